"""Streaming grasp recognition: a vote over recent frames and a decision that commits only when sure.

Each frame's class probabilities (a frame model's, or a ``GraspGRU``'s over the window ending at
the frame; both softened by the model's calibrated ``temperature``) go into a sliding window of
``window`` frames. The stream **commits** to the window's best object once its mean probability
reaches ``threshold`` and stays committed while that object's mean stays at or above
``release`` (default ``threshold - 0.15``: one doubtful frame does not flip the fact).
Otherwise the hand is seen but the object is **unsure**: ``GraspedObject(unsure=True)`` with
the best guess, which no rule that names an object matches, so the cell asks instead of
guessing. A frame without a hand (a
MediaPipe dropout) adds nothing and the last decision is kept for up to ``hold`` frames; after
that the hand is gone (``None``).

:func:`replay` scores a recording as the cell would live it: ``stream_accuracy`` (frames, from
the first full window on, whose committed object is right), ``commit_precision`` (committed
frames that are right), ``commit_coverage`` (frames after the first second that carry a
committed object) and ``first_commit_s``.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..observations import GraspedObject
from .dataset import FRAME_RATE, LARGEST_COORDINATE, GraspDataset, normalise

# THRESHOLD: the highest commit threshold benchmarks/grasp_real.py's nested protocol chose in
# any fold (0.8 and 0.4 for the gru): the lowest whose commit precision on the training
# operator's held-out sessions reached 0.95. BAND: threshold - release.
WINDOW, THRESHOLD, BAND, HOLD = 30, 0.8, 0.15, 15
SETTLE_S = 1.0  # coverage counts frames after the first second of a recording


class GraspStream:
    """Feed raw 21x3 keypoints (or ``None``) per frame; read the current ``GraspedObject``."""

    def __init__(
        self,
        model: Any,
        classes: tuple[str, ...],
        *,
        window: int = WINDOW,
        threshold: float = THRESHOLD,
        release: float | None = None,
        hold: int = HOLD,
    ) -> None:
        self.model, self.classes, self.size = model, classes, window
        self.window: deque[NDArray[np.float32]] = deque(maxlen=window)
        self.threshold, self.hold = threshold, hold
        self.release = min(threshold, threshold - BAND if release is None else release)
        self.missing = 0
        self.committed: int | None = None
        self.current: GraspedObject | None = None
        width = int(getattr(model, "window", 1))
        self.frames: deque[NDArray[np.float32]] = deque(maxlen=width)  # a temporal model's input

    def update(self, keypoints: NDArray[np.floating] | None) -> GraspedObject | None:
        """Feed one frame's keypoints (``None``: no hand seen) and get the decision after it.

        Keypoints that are not 21 finite points count as no hand seen: what cannot be read is
        never taken for a grasp."""
        from .train import predict

        if keypoints is not None and not _readable(keypoints):
            keypoints = None
        if self.frames.maxlen and self.frames.maxlen > 1:
            blank = np.full((21, 3), np.nan, dtype=np.float32)
            self.frames.append(blank if keypoints is None else normalise(keypoints))
            if keypoints is None:
                return self.update_probabilities(None)
            pad = [blank] * (self.frames.maxlen - len(self.frames))
            window = np.stack([*pad, *self.frames])[None]
            return self.update_probabilities(predict(self.model, window)[0])
        if keypoints is None:
            return self.update_probabilities(None)
        return self.update_probabilities(predict(self.model, normalise(keypoints)[None])[0])

    def update_probabilities(self, probabilities: NDArray[np.floating] | None) -> GraspedObject | None:
        """As :meth:`update`, given the classifier's class probabilities for the frame (or ``None``;
        probabilities that are not finite count as ``None``)."""
        if probabilities is not None and not np.all(np.isfinite(probabilities)):
            probabilities = None
        if probabilities is None:
            self.missing += 1
            if self.missing > self.hold:
                self.window.clear()
                self.committed, self.current = None, None
            return self.current
        self.missing = 0
        self.window.append(np.asarray(probabilities, dtype=np.float32))
        mean = np.mean(self.window, axis=0)
        best = int(mean.argmax())
        if self.committed is not None and mean[self.committed] < self.release:
            self.committed = None
        if self.committed is None and mean[best] >= self.threshold:
            self.committed = best
        shown = best if self.committed is None else self.committed
        self.current = GraspedObject(
            object=self.classes[shown],
            confidence=round(float(mean[shown]), 4),
            unsure=self.committed is None,
        )
        return self.current


def _readable(keypoints: NDArray[np.floating]) -> bool:
    """21 points of 3 finite numbers whose size the float32 features can hold."""
    try:
        k = np.asarray(keypoints, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    if k.shape != (21, 3) or not np.all(np.isfinite(k)):
        return False
    return float(np.abs(k).max()) <= LARGEST_COORDINATE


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
    Per recording: ``stream_accuracy``, ``commit_precision`` (``None`` if it never committed),
    ``commit_coverage``, ``first_commit_s`` and ``first_correct_s`` (seconds from the
    recording's start, ``None`` if never), ``frames`` fed and ``dropouts`` among them.
    ``probabilities`` are the model's for every frame of ``ds`` if already computed
    (:func:`cellbrain.grasp.temporal.probabilities`).
    """
    from .inference import probabilities as frame_probabilities

    assert ds.file_ids is not None and ds.times is not None
    probs = frame_probabilities(model, ds) if probabilities is None else probabilities
    out = []
    for idx in ds.recordings():
        truth = classes[int(ds.labels[idx[0]])]
        slots = np.rint(ds.times[idx] * rate).astype(np.int64)
        at = dict(zip(slots.tolist(), idx.tolist(), strict=False))
        stream = GraspStream(model, classes, **options)
        seen = correct = judged = committed = right_commits = settled = covered = 0
        first: float | None = None
        first_commit: float | None = None
        for k in range(int(slots.max()) + 1):
            i = at.get(k)
            got = stream.update_probabilities(None if i is None else probs[i])
            seen += i is not None
            sure = got is not None and not got.unsure
            right = sure and got is not None and got.object == truth
            if sure:
                committed += 1
                right_commits += right
                if first_commit is None:
                    first_commit = round(k / rate, 3)
            if right and first is None:
                first = round(k / rate, 3)
            if k / rate >= SETTLE_S:
                settled += 1
                covered += sure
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
                "committed": committed,
                "right_commits": right_commits,
                "settled": settled,
                "covered": covered,
                "commit_precision": round(right_commits / committed, 4) if committed else None,
                "commit_coverage": round(covered / settled, 4) if settled else 0.0,
                "first_commit_s": first_commit,
                "first_correct_s": first,
            }
        )
    return out


def stream_accuracy(judged: list[dict[str, Any]]) -> float:
    """The stream accuracy over all recordings of a ``replay`` (each weighted by its judged frames)."""
    total = sum(j["judged"] for j in judged)
    return round(sum(j["stream_accuracy"] * j["judged"] for j in judged) / total, 4) if total else 0.0


def commit_summary(judged: list[dict[str, Any]]) -> dict[str, Any]:
    """``commit_precision`` and ``commit_coverage`` pooled over the recordings of a ``replay``,
    and ``median_commit_s``, the median time to the first commit (recordings that never commit
    are counted in ``never_committed``)."""
    committed = sum(j["committed"] for j in judged)
    settled = sum(j["settled"] for j in judged)
    firsts = [j["first_commit_s"] for j in judged if j["first_commit_s"] is not None]
    return {
        "commit_precision": round(sum(j["right_commits"] for j in judged) / committed, 4)
        if committed
        else None,
        "commit_coverage": round(sum(j["covered"] for j in judged) / settled, 4) if settled else 0.0,
        "median_commit_s": round(float(np.median(firsts)), 3) if firsts else None,
        "never_committed": len(judged) - len(firsts),
    }
