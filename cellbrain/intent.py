"""Early intent: where a moving hand is heading, as a posterior over the goals on the table.

The operator's hand travels to a signal block before it hovers there, to a handover mat
before it takes a block, to the flag before it places one. ``IntentEstimator`` follows each
reach from its onset (the hand setting off at ``min_speed`` or more) and scores every goal g by
how well the partial path fits a reach to g (goal inference, after Dragan & Srinivasa 2013
and Pérez-D'Arpino & Shah 2015):

- *detour*: path length so far + distance left to g - distance from the onset to g, over the
  latter: 0 for a straight reach to g, large for a goal the hand has been moving away from;
- *path*: human reaches bow a little (Morasso 1981); the bow that would explain the hand's
  sideways offset from the straight line to g, against how much this operator's reaches bowed
  so far (learnt from each reach that ended at a goal), and the heading that bowed path
  predicts here against the hand's;
- *extent*: human reaches have a bell-shaped speed profile (minimum jerk); once the hand
  slows, speed / peak speed gives the phase, hence how long the whole reach is: a hand still
  fast over a block is not reaching for that block but for one beyond it.

``evidence`` is the posterior over goals with a uniform prior (what the motion alone says),
with ``elsewhere`` for a hand that fits none of them (a constant log-likelihood, a 3-sigma miss);
a policy fuses it with its own prior over the next colour (``BayesPolicy``). ``progress``
is the fraction of the reach done toward the likeliest goal. ``update`` returns the likeliest
signal colour when its posterior reaches ``threshold`` (``Observation.intent``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .flags import FlagSet
    from .layout import Layout

PRIOR_REACHES = 3  # the initial bow spread counts as this many reaches
MIN_BOW = 0.02  # the bow spread never falls below 2 % of a reach (sensor noise, jitter)
ELSEWHERE = "elsewhere"  # the evidence's name for "none of the goals"
Vec3 = tuple[float, float, float]
XY = tuple[float, float]


def min_jerk_speed(tau: float) -> float:
    """ds/dtau of the minimum-jerk progress s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5."""
    return 30 * tau**2 * (1 - tau) ** 2


def min_jerk_phase(s: float) -> float:
    """The normalised time tau at which minimum-jerk progress is ``s`` (0..1), by bisection."""
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = (lo + hi) / 2
        if mid**3 * (10 - 15 * mid + 6 * mid**2) < s:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


class IntentEstimator:
    """``update(t, hand)``: the signal colour the hand is heading to, or ``None``;
    ``evidence`` and ``progress`` after each update."""

    def __init__(
        self,
        signals: Mapping[str, XY],
        *,
        others: Mapping[str, XY] | None = None,
        window: float = 0.15,
        min_speed: float = 0.15,
        threshold: float = 0.5,
        detour_sd: float = 0.12,
        heading_sd: float = 8.0,
        bow_sd: float = 0.1,
        extent_sd: float = 0.3,
        elsewhere: float = -4.5,
    ) -> None:
        """``signals``: colour -> position of its signal block; ``others``: further goals a
        hand reaches for (mats, the flag), named as they should appear in ``evidence``."""
        self.signals = dict(signals)
        self.goals: dict[str, XY] = {**self.signals, **dict(others or {})}
        self.window, self.min_speed, self.threshold = window, min_speed, threshold
        self.detour_sd, self.heading_sd, self.extent_sd = detour_sd, math.radians(heading_sd), extent_sd
        self.bow_sd, self.elsewhere = bow_sd, elsewhere
        self.track: deque[tuple[float, Vec3]] = deque()
        self.evidence: dict[str, float] = {}
        self.progress: float | None = None
        self._onset: XY | None = None
        self._length = 0.0
        self._peak = 0.0
        self._still_since: float | None = None
        self._path: list[XY] = []  # the reach's positions since its onset
        self.bows: list[float] = []  # each completed reach's sideways bow / length (``_learn``)
        self.bow_prior = bow_sd

    @classmethod
    def for_layout(cls, layout: Layout, flags: FlagSet, **options: Any) -> IntentEstimator:
        """The goals of a cell layout: its signal blocks, the handover mats (``mat:left``,
        ``mat:right``) and the flag (``flag``)."""
        others = {f"mat:{side}": (float(x), float(y)) for side, (x, y) in layout.handover.items()}
        fx, fy, _ = layout.flag_position(0, 1)
        others["flag"] = (fx, fy)
        return cls(layout.signal_positions(flags), others=others, **options)

    def reset(self) -> None:
        self.track.clear()
        self.evidence, self.progress = {}, None
        self._onset, self._length, self._peak, self._still_since = None, 0.0, 0.0, None
        self._path = []

    def update(self, t: float, hand: Vec3 | None) -> str | None:
        if hand is None:
            self.reset()
            return None
        last = self.track[-1][1] if self.track else None
        self.track.append((t, hand))
        while self.track and t - self.track[0][0] > self.window:
            self.track.popleft()
        t0, (x0, y0, _) = self.track[0]
        if t - t0 <= 0:
            return None
        vx, vy = (hand[0] - x0) / (t - t0), (hand[1] - y0) / (t - t0)
        speed = math.hypot(vx, vy)
        if self._onset is not None and last is not None:  # the path so far, slow parts too
            self._length += math.hypot(hand[0] - last[0], hand[1] - last[1])
            self._path.append((hand[0], hand[1]))
        if speed < self.min_speed:
            if self._still_since is None:
                self._still_since = t
            if t - self._still_since >= self.window and self._onset is not None:
                self._learn((hand[0], hand[1]))  # the reach is over: the next starts afresh
                self._onset, self._length, self._peak, self._path = None, 0.0, 0.0, []
            self.evidence, self.progress = {}, None
            return None
        self._still_since = None
        if self._onset is None:
            self._onset = (x0, y0)
            self._path = [(p[0], p[1]) for _, p in self.track]
            self._length = sum(
                math.hypot(b[0] - a[0], b[1] - a[1])
                for (_, a), (_, b) in zip(self.track, list(self.track)[1:], strict=False)
            )
            self._peak = 0.0
        self._peak = max(self._peak, speed)
        self.evidence = self._posterior((hand[0], hand[1]), (vx, vy), speed)
        best = max(self.goals, key=lambda g: (self.evidence[g], g))
        gx, gy = self.goals[best]
        left = math.hypot(gx - hand[0], gy - hand[1])
        self.progress = self._length / (self._length + left) if self._length + left > 0 else 1.0
        color = max(self.signals, key=lambda c: (self.evidence.get(c, 0.0), c), default=None)
        if color is None or self.evidence.get(color, 0.0) < self.threshold:
            return None
        return color

    def _extent(self, speed: float) -> float | None:
        """The reach's whole length as its speed profile tells it, or ``None``.

        Past the peak of a minimum-jerk reach (the hand slowing down), speed / peak speed
        gives the phase, hence the share of the reach done and the length still to come,
        whatever the reach's duration. Before the peak, or for a reach at constant speed, the
        speed tells nothing this way."""
        if self._length < 0.03 or self._peak <= 0 or speed > 0.9 * self._peak:
            return None
        ratio = speed / self._peak  # = s'(tau) / s'(0.5) for tau > 0.5
        lo, hi = 0.5, 1.0
        for _ in range(30):
            mid = (lo + hi) / 2
            if min_jerk_speed(mid) / min_jerk_speed(0.5) > ratio:
                lo = mid
            else:
                hi = mid
        tau = (lo + hi) / 2
        done = tau**3 * (10 - 15 * tau + 6 * tau**2)
        return self._length / max(done, 0.05)

    def _learn(self, end: XY) -> None:
        """A reach ended at a goal: how much did it bow? The spread the path cue allows is the
        root mean square of this operator's bows so far, starting from ``bow_sd`` worth
        ``PRIOR_REACHES`` reaches (a person who reaches straight is read sooner)."""
        if self._onset is None or len(self._path) < 3:
            return
        goal = min(self.goals.values(), key=lambda g: math.dist(g, end))
        if math.dist(goal, end) > 0.04:
            return  # it did not end at a goal: nothing to learn about reaching for one
        ox, oy = self._onset
        dx, dy = goal[0] - ox, goal[1] - oy
        d = math.hypot(dx, dy)
        if d < 0.1:
            return
        side = max((abs(-(x - ox) * dy + (y - oy) * dx) / d for x, y in self._path), default=0.0)
        self.bows.append(side / d)
        n = len(self.bows)
        ms = (PRIOR_REACHES * self.bow_prior**2 + sum(b * b for b in self.bows)) / (PRIOR_REACHES + n)
        self.bow_sd = max(math.sqrt(ms), MIN_BOW)

    def _path_fit(self, goal: XY, at: XY, velocity: XY) -> float:
        """Log-likelihood of the hand at ``at`` moving at ``velocity`` (both from the onset) on
        a reach bowed like a person's toward ``goal``: the bow that explains the hand's sideways
        offset from the straight line, and the heading that bow predicts here."""
        d = math.hypot(*goal)
        if d < 0.05:
            return 0.0
        ux, uy = goal[0] / d, goal[1] / d
        along, side = at[0] * ux + at[1] * uy, -at[0] * uy + at[1] * ux
        s = min(max(along / d, 0.05), 0.95)
        bow = side / (4 * s * (1 - s))  # the path's offset at its middle that puts the hand here
        log = -0.5 * (bow / (self.bow_sd * d)) ** 2
        vu, vn = velocity[0] * ux + velocity[1] * uy, -velocity[0] * uy + velocity[1] * ux
        expected = math.atan2(4 * (1 - 2 * s) * bow, d)  # the bowed path's heading at s
        off = (math.atan2(vn, vu) - expected + math.pi) % (2 * math.pi) - math.pi
        return log - 0.5 * (off / self.heading_sd) ** 2

    def _posterior(self, at: XY, velocity: XY, speed: float) -> dict[str, float]:
        assert self._onset is not None
        ox, oy = self._onset
        extent = self._extent(speed)
        logs: dict[str, float] = {}
        for name, (gx, gy) in self.goals.items():
            left = math.hypot(gx - at[0], gy - at[1])
            whole = max(math.hypot(gx - ox, gy - oy), 0.05)
            detour = (self._length + left - whole) / whole
            log = -0.5 * (detour / self.detour_sd) ** 2
            log += self._path_fit((gx - ox, gy - oy), (at[0] - ox, at[1] - oy), velocity)
            if extent is not None:  # how far the reach goes, from its speed profile
                log -= 0.5 * (math.log((self._length + left) / extent) / self.extent_sd) ** 2
            logs[name] = log
        logs[ELSEWHERE] = self.elsewhere  # none of them: the hand fits no goal well
        top = max(logs.values())
        weights = {g: math.exp(v - top) for g, v in logs.items()}
        total = sum(weights.values())
        return {g: w / total for g, w in weights.items()}
