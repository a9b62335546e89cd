"""The separation monitor (ISO/TS 15066) and the cell's interlock around the rule engine."""

from __future__ import annotations

import math
import random

import pytest

import cellbrain
from cellbrain._experta import Rule
from cellbrain.cell import Cell, ManualClock
from cellbrain.engine import Engine
from cellbrain.facts import Fetch, Robot, Tick
from cellbrain.hand_tracking import Zone
from cellbrain.observations import Observation
from cellbrain.safety import SafetyParams, SeparationMonitor, allowed_speed, protective_separation
from cellbrain.statemachine import StateMachine
from cellbrain.testing import FakeArm
from cellbrain.workspace import Workspace

P = SafetyParams()


def test_protective_separation_matches_the_worked_example():
    # facts.md: v_h 1.6, T_r 0.1, T_s 0.3, v_r 1.0, stop 0.15 -> 0.89 m before C and Z
    params = SafetyParams(intrusion=0.0, uncertainty=0.0)
    assert protective_separation(params, 1.6, 1.0) == pytest.approx(0.89)
    assert protective_separation(P, 0.0, 0.0) == pytest.approx(0.15)


def _seen(monitor, hand, tool, v=(0.0, 0.0, 0.0), t0=0.0, ticks=3, dt=0.1):
    """Show a still hand for a few ticks (so its speed is measured); the last verdict."""
    for k in range(ticks):
        status = monitor.update(t0 + k * dt, hand, tool, v)
    return status


def test_a_still_hand_far_away_is_clear_and_sets_a_speed_limit():
    monitor = SeparationMonitor()
    status = _seen(monitor, (1.5, 0.0, 0.4), (0.3, 0.0, 0.4), (0.5, 0.0, 0.0))
    assert status.clear and not status.tripped and status.hand_seen
    assert status.separation == pytest.approx(1.2)
    assert status.speed_limit == pytest.approx(allowed_speed(P, status.separation, P.assumed_hand_speed))


def test_a_first_reading_slows_the_arm_until_the_hand_speed_is_measured():
    monitor = SeparationMonitor()
    first = monitor.update(0.0, (1.5, 0.0, 0.4), (0.3, 0.0, 0.4), (0.0, 0.0, 0.0))
    assert first.clear and not first.tripped
    assert first.hand_speed == P.max_hand_speed and first.speed_limit == P.creep_speed


def test_an_approaching_hand_trips_once_then_resumes_after_the_hold_time():
    monitor = SeparationMonitor()
    tool, v = (0.5, 0.0, 0.3), (0.4, 0.0, 0.0)
    assert _seen(monitor, (1.9, 0.0, 0.3), tool, v, ticks=2).clear
    tripped = monitor.update(0.2, (1.7, 0.0, 0.3), tool, v)  # the hand comes in at 2 m/s
    assert (tripped.clear, tripped.tripped, tripped.hand_speed) == (False, True, pytest.approx(2.0))
    assert tripped.reason == "hand 1.20 m from the tool, needs 1.93 m"  # braking from 0.4 m/s: 0.22 s
    held = [monitor.update(0.2 + 0.1 * k, (1.7, 0.0, 0.3), tool, None) for k in range(1, 12)]
    # the hand stops at once, but the monitor holds until its speed reads low for resume_after
    first_clear = next(k for k, s in enumerate(held, start=1) if s.clear)
    assert not any(s.tripped for s in held)
    assert held[first_clear - 2].reason.startswith("hand 1.20 m from the tool, allows")
    assert first_clear * 0.1 == pytest.approx(0.6)  # one tick to see it still, then 0.5 s
    assert monitor.trips == 1


@pytest.mark.parametrize("hand", [None, (math.inf, math.inf, math.inf), (math.nan, 0.0, 0.3)])
def test_a_hand_never_seen_holds_the_arm_without_a_zone(hand):
    """Regression (item 1): a hand never seen, or at infinity, let the arm run at full speed."""
    monitor = SeparationMonitor()
    status = monitor.update(0.0, hand, (0.5, 0.0, 0.3), (1.0, 0.0, 0.0))
    assert (status.clear, status.tripped, status.hand_seen, status.speed_limit) == (False, True, False, 0.0)
    assert not monitor.update(5.0, hand, (0.5, 0.0, 0.3), (0.0, 0.0, 0.0)).clear  # and keeps holding


@pytest.mark.parametrize(
    ("hand", "hand_t", "why"),
    [
        ((math.nan, 0.0, 0.3), None, "non-finite hand position"),
        ((0.9, 0.0, 0.3), math.nan, "non-finite capture time (nan) of the hand reading"),
        ((0.9, 0.0, 0.3), -math.inf, "non-finite capture time (-inf) of the hand reading"),
    ],
)
def test_a_reading_with_a_non_finite_position_or_time_is_refused_and_says_which(hand, hand_t, why):
    """A frame stamped NaN was refused as a "non-finite hand position", though the hand was finite."""
    monitor = SeparationMonitor()
    tool = (0.2, 0.0, 0.3)
    assert monitor.update(0.0, (0.9, 0.0, 0.3), tool, (0.0, 0.0, 0.0), hand_t=0.0).hand_seen
    status = monitor.update(0.1, hand, tool, (0.0, 0.0, 0.0), hand_t=hand_t)
    assert not status.hand_seen and monitor.tracker.check(0.1 if hand_t is None else hand_t, hand) == why


