"""The state machine driving the pybullet arm: preemption, returns, re-targeting."""

from __future__ import annotations

import pytest

from cellbrain.facts import Abort, Fetch, Retarget
from cellbrain.observations import Observation
from cellbrain.sim.episode import STEPS
from cellbrain.statemachine import Delivered, Returned, StateMachine, TickInput


class Harness:
    def __init__(self, world, arm):
        self.world, self.arm = world, arm
        self.machine = StateMachine(arm, world.workspace)
        self.events = []

    def tick(self, *decisions, side="right"):
        inp = TickInput(
            self.world.t, list(decisions), Observation(t=self.world.t, user_side=side), self.arm.status()
        )
        self.events += self.machine.step(inp)
        for _ in range(STEPS):
            self.arm.control()
            self.world.step()

    def until(self, cond, limit=400, side="right"):
        for _ in range(limit):
            if cond():
                return
            self.tick(side=side)
        raise AssertionError(f"condition not met; state {self.machine.state}")


@pytest.mark.parametrize(
    ("state", "after_grasp"),
    [("picking_up", False), ("picking_up", True), ("moving_closer", True), ("putting_down", True)],
)
def test_wrong_guess_in_each_moving_state_returns_block_to_its_slot(world, arm, state, after_grasp):
    h = Harness(world, arm)
    h.tick(Fetch(color="white", why="test"))
    h.until(lambda: h.machine.state == state and (h.machine.holding is not None) == after_grasp)
    if state == "putting_down":
        h.tick()  # on the way down, still holding
    h.tick(Abort(reason="wrong_guess", color="white"))
    assert h.machine.state == "stop_wrong_guess"
    h.until(lambda: h.machine.state == "idle")
    assert world.in_stock("white#1")
    assert not arm.status().holding
    assert not any(isinstance(e, Delivered) for e in h.events)
    assert any(isinstance(e, Returned) for e in h.events) == after_grasp


def test_side_switch_while_moving_closer_retargets(world, arm):
    h = Harness(world, arm)
    h.tick(Fetch(color="green", why="test"))
    h.until(lambda: h.machine.state == "moving_closer")
    h.tick()
    h.tick(Retarget(side="left"), side="left")
    assert h.machine.state == "stop_side_switch"
    h.until(lambda: h.machine.state == "idle", side="left")
    assert [e for e in h.events if isinstance(e, Delivered)] == [Delivered("green#1", "green", "left")]
    assert world.at("green#1", world.workspace.handover["left"])
    states = [t.target for t in h.machine.transitions]
    assert states.index("stop_side_switch") < states.index("putting_down")
