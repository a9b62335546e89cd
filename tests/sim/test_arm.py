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