def test_a_hand_never_seen_is_presumed_at_the_zone_edge():
    zone = Zone((-1.0, -1.0, -0.5), (2.0, 1.5, 2.0))
    params = SafetyParams(zone=zone)
    monitor = SeparationMonitor(params)
    tool = (0.0, 0.0, 0.4)  # 1.0 m from the nearest wall (x = -1 and y = -1)
    status = monitor.update(0.0, None, tool, (0.0, 0.0, 0.0))
    assert status.separation == pytest.approx(1.0) and not status.hand_seen
    assert not status.clear and status.tripped  # 1.0 m is too close for a hand at 1.6 m/s
    far = SeparationMonitor(SafetyParams(zone=Zone((-3.0, -3.0, -0.5), (3.0, 3.0, 2.0))))
    status = far.update(0.0, None, tool, (0.0, 0.0, 0.0))
    assert status.clear and status.speed_limit == pytest.approx(allowed_speed(P, 3.0, 1.6))
    # a reading outside the zone is not trusted
    assert far.update(0.1, (3.5, 0.0, 0.3), tool, (0.0, 0.0, 0.0)).hand_seen is False


def test_clear_cell_lets_the_arm_move_until_a_hand_is_seen():
    monitor = SeparationMonitor()
    tool = (0.5, 0.0, 0.3)
    assert not monitor.update(0.0, None, tool, None).clear
    monitor.clear_cell()
    statuses = [monitor.update(0.1 * k, None, tool, (0.0, 0.0, 0.0)) for k in range(1, 8)]
    assert statuses[-1].clear  # after the hold time
    assert not monitor.update(0.8, (0.6, 0.0, 0.3), tool, (0.0, 0.0, 0.0)).clear  # a hand at the tool


def test_a_lost_hand_may_be_anywhere_a_hand_can_reach_in_the_time_unseen():
    """Regression (item 2): a hand lost from view was frozen where it was last seen."""
    monitor = SeparationMonitor()
    tool, x = (0.0, 0.0, 0.3), 1.2
    for k in range(9):  # seen approaching at 0.5 m/s from 1.2 m to 0.8 m
        status = monitor.update(k * 0.1, (x, 0.0, 0.3), tool, (0.0, 0.0, 0.0))
        x -= 0.05
    assert status.clear and status.speed_limit == pytest.approx(0.714, abs=1e-3)
    unseen = [monitor.update(0.8 + 0.1 * k, None, tool, (0.0, 0.0, 0.0)) for k in range(1, 10)]
    assert [s.separation for s in unseen[:3]] == pytest.approx([0.64, 0.48, 0.32])
    assert unseen[0].tripped and all(not s.clear and not s.hand_seen and s.hand_speed == 1.6 for s in unseen)
    assert unseen[-1].separation == 0.0


def test_a_stale_reading_counts_as_unseen():
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (2.5, 0.0, 0.3), tool)
    fresh = monitor.update(0.3, (2.5, 0.0, 0.3), tool, None, hand_t=0.25)
    stale = monitor.update(1.5, (2.5, 0.0, 0.3), tool, None, hand_t=0.3)
    assert fresh.hand_seen and fresh.separation == pytest.approx(2.5 - 1.6 * 0.05)
    assert not stale.hand_seen and stale.separation == pytest.approx(2.5 - 1.6 * 1.2)
    assert "old" in stale.reason or stale.clear


def test_a_reading_stamped_ahead_of_the_cells_clock_counts_as_unseen():
    """Found trying perception plugins: frames stamped on another clock (``time.time()``
    against the cell's monotonic one, a camera ahead by 5 s) always looked fresh, so a stuck
    camera's frame of long ago passed the age check."""
    tool, hand = (0.0, 0.0, 0.3), (1.3, 0.0, 0.3)
    ahead = SeparationMonitor()
    for k in range(6):
        status = ahead.update(k * 0.1, hand, tool, (0.0, 0.0, 0.0), hand_t=k * 0.1 + 5.0)
    assert not status.hand_seen and status.speed_limit == 0.0  # never seen: held, without a zone
    assert status.reason == (
        "unseen hand (hand reading stamped 5.00 s ahead of the cell's clock), at worst 0.00 m "
        "from the tool, allows 0.00 m/s (resumes at 0.25)"
    )
    late_tick = SeparationMonitor()  # a frame captured after the tick began, within a period
    for k in range(6):
        status = late_tick.update(k * 0.1, hand, tool, (0.0, 0.0, 0.0), hand_t=k * 0.1 + 0.05)
    assert status.hand_seen and status.clear and status.separation == pytest.approx(1.3)
    held = SeparationMonitor()  # held for want of a tool position, the hand is still tracked ...
    held.update(0.0, hand, None, None, hand_t=0.0)
    held.update(0.1, (1.2, 0.0, 0.3), None, None, hand_t=5.1)  # ... but not from another clock
    assert held.tracker.position == hand


