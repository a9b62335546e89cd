"""Training on CPU with early stopping on validation loss and best-weight restore, seeded."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from .features import restyle
from .models import ARCHITECTURES

SETTINGS: dict[str, dict[str, float]] = {
    "cnn": {"lr": 1e-3, "batch": 128, "epochs": 300, "patience": 30},
    "transformer": {"lr": 1e-4, "batch": 256, "epochs": 300, "patience": 30},
    # the mlp keeps its last weights: a validation split of the training operators says little
    # about a new operator, and a fixed short schedule generalises better (measured LOUO)
    "mlp": {"lr": 1e-3, "batch": 128, "epochs": 20, "patience": 20, "augment": 4, "weight_decay": 1e-4}
    | {"restore_best": 0},
}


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
    max_epochs: int | None = None,
    patience: int | None = None,
    classes: int = 4,
    augment: int | None = None,
    model: nn.Module | None = None,
    lr: float | None = None,
    on_epoch: Callable[[int, float], object] | None = None,
) -> Trained:
    """Adam + cross-entropy; stop when validation loss has not improved for ``patience`` epochs.

    Models with ``prepare``/``classify`` (the ``mlp``) train on ``augment`` restyled copies of
    every frame beside the frame itself. ``model`` continues training a given model (enrolment);
    ``None`` settings take the architecture's defaults (``SETTINGS``). ``on_epoch(epoch,
    validation loss)`` is called after every epoch (progress bars).
    """
    conf = SETTINGS[arch]
    max_epochs = int(conf["epochs"]) if max_epochs is None else max_epochs
    patience = int(conf["patience"]) if patience is None else patience
    augment = int(conf.get("augment", 0)) if augment is None else augment
    restore = bool(conf.get("restore_best", 1))
    torch.manual_seed(seed)
    torch.set_num_threads(min(2, torch.get_num_threads()))
    fresh = model is None
    model = ARCHITECTURES[arch](classes) if model is None else model
    net: Any = model  # the mlp's prepare/classify are not on nn.Module
    gen = torch.Generator().manual_seed(seed)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    xv, yv = torch.from_numpy(x_val), torch.from_numpy(y_val)
    prepared = hasattr(model, "prepare")
    if prepared:
        xt, xv = net.prepare(xt), net.prepare(xv)
        if augment:
            xt = torch.cat([xt, *(restyle(xt, gen) for _ in range(augment))])
            yt = yt.repeat(augment + 1)
        if fresh:
            net.fit_standardisation(xt)
    run = net.classify if prepared else net
    lr, batch = float(conf["lr"]) if lr is None else lr, int(conf["batch"])
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=float(conf.get("weight_decay", 0.0)))
    loss_fn = nn.CrossEntropyLoss()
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
            loss = loss_fn(run(xt[b]), yt[b])
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        model.eval()
        with torch.no_grad():
            val = float(loss_fn(run(xv), yv)) if len(xv) else total / len(xt)
        curve.append((total / len(xt), val))
        if on_epoch is not None:
            on_epoch(epoch, val)
        if val < best_loss - 1e-6 or not restore:
            best, best_loss, best_epoch = copy.deepcopy(model.state_dict()), val, epoch
        elif epoch - best_epoch >= patience:
            break
    model.load_state_dict(best)
    model.eval()
    return Trained(model, epoch, best_epoch, time.perf_counter() - start, curve)


def predict(model: nn.Module, x: NDArray[np.float32]) -> NDArray[np.float32]:
    """Class probabilities (N, classes), softened by the model's ``temperature`` (1 unless
    calibrated, :mod:`cellbrain.grasp.commit`)."""
    model.eval()
    temperature = float(getattr(model, "temperature", 1.0))
    with torch.no_grad():
        logits = model(torch.from_numpy(x)) / temperature
        out: NDArray[np.float32] = torch.softmax(logits, dim=-1).numpy()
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


def fit(
    arch: str,
    ds: Any,
    frames: Indices,
    val: Indices | None = None,
    *,
    seed: int = 0,
    max_epochs: int | None = None,
    patience: int | None = None,
    window: int | None = None,
    on_epoch: Callable[[int, float], object] | None = None,
) -> Trained:
    """Any architecture trained on the frames ``frames`` of a ``GraspDataset`` (a temporal model
    on the windows ending at them, ``window`` frames long), validated on ``val`` where the
    architecture uses it."""
    if arch == "gru":
        from .temporal import SETTINGS as TEMPORAL
        from .temporal import WINDOW, train_temporal

        width = WINDOW if window is None else window
        model, seconds = train_temporal(
            ds, frames, seed=seed, epochs=max_epochs, window=width, on_epoch=on_epoch
        )
        epochs = int(TEMPORAL["epochs"]) if max_epochs is None else max_epochs
        return Trained(model, epochs, epochs, seconds)
    val = frames[:0] if val is None else val
    return train(
        arch,
        ds.x[frames],
        ds.labels[frames],
        ds.x[val],
        ds.labels[val],
        seed=seed,
        max_epochs=max_epochs,
        patience=patience,
        classes=len(ds.classes),
        on_epoch=on_epoch,
    )
