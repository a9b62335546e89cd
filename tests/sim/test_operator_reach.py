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