def test_a_hand_at_rest_in_an_old_frame_is_presumed_able_to_be_moving_by_now():
    """Found by the soak with a fault profile it had not run (``latency:0.1``): a still hand in
    frames 0.1 s old let the tool come on at full speed, the intruder set off unseen, and the
    stop came a tick late (50 separation violations in 10 episodes)."""
    tool, hand = (0.0, 0.0, 0.3), (1.2, 0.0, 0.3)
    limits = []
    for age in (0.0, 0.1, 0.2):
        monitor = SeparationMonitor()
        for k in range(6):  # a still hand, each frame ``age`` s old when judged
            status = monitor.update(k * 0.1 + age, hand, tool, (0.0, 0.0, 0.0), hand_t=k * 0.1)
        p = monitor.params
        assumed = p.assumed_hand_speed + (p.max_hand_speed - p.assumed_hand_speed) * age / p.max_hand_age
        assert monitor.assumed_speed(0.5 + age) == pytest.approx(assumed)
        d = 1.2 - p.max_hand_speed * age
        assert status.clear and status.separation == pytest.approx(d)
        assert status.speed_limit == pytest.approx(max(p.creep_speed, allowed_speed(p, d, assumed)))
        limits.append(status.speed_limit)
    assert limits == pytest.approx([2.314, 0.867, 0.040], abs=1e-3)  # fresh, 0.1 s and 0.2 s old


def test_an_impossible_jump_is_not_trusted():
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (2.5, 0.0, 0.3), tool)
    status = monitor.update(0.3, (0.2, 0.0, 0.3), tool, None)  # 2.3 m in 0.1 s
    # not the tracked hand, but perhaps another one: the nearer of the two is judged
    assert not status.hand_seen and status.separation == pytest.approx(0.2) and status.tripped
    assert monitor.tracker.refused == 1 and monitor.tracker.position == (2.5, 0.0, 0.3)
    far_jump = monitor.update(0.4, (2.5, 2.0, 0.3), tool, None)  # a jump away from the tool
    assert not far_jump.hand_seen and far_jump.separation == pytest.approx(2.5 - 0.32)


def test_hand_speed_comes_from_a_window_not_from_one_difference():
    """Regression (item 3): 1 mm over 1 ms read as 1 m/s; a noisy still hand tripped stops."""
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (0.7, 0.0, 0.3), tool)
    status = monitor.update(0.201, (0.699, 0.0, 0.3), tool, None)
    assert status.hand_speed < 0.05 and not status.tripped


@pytest.mark.parametrize(("sigma", "hz"), [(0.005, 30), (0.005, 10), (0.01, 10)])
def test_a_noisy_still_hand_trips_no_stop(sigma, hz):
    rng = random.Random(1)
    monitor = SeparationMonitor()
    tool = (0.5, 0.0, 0.3)
    for k in range(60 * hz):
        hand = (1.1 + rng.gauss(0, sigma), rng.gauss(0, sigma), 0.3 + rng.gauss(0, sigma))
        monitor.update(k / hz, hand, tool, (0.0, 0.0, 0.0))
    assert monitor.trips == 0


def test_a_hand_that_starts_to_reach_is_measured_at_once():
    """The window's fit would lag a reach by half its length: the newest step is taken."""
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (1.5, 0.0, 0.3), tool, ticks=5)
    status = monitor.update(0.5, (1.42, 0.0, 0.3), tool, (0.0, 0.0, 0.0))  # 0.8 m/s from rest
    # a first step is taken at its upper bound: its displacement plus the noise (the floor here)
    assert status.hand_speed == pytest.approx((0.08 + monitor.tracker.noise_floor) / 0.1)


@pytest.mark.parametrize("rest", [5, 15])  # readings at rest before the reach: 0.5 s, 1.5 s
def test_a_reach_from_rest_is_measured_at_its_speed_from_its_first_readings(rest):
    """A hand at rest for a second is placed at the mean of its readings; once it has set off,
    the newest step is its speed (not the way from where it rested over one interval)."""
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (1.5, 0.0, 0.3), tool, ticks=rest)
    t = rest / 10
    first = monitor.update(t, (1.42, 0.0, 0.3), tool, (0.0, 0.0, 0.0))
    assert first.hand_speed == pytest.approx((0.08 + monitor.tracker.noise_floor) / 0.1)
    second = monitor.update(t + 0.1, (1.34, 0.0, 0.3), tool, (0.0, 0.0, 0.0))
    assert second.hand_speed == pytest.approx(0.8)


