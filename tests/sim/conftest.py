from __future__ import annotations

import pytest

from cellbrain.sim.arm import PybulletArm
from cellbrain.sim.layout import load_layout
from cellbrain.sim.world import SimWorld


@pytest.fixture
def world(flags):
    w = SimWorld(load_layout(), flags)
    w.setup()
    yield w
    w.close()


@pytest.fixture
def arm(world):
    a = PybulletArm(world)
    a.setup()
    return a


def run_until_idle(arm: PybulletArm, limit: float = 15.0) -> float:
    """Step physics until the arm is not busy; return the simulated seconds it took."""
    w = arm.world
    t0 = w.t
    while arm.status().busy and w.t - t0 < limit:
        arm.control()
        w.step()
    for _ in range(12):
        arm.control()
        w.step()
    return w.t - t0
