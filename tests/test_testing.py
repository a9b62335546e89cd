"""The conformance checkers pass for the shipped parts and fail clearly on broken doubles."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cellbrain
from cellbrain.observations import HoverEvent, Observation
from cellbrain.policies import POLICIES
from cellbrain.policies.costs import Costs
from cellbrain.statemachine import StateMachine, TickInput
from cellbrain.states import state
from cellbrain.testing import (
    ConformanceError,
    FakeArm,
    ScriptedOperator,
    check_arm,
    check_machine,
    check_perception,
    check_policy,
)
from cellbrain.workspace import Workspace


def test_the_shipped_parts_conform(flags, rules):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    check_arm(arm, arm.advance)
    check_perception(ScriptedOperator(FakeArm(ws), ws, flags.flag("Peru")))
    costs = Costs((3.7, 4.9), (4.2, 8.0), (3.3, 2.5))  # the bayes policy's (measured: cellbrain costs)
    for name in POLICIES:
        check_policy(cellbrain.make_policy(name, flags=flags, rules=rules, target="Peru", costs=costs), flags)
    check_machine(StateMachine, flags)


def test_the_pybullet_arm_and_perception_conform(flags, rules):
    from cellbrain.sim import SimConfig, Simulation

    with Simulation(SimConfig(flags=flags, rules=rules)) as sim:
        ep = sim.start(0, 1)

        def step(dt: float) -> None:
            for _ in range(round(dt * 240)):
                sim.arm.control()
                sim.world.step()

        check_arm(sim.arm, step)
        check_perception(ep.perception, (sim.world.t, sim.world.t))
    with Simulation(SimConfig(flags=flags, rules=rules, perception="camera")) as sim:
        ep = sim.start(0, 1)
        check_perception(ep.perception, (0.0, 0.1))


class NoWait(FakeArm):
    def status(self):
        s = super().status()
        return cellbrain.ArmStatus(busy=False, holding=s.holding, tool=s.tool, tool_velocity=s.tool_velocity)


class BlockHolder(FakeArm):
    def status(self):
        s = super().status()
        return cellbrain.ArmStatus(busy=s.busy, holding="red#1", tool=s.tool, tool_velocity=s.tool_velocity)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("arm", "message"),
    [
        (
            NoWait,
            "NoWait: status().busy is False right after move(); it must stay True until the motion ends",
        ),
        (BlockHolder, "BlockHolder: ArmStatus.holding must be a bool, found str"),
    ],
)
def test_check_arm_names_the_broken_promise(flags, arm, message):
    a = arm(Workspace.grid(flags))
    with pytest.raises(ConformanceError) as err:
        check_arm(a, a.advance)
    assert str(err.value) == message


class Repeating:
    def __init__(self) -> None:
        self.seq = 0

    def observe(self, t):
        return Observation(t=t, hovers=(HoverEvent(color="red", seq=1),))


class Late:
    def observe(self, t):
        return Observation(t=t + 1)


class Truthy:
    """Builds its observation with ``model_copy``, which skips pydantic's checks."""

    def observe(self, t):
        return Observation(t=t).model_copy(update={"stock": {"red": True}, "hand": (0.5, "x", 0.3)})


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (Repeating(), "Repeating: hover seq numbers must increase and never repeat, found [1, 1, 1]"),
        (Late(), "Late: observe(0.0) returned an observation at t=1.0; report the time asked"),
        (
            Truthy(),
            "Truthy: observe() returned an Observation with stock.red: Input should be a whole number, "
            "not a truth value (found True); hand.1: Input should be a valid number, unable to parse "
            "string as a number (found 'x')",
        ),
    ],
)
def test_check_perception_names_the_broken_promise(source, message):
    with pytest.raises(ConformanceError) as err:
        check_perception(source)
    assert str(err.value) == message


class Worst:
    name = "worst"
    anticipates_first = False

    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
        return [cellbrain.Candidate("red", 0.1), cellbrain.Candidate("white", 0.9)]


class Strict:
    name = "strict"
    anticipates_first = False

    def candidates(self, *, delivered=(), rejected=(), stock=None):
        return []


class Nowhere:
    """Proposes nothing and waits at a weight of NaN."""

    name = "nowhere"
    anticipates_first = False

    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
        return []

    def standby(self, **context):
        return {"red": float("nan")}


class Numpy(Nowhere):
    """Scores and waits in numpy's numbers: both are numbers."""

    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
        return [cellbrain.Candidate("red", np.float32(0.9)), cellbrain.Candidate("white", np.float64(0.1))]

    def standby(self, **context):
        return {"red": np.float32(1.0)}


def test_check_policy_takes_numpy_numbers(flags):
    check_policy(Numpy(), flags)


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        (Worst(), "Worst: candidates() must be best first with finite scores, found [0.1, 0.9]"),
        (Strict(), "Strict: candidates() must take keyword context (**context): "),
        (
            Nowhere(),
            "Nowhere: policy 'nowhere': standby() must return a mapping colour -> weight "
            "(a finite number >= 0); found nan (a float) for 'red'",
        ),
    ],
)
def test_check_policy_names_the_broken_promise(flags, policy, message):
    with pytest.raises(ConformanceError) as err:
        check_policy(policy, flags)
    assert str(err.value).startswith(message)


class Lazy(StateMachine):
    """Never starts a fetch."""

    @state(initial=True, takes_requests=True, to=("picking_up",))
    def idle(self, inp: TickInput) -> None:
        pass


def test_check_machine_names_the_broken_promise(flags):
    with pytest.raises(ConformanceError) as err:
        check_machine(Lazy, flags)
    assert str(err.value) == "Lazy: a Fetch in 'idle' started nothing (still takes requests)"


def test_check_arm_fails_an_arm_that_does_not_report_its_tool(flags):
    """Regression (issue 14, item 4): such an arm passed, and the monitor never held it."""
    import dataclasses

    from cellbrain.arm import Pose
    from cellbrain.testing import ConformanceError, FakeArm, check_arm
    from cellbrain.workspace import Workspace

    class NoToolArm(FakeArm):
        def status(self):
            return dataclasses.replace(super().status(), tool=None, tool_velocity=None)

    arm = NoToolArm(Workspace.grid(flags))
    with pytest.raises(ConformanceError, match=r"NoToolArm: status\(\)\.tool is None: report the tool"):
        check_arm(arm, arm.advance, pose=Pose(0.3, 0.0, 0.55))


@pytest.mark.parametrize("rest", [-1.0, math.nan])
def test_check_arm_fails_an_arm_that_claims_an_impossible_time_to_rest(flags, rest):
    """The separation monitor lets a tool end a motion that comes to rest sooner than a stop
    would: an arm that claimed a negative or non-finite time must not pass."""
    import dataclasses

    from cellbrain.arm import Pose
    from cellbrain.testing import ConformanceError, FakeArm, check_arm
    from cellbrain.workspace import Workspace

    class Claims(FakeArm):
        def status(self):
            return dataclasses.replace(super().status(), time_to_rest=rest)

    arm = Claims(Workspace.grid(flags))
    message = rf"Claims: status\(\)\.time_to_rest is {rest!r}: give the seconds \(>= 0\)"
    with pytest.raises(ConformanceError, match=message):
        check_arm(arm, arm.advance, pose=Pose(0.3, 0.0, 0.55))