def noisy(rng: random.Random, x: float, sigma: float) -> tuple[float, float, float]:
    return (x + rng.gauss(0, sigma), rng.gauss(0, sigma), 0.3 + rng.gauss(0, sigma))


def onset_speeds(sigma: float, seeds: range) -> list[float]:
    """The approach speed measured on the first and second readings of a reach at 0.8 m/s that
    starts from 2 s at rest, under ``sigma`` of noise per axis, 10 readings a second."""
    out = []
    for seed in seeds:
        rng = random.Random(seed)
        monitor, tool = SeparationMonitor(), (0.0, 0.0, 0.3)
        for k in range(20):
            monitor.update(k / 10, noisy(rng, 1.5, sigma), tool, (0.0, 0.0, 0.0))
        first = monitor.update(2.0, noisy(rng, 1.42, sigma), tool, (0.0, 0.0, 0.0)).hand_speed
        second = monitor.update(2.1, noisy(rng, 1.34, sigma), tool, (0.0, 0.0, 0.0)).hand_speed
        out.append(min(first, second) if monitor.trips == 0 else 0.8)
    return out


def test_a_reach_under_noise_is_measured_fast_from_its_first_readings():
    """Regression: with 1 cm of noise the window's own scatter hid a reach's first step (read as
    0.15-0.4 m/s for 0.8 m/s: 35 of 200 reaches read 0.5 m/s or more), so the stop came a tick
    late: the intruder violated the separation in 46 ticks of 120 episodes (seed 3030)."""
    speeds = onset_speeds(0.01, range(200))
    assert sum(s >= 0.5 for s in speeds) >= 0.95 * len(speeds)


def test_a_reach_under_heavy_noise_is_measured_along_its_approach():
    """Regression: under 2 cm of noise per axis a reach's first step (8 cm) hid in the 3-D
    test's 9 cm, so 0.8 m/s read 0.5 m/s or more from its first two readings in 38 reaches of
    100 (3 cm: 12), and the intruder violated the separation in 42 of 240 soak episodes
    (seed 9191). Along the approach the noise is sqrt(3) times smaller."""
    assert sum(s >= 0.5 for s in onset_speeds(0.02, range(200))) >= 0.75 * 200
    assert sum(s >= 0.5 for s in onset_speeds(0.03, range(200))) >= 0.45 * 200


def test_a_noisy_still_hand_rarely_reads_as_moving():
    """The price of measuring a reach at once: a still hand reads faster than 0.3 m/s in under
    one reading in two hundred under 1 cm of noise, under two in a hundred under 2 cm (where
    its readings are also tested along the approach), none under 5 mm. Regression: a still
    hand was placed by the line through the window's 4-5 readings, whose extrapolation
    carries 2.5 times the noise's variance: 3.3 and 8.0 in a hundred."""
    for sigma, most in ((0.005, 0.0), (0.01, 0.005), (0.02, 0.02)):
        fast = total = 0
        for seed in range(50):
            rng = random.Random(seed)
            monitor, tool = SeparationMonitor(), (0.0, 0.0, 0.3)
            for k in range(100):
                status = monitor.update(k / 10, noisy(rng, 1.5, sigma), tool, (0.0, 0.0, 0.0))
                if k >= 5:
                    total += 1
                    fast += status.hand_speed > 0.3
        assert fast <= most * total


def test_a_resting_tool_near_an_approaching_hand_is_held_by_its_limit_not_stopped():
    """Stopping a tool already slower than creep_speed would change nothing but the state."""
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (0.9, 0.0, 0.3), tool, ticks=5)
    status = monitor.update(0.5, (0.82, 0.0, 0.3), tool, (0.0, 0.0, 0.0))  # 0.8 m/s, tool at rest
    # inside the stop trigger (S_p + what both close in a period + the hand while braking) ...
    ahead = P.lookahead + P.stopping_time + P.hand_lookahead
    assert status.required < status.separation < status.required + 0.8 * ahead
    assert (status.clear, status.tripped) == (True, False)  # ... but beyond S_p: held by the limit
    assert status.hand_speed == pytest.approx((0.08 + monitor.tracker.noise_floor) / 0.1)
    assert status.speed_limit == pytest.approx(max(P.creep_speed, allowed_speed(P, 0.82, status.hand_speed)))
    assert status.speed_limit < 0.1  # a crawl
    moving = SeparationMonitor()
    _seen(moving, (0.9, 0.0, 0.3), tool, (0.2, 0.0, 0.0), ticks=5)
    assert moving.update(0.5, (0.82, 0.0, 0.3), tool, (0.2, 0.0, 0.0)).tripped  # a moving tool is stopped
    inside = SeparationMonitor()
    _seen(inside, (0.5, 0.0, 0.3), tool, ticks=5)
    assert inside.update(0.5, (0.42, 0.0, 0.3), tool, (0.0, 0.0, 0.0)).tripped  # within S_p: stopped


