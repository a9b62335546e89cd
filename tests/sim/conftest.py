from __future__ import annotations

import pytest

from cellbrain.sim.arm import PybulletArm
from cellbrain.sim.kinematic_arm import KinematicArm
from cellbrain.sim.layout import load_layout
from cellbrain.sim.world import SimWorld


@pytest.fixture
def world(request, flags):
    """The pybullet scene; ``parametrize("world", ["kinematic"], indirect=True)`` for kinematic mode."""
    w = SimWorld(load_layout(), flags, physics=getattr(request, "param", "physics"))
    w.setup()
    yield w
    w.close()


@pytest.fixture
def arm(world):
    a = (KinematicArm if world.kinematic else PybulletArm)(world)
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
