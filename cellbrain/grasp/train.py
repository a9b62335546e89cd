"""Training on CPU with early stopping on validation loss and best-weight restore, seeded."""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from .models import ARCHITECTURES

SETTINGS = {"cnn": {"lr": 1e-3, "batch": 128}, "transformer": {"lr": 1e-4, "batch": 256}}


@dataclass
class Trained:
    model: nn.Module
    epochs: int
    best_epoch: int
    seconds: float
    curve: list[tuple[float, float]] = field(default_factory=list)  # (train loss, val loss) per epoch


Indices = NDArray[np.int64]


def stratified_split(
    labels: Indices, seed: int, fractions: tuple[float, float] = (0.6, 0.2)
) -> tuple[Indices, Indices, Indices]:
    """Index arrays (train, val, test) with each class split 60/20/20."""
    rng = np.random.default_rng(seed)
    parts: list[list[int]] = [[], [], []]
    for c in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == c))
        a, b = int(len(idx) * fractions[0]), int(len(idx) * (fractions[0] + fractions[1]))
        parts[0] += idx[:a].tolist()
        parts[1] += idx[a:b].tolist()
        parts[2] += idx[b:].tolist()
    train, val, test = (np.array(sorted(p), dtype=np.int64) for p in parts)
    return train, val, test


def train(
    arch: str,
    x: NDArray[np.float32],
    y: NDArray[np.int64],
    x_val: NDArray[np.float32],
    y_val: NDArray[np.int64],
    *,
    seed: int = 0,
    max_epochs: int = 300,
    patience: int = 30,
    classes: int = 4,
) -> Trained:
    """Adam + cross-entropy; stop when validation loss has not improved for ``patience`` epochs."""
    torch.manual_seed(seed)
    torch.set_num_threads(min(2, torch.get_num_threads()))
    model = ARCHITECTURES[arch](classes)
    lr, batch = float(SETTINGS[arch]["lr"]), int(SETTINGS[arch]["batch"])
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = nn.CrossEntropyLoss()
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    xv, yv = torch.from_numpy(x_val), torch.from_numpy(y_val)
    gen = torch.Generator().manual_seed(seed)
    best, best_loss, best_epoch, curve = copy.deepcopy(model.state_dict()), float("inf"), 0, []
    start = time.perf_counter()
    epoch = 0
    for epoch in range(1, max_epochs + 1):
        model.train()
        order = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(order), batch):
            b = order[i : i + batch]
            opt.zero_grad()
            loss = loss_fn(model(xt[b]), yt[b])
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        model.eval()
        with torch.no_grad():
            val = float(loss_fn(model(xv), yv))
        curve.append((total / len(xt), val))
        if val < best_loss - 1e-6:
            best, best_loss, best_epoch = copy.deepcopy(model.state_dict()), val, epoch
        elif epoch - best_epoch >= patience:
            break
    model.load_state_dict(best)
    model.eval()
    return Trained(model, epoch, best_epoch, time.perf_counter() - start, curve)


def predict(model: nn.Module, x: NDArray[np.float32]) -> NDArray[np.float32]:
    """Class probabilities (N, classes)."""
    model.eval()
    with torch.no_grad():
        out: NDArray[np.float32] = torch.softmax(model(torch.from_numpy(x)), dim=-1).numpy()
    return out


def scores(y: NDArray[np.int64], pred: NDArray[np.int64], classes: int = 4) -> dict[str, Any]:
    """Accuracy, macro precision/recall/F1 and the confusion matrix (rows: truth)."""
    cm = np.zeros((classes, classes), dtype=int)
    for t, p in zip(y, pred, strict=True):
        cm[t, p] += 1
    tp = np.diag(cm).astype(float)
    prec = np.divide(tp, cm.sum(axis=0), out=np.zeros(classes), where=cm.sum(axis=0) > 0)
    rec = np.divide(tp, cm.sum(axis=1), out=np.zeros(classes), where=cm.sum(axis=1) > 0)
    f1 = np.divide(2 * prec * rec, prec + rec, out=np.zeros(classes), where=(prec + rec) > 0)
    return {
        "accuracy": round(float(tp.sum() / max(1, cm.sum())), 4),
        "precision": round(float(prec.mean()), 4),
        "recall": round(float(rec.mean()), 4),
        "f1": round(float(f1.mean()), 4),
        "confusion": cm.tolist(),
    }