def test_a_tool_moving_away_from_a_near_still_hand_only_creeps():
    """Regression: the creep allowance was divided by the share of the speed toward the hand,
    so a tool moving partly away crept at up to 0.13 m/s: over 0.05 m/s it is moving, and a
    hand that sets off toward it finds the separation not protective (ISO/TS 15066 counts
    every tool speed, whatever its direction)."""
    monitor = SeparationMonitor()
    hand, tool = (0.35, 0.0, 0.3), (0.0, 0.0, 0.3)
    away = (-0.02, 0.02, 0.0)  # as much away from the hand as across it, at creep
    status = _seen(monitor, hand, tool, away, ticks=5)
    assert allowed_speed(P, status.separation, P.assumed_hand_speed) == 0.0
    assert status.clear and status.speed_limit == P.creep_speed
    farther = _seen(SeparationMonitor(), (1.2, 0.0, 0.3), tool, away, ticks=5)
    toward = allowed_speed(P, 1.2, P.assumed_hand_speed)
    assert farther.speed_limit == pytest.approx(toward / 0.3)  # beyond it, moving away is not slowed


def _approach(tool_velocity, ticks=6):
    """A hand coming along x at 0.5 m/s toward a tool at the origin: the last verdict, and
    how many stops the monitor commanded."""
    monitor, tool = SeparationMonitor(), (0.0, 0.0, 0.3)
    for k in range(ticks):
        status = monitor.update(k * 0.1, (0.75 - 0.05 * k, 0.0, 0.3), tool, tool_velocity)
    return status, monitor.trips


def test_a_tool_moving_away_faster_than_the_hand_comes_is_not_stopped():
    """Regression: a tool leaving a hand that came toward it (or whose noise read as coming)
    was stopped, which narrows the separation that its motion was widening; under 1 cm of
    hand noise this was a quarter of the default operator's spurious stops."""
    away, trips = _approach((-0.8, 0.0, 0.0))
    assert away.hand_speed == pytest.approx(0.5) and away.tool_speed == 0.0
    trigger = away.required + 0.5 * (P.lookahead + P.stopping_time + P.hand_lookahead)
    assert away.required < away.separation < trigger  # a stop would be due, were it not leaving
    assert (away.clear, trips) == (True, 0)
    # a tool moving across the hand's path, or away slower than the hand comes, is stopped
    assert _approach((0.0, 0.8, 0.0))[1] == 1
    assert _approach((-0.3, 0.0, 0.0))[1] == 1
    # and so is one within the protective separation itself
    assert _approach((-0.8, 0.0, 0.0), ticks=14)[1] == 1


def test_an_arm_stopped_while_the_hand_was_unseen_resumes_out_of_reach_or_once_it_is_tracked_again():
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (1.0, 0.0, 0.3), tool)
    assert monitor.update(0.3, None, tool, None).tripped  # lost: held
    # glimpses at 0.6 m (< resume_separation()), lost again before its speed is measured
    glimpses = [
        monitor.update(0.4 + 0.1 * k, None if k % 4 == 3 else (0.6, 0.0, 0.3), tool, None) for k in range(30)
    ]
    assert not any(s.clear for s in glimpses)
    assert monitor.resume_separation() == pytest.approx(0.65)
    assert not monitor.update(3.4, None, tool, None).clear  # lost once more
    # then seen in every reading, still: known again after velocity_window, resumes resume_after later
    tracked = [monitor.update(3.5 + 0.1 * k, (0.6, 0.0, 0.3), tool, None) for k in range(15)]
    first = next(k for k, s in enumerate(tracked) if s.clear)
    assert first * 0.1 == pytest.approx(P.velocity_window + P.resume_after)
    # (issue 18: an arm stopped 0.61 m from a hand resting there used to wait for ever)
    far = SeparationMonitor()
    _seen(far, (1.0, 0.0, 0.3), tool)
    far.update(0.3, None, tool, None)
    back = [far.update(0.4 + 0.1 * k, (0.7, 0.0, 0.3), tool, None) for k in range(10)]
    assert back[-1].clear  # beyond resume_separation(): the usual resume, no tracking time needed


def test_a_tool_well_over_its_limit_is_stopped():
    """The arm's limiter may lag behind a falling limit; the monitor does not wait for it."""
    monitor = SeparationMonitor()
    tool = (0.0, 0.0, 0.3)
    _seen(monitor, (0.8, 0.0, 0.3), tool, (1.0, 0.0, 0.0))
    status = monitor.update(0.3, (0.8, 0.0, 0.3), tool, (1.5, 0.0, 0.0))
    assert status.tripped
    assert status.reason == "tool at 1.50 m/s, over its limit of 1.17 m/s with the hand 0.80 m away"


