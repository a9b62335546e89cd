"""Hover gestures over signal blocks: covered long enough, then visible again -> one event.

The thesis fired when a small block became visible again after being covered. Here a cover
counts only if it lasts ``min_covered`` frames (a hand passing over takes less) and uses
hysteresis: a block is covered below ``covered_below`` of its pixels visible and visible
again above ``visible_above``, so flicker at the edge of the hand does not fire twice.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class HoverDetector:
    """One per signal block; ``update`` returns True on the frame the gesture completes.

    A block that something other than a hand already hides (the operator's other arm resting
    on it) cannot be covered and revealed: over it, a hover is the hand held over the block
    (``hand_over``: the block nearest the hand) for ``min_covered`` to ``max_covered`` frames,
    then gone for ``gone_after`` frames, while the block stays hidden.
    """

    min_covered: int = 3
    max_covered: int = 30  # a cover longer than this (3 s at 10 Hz) is something resting there
    covered_below: float = 0.25
    visible_above: float = 0.55
    hidden_after: int = 2  # frames hidden with no hand near: something else rests on the block
    gone_after: int = 3  # frames without the hand over a hidden block that end its hover
    covered: bool = False
    frames_covered: int = 0
    frames_with_hand: int = 0
    frames_hidden: int = 0  # hidden with no hand near, in a row
    frames_over: int = 0  # the hand over a block something else hides, in a row
    frames_gone: int = 0  # then without it, in a row

    def update(self, visible_fraction: float, hand_present: bool, hand_over: bool | None = None) -> bool:
        over = hand_present if hand_over is None else hand_over
        if self.frames_hidden >= self.hidden_after:
            return self._over_hidden(visible_fraction, over)
        if not self.covered:
            if visible_fraction < self.covered_below:
                if hand_present:
                    self.covered, self.frames_covered, self.frames_with_hand = True, 1, 1
                else:
                    self.frames_hidden += 1
            else:
                self.frames_hidden = 0
            return False
        if visible_fraction > self.visible_above:
            # a gesture: the hand was there for most of the cover, and the cover was short
            fired = (
                self.min_covered <= self.frames_covered <= self.max_covered
                and 2 * self.frames_with_hand >= self.frames_covered
            )
            self.covered, self.frames_covered, self.frames_with_hand = False, 0, 0
            return fired
        self.frames_covered += 1
        self.frames_with_hand += bool(hand_present)
        return False

    def _over_hidden(self, visible_fraction: float, over: bool) -> bool:
        """The block is hidden by something else: a hover is the hand held over it, then gone."""
        revealed = visible_fraction > self.visible_above
        if over and not revealed:
            self.frames_over += 1 + self.frames_gone  # a frame or so without it is flicker
            self.frames_gone = 0
            return False
        if not revealed and self.frames_over:
            self.frames_gone += 1
            if self.frames_gone < self.gone_after:
                return False
        # the hand gone, or the block shown again (what hid it went with the hand)
        fired = self.min_covered <= self.frames_over <= self.max_covered
        self.frames_over = self.frames_gone = 0
        if revealed:  # back to covers and reveals
            self.frames_hidden = 0
        return fired


@dataclass
class SideDetector:
    """Left/right from the operator's nearest point; switches after ``confirm`` frames past ``margin``."""

    margin: float = 0.08
    confirm: int = 3
    side: str | None = None
    _pending: int = 0

    def update(self, y: float | None) -> str | None:
        if y is None:
            return self.side
        seen = "left" if y > 0 else "right"
        if self.side is None:
            self.side = seen
        elif seen != self.side and abs(y) > self.margin:
            self._pending += 1
            if self._pending >= self.confirm:
                self.side, self._pending = seen, 0
        else:
            self._pending = 0
        return self.side


@dataclass
class Pool:
    """Majority over the last ``n`` frames (the thesis pooled 3 frames), with hysteresis when
    ``hold``: an item already pooled stays while it was seen in any of the last ``n`` frames,
    so one noisy frame neither adds nor drops it."""

    n: int = 3
    hold: bool = False
    frames: list[frozenset[tuple[str, str]]] = field(default_factory=list)
    pooled: frozenset[tuple[str, str]] = frozenset()

    def update(self, items: frozenset[tuple[str, str]]) -> frozenset[tuple[str, str]]:
        self.frames = [*self.frames[-(self.n - 1) :], items]
        counts: dict[tuple[str, str], int] = {}
        for f in self.frames:
            for it in f:
                counts[it] = counts.get(it, 0) + 1
        need = len(self.frames) // 2 + 1
        kept = self.pooled if self.hold else frozenset()
        self.pooled = frozenset(it for it, c in counts.items() if c >= need or it in kept)
        return self.pooled
