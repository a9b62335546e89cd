"""Early intent: which signal block a moving hand is heading to, from its partial path.

The operator's hand travels to a signal block before it hovers there. ``IntentEstimator``
keeps the last ``window`` seconds of perceived hand positions and, while the hand moves at
``min_speed`` or more, names the signal block closest to the ray of its motion (within
``max_angle`` degrees and ahead of the hand). Perception sources report it as
``Observation.intent``; the engine declares it as an ``Intent`` fact, which rules and policies
may use to start on a request before the hover completes (no built-in rule does).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

Vec3 = tuple[float, float, float]


class IntentEstimator:
    """``update(t, hand)`` gives the signal colour the hand is heading to, or ``None``."""

    def __init__(
        self,
        signals: Mapping[str, tuple[float, float]],
        *,
        window: float = 0.3,
        min_speed: float = 0.15,
        max_angle: float = 20.0,
    ) -> None:
        self.signals = dict(signals)
        self.window, self.min_speed = window, min_speed
        self.cos_limit = math.cos(math.radians(max_angle))
        self.track: deque[tuple[float, Vec3]] = deque()

    def update(self, t: float, hand: Vec3 | None) -> str | None:
        if hand is None:
            self.track.clear()
            return None
        self.track.append((t, hand))
        while self.track and t - self.track[0][0] > self.window:
            self.track.popleft()
        t0, (x0, y0, _) = self.track[0]
        if t - t0 <= 0:
            return None
        dx, dy = hand[0] - x0, hand[1] - y0
        speed = math.hypot(dx, dy) / (t - t0)
        if speed < self.min_speed:
            return None
        best, best_cos = None, self.cos_limit
        for color, (sx, sy) in self.signals.items():
            vx, vy = sx - hand[0], sy - hand[1]
            dist = math.hypot(vx, vy)
            if dist < 1e-6:
                return color
            cos = (dx * vx + dy * vy) / (math.hypot(dx, dy) * dist)
            # the nearest block to the ray wins among those within the angle
            if cos > best_cos:
                best, best_cos = color, cos
        return best
