"""The state machine's paths on the simulated UR10e: where the gripper goes between blocks."""

from __future__ import annotations

import pytest

from cellbrain.facts import Fetch, Prepare
from cellbrain.observations import Observation
from cellbrain.safety import CLEAR
from cellbrain.sim.episode import STEPS
from cellbrain.statemachine import StateMachine, TickInput

BLOCK_HALF = 0.025  # m: a block's half height


def clearance(world, path, skip: str) -> float:
    """The gripper's least height over the top of any block but ``skip`` it passed above."""
    least = 1.0
    for name, block in world.blocks.items():
        if name == skip:
            continue
        bx, by, bz = world.position(block.body)
        for x, y, z in path:
            if abs(x - bx) < 0.06 and abs(y - by) < 0.06:
                least = min(least, z - (bz + BLOCK_HALF))
    return least


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
@pytest.mark.parametrize(("standby", "wanted"), [("yellow", "red"), ("white", "red")])
def test_a_fetch_while_the_arm_heads_for_a_standby_pose_keeps_clear_of_the_stock(world, arm, standby, wanted):
    """Regression: the pick was planned from the arm's motion towards the standby pose; such a
    path is no straight line: these two swept 2 mm into a block's top (yellow) and to 15 mm over
    one (white), the gripper 2 mm over the table. The arm now stops first and plans the pick from rest."""
    machine = StateMachine(arm, world.workspace)

    def tick(*decisions):
        inp = TickInput(
            world.t, list(decisions), Observation(t=world.t, user_side="right"), arm.status(), CLEAR
        )
        machine.step(inp)
        path = []
        for _ in range(STEPS):
            arm.control()
            world.step()
            path.append(arm.tcp_motion()[0])
        return path

    wait = Prepare(color=standby, colors=(standby,), weights=(1.0,), why="test")
    for _ in range(10):
        tick(wait)
    assert machine.state == "preparing" and arm.status().busy  # still on its way
    path = tick(Fetch(color=wanted, why="test"))
    slot = machine.fetching
    for _ in range(60):  # until the pick's first move is done
        path += tick()
        if machine.current is not None and machine.current.pose == slot.pose:
            break
    else:
        pytest.fail(f"the arm did not reach above {slot.block} (in {machine.state!r})")
    assert clearance(world, path, slot.block) > 0.1
