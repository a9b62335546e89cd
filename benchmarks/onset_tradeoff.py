"""The hand tracker's trade-off under sensor noise: reaches caught late against still hands
read as moving, with the tracker's onset detection and without it (a plain windowed fit).

Usage: ``python benchmarks/onset_tradeoff.py [--sigma M] [--trials N] [--seed S] [--json]``.

Two scenarios, on the ``SeparationMonitor`` alone (no simulator), 10 readings a second:

* ``reach``: a tool approaching a still hand at 0.9 m/s from 1.5 m; when they are 1.1 m apart
  the hand reaches toward the tool at 0.8 m/s (at once, from a random moment within a tick,
  like the simulated intruder). After the monitor's stop the tool brakes as the simulated
  UR10e does in kinematic mode (0.6 then 0.09 of its speed a tick later, then rest). Judged
  like an episode: the true hand, the standard's terms, every tick the tool moves. Counts the
  trials with a separation violation.
* ``still``: a still hand with a tool 0.45-0.9 m away moving at 0.1-0.8 m/s toward it, across
  it or away from it, within the speed limit the monitor sets near a still hand (a new pose
  every tick). Counts protective stops per 1,000 readings.

Noise-free, the tracker catches every reach on time and stops for no still hand, while the
plain fit catches almost every reach late; noise makes the tracker pay for its onset detection
with stops for still hands (measured: docs/loop.md). Prints ``{"sigma", "trials",
"with_onset": {...}, "fit_only": {...}, "late_reaches_ratio", "still_stops_ratio"}`` (with onset
detection over fit only).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from cellbrain.safety import SafetyParams, SeparationMonitor, allowed_speed, protective_separation

TICK = 0.1
BRAKE = (0.6, 0.09, 0.0)  # the tool's speed, as a fraction of its speed at the stop, tick by tick
JUDGE = PARAMS = SafetyParams()


def monitor(onset: bool) -> SeparationMonitor:
    m = SeparationMonitor()
    if not onset:  # no reading ever leaves the line by this much: always the windowed fit
        m.tracker.noise_factor = math.inf
    return m


def reach_trial(rng: np.random.Generator, sigma: float, onset: bool) -> bool:
    """True if the reach caused a separation violation."""
    m = monitor(onset)
    hand, tool = np.array([1.5, 0.0, 0.3]), np.array([0.0, 0.0, 0.3])
    v_r, v_h = 0.9, 0.8
    speed, stopped_at, reaching = v_r, None, False
    phase = float(rng.random())
    for k in range(60):
        to_hand = (hand - tool) / np.linalg.norm(hand - tool)
        reading = tuple(float(x) for x in hand + rng.normal(0.0, sigma, 3))
        status = m.update(k * TICK, reading, tuple(tool), tuple(to_hand * speed))
        if status.tripped and stopped_at is None:
            stopped_at = k
        if stopped_at is not None:
            speed = v_r * BRAKE[min(k - stopped_at, len(BRAKE) - 1)]
        d = float(np.linalg.norm(hand - tool))
        step = 0.0
        if reaching:
            step = v_h * TICK
        elif d < 1.1:
            reaching, step = True, v_h * TICK * (1.0 - phase)
        hand = hand - to_hand * min(step, max(0.0, d - 0.2))
        tool = tool + to_hand * speed * TICK
        margin = float(np.linalg.norm(hand - tool)) - protective_separation(JUDGE, step / TICK, speed)
        if speed > 0.05 and margin < 0:
            return True
        if stopped_at is not None and speed == 0.0:
            return False
    return False


def still_stops(rng: np.random.Generator, sigma: float, onset: bool, readings: int) -> int:
    """Protective stops while a still hand is watched for ``readings`` readings."""
    m = monitor(onset)
    hand = np.array([0.6, 0.0, 0.3])
    for k in range(readings):
        angle, d = rng.uniform(0.0, 2 * math.pi), rng.uniform(0.45, 0.9)
        out = np.array([math.cos(angle), math.sin(angle), 0.0])
        across = np.array([-out[1], out[0], 0.0])
        mix = rng.uniform(-1.0, 1.0)  # toward the hand (< 0), across it (0) or away (> 0)
        direction = mix * out + (1.0 - abs(mix)) * across
        direction /= np.linalg.norm(direction)
        # within the limit the monitor sets near a still hand (faster would be an overspeed stop)
        toward = max(0.0, -float(direction @ out))
        limit = allowed_speed(PARAMS, d, PARAMS.assumed_hand_speed) / max(toward, 0.3)
        velocity = min(rng.uniform(0.1, 0.8), 0.8 * limit) * direction
        reading = tuple(float(x) for x in hand + rng.normal(0.0, sigma, 3))
        m.update(k * TICK, reading, tuple(hand + d * out), tuple(velocity))
    return m.trips


def measure(sigma: float, trials: int, seed: int, onset: bool) -> dict[str, float]:
    # a random stream per trial: a trial that ends sooner (another monitor, another setting)
    # leaves every other trial's draws as they were, so two monitors meet the same reaches
    late = sum(reach_trial(np.random.default_rng([seed, i]), sigma, onset) for i in range(trials))
    readings = 10 * trials
    runs = readings // 600 + 1
    streams = (np.random.default_rng([seed, trials + j]) for j in range(runs))
    stops = sum(still_stops(rng, sigma, onset, 600) for rng in streams)
    return {
        "late_reaches": late,
        "late_reach_fraction": round(late / trials, 4),
        "still_stops_per_1000_readings": round(1000 * stops / (600 * (readings // 600 + 1)), 2),
    }


def main(argv: list[str] | None = None) -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigma", type=float, default=0.01, help="hand noise per axis (m)")
    parser.add_argument("--trials", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print the JSON document only")
    args = parser.parse_args(argv)
    with_onset = measure(args.sigma, args.trials, args.seed, onset=True)
    fit_only = measure(args.sigma, args.trials, args.seed, onset=False)
    doc: dict[str, object] = {
        "sigma": args.sigma,
        "trials": args.trials,
        "with_onset": with_onset,
        "fit_only": fit_only,
        "late_reaches_ratio": round(with_onset["late_reaches"] / max(1, fit_only["late_reaches"]), 3),
        "still_stops_ratio": round(
            with_onset["still_stops_per_1000_readings"]
            / max(0.01, fit_only["still_stops_per_1000_readings"]),
            3,
        ),
    }
    print(json.dumps(doc, indent=None if args.json else 2))
    return doc


if __name__ == "__main__":
    main()
