"""The intent estimate from a hand's partial path."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.intent import IntentEstimator

SIGNALS = {c: (0.88, -0.30 + 0.085 * i) for i, c in enumerate(["red", "white", "green", "violet"])}


def reach(est: IntentEstimator, start, goal, steps: int = 20, speed: float = 0.8) -> list[str | None]:
    start, goal = np.array(start), np.array(goal)
    n = np.linalg.norm(goal - start)
    out = []
    for k in range(steps + 1):
        p = start + (goal - start) * min(1.0, k * 0.1 * speed / n)
        out.append(est.update(k * 0.1, (float(p[0]), float(p[1]), 0.2)))
    return out


def test_a_reaching_hand_names_its_target_early():
    for color, (x, y) in SIGNALS.items():
        got = reach(IntentEstimator(SIGNALS), (1.2, 0.0), (x, y), steps=4)
        assert got[0] is None and got[2:] == [color] * 3, color  # after two ticks of motion


def test_a_still_or_unseen_hand_has_no_intent():
    est = IntentEstimator(SIGNALS)
    assert [est.update(t / 10, (1.2, 0.0, 0.2)) for t in range(5)] == [None] * 5
    assert est.update(0.6, None) is None
    away = reach(IntentEstimator(SIGNALS), (1.0, 0.0), (1.5, 0.0), steps=4)  # moving away from them
    assert away == [None] * 5


@settings(max_examples=50, deadline=None)
@given(st.floats(1.0, 1.4), st.floats(-0.5, 0.5), st.sampled_from(sorted(SIGNALS)))
def test_from_anywhere_in_front_the_last_half_of_a_reach_is_named(x0, y0, color):
    goal = SIGNALS[color]
    got = reach(IntentEstimator(SIGNALS), (x0, y0), goal, steps=30, speed=0.6)
    n = int(np.ceil(np.hypot(goal[0] - x0, goal[1] - y0) / 0.06))  # ticks until arrival
    late = got[n // 2 + 1 : n]
    assert all(g == color for g in late), (got, n)


def test_the_intent_is_a_fact_rules_can_read(flags):
    import cellbrain
    from cellbrain.engine import Engine, RobotSnapshot
    from cellbrain.facts import Intent
    from cellbrain.memory import TaskMemory
    from cellbrain.observations import Observation

    engine = Engine(cellbrain.make_policy("reactive", flags=flags))
    robot = RobotSnapshot(state="idle", takes_requests=True)
    facts = engine.snapshot_facts(
        Observation(stock=dict(flags.inventory), intent="white"), TaskMemory(), robot
    )
    assert [f["color"] for f in facts if isinstance(f, Intent)] == ["white"]
    facts = engine.snapshot_facts(Observation(stock=dict(flags.inventory)), TaskMemory(), robot)
    assert not any(isinstance(f, Intent) for f in facts)
