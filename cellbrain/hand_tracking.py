"""Where the operator's hand is, and how fast it moves, from timestamped readings.

Perception reports the hand with the time its frame was captured. ``HandTracker`` keeps the
readings it can trust and estimates the hand's velocity as the least-squares slope of the
positions over a short window (the readings of the last ``velocity_window`` s, at least two;
never over less than ``min_dt``): one
reading's noise cannot read as a fast hand, and a millimetre in a millisecond is not 1 m/s.

A reading is *refused* (and the hand counts as unseen for it) when it is non-finite, outside
the monitored zone (``Zone``), or farther from the last trusted reading than a hand can move in
the time between them (``max_hand_speed``, plus ``jump_allowance`` for sensor noise). A refused
jump is kept as ``suspect``: it may be another hand, so the monitor judges the nearer of it and
the tracked hand's worst case.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Zone:
    """The monitored zone: an axis-aligned box (base frame, m) that perception watches.

    A hand cannot be seen outside it; a hand that has never been seen is presumed just
    outside it, so it can come no nearer the tool than the zone's nearest side wall.
    """

    low: Vec3
    high: Vec3

    def contains(self, p: Vec3) -> bool:
        """True if ``p`` is inside the box."""
        return all(lo <= x <= hi for lo, x, hi in zip(self.low, p, self.high, strict=True))

    def edge_distance(self, p: Vec3) -> float:
        """Distance (m) from ``p`` to the nearest side wall (0 when ``p`` is outside the box).

        Only the four vertical walls count: a person reaches in from a side, not through the
        floor or from the ceiling.
        """
        if not self.contains(p):
            return 0.0
        x, y, _ = p
        return min(x - self.low[0], self.high[0] - x, y - self.low[1], self.high[1] - y)


def finite(p: object) -> bool:
    """True if ``p`` is a 3-vector of finite numbers."""
    if not isinstance(p, (tuple, list)) or len(p) != 3:
        return False
    try:
        return all(math.isfinite(float(v)) for v in p)
    except (TypeError, ValueError):
        return False


class HandTracker:
    """The last trusted hand reading and a velocity estimate; see the module doc."""

    def __init__(
        self,
        *,
        max_hand_speed: float,
        zone: Zone | None = None,
        velocity_window: float = 0.4,
        noise_factor: float = 3.0,
        min_dt: float = 0.05,
        jump_allowance: float = 0.1,
        max_gap: float = 0.5,
    ) -> None:
        self.max_hand_speed = max_hand_speed
        self.zone = zone
        self.velocity_window = velocity_window
        self.noise_factor = noise_factor
        self.min_dt = min_dt
        self.jump_allowance = jump_allowance
        self.max_gap = max_gap
        self.reset()

    def reset(self) -> None:
        """Forget every reading."""
        self._readings: deque[tuple[float, Vec3]] = deque()
        self.refused = 0
        self.suspect: Vec3 | None = None  # the last refused reading, if it was a jump

    @property
    def position(self) -> Vec3 | None:
        """The last trusted reading (``None`` before the first)."""
        return self._readings[-1][1] if self._readings else None

    @property
    def captured(self) -> float | None:
        """Capture time (s) of the last trusted reading."""
        return self._readings[-1][0] if self._readings else None

    def velocity(self) -> Vec3 | None:
        """The hand's velocity (m/s); ``None`` from a single reading.

        The least-squares slope over the window; but when the newest reading departs from the
        line through the ones before by more than their own scatter explains (a hand that
        starts, stops or turns), the newest step's. Readings closer in time than ``min_dt``
        give their displacement over ``min_dt``.
        """
        readings = list(self._readings)
        if len(readings) < 2:
            return None
        (t0, a), (t1, b) = readings[-2], readings[-1]
        dt = max(t1 - t0, self.min_dt)
        if len(readings) < 3:
            return ((b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt)
        before = readings[:-1]
        line, scatter = _fit(before)
        mean_t = sum(t for t, _ in before) / len(before)
        predicted = tuple(c + k * (t1 - mean_t) for c, k in line)
        if math.dist(b, predicted) > self.noise_factor * scatter + 1e-6:
            # from where the line put the hand at the previous reading (less noisy than it)
            start = tuple(c + k * (t0 - mean_t) for c, k in line)
            return ((b[0] - start[0]) / dt, (b[1] - start[1]) / dt, (b[2] - start[2]) / dt)
        fitted, _ = _fit(readings)
        return (fitted[0][1], fitted[1][1], fitted[2][1])

    def check(self, captured: float, hand: object) -> str:
        """Why a reading would be refused ("" if it would be trusted)."""
        if not finite(hand) or not math.isfinite(captured):
            return "non-finite hand position"
        p: Vec3 = tuple(float(v) for v in hand)  # type: ignore[assignment, attr-defined]
        if self.zone is not None and not self.zone.contains(p):
            return "hand outside the monitored zone"
        last = self._readings[-1] if self._readings else None
        if last is not None:
            dt = captured - last[0]
            if dt < 0:
                return "hand reading older than the last one"
            if math.dist(last[1], p) > self.max_hand_speed * dt + self.jump_allowance:
                return f"hand jumped {math.dist(last[1], p):.2f} m in {dt:.3f} s"
        return ""

    def add(self, captured: float, hand: object) -> str:
        """Take a reading captured at ``captured``; return why it was refused ("" if trusted)."""
        why = self.check(captured, hand)
        self.suspect = None
        if why:
            self.refused += 1
            if why.startswith("hand jumped"):
                self.suspect = tuple(float(v) for v in hand)  # type: ignore[assignment, attr-defined]
            return why
        p: Vec3 = tuple(float(v) for v in hand)  # type: ignore[assignment, attr-defined]
        if self._readings and captured == self._readings[-1][0]:
            self._readings[-1] = (captured, p)  # the same frame again
        else:
            if self._readings and captured - self._readings[-1][0] > self.max_gap:
                self._readings.clear()  # a long gap: the old readings say nothing of the speed now
            self._readings.append((captured, p))
        while len(self._readings) > 2 and captured - self._readings[0][0] > self.velocity_window + 1e-9:
            self._readings.popleft()
        return ""


def _fit(readings: list[tuple[float, Vec3]]) -> tuple[list[tuple[float, float]], float]:
    """Per axis (value at the mean time, slope) of a least-squares line, and the scatter (m)
    of the readings about it (0 with two readings)."""
    n = len(readings)
    ts = [t for t, _ in readings]
    mean_t = sum(ts) / n
    dts = [t - mean_t for t in ts]  # the same terms, in the same order, as summed before
    den = sum([d**2 for d in dts]) or 1e-12
    line, squares = [], 0.0
    for axis in range(3):
        xs = [p[axis] for _, p in readings]
        mean_x = sum(xs) / n
        k = sum([d * (x - mean_x) for d, x in zip(dts, xs, strict=True)]) / den
        line.append((mean_x, k))
        squares += sum([(x - mean_x - k * d) ** 2 for d, x in zip(dts, xs, strict=True)])
    dof = 3 * (n - 2)
    return line, math.sqrt(squares / dof) * math.sqrt(3) if dof > 0 else 0.0
