"""Where the operator's hand is, and how fast it moves, from timestamped readings.

Perception reports the hand with the time its frame was captured. ``HandTracker`` keeps the
readings it can trust and estimates the hand's velocity as the least-squares slope of the
positions over a short window (the readings of the last ``velocity_window`` s, at least two;
never over less than ``min_dt``): one
reading's noise cannot read as a fast hand, and a millimetre in a millisecond is not 1 m/s.
A hand that sets off is measured at once: when the newest reading (or the newest two) leaves
the line through the ones before by more than ``noise_factor`` times the sensor's noise (the
scatter of the readings about their lines, averaged over time: ``noise``), the speed is the
newest step's, and a first step is taken at its upper bound (its displacement plus the noise):
under noise, the first step of a reach is the least certain, and the one a stop depends on.
A hand at rest (a second of readings, ``rest_window``, or their newest ``rest_readings``, whose
line is flat within the noise and which scatter no more than it) is placed at their mean
instead, and the newest reading is compared with that: the mean of ten readings places a still
hand far better than the line through the window's four, so its noise reads as a reach about
thirty times less often, and a reach from rest is seen as soon.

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
REST_SCATTER = 1.5  # a hand at rest: its readings scatter no more than this times the noise
REST_SLOPE = 4.0  # and their line's slope is within this many standard errors of 0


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
        noise_factor: float = 2.5,
        noise_floor: float = 0.002,
        min_dt: float = 0.05,
        jump_allowance: float = 0.1,
        max_gap: float = 0.5,
        rest_window: float = 1.0,
        rest_readings: int = 6,
    ) -> None:
        self.max_hand_speed = max_hand_speed
        self.zone = zone
        self.velocity_window = velocity_window
        self.noise_factor = noise_factor
        self.noise_floor = noise_floor
        self.min_dt = min_dt
        self.jump_allowance = jump_allowance
        self.max_gap = max_gap
        self.rest_window = rest_window
        self.rest_readings = rest_readings
        self.reset()

    def reset(self) -> None:
        """Forget every reading."""
        self._readings: deque[tuple[float, Vec3]] = deque()
        self._history: deque[tuple[float, Vec3]] = deque()  # the last rest_window s of readings
        self.refused = 0
        self.suspect: Vec3 | None = None  # the last refused reading, if it was a jump
        self._noise2: float | None = None  # mean square scatter of the readings about their line
        self._before_fit: tuple[list[tuple[float, float]], float] | None = None  # of all but the newest

    @property
    def position(self) -> Vec3 | None:
        """The last trusted reading (``None`` before the first)."""
        return self._readings[-1][1] if self._readings else None

    @property
    def captured(self) -> float | None:
        """Capture time (s) of the last trusted reading."""
        return self._readings[-1][0] if self._readings else None

    @property
    def noise(self) -> float | None:
        """The sensor's noise (m, RMS over the three axes) as measured so far (``None`` before
        four readings), never below ``noise_floor``."""
        return None if self._noise2 is None else max(self.noise_floor, math.sqrt(self._noise2))

    def hidden_speed(self, period: float = 0.0, age: float = 0.0) -> float:
        """The fastest approach (m/s) that may hide in the sensor's noise for longer than
        ``period`` (s, the monitor's sampling period; or the time between readings, if longer)
        less ``age`` (s, how old the newest reading is: a reach that a frame of age ``age``
        shows only ``age`` after its capture has that much less time to show before the monitor
        looks again): a step toward the tool within ``noise_factor`` times one axis's noise
        (``noise`` / sqrt(3)) is not told from noise. 0 before the noise is measured; at most
        ``max_hand_speed``."""
        noise = self.noise
        if noise is None or len(self._readings) < 2:
            return 0.0
        (t0, _), (t1, _) = self._readings[-2], self._readings[-1]
        window = max(max(t1 - t0, period) - max(0.0, age), self.min_dt)
        return min(self.max_hand_speed, self.noise_factor * noise / math.sqrt(3) / window)

    def velocity(self, toward: Vec3 | None = None) -> Vec3 | None:
        """The hand's velocity (m/s); ``None`` from a single reading.

        The least-squares slope over the window; but when the hand sets off (see the module
        doc), the newest step's. Readings closer in time than ``min_dt`` give their
        displacement over ``min_dt``. With ``toward`` (the tool), a newest reading that
        leaves the line (or the place of a hand at rest) toward it by more than
        ``noise_factor`` times one axis's noise sets off too: along one direction the noise is
        sqrt(3) times smaller than in space, so a reach is seen a frame sooner under heavy
        noise (and a still hand's noise reads as a reach more often).
        """
        readings = list(self._readings)
        if len(readings) < 2:
            return None
        (t0, a), (t1, b) = readings[-2], readings[-1]
        dt = max(t1 - t0, self.min_dt)
        if len(readings) < 3:
            return _step(a, b, dt)
        before = readings[:-1]
        # add() fitted the readings before the newest already (for the noise); reuse that fit
        line, scatter = self._before_fit if self._before_fit is not None else _fit(before)
        noise = self.noise
        ref = noise if noise is not None else scatter
        threshold = self.noise_factor * ref + 1e-6
        along = threshold / math.sqrt(3)  # the same test along one direction
        rest = self._rest(ref)
        if rest is not None:  # a hand at rest: its place is the mean of the last second's readings
            off_b = math.dist(b, rest)
            if off_b > threshold and math.dist(a, rest) > threshold:
                return _step(a, b, dt)  # it had set off by the reading before: the newest step
            if off_b > threshold or _toward(rest, b, toward) > along:  # it sets off
                return _first_step(rest, b, dt, ref)
            return _slope(readings)
        if len(readings) >= 4:  # the newest two left the line through the ones before them
            base, _ = _fit(readings[:-2])
            base_t = _mean_time(readings[:-2])
            off_a, off_b = math.dist(a, _at(base, base_t, t0)), math.dist(b, _at(base, base_t, t1))
            if threshold < off_a < off_b:
                return _step(a, b, dt)
        before_t = _mean_time(before)
        start = _at(line, before_t, t0)  # where the line put the hand at the previous reading
        expected = _at(line, before_t, t1)
        if math.dist(b, expected) > threshold or _toward(expected, b, toward) > along:
            return _first_step(start, b, dt, ref)
        return _slope(readings)

    def _rest(self, ref: float) -> Vec3 | None:
        """Where a hand at rest is (the mean of the readings before the newest, over
        ``rest_window`` or else over their newest ``rest_readings``), if those readings show a
        hand at rest: at least ``rest_readings`` of them, their line's slope within what the
        noise ``ref`` explains, their scatter no more than it. ``None`` otherwise.

        The mean of a second of readings places a still hand far better than the line through
        the window's few (whose extrapolation to the newest reading has 2.5 times the noise's
        variance), so a still hand's noise reads as a reach far less often.
        """
        history = list(self._history)[:-1]
        if len(history) < self.rest_readings:
            return None
        # the whole window, or (a hand that came to rest less than a window ago) its newest part
        for part in (history, history[-self.rest_readings :]):
            line, scatter = _fit(part)
            ts = [t for t, _ in part]
            mean_t = sum(ts) / len(ts)
            spread = math.sqrt(sum((t - mean_t) ** 2 for t in ts)) or 1e-12
            slope = math.sqrt(line[0][1] ** 2 + line[1][1] ** 2 + line[2][1] ** 2)
            # ref is an RMS over three axes: an axis's noise is ref / sqrt(3), its slope's that / spread
            if scatter <= REST_SCATTER * ref and slope <= REST_SLOPE * ref / math.sqrt(3) / spread:
                return (line[0][0], line[1][0], line[2][0])
            if len(part) == self.rest_readings:
                break
        return None

    def check(self, captured: float, hand: object) -> str:
        """Why a reading would be refused ("" if it would be trusted)."""
        if not finite(hand):
            return "non-finite hand position"
        if not math.isfinite(captured):
            return f"non-finite capture time ({captured!r}) of the hand reading"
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
            self._readings[-1] = self._history[-1] = (captured, p)  # the same frame again
        else:
            if self._readings and captured - self._readings[-1][0] > self.max_gap:
                self._readings.clear()  # a long gap: the old readings say nothing of the speed now
                self._history.clear()
            self._readings.append((captured, p))
            self._history.append((captured, p))
        while len(self._readings) > 2 and captured - self._readings[0][0] > self.velocity_window + 1e-9:
            self._readings.popleft()
        while captured - self._history[0][0] > self.rest_window + 1e-9:
            self._history.popleft()
        self._before_fit = None
        if len(self._readings) >= 4:  # the readings before the newest (which may be a reach's start)
            self._before_fit = _fit(list(self._readings)[:-1])
            scatter = self._before_fit[1]
            n2 = self._noise2
            # a running mean, each step at most 4x it: a reach that turns is not sensor noise
            self._noise2 = scatter**2 if n2 is None else 0.9 * n2 + 0.1 * min(scatter**2, 4 * n2)
        return ""


def _toward(a: Vec3, b: Vec3, target: Vec3 | None) -> float:
    """How far ``b`` lies beyond ``a`` in the direction of ``target`` (m; 0 without one)."""
    if target is None:
        return 0.0
    d = math.dist(a, target)
    if d < 1e-9:
        return 0.0
    return sum((q - p) * (g - p) / d for p, q, g in zip(a, b, target, strict=True))


def _step(a: Vec3, b: Vec3, dt: float) -> Vec3:
    return ((b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt)


def _first_step(start: Vec3, b: Vec3, dt: float, noise: float) -> Vec3:
    """A reach's first step, from ``start`` to ``b``, at its upper bound (its displacement
    plus the noise): under noise it is the least certain step, and the one a stop depends on."""
    upper = 1.0 + noise / max(math.dist(start, b), 1e-9)
    v = _step(start, b, dt)
    return (v[0] * upper, v[1] * upper, v[2] * upper)


def _slope(readings: list[tuple[float, Vec3]]) -> Vec3:
    """The least-squares slope of the readings (m/s)."""
    fitted, _ = _fit(readings)
    return (fitted[0][1], fitted[1][1], fitted[2][1])


def _mean_time(readings: list[tuple[float, Vec3]]) -> float:
    return sum(t for t, _ in readings) / len(readings)


def _at(line: list[tuple[float, float]], mean_t: float, t: float) -> Vec3:
    """Where a fitted line (``_fit``'s, about ``mean_t``) puts the hand at ``t``."""
    return (
        line[0][0] + line[0][1] * (t - mean_t),
        line[1][0] + line[1][1] * (t - mean_t),
        line[2][0] + line[2][1] * (t - mean_t),
    )


def _fit(readings: list[tuple[float, Vec3]]) -> tuple[list[tuple[float, float]], float]:
    """Per axis (value at the mean time, slope) of a least-squares line, and the scatter (m)
    of the readings about it (0 with two readings).

    The three axes in one pass each for the means, the slopes and the scatter (the monitor
    fits several times a tick); every sum adds the same terms in the same order as one
    ``sum()`` per axis would, so the figures are the same to the last bit.
    """
    n = len(readings)
    mean_t = sum(t for t, _ in readings) / n
    dts = [t - mean_t for t, _ in readings]
    den = sum(d**2 for d in dts) or 1e-12
    sx: float = 0
    sy: float = 0
    sz: float = 0
    for _, (x, y, z) in readings:
        sx, sy, sz = sx + x, sy + y, sz + z
    mx, my, mz = sx / n, sy / n, sz / n
    kx: float = 0
    ky: float = 0
    kz: float = 0
    for d, (_, (x, y, z)) in zip(dts, readings, strict=True):
        kx, ky, kz = kx + d * (x - mx), ky + d * (y - my), kz + d * (z - mz)
    kx, ky, kz = kx / den, ky / den, kz / den
    qx: float = 0
    qy: float = 0
    qz: float = 0
    for d, (_, (x, y, z)) in zip(dts, readings, strict=True):
        qx += (x - mx - kx * d) ** 2
        qy += (y - my - ky * d) ** 2
        qz += (z - mz - kz * d) ** 2
    squares = 0.0 + qx + qy + qz
    dof = 3 * (n - 2)
    return [(mx, kx), (my, ky), (mz, kz)], math.sqrt(squares / dof) * math.sqrt(3) if dof > 0 else 0.0
