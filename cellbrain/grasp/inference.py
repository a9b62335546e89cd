"""Class probabilities of every frame of a dataset, from any grasp model.

A frame model (``mlp``, ``cnn``, ``transformer``) reads each frame; a temporal model
(``gru``) reads the window ending at each frame, at the recording's real timing."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dataset import GraspDataset
from .temporal import GraspGRU, gather, windows
from .train import predict


def probabilities(
    model: Any, ds: GraspDataset, frames: NDArray[np.int64] | None = None
) -> NDArray[np.float32]:
    """Class probabilities (N, classes) of every frame of ``ds`` (or of ``frames``): a frame model
    reads each frame, a ``GraspGRU`` the window ending at it (within ``frames``)."""
    frames = np.arange(len(ds)) if frames is None else frames
    if not isinstance(model, GraspGRU):
        return predict(model, ds.x[frames])
    idx = windows(ds, frames, model.window)
    out = [predict(model, gather(ds.x, idx[i : i + 2048]).numpy()) for i in range(0, len(idx), 2048)]
    return np.concatenate(out) if out else np.zeros((0, len(ds.classes)), dtype=np.float32)
