"""The simulated arm's speed limiter: the tool keeps under the cap it is given, all along a move."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cellbrain.sim import kinematics as K
from cellbrain.sim.arm import step_world

TICK_STEPS = 24  # physics steps in a control tick (0.1 s)


def test_batched_positions_are_forward_kinematics():
    qs = np.random.default_rng(3).uniform(-math.pi, math.pi, (50, 6))
    expected = np.array([K.forward(q)[:3, 3] for q in qs])
    assert np.abs(K.positions(qs) - expected).max() < 1e-12


def capped_speeds(world, arm, target, cap: float, ticks: int = 60) -> list[float]:
    """The tool speed at every physics step of a move to ``target``, with ``cap`` given every tick."""
    arm.limit_speed(cap)
    arm.move(target)
    speeds = []
    for _ in range(ticks):
        arm.limit_speed(cap)
        for _ in range(TICK_STEPS):
            step_world(arm, 1)
            speeds.append(math.hypot(*arm.tcp_motion()[1]))
        if not arm.status().busy:
            break
    return speeds


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
@pytest.mark.parametrize("cap", [0.04, 0.15, 0.5])
def test_a_capped_move_from_rest_never_goes_faster_than_the_cap(world, arm, cap):
    """Regression: the limiter corrected only the measured speed, once a tick, so a move that
    started under the cap accelerated to 2.5 times it before the next correction."""
    ws = world.workspace
    speeds = capped_speeds(world, arm, ws.slots[-1].pose.above(ws.approach), cap)
    assert max(speeds) <= cap
    assert max(speeds) > 0.6 * cap  # it does move at what the cap allows


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
def test_a_cap_that_rises_lets_the_arm_speed_up_only_as_far_as_the_new_cap(world, arm):
    ws = world.workspace
    arm.move(ws.slots[-1].pose.above(ws.approach))
    peak = {0.05: 0.0, 0.3: 0.0}
    for tick in range(80):
        cap = 0.05 if tick < 10 else 0.3
        arm.limit_speed(cap)
        for _ in range(TICK_STEPS):
            step_world(arm, 1)
            peak[cap] = max(peak[cap], math.hypot(*arm.tcp_motion()[1]))
        if not arm.status().busy:
            break
    assert peak[0.05] <= 0.05 and peak[0.3] <= 0.3
    assert peak[0.3] > 0.2  # it did speed up again


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
def test_no_cap_moves_at_the_nominal_joint_speeds(world, arm):
    ws = world.workspace
    arm.limit_speed(0.1)
    arm.limit_speed(None)
    arm.move(ws.slots[-1].pose.above(ws.approach))
    assert np.array_equal(arm.max_velocity, arm.base_velocity)


# A state recorded in the soak (seed 2026, erratic operator, `dropout:3/6`, episode 410): a
# 0.3 mrad move planned while the arm still moved, on which ruckig 0.19 raises "error in step 2
# in dof: 2 for t sync" under time synchronisation. Floats exact (hex).
_TINY_MOVE = {
    "q": ["0x1.bc50f948b02d7p+0", "-0x1.6bcee19af970dp-1", "0x1.c521246bf41dfp-1",
          "-0x1.beb890bab6e0ap+0", "-0x1.921fa4ce4f5a0p+0", "0x1.518a0e5861672p-3"],
    "dq": ["-0x1.45cbc6a53e43cp-22", "-0x1.056710d36c942p-6", "-0x1.0e181264ada9ep-6",
           "0x1.0e181264adaa0p-6", "0x1.aaaef54d1893fp-24", "-0x1.4c8aafb60149fp-22"],
    "ddq": ["0x0.0p+0", "0x1.0cb7eacb8ac04p-1", "0x1.68100be7911c0p-1",
            "-0x1.68100be7911c0p-1", "0x0.0p+0", "0x0.0p+0"],
    "target": ["0x1.bc50f90bc6b1fp+0", "-0x1.6bf082d59123bp-1", "0x1.c4ff5fe8677cdp-1",
               "-0x1.bea7ae78f0901p+0", "-0x1.921fa4ba52b59p+0", "0x1.518a0c6702940p-3"],
    "max_velocity": ["0x1.1cfe5f8b8e34dp-1"] * 2 + ["0x1.ab7d8f51554f5p-1"] * 4,
}  # fmt: skip


def _recorded(name: str) -> np.ndarray:
    return np.array([float.fromhex(x) for x in _TINY_MOVE[name]])


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
def test_a_move_ruckig_cannot_synchronise_is_planned_joint_by_joint(world, arm):
    """Regression: ruckig raised on this input and the exception faulted the cell (twice in
    the 1,000-episode soak)."""
    from ruckig import InputParameter, Ruckig, RuckigError, Trajectory

    inp = InputParameter(6)
    inp.current_position, inp.current_velocity = _recorded("q"), _recorded("dq")
    inp.current_acceleration, inp.target_position = _recorded("ddq"), _recorded("target")
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = _recorded("max_velocity"), [2.0] * 6, [15.0] * 6
    with pytest.raises(RuckigError):  # the library's own failure, still there
        Ruckig(6).calculate(inp, Trajectory(6))
    arm.q, arm.dq, arm.ddq = _recorded("q"), _recorded("dq"), _recorded("ddq")
    arm.max_velocity = _recorded("max_velocity")
    arm._plan_once(_recorded("target"))
    assert arm.error is None and arm.plan is not None
    end, velocity, _ = arm.plan.traj.at_time(arm.plan.traj.duration)
    assert np.abs(np.array(end) - _recorded("target")).max() < 1e-9
    assert np.abs(np.array(velocity)).max() < 1e-9


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
def test_a_stop_without_a_braking_trajectory_holds_the_arm_where_it_is(world, arm, monkeypatch):
    """Regression: when ruckig found no braking profile the arm went on with its motion (its
    old plan kept), and a ``RuckigError`` there left it moving under a faulted cell."""
    from ruckig import RuckigError

    ws = world.workspace
    arm.move(ws.slots[-1].pose.above(ws.approach))
    for _ in range(5):
        arm.limit_speed(None)
        step_world(arm, TICK_STEPS)
    assert math.hypot(*arm.tcp_motion()[1]) > 0.1  # moving

    def fail(*_args):
        raise RuckigError("[ruckig] error in step 2")

    monkeypatch.setattr(arm, "otg", type("Failing", (), {"calculate": staticmethod(fail)})())
    arm.stop("controlled")
    held = arm.tcp_pose()[0].copy()
    step_world(arm, TICK_STEPS)
    assert math.hypot(*arm.tcp_motion()[1]) < 1e-9
    assert np.abs(arm.tcp_pose()[0] - held).max() < 1e-9
    assert not arm.status().busy


@pytest.mark.parametrize("world", ["kinematic"], indirect=True)
def test_a_speed_limit_that_is_not_a_number_is_a_limit_of_zero(world, arm):
    """Regression: a NaN cap compared false with every speed and left the arm unlimited."""
    ws = world.workspace

    def speeds(limit: float | None) -> list[float]:
        arm.setup()
        arm.move(ws.slots[-1].pose.above(ws.approach))
        out = []
        for _ in range(15):
            arm.limit_speed(limit)
            step_world(arm, TICK_STEPS)
            out.append(math.hypot(*arm.tcp_motion()[1]))
        return out

    unlimited, nan, zero = speeds(None), speeds(float("nan")), speeds(0.0)
    assert max(unlimited) > 0.5
    assert nan == zero
    assert max(nan) < 0.05
