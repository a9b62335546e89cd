"""The intent estimate from a hand's partial path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.intent import ELSEWHERE, IntentEstimator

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


def human_reach(est: IntentEstimator, start, goal, bow: float, dt: float = 0.05, until: float = 1.0):
    """A minimum-jerk reach bowed sideways by ``bow`` x its length: (phase, intent) per sample."""
    start, goal = np.array(start), np.array(goal)
    d = goal - start
    length = float(np.linalg.norm(d))
    side = np.array([-d[1], d[0]]) / length
    duration = length / 0.8
    out = []
    for k in range(int(duration / dt) + 2):
        tau = min(1.0, k * dt / duration)
        if tau > until:
            break
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        p = start + d * s + side * bow * length * 4 * s * (1 - s)
        out.append((tau, est.update(k * dt, (float(p[0]), float(p[1]), 0.2))))
    return out


@settings(max_examples=60, deadline=None)
@given(st.floats(1.1, 1.4), st.floats(-0.4, 0.4), st.sampled_from(sorted(SIGNALS)), st.floats(-0.05, 0.05))
def test_a_human_like_reach_is_named_once_it_slows_down(x0, y0, color, bow):
    got = human_reach(IntentEstimator(SIGNALS), (x0, y0), SIGNALS[color], bow)
    late = [intent for tau, intent in got if 0.8 <= tau < 1.0 and intent is not None]
    assert late and all(intent == color for intent in late), got  # (a hand at rest names nothing)


def test_the_evidence_is_a_posterior_over_every_goal_and_elsewhere():
    est = IntentEstimator(SIGNALS, others={"flag": (1.02, 0.0)})
    human_reach(est, (1.3, 0.2), SIGNALS["white"], 0.0, until=0.7)
    assert set(est.evidence) == {*SIGNALS, "flag", ELSEWHERE}
    assert sum(est.evidence.values()) == pytest.approx(1.0)
    assert max(est.evidence, key=est.evidence.get) == "white"
    assert 0.5 < est.progress < 1.0


def test_a_hand_still_fast_over_a_block_is_heading_beyond_it():
    # from the right end of the row toward violet, the hand passes over green at full speed
    start, goal = (0.95, -0.45), SIGNALS["violet"]
    got = human_reach(IntentEstimator(SIGNALS), start, goal, 0.0, dt=0.02)
    late = [intent for tau, intent in got if 0.85 <= tau < 1.0 and intent is not None]
    assert late and all(intent == "violet" for intent in late)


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


def test_it_learns_how_much_this_operator_bows_and_reads_a_straight_reacher_sooner():
    naive = IntentEstimator(SIGNALS)
    assert naive.bow_sd == 0.1 and naive.bows == []
    learnt = IntentEstimator(SIGNALS)
    for i, color in enumerate(["red", "green", "white", "violet"]):
        est_t = 10.0 * i
        # feed the reach with this estimator's own clock
        start, goal = np.array((1.19, -0.30)), np.array(SIGNALS[color])
        d = goal - start
        duration = float(np.linalg.norm(d)) / 0.8
        for k in range(int(duration / 0.05) + 2):
            tau = min(1.0, k * 0.05 / duration)
            s = tau**3 * (10 - 15 * tau + 6 * tau**2)
            p = start + d * s
            learnt.update(est_t + k * 0.05, (float(p[0]), float(p[1]), 0.2))
        for k in range(8):
            learnt.update(est_t + duration + 0.1 + 0.05 * k, (float(goal[0]), float(goal[1]), 0.2))
        learnt.update(est_t + 5.0, None)
    assert len(learnt.bows) == 4 and max(learnt.bows) < 0.01  # straight reaches
    assert learnt.bow_sd == pytest.approx(0.1 * (3 / 7) ** 0.5, rel=0.05)

    def white_at_half(est: IntentEstimator) -> float:
        human_reach(est, (1.19, -0.30), SIGNALS["white"], 0.0, until=0.5)
        return est.evidence["white"]

    assert white_at_half(learnt) > white_at_half(IntentEstimator(SIGNALS))