def test_no_tool_position_holds_the_arm():
    """Regression (item 4): an arm that did not report its tool was never held."""
    monitor = SeparationMonitor()
    _seen(monitor, (1.5, 0.0, 0.3), (0.5, 0.0, 0.3))
    for tool in (None, (math.nan, 0.0, 0.3)):
        status = monitor.update(0.5, (1.5, 0.0, 0.3), tool, None)
        assert not status.clear and status.speed_limit == 0.0
        assert status.reason == "no tool position: the arm does not report where its tool is"


@pytest.mark.parametrize("reported", [None, (math.nan, 0.0, 0.0)])
def test_a_tool_velocity_not_reported_is_measured_from_the_tools_positions(reported):
    """Found trying arm plugins: an arm that reported its tool but no velocity (``ArmStatus``'s
    default) or a non-finite one was taken as at rest, so a tool crossing toward a hand at 1 m/s
    was never stopped (only its limit applied)."""
    hand = (1.5, 0.0, 0.3)

    def approach(monitor, velocity):  # the tool comes along x at 1 m/s, the hand is still
        out = []
        for k in range(7):
            out.append(monitor.update(k * 0.1, hand, (0.1 * k, 0.0, 0.3), velocity))
        return out

    told, measured = approach(SeparationMonitor(), (1.0, 0.0, 0.0)), approach(SeparationMonitor(), reported)
    first = measured[0]
    assert (first.clear, first.tripped) == (False, True)
    assert first.reason == "no tool velocity: the arm does not report how fast its tool moves"
    assert [s.tool_speed for s in measured[1:]] == pytest.approx([1.0] * 6)
    assert [s.tool_speed for s in told[1:]] == pytest.approx([1.0] * 6)
    assert [s.required for s in measured[1:]] == pytest.approx([s.required for s in told[1:]])


TERMS = [f for f in SafetyParams.__dataclass_fields__ if f != "zone"]


@pytest.mark.parametrize("term", TERMS)
def test_a_monitor_is_never_built_on_a_term_that_is_not_a_finite_number(term):
    """Regression: SafetyParams(stopping_time=nan) made a protective separation of NaN, and a
    tool closing at 0.5 m/s on a hand 0.5 m away was "clear" (the layout checked its terms,
    the Python API did not)."""
    for bad in (float("nan"), float("inf"), -1.0, True, "0.3"):
        with pytest.raises(ValueError) as err:
            SeparationMonitor(SafetyParams(**{term: bad}))
        assert str(err.value).startswith(f"safety '{term}' must be "), (bad, str(err.value))
        assert str(err.value).endswith(f", found {bad!r}")


@pytest.mark.parametrize(
    ("low", "high"),
    [
        ((-math.inf, -1.0, 0.0), (1.0, 1.0, 2.0)),  # a hand never seen, presumed infinitely far
        ((math.nan, -1.0, 0.0), (1.0, 1.0, 2.0)),
        ((1.0, -1.0, 0.0), (-1.0, 1.0, 2.0)),
    ],
)
def test_a_monitor_is_never_built_on_a_zone_it_cannot_place_a_hand_by(low, high):
    zone = Zone(low, high)
    with pytest.raises(ValueError) as err:
        SeparationMonitor(SafetyParams(zone=zone))
    assert str(err.value) == (
        "safety 'zone' must be a box of finite corners, each coordinate of 'high' above that of "
        f"'low' (a hand never seen is presumed at its wall), found {zone!r}"
    )


def test_every_term_out_of_range_is_named_at_once():
    params = SafetyParams(stopping_time=float("nan"), creep_speed=0.5, velocity_window=0.0)
    with pytest.raises(ValueError) as err:
        SeparationMonitor(params)
    assert str(err.value) == (
        "safety 'stopping_time' must be at least 0.1 s (a UR arm at speed needs 0.16-0.53 s to "
        "stop), found nan; safety 'creep_speed' must be at most 0.05 m/s (slower than a tool at "
        "rest: it must never carry the arm to a person), found 0.5; safety 'velocity_window' must "
        "be more than 0 s (a hand's speed is measured over some time), found 0.0"
    )
    assert [term for term, _ in params.problems()] == ["stopping_time", "creep_speed", "velocity_window"]


def test_safety_terms_below_plausible_minimums_are_refused():
    """Regression (item 6): a layout at 1e-9 s switched the monitor off."""
    tiny = SafetyParams(reaction_time=1e-9, stopping_time=1e-9, intrusion=1e-9, uncertainty=1e-9)
    assert [name for name, _ in tiny.problems()] == [
        "reaction_time",
        "stopping_time",
        "intrusion",
        "uncertainty",
    ]
    assert tiny.problems()[0][1] == (
        "safety 'reaction_time' must be at least 0.02 s (no controller reacts faster than its "
        "cycle and the sensor's frame), found 1e-09"
    )
    assert SafetyParams(max_hand_speed=1.0).problems()[0][0] == "max_hand_speed"
    assert SafetyParams().problems() == []
    assert tiny.at_least_standard().stopping_time == P.stopping_time


