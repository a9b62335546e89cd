"""Streaming grasp recognition: a sliding-window vote over per-frame predictions (thesis §4.7).

A frame without a hand (a MediaPipe dropout) adds nothing to the window and the last
decision is kept for up to ``hold`` frames, so short dropouts do not flicker the fact. The
object is reported only when the window's mean probability of the best class reaches
``threshold``; below it the hand holds "no object" (``None``).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..observations import GraspedObject
from .dataset import normalise


class GraspStream:
    """Feed raw 21x3 keypoints (or ``None``) per frame; read the current ``GraspedObject``."""

    def __init__(
        self, model: Any, classes: tuple[str, ...], *, window: int = 8, threshold: float = 0.7, hold: int = 15
    ) -> None:
        self.model, self.classes = model, classes
        self.window: deque[NDArray[np.float32]] = deque(maxlen=window)
        self.threshold, self.hold = threshold, hold
        self.missing = 0
        self.current: GraspedObject | None = None

    def update(self, keypoints: NDArray[np.floating] | None) -> GraspedObject | None:
        if keypoints is None:
            self.missing += 1
            if self.missing > self.hold:
                self.window.clear()
                self.current = None
            return self.current
        self.missing = 0
        from .train import predict

        self.window.append(predict(self.model, normalise(keypoints)[None])[0])
        mean = np.mean(self.window, axis=0)
        best = int(mean.argmax())
        conf = float(mean[best])
        self.current = (
            GraspedObject(object=self.classes[best], confidence=round(conf, 4))
            if conf >= self.threshold
            else None
        )
        return self.current
