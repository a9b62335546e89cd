"""A tool cell as a plugin: the operator holds a tool and the robot brings the part it needs,
recognised from hand keypoints alone.

Run it in the pybullet cell (it needs the grasp extra for torch)::

    cellbrain simulate --plugin examples/tool_handover.py --perception tools --policy tools \\
        --flags examples/tool_cell_flags.yaml --rules examples/tool_cell_rules.yaml

- ``tools`` perception: the ground-truth source of the cell, plus the operator's right-hand
  keypoints (from the synthetic generator, as MediaPipe would give them) for the tool that
  goes with the part they need next, through the shipped grasp classifier and a
  sliding-window vote; the result is the observation's ``grasped``.
- ``tools`` policy: the YAML rules (``grasped: screwdriver`` -> ``screws``, ...), allowed to
  anticipate the first (here: only) stripe of a flag.

``python examples/tool_handover.py`` builds each tool's part once and prints how long the
robot took and whether the operator had to ask.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import asset

HERE = Path(__file__).resolve()
PARTS = {"screwdriver": "screws", "bottle": "funnel", "phone": "charger", "cube": "lid"}
TOOL_FOR = {part: tool for tool, part in PARTS.items()}


class ToolPerception:
    """The cell's perception plus the grasped tool, recognised from a keypoint stream."""

    def __init__(self, oracle: Any, operator: Any, rng: np.random.Generator) -> None:
        from cellbrain.grasp.store import load_model
        from cellbrain.grasp.stream import GraspStream
        from cellbrain.grasp.synth import generate

        model, classes, _ = load_model(asset("models", "grasp_cnn.pt"))
        self.oracle, self.operator = oracle, operator
        self.stream = GraspStream(model, classes)
        self.frames = generate(users=1, sessions=1, frames=600, seed=int(rng.integers(1 << 30)), drop=0.1)
        self.i = 0

    def observe(self, t: float) -> cellbrain.Observation:
        obs = self.oracle.observe(t)
        need = self.operator.needed()
        frame = None
        if need is not None and self.operator.carrying is None:
            frames = self.frames[(TOOL_FOR[need], 1, 1)]
            frame = frames[self.i % len(frames)]
            self.i += 1
        return obs.model_copy(update={"grasped": self.stream.update(frame)})


def tool_perception(*, world: Any, operator: Any, oracle: Any, rng: np.random.Generator) -> ToolPerception:
    """the grasped tool from hand keypoints (plugin example)"""
    return ToolPerception(oracle, operator, rng)


def tools(
    flags: cellbrain.FlagSet | None = None, rules: cellbrain.RuleSet | None = None, **context: Any
) -> Any:
    """the YAML rules, anticipating a flag's first stripe (plugin example)"""
    if rules is None:
        raise TypeError("the tools policy needs rules= (give --rules)")
    return cellbrain.make_policy("rules", flags=flags, rules=rules, anticipate_first=True)


perception = {"tools": tool_perception}
policies = {"tools": tools}
palette = {
    "screws": (0.6, 0.6, 0.65),
    "funnel": (0.9, 0.5, 0.1),
    "charger": (0.1, 0.1, 0.1),
    "lid": (0.2, 0.4, 0.9),
}


def main(seed: int = 3) -> list[dict[str, Any]]:
    """Build each tool's part once in the pybullet cell, with this file as the plugin."""
    from cellbrain.plugins import load_plugin
    from cellbrain.sim import SimConfig, Simulation

    flags = cellbrain.load_flags(HERE.with_name("tool_cell_flags.yaml"))
    rules = cellbrain.load_rules(HERE.with_name("tool_cell_rules.yaml"), flags=flags)
    config = SimConfig(
        flags=flags, rules=rules, policy="tools", perception="tools", plugins=[load_plugin(HERE)], max_time=60
    )
    results = []
    with Simulation(config) as sim:
        for i, part in enumerate(PARTS.values()):
            m = sim.run_episode(i, seed, target=part)
            results.append(m)
            print(
                f"operator holds the {TOOL_FOR[part]:<12} -> robot brought {'-'.join(m['built']) or '-':<8} "
                f"in {m['makespan_s']:5.1f} s, {m['explicit_requests']} explicit requests"
            )
    return results


if __name__ == "__main__":
    main()