def _cell(flags, extra_rules=()):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)

    class Hand:
        at: tuple[float, float, float] | None = (1.5, -0.45, 0.3)

        def observe(self, t: float) -> Observation:
            return Observation(t=t, stock=dict(flags.inventory), user_side="right", hand=self.at)

    hand = Hand()
    cell = Cell(
        engine=Engine(cellbrain.make_policy("oracle", flags=flags, target="Peru"), extra_rules=extra_rules),
        machine=StateMachine(arm, ws),
        perception=hand,
        clock=ManualClock(),
    )
    cell.setup()
    return cell, arm, hand


@Rule(Robot(state="protective_stop"), Tick())
def protective_stop(engine):
    engine.declare(Fetch(color="red", why="a rule that tries to end the stop"))


@pytest.mark.parametrize("extra", [(), {"protective_stop": protective_stop}])
def test_no_rule_can_remove_the_interlock(flags, extra):
    """Regression (item 6): a rule named protective_stop replaced the safety rule."""
    cell, arm, hand = _cell(flags, extra)
    for _ in range(5):
        cell.run(1, 0.1, step=[arm])
    assert cell.machine.state == "picking_up"
    hand.at = (arm.pose.x, arm.pose.y, arm.pose.z)  # the hand reaches into the arm
    record = cell.tick()
    assert record.safety.tripped and arm.stop_kinds[-1] == "controlled"
    assert cell.machine.state == "protective_stop"
    sent = len(arm.log)
    for _ in range(20):
        arm.advance(0.1)
        cell.clock.advance(0.1)  # type: ignore[attr-defined]
        cell.tick()
    assert cell.machine.state == "protective_stop"
    assert [c for c, _ in arm.log[sent:] if c != "stop"] == []
    hand.at = (1.5, -0.45, 0.3)  # back where it was: after the hand at the tool, a jump at first
    for _ in range(20):
        arm.advance(0.1)
        cell.clock.advance(0.1)  # type: ignore[attr-defined]
        cell.tick()
    assert cell.machine.state == "picking_up"  # resumed where it was
    assert cell.monitor.trips == 1


@pytest.mark.parametrize(
    ("time_to_rest", "stopped"), [(0.1, False), (0.5, True), (None, True), (0.0, True), (math.nan, True)]
)
def test_a_tool_that_comes_to_rest_sooner_than_a_stop_would_is_let_end_its_motion(time_to_rest, stopped):
    """Under 1 cm of noise most of the default operator's stops were of a tool arriving at the
    handover (0.30, then 0.12 m/s, at rest the next tick) as the hand reached out 1 m away: a
    stop changed nothing but the machine's state. The arm says when its motion ends at rest
    (``ArmStatus.time_to_rest``); within the braking time of its speed, and with the separation
    protective, it is let end it. A claim to rest sooner than it could brake (0 s at 0.12 m/s) is
    not believed."""
    monitor, tool = SeparationMonitor(), (0.0, 0.0, 0.3)
    for k in range(8):  # a reach at 1 m/s toward a tool at rest: held by its limit, not stopped
        status = monitor.update(k * 0.1, (1.5 - 0.1 * k, 0.0, 0.3), tool, (0.0, 0.0, 0.0))
        assert not status.tripped
    arriving = (0.12, 0.0, 0.0)  # the tool's last step toward the hand, now 0.7 m away
    status = monitor.update(0.8, (0.7, 0.0, 0.3), tool, arriving, time_to_rest=time_to_rest)
    assert status.required < status.separation < status.required + 0.4  # protective, inside the trigger
    assert monitor.braking_time(0.12) == pytest.approx(0.136)
    assert (status.tripped, status.clear) == (stopped, not stopped)


def test_a_slow_tool_brakes_sooner_so_a_reach_stops_it_later():
    """Regression (spurious stops under noise): the stop trigger let the hand close for the
    whole stopping_time while the tool braked, even from 0.12 m/s (a tool coming to rest at
    the end of its move), so a reach read a little fast 0.96 m away stopped a tool that was
    stopping anyway: half of the default operator's stops under 1 cm of noise."""
    monitor = SeparationMonitor()
    assert monitor.braking_time(0.0) == pytest.approx(P.lookahead)  # it may speed up first
    assert monitor.braking_time(0.5) == pytest.approx(0.5 * P.stopping_time + P.lookahead)
    assert monitor.braking_time(P.stopping_speed) == monitor.braking_time(3.0) == P.stopping_time

    def reach(speed):
        """A hand coming at 1 m/s to 0.96 m of a tool crossing its path at ``speed``."""
        monitor, tool, across = SeparationMonitor(), (0.0, 0.0, 0.3), (0.0, speed, 0.0)
        for k in range(5):
            status = monitor.update(k * 0.1, (1.36 - 0.1 * k, 0.0, 0.3), tool, across)
        return status

    slow, fast = reach(0.12), reach(1.0)
    assert slow.hand_speed == fast.hand_speed == pytest.approx(1.0)
    assert (slow.tripped, fast.tripped) == (False, True)
    assert fast.reason == "hand 0.96 m from the tool, needs 1.05 m"
    # what the slow tool would need: S_p, a period of the hand, the hand while it brakes
    needs = (
        slow.required + 1.0 * P.lookahead + 1.0 * (0.12 * P.stopping_time + P.lookahead + P.hand_lookahead)
    )
    assert needs == pytest.approx(0.8860) and needs < slow.separation


