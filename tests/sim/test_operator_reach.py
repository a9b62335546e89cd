from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cellbrain.sim import profile
from cellbrain.sim.operator import Reach


def test_a_human_like_reach_is_bell_shaped_bowed_and_ends_on_its_target():
    human = profile("human")
    assert human.human_reaches and not profile("default").human_reaches
    reach = Reach.plan((1.2, -0.3, 0.2), (0.88, 0.1, 0.08), human, np.random.default_rng(3))
    length = math.dist(reach.start, reach.target)
    points, t = [reach.start], 0.0
    while not reach.done:
        pos, left = reach.advance(0.01)
        points.append(pos)
        t += 0.01 - left
    assert points[-1] == reach.target and t == pytest.approx(reach.duration)
    speeds = [math.dist(a, b) / 0.01 for a, b in itertools.pairwise(points)]
    peak = int(np.argmax(speeds))
    assert 0.4 < peak / len(speeds) < 0.6  # the speed peaks half-way (minimum jerk)
    assert speeds[0] < 0.1 * max(speeds) and speeds[-1] < 0.1 * max(speeds)  # starts and ends slow
    mid = reach.at(0.5)
    straight = [(a + b) / 2 for a, b in zip(reach.start, reach.target, strict=True)]
    assert math.dist(mid[:2], straight[:2]) == pytest.approx(math.hypot(*reach.bow))  # bowed
    assert 0 < math.hypot(*reach.bow) < 0.3 * length


def test_reach_durations_vary_around_the_profiles_mean_speed():
    human = profile("human")
    rng = np.random.default_rng(0)
    durations = [Reach.plan((0, 0, 0), (0.4, 0, 0), human, rng).duration for _ in range(400)]
    assert np.median(durations) == pytest.approx(0.4 / human.hand_speed, rel=0.05)
    assert np.std(np.log(durations)) == pytest.approx(human.reach_variability, rel=0.15)


def test_a_carried_block_passes_over_the_stripes_already_on_the_flag(flags, rules):
    """Regression (stop 45): the operator carried a block 3.5 cm above the table (its hand at
    0.12 m), lower than the 5 cm stripes already placed, so a bowed human reach swept it through
    one (physics soak, seed 9494, episode 85: 'dark_blue#1 moved off the flag'). Checked here
    on the kinematic cell, tick by tick, over human and straight-line operators."""
    from cellbrain.sim import SimConfig, Simulation

    clashes: list[tuple[float, str, str]] = []

    def watch(ep, record):
        op, world = ep.operator, sim.world
        if op.carrying is None:
            return
        size = world.layout.block_size
        cx, cy, cz = world.position(world.blocks[op.carrying].body)
        for name in op.on_flag:
            x, y, z = world.position(world.blocks[name].body)
            if abs(cx - x) < size and abs(cy - y) < size and cz - size / 2 < z + size / 2:
                clashes.append((round(world.t, 2), op.carrying, name))

    for who in ("human", "default"):
        config = SimConfig(flags=flags, rules=rules, operator=profile(who), physics="kinematic")
        with Simulation(config) as sim:
            sim.on_tick.append(watch)
            done = [sim.run_episode(i, 45)["completed"] for i in range(6)]
        assert all(done)
    assert clashes == []
