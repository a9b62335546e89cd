"""A second cell built with the public API: the operator picks up a tool and the robot brings
the part that tool needs, recognised from hand keypoints alone.

The operator's right-hand keypoints (here from the synthetic generator, as MediaPipe would
give them) go through the shipped grasp classifier with a sliding-window vote; the
resulting ``Grasped`` observation drives four YAML rules in the pybullet cell:
screwdriver -> screws, bottle -> funnel, phone -> charger, cube -> lid.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import asset
from cellbrain.cell import Cell
from cellbrain.engine import Engine
from cellbrain.flags import parse_flags
from cellbrain.grasp.store import load_model
from cellbrain.grasp.stream import GraspStream
from cellbrain.grasp.synth import generate
from cellbrain.observations import Observation
from cellbrain.rules import parse_rules
from cellbrain.sim.arm import PybulletArm
from cellbrain.sim.episode import STEPS
from cellbrain.sim.layout import load_layout
from cellbrain.sim.world import SimWorld
from cellbrain.statemachine import Delivered, StateMachine

PARTS = {"screwdriver": "screws", "bottle": "funnel", "phone": "charger", "cube": "lid"}
INVENTORY = "inventory: {screws: 2, funnel: 1, charger: 1, lid: 1}\nflags:\n" + "".join(
    f"  {p}: [{p}]\n" for p in PARTS.values()
)
RULES = "rules:\n" + "".join(
    f"  - name: {tool}-needs-{part}\n"
    f"    when: {{grasped: {tool}, min_confidence: 0.8}}\n"
    f"    then: {{fetch: {part}}}\n"
    for tool, part in PARTS.items()
)


class ToolBench:
    """Perception for this cell: stock from the scene, the grasped tool from the keypoint stream."""

    def __init__(self, world: SimWorld, stream: GraspStream) -> None:
        self.world, self.stream = world, stream
        self.frame: Any = None

    def observe(self, t: float) -> Observation:
        stock = dict.fromkeys(self.world.flags.inventory, 0)
        for name, block in self.world.blocks.items():
            stock[block.color] += int(self.world.in_stock(name))
        grasped = self.stream.update(self.frame)
        return Observation(t=t, stock=stock, grasped=grasped, user_side="right")


def main(
    tools: tuple[str, ...] = ("screwdriver", "phone", "bottle", "cube"), seed: int = 3
) -> list[dict[str, Any]]:
    flags = parse_flags(INVENTORY, "tool_cell.yaml")
    rules = parse_rules(RULES, "tool_rules.yaml", flags=flags)
    model, classes, card = load_model(asset("models", "grasp_cnn.pt"))
    world = SimWorld(load_layout(), flags)
    world.setup()
    arm = PybulletArm(world)
    arm.setup()
    bench = ToolBench(world, GraspStream(model, classes))
    policy = cellbrain.make_policy("rules", flags=flags, rules=rules, anticipate_first=True)
    cell = Cell(
        engine=Engine(policy), machine=StateMachine(arm, world.workspace), perception=bench, clock=world
    )
    cell.setup()
    frames = generate(users=1, sessions=1, frames=400, seed=seed, drop=0.1)
    results = []
    try:
        for k, tool in enumerate(tools):
            stream = iter(frames[(tool, 1, 1)])
            delivered, start, fetched = None, world.t, []
            while delivered is None and world.t - start < 60:
                bench.frame = next(stream, None)
                record = cell.tick()
                fetched += [d["color"] for d in record.decisions if type(d).__name__ == "Fetch"]
                delivered = next((e for e in record.events if isinstance(e, Delivered)), None)
                for _ in range(STEPS):
                    arm.control()
                    world.step()
            results.append(
                {
                    "tool": tool,
                    "delivered": delivered.color if delivered else None,
                    "fetched": fetched,
                    "seconds": round(world.t - start, 1),
                }
            )
            print(
                f"operator holds the {tool:<12} -> robot brought {results[-1]['delivered']} "
                f"in {results[-1]['seconds']} s"
            )
            if delivered is not None:  # the operator takes the part away; the hand leaves the tool
                world.move_body(world.blocks[delivered.block].body, (1.15, 0.45 - 0.07 * k, 0.025))
            cell.new_flag()
            bench.frame = None
            for _ in range(bench.stream.hold + 2):
                cell.tick()
                for _ in range(STEPS):
                    arm.control()
                    world.step()
    finally:
        world.close()
    print(
        f"classifier: {card.get('arch')} with {card.get('parameters')} parameters, "
        f"test accuracy {card.get('test', {}).get('accuracy')} on synthetic data"
    )
    return results


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
