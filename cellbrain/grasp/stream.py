"""Streaming grasp recognition: a sliding-window vote over per-frame predictions (thesis §4.7).

A frame without a hand (a MediaPipe dropout) adds nothing to the window and the last
decision is kept for up to ``hold`` frames, so short dropouts do not flicker the fact. The
object is reported only when the window's mean probability of the best class reaches
``threshold``; below it the hand holds "no object" (``None``). The defaults (a 1 s window at
30 Hz, threshold 0.4) gave the best stream accuracy on real operators the model had not seen
(``benchmarks/grasp_real.py``): shorter windows flicker, higher thresholds say "no object" too often.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..observations import GraspedObject
from .dataset import FRAME_RATE, GraspDataset, normalise


class GraspStream:
    """Feed raw 21x3 keypoints (or ``None``) per frame; read the current ``GraspedObject``."""

    def __init__(
        self,
        model: Any,
        classes: tuple[str, ...],
        *,
        window: int = 30,
        threshold: float = 0.4,
        hold: int = 15,
    ) -> None:
        self.model, self.classes, self.size = model, classes, window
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
        from .train import predict

        return self.update_probabilities(predict(self.model, normalise(keypoints)[None])[0])

    def update_probabilities(self, probabilities: NDArray[np.floating] | None) -> GraspedObject | None:
        """As :meth:`update`, given the classifier's class probabilities for the frame (or ``None``)."""
        if probabilities is None:
            return self.update(None)
        self.missing = 0
        self.window.append(np.asarray(probabilities, dtype=np.float32))
        mean = np.mean(self.window, axis=0)
        best = int(mean.argmax())
        conf = float(mean[best])
        self.current = (
            GraspedObject(object=self.classes[best], confidence=round(conf, 4))
            if conf >= self.threshold
            else None
        )
        return self.current


def replay(
    model: Any,
    classes: tuple[str, ...],
    ds: GraspDataset,
    *,
    rate: float = FRAME_RATE,
    probabilities: NDArray[np.floating] | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """Feed each recording of ``ds`` through a fresh :class:`GraspStream`, frame by frame.

    Frames missing from a recording (no right hand) are fed as ``None`` at their place in time.
    Per recording: ``stream_accuracy`` (the share of frames, from the first full window on,
    where the reported object is the recording's), ``first_correct_s`` (seconds from the
    recording's start to the first correct report, ``None`` if never), ``frames`` fed and
    ``dropouts`` among them. ``probabilities`` are the model's for ``ds.x`` if already computed.
    """
    from .train import predict

    assert ds.file_ids is not None and ds.times is not None
    probs = predict(model, ds.x) if probabilities is None else probabilities
    out = []
    for idx in ds.recordings():
        truth = classes[int(ds.labels[idx[0]])]
        slots = np.rint(ds.times[idx] * rate).astype(np.int64)
        at = dict(zip(slots.tolist(), idx.tolist(), strict=False))
        stream = GraspStream(model, classes, **options)
        seen = correct = judged = 0
        first: float | None = None
        for k in range(int(slots.max()) + 1):
            i = at.get(k)
            got = stream.update_probabilities(None if i is None else probs[i])
            seen += i is not None
            right = got is not None and got.object == truth
            if right and first is None:
                first = round(k / rate, 3)
            if seen >= stream.size:
                judged += 1
                correct += right
        out.append(
            {
                "file": ds.files[int(ds.file_ids[idx[0]])],
                "object": truth,
                "frames": int(slots.max()) + 1,
                "dropouts": int(slots.max()) + 1 - len(at),
                "stream_accuracy": round(correct / judged, 4) if judged else 0.0,
                "judged": judged,
                "first_correct_s": first,
            }
        )
    return out


def stream_accuracy(judged: list[dict[str, Any]]) -> float:
    """The stream accuracy over all recordings of a ``replay`` (each weighted by its judged frames)."""
    total = sum(j["judged"] for j in judged)
    return round(sum(j["stream_accuracy"] * j["judged"] for j in judged) / total, 4) if total else 0.0