def _noisy_still_hand(sigma: float, tool=(0.3, 0.0, 0.3), readings: int = 30, hz: int = 10):
    rng = random.Random(7)
    monitor = SeparationMonitor()
    for k in range(readings):
        status = monitor.update(k / hz, noisy(rng, 1.3, sigma), tool, (0.0, 0.0, 0.0))
    return monitor, status


@pytest.mark.parametrize(
    ("sigma", "hz", "hidden"),
    [(0.0, 10, False), (0.01, 10, False), (0.01, 30, False), (0.02, 10, True), (0.03, 10, True)],
)
def test_a_sensor_whose_noise_can_hide_a_reach_slows_the_arm_for_it(sigma, hz, hidden):
    """Regression: the limit presumed a seen hand able to set off at 0.3 m/s, however noisy its
    readings; under 2-3 cm a reach of 0.8 m/s hid in a frame's noise at full tool speed. The
    limit now presumes the fastest reach the measured noise can hide along the approach for
    longer than the monitor's period (noise_factor x one axis's noise per period), where that is
    faster. A faster camera hides a reach no longer: 1 cm at 30 Hz is as 1 cm at 10 Hz."""
    monitor, status = _noisy_still_hand(sigma, readings=3 * hz, hz=hz)
    speed = monitor.tracker.hidden_speed(P.lookahead)
    assert (speed > P.assumed_hand_speed) is hidden
    presumed = max(P.assumed_hand_speed, speed)
    assert status.speed_limit == pytest.approx(allowed_speed(P, status.separation, presumed))
    if hidden:  # e.g. 2 cm per axis: 2.5 x 2 cm per 0.1 s, 0.5 m/s
        assert speed == pytest.approx(2.5 * sigma / 0.1, rel=0.35)


@pytest.mark.parametrize(
    ("age", "tool_speed", "seen"),
    [(0.033, 0.8, True), (0.033, 0.0, False), (0.0, 0.8, False), (0.1, 0.8, True)],
)
def test_a_frames_age_leaves_a_reach_less_time_to_show_through_the_noise(age, tool_speed, seen):
    """Regression: with 1 cm of noise and frames 33 ms old (a 30 Hz camera), the intruder's reach
    into an approaching tool was seen a frame late (22 violations in 40 episodes, seed 1616): its
    first frame showed the reach for 67 ms of the 100 ms between frames, 3.5-4 cm, inside the
    3-D noise test (2.5 x 1.7 cm). A reach that may hide for the period less the frame's age is
    now tested along the approach (2.5 x 1 cm) while the tool closes on the hand; a tool at rest
    and fresh frames are judged as before (no stop more for a still hand's noise)."""
    rng = random.Random(11)
    monitor = SeparationMonitor()
    tool = (0.5, 0.0, 0.3)
    velocity = (tool_speed, 0.0, 0.0)
    for k in range(30):  # a still hand 0.8 m from the tool, 1 cm of noise per axis
        t = k / 10
        monitor.update(t, noisy(rng, 1.3, 0.01), tool, velocity, hand_t=t - age)
    status = monitor.update(3.0, (1.3 - 0.035, 0.0, 0.3), tool, velocity, hand_t=3.0 - age)
    assert status.hand_seen and (status.hand_speed > P.assumed_hand_speed) is seen
    assert monitor.tracker.hidden_speed(P.lookahead) < P.assumed_hand_speed  # 1 cm alone hides no reach
    assert monitor.tracker.hidden_speed(P.lookahead, age) == pytest.approx(
        min(P.max_hand_speed, 2.5 * 0.01 / max(0.1 - age, 0.05)), rel=0.35
    )


def test_a_tool_over_the_limit_of_a_hidden_reach_alone_is_slowed_not_stopped():
    """The limit for a reach that noise may hide falls and rises with the noise: the arm's
    limiter lags it, and stopping it over that limit alone would stop every noisy approach."""
    monitor, status = _noisy_still_hand(0.03, readings=29)
    d = status.separation
    fast = (
        allowed_speed(P, d, max(P.assumed_hand_speed, monitor.tracker.hidden_speed(P.lookahead))) * 1.5 + 0.05
    )
    assert allowed_speed(P, d, P.assumed_hand_speed) > fast * 1.2 + 0.05  # under the usual limit
    coming = monitor.update(2.9, (1.3, 0.0, 0.3), (0.3, 0.0, 0.3), (fast, 0.0, 0.0))
    assert coming.clear and not coming.tripped, coming.reason
    assert coming.speed_limit < fast  # slowed
