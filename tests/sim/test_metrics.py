from __future__ import annotations

import pytest

from cellbrain.sim.metrics import fluency, intervals_from_samples, merge, overlap


def test_merge_and_overlap():
    assert merge([(3, 5), (0, 1), (4, 6), (9, 12)], 10) == [(0, 1), (3, 6), (9, 10)]
    assert overlap([(0, 4), (6, 8)], [(2, 7)]) == 3


def test_fluency_by_hand():
    # robot 0-4, human 5-6 (waited 1 s), robot 7-9 (waited 1 s), human 9.5-10 (waited 0.5 s)
    f = fluency(human=[(5, 6), (9.5, 10)], robot=[(0, 4), (7, 9)], t_end=10)
    assert f["human_idle"] == pytest.approx(0.85)
    assert f["robot_idle"] == pytest.approx(0.4)
    assert f["concurrent_activity"] == 0
    assert f["functional_delay"] == pytest.approx(0.25)


def test_overlapping_work_has_no_delay():
    f = fluency(human=[(4, 6), (9, 10)], robot=[(0, 4), (5, 9)], t_end=10)
    assert f["concurrent_activity"] == pytest.approx(0.1)
    assert f["functional_delay"] == 0


def test_samples_to_intervals():
    samples = [(0.0, False), (0.1, True), (0.2, True), (0.3, False), (0.4, True)]
    assert intervals_from_samples(samples, 0.1) == [(0.1, 0.3), (0.4, 0.5)]
