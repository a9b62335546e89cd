"""A temporal grasp model: a GRU over the last ``WINDOW`` frames of canonical hand features.

A hand seen for a moment in an odd pose, or lost for a few frames, says little; the last
two thirds of a second say more. ``GraspGRU`` reads a window of raw keypoints ``(B, W, 21,
3)`` whose missing frames (MediaPipe dropouts) are NaN, turns each seen frame into the
viewpoint-invariant features of :mod:`cellbrain.grasp.features`, and gives the class logits
of the window's last frame. Windows are cut from the recordings at their real timing: frame
``k`` of a window is the slot ``k`` frames before the last at the recording's rate, so a
dropout is a gap, not a shift (:func:`windows`).

Training samples every window of the training recordings, drops a further 20 % of their
frames at random (dropouts the recordings did not have) and stops after a fixed, short
schedule: more epochs fit the training operator, not the next one (``benchmarks/grasp_real.py``
chose it on session splits of the training operator).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from .dataset import FRAME_RATE, GraspDataset
from .features import ASPECT, SIZE, canonical, features

WINDOW = 20  # frames (0.67 s at 30 Hz)
HIDDEN = 64
SETTINGS = {"lr": 1e-3, "batch": 128, "epochs": 5, "frame_dropout": 0.2, "weight_decay": 1e-4}


class GraspGRU(nn.Module):
    """(B, W, 21, 3) keypoints, NaN where a frame is missing -> logits of the last frame.

    Per frame: 93 standardised hand features and a seen flag -> 64 ReLU -> dropout 0.3; a GRU
    of 64 over the window; a linear layer to the classes from its last state."""

    aspect: torch.Tensor
    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, classes: int = 4, window: int = WINDOW) -> None:
        super().__init__()
        self.window = window
        self.register_buffer("aspect", torch.tensor(ASPECT))
        self.register_buffer("mean", torch.zeros(SIZE))
        self.register_buffer("std", torch.ones(SIZE))
        self.inp = nn.Sequential(nn.Linear(SIZE + 1, HIDDEN), nn.ReLU(), nn.Dropout(0.3))
        self.gru = nn.GRU(HIDDEN, HIDDEN, batch_first=True)
        self.out = nn.Linear(HIDDEN, classes)

    def frame_features(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 21, 3) keypoints -> (N, 93) standardised features; NaN frames give zeros."""
        seen = ~torch.isnan(x).flatten(1).any(1)
        out = torch.zeros(len(x), SIZE, dtype=x.dtype)
        if bool(seen.any()):
            out[seen] = (features(canonical(x[seen], self.aspect)) - self.mean) / self.std
        return out

    def fit_standardisation(self, x: torch.Tensor) -> None:
        """Standardise the features by their mean and spread over the keypoints ``x`` (N, 21, 3)."""
        f = features(canonical(x, self.aspect))
        self.mean.copy_(f.mean(0))
        self.std.copy_(f.std(0) + 1e-6)

    def classify(self, f: torch.Tensor, seen: torch.Tensor) -> torch.Tensor:
        """Logits from (B, W, 93) features and (B, W) seen flags (1 seen, 0 missing)."""
        h = self.inp(torch.cat([f * seen[..., None], seen[..., None]], -1))
        o, _ = self.gru(h)
        out: torch.Tensor = self.out(o[:, -1])
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, w = x.shape[:2]
        seen = (~torch.isnan(x).flatten(2).any(2)).to(x.dtype)
        f = self.frame_features(x.reshape(b * w, 21, 3)).reshape(b, w, SIZE)
        return self.classify(f, seen)


def windows(
    ds: GraspDataset, frames: NDArray[np.int64], width: int, rate: float = FRAME_RATE
) -> NDArray[np.int64]:
    """(len(frames), width) indices into ``ds``: the window ending at each of ``frames``.

    Only ``frames`` fill the windows (another split's frames never leak in); a slot with no
    frame of the recording at that time is -1."""
    assert ds.file_ids is not None and ds.times is not None
    chosen = np.zeros(len(ds), dtype=bool)
    chosen[frames] = True
    out = np.full((len(ds), width), -1, dtype=np.int64)
    for rec in ds.recordings():
        rec = rec[chosen[rec]]
        if not len(rec):
            continue
        slots = np.rint((ds.times[rec] - ds.times[rec[0]]) * rate).astype(np.int64)
        at = np.full(int(slots.max()) + width, -1, dtype=np.int64)
        at[slots + width - 1] = rec
        for i, s in zip(rec.tolist(), slots.tolist(), strict=True):
            out[i] = at[s : s + width]
    result: NDArray[np.int64] = out[frames]
    return result


def gather(x: NDArray[np.float32], idx: NDArray[np.int64]) -> torch.Tensor:
    """Keypoint windows (N, W, 21, 3) for index windows; -1 slots are NaN."""
    padded = np.concatenate([x, np.full((1, 21, 3), np.nan, dtype=np.float32)])
    return torch.from_numpy(padded[np.where(idx < 0, len(x), idx)])


def train_temporal(
    ds: GraspDataset,
    frames: NDArray[np.int64],
    *,
    seed: int = 0,
    epochs: int | None = None,
    model: GraspGRU | None = None,
    lr: float | None = None,
    window: int = WINDOW,
    on_epoch: Any = None,
) -> tuple[GraspGRU, float]:
    """A ``GraspGRU`` of ``window`` frames trained on the windows ending at ``frames`` (or
    ``model`` trained further: enrolment keeps its window and standardisation); returns (model,
    seconds)."""
    torch.manual_seed(seed)
    torch.set_num_threads(min(2, torch.get_num_threads()))
    gen = torch.Generator().manual_seed(seed)
    fresh = model is None
    net = GraspGRU(len(ds.classes), window) if model is None else model
    if fresh:
        net.fit_standardisation(torch.from_numpy(ds.x[frames]))
    idx = torch.from_numpy(windows(ds, frames, net.window))
    y = torch.from_numpy(ds.labels[frames])
    table = torch.cat([net.frame_features(torch.from_numpy(ds.x)), torch.zeros(1, SIZE)])
    pos = torch.where(idx < 0, len(ds), idx)
    epochs = int(SETTINGS["epochs"]) if epochs is None else epochs
    opt = torch.optim.Adam(
        net.parameters(),
        lr=float(SETTINGS["lr"]) if lr is None else lr,
        weight_decay=SETTINGS["weight_decay"],
    )
    batch, drop = int(SETTINGS["batch"]), float(SETTINGS["frame_dropout"])
    loss_fn = nn.CrossEntropyLoss()
    start = time.perf_counter()
    for epoch in range(1, epochs + 1):
        net.train()
        order = torch.randperm(len(idx), generator=gen)
        total = 0.0
        for i in range(0, len(order), batch):
            b = order[i : i + batch]
            seen = (idx[b] >= 0).float() * (torch.rand(len(b), net.window, generator=gen) >= drop).float()
            seen[:, -1] = 1.0
            opt.zero_grad()
            loss = loss_fn(net.classify(table[pos[b]], seen), y[b])
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        if on_epoch is not None:
            on_epoch(epoch, total / len(idx))
    net.eval()
    return net, time.perf_counter() - start
