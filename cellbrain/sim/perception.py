"""Oracle perception: the simulator's ground truth as observations, with optional detection noise."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..intent import IntentEstimator
from ..observations import HoverEvent, Observation
from .operator import Operator
from .world import SimWorld


@dataclass(frozen=True)
class HandNoise:
    """MediaPipe-like hand detection (thesis Table 4.1): per-frame detection rates for a still
    and a moving hand, and bursty dropouts (a missed frame is followed by another with
    ``burst``), capped at ``max_gap`` frames (42 frames = 4 s at 10 fps in the thesis)."""

    still_rate: float = 0.965
    moving_rate: float = 0.84
    burst: float = 0.8
    max_gap: int = 42


@dataclass
class OraclePerception:
    """Reads stock, hover gestures, the operator's side and hand position from the scene.

    The hand position stands for a safety-rated sensor and is exact; ``noise`` models the
    hand detection that gestures rely on.
    """

    world: SimWorld
    operator: Operator
    noise: HandNoise | None = None
    rng: np.random.Generator | None = None
    detected_frames: int = 0
    frames: int = 0
    _seq: int = 0
    _seen_gestures: int = 0
    _gap: int = 0
    _last_hand: tuple[float, float, float] | None = None
    _counted: tuple[int, dict[str, int]] | None = None  # (world.placements, stock) last counted
    intent: IntentEstimator = field(init=False)

    def __post_init__(self) -> None:
        self.intent = IntentEstimator.for_layout(self.world.layout, self.world.flags)

    _pending: list[str] = field(default_factory=list)

    def observe(self, t: float) -> Observation:
        return self._observe(t, dict(self._stock()))

    def _stock(self) -> dict[str, int]:
        """Blocks per colour in their stock slots (kinematic: counted again only after a block
        was put somewhere)."""
        w = self.world
        if w.kinematic and self._counted is not None and self._counted[0] == w.placements:
            return self._counted[1]
        stock: dict[str, int] = dict.fromkeys(w.flags.inventory, 0)
        for name, block in w.blocks.items():
            if w.in_stock(name):
                stock[block.color] += 1
        self._counted = (w.placements, stock)
        return stock

    def _observe(self, t: float, stock: dict[str, int]) -> Observation:
        w = self.world
        new = self.operator.gestures[self._seen_gestures :]
        self._seen_gestures = len(self.operator.gestures)
        self._pending += [g.color for g in new]
        hovers: tuple[HoverEvent, ...] = ()
        if self._pending and self._hand_detected():
            events = []
            for color in self._pending:
                self._seq += 1
                events.append(HoverEvent(color=color, seq=self._seq))
            hovers, self._pending = tuple(events), []
        side = min(w.layout.operator, key=lambda s: math.dist(w.layout.operator[s], self.operator.body[:2]))
        carrying = self.operator.carrying
        return Observation(
            t=t,
            stock=stock,
            hovers=hovers,
            user_side=side,  # type: ignore[arg-type]
            in_hand=w.blocks[carrying].color if carrying is not None else None,
            hand=self.operator.hand,
            intent=self.intent.update(t, self.operator.hand),
            intent_evidence=self.intent.evidence,
            intent_progress=self.intent.progress,
        )

    def _hand_detected(self) -> bool:
        self.frames += 1
        if self.noise is None or self.rng is None:
            self.detected_frames += 1
            return True
        hand = self.operator.hand
        moving = self._last_hand is not None and math.dist(hand, self._last_hand) > 0.01
        self._last_hand = hand
        rate = self.noise.moving_rate if moving else self.noise.still_rate
        if self._gap > 0 and self._gap < self.noise.max_gap and self.rng.random() < self.noise.burst:
            self._gap += 1
            return False
        if self._gap == 0 and self.rng.random() > rate:
            self._gap = 1
            return False
        self._gap = 0
        self.detected_frames += 1
        return True
