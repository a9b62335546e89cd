"""Calibrated confidence: one temperature that makes a model's probabilities mean what they say.

A classifier trained on one set of operators is over-confident on the next: 0.95 from its
softmax is right far less than 95 % of the time. Temperature scaling (Guo et al. 2017) divides
the logits by one number T, fitted to minimise the negative log-likelihood of frames the model
was **not** trained on; the predicted class never changes, only how sure it says it is. The
stream's commit threshold (:mod:`cellbrain.grasp.stream`) is only meaningful on calibrated
probabilities.

Frames for the fit should differ from the training frames the way a new operator will: a
held-out session (:func:`session_holdout`), not a random frame split, whose frames sit next to
training frames in time.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dataset import GraspDataset

METHOD = (
    "temperature scaling: one T fitted (NLL) on each operator's last session by a twin model "
    "trained without it"
)


GRID = np.geomspace(0.2, 20.0, 241)  # temperatures tried; the fit is a deterministic 1-D search


def fit_temperature(probabilities: NDArray[np.floating], labels: NDArray[np.int64]) -> float:
    """The temperature (on ``GRID``) minimising the NLL of ``labels`` under ``probabilities``
    (computed at temperature 1) divided by it; 1.0 when there are no frames."""
    if not len(labels):
        return 1.0
    logp = np.log(np.clip(np.asarray(probabilities, dtype=np.float64), 1e-12, 1.0))
    best, best_nll = 1.0, np.inf
    for t in GRID:
        z = logp / t
        z = z - z.max(axis=1, keepdims=True)
        nll = float(np.mean(np.log(np.exp(z).sum(axis=1)) - z[np.arange(len(labels)), labels]))
        if nll < best_nll - 1e-12:
            best, best_nll = float(t), nll
    return round(best, 4)


def session_holdout(
    ds: GraspDataset, frames: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(fit, held) among ``frames``: each operator's last session held out for calibration.
    An operator with one session keeps it all for the fit (and gives no held frames)."""
    held = np.zeros(len(frames), dtype=bool)
    for u in np.unique(ds.users[frames]):
        own = ds.users[frames] == u
        sessions = np.unique(ds.sessions[frames][own])
        if len(sessions) > 1:
            held |= own & (ds.sessions[frames] == sessions[-1])
    return frames[~held], frames[held]


def expected_calibration_error(
    probabilities: NDArray[np.floating], labels: NDArray[np.int64], bins: int = 10
) -> float:
    """Mean |accuracy - confidence| over equal-width confidence bins, weighted by their frames."""
    p = np.asarray(probabilities)
    conf, pred = p.max(axis=1), p.argmax(axis=1)
    edges = np.linspace(0.0, 1.0, bins + 1)
    total = 0.0
    for lo, hi in itertools.pairwise(edges):
        inside = (conf > lo) & (conf <= hi)
        if inside.any():
            total += inside.sum() * abs(
                float(np.mean(pred[inside] == labels[inside])) - float(conf[inside].mean())
            )
    return round(total / max(1, len(labels)), 4)


def _fit(
    arch: str,
    ds: GraspDataset,
    idx: NDArray[np.int64],
    seed: int,
    window: int | None,
    max_epochs: int | None,
    patience: int | None,
) -> tuple[Any, float]:
    from .train import fit, stratified_split

    if arch == "gru":
        got = fit(arch, ds, idx, seed=seed, window=window, max_epochs=max_epochs, patience=patience)
    else:
        tr, va, _ = stratified_split(ds.labels[idx], seed, (0.8, 0.2))
        got = fit(arch, ds, idx[tr], idx[va], seed=seed, max_epochs=max_epochs, patience=patience)
    return got.model, got.seconds


def session_temperature(
    arch: str,
    ds: GraspDataset,
    frames: NDArray[np.int64],
    *,
    seed: int = 0,
    window: int | None = None,
    max_epochs: int | None = None,
    patience: int | None = None,
) -> float:
    """The temperature for a model of ``arch`` trained on ``frames``: fitted on each operator's
    last session by a twin trained without it (:func:`session_holdout`) the way the model is
    (``max_epochs`` and ``patience``, default the architecture's); 1.0 with one session."""
    from .inference import probabilities

    part, held = session_holdout(ds, frames)
    if not len(held) or not len(part):
        return 1.0
    twin, _ = _fit(arch, ds, part, seed, window, max_epochs, patience)
    return fit_temperature(probabilities(twin, ds, held), ds.labels[held])


def calibrated_fit(
    arch: str,
    ds: GraspDataset,
    frames: NDArray[np.int64],
    *,
    seed: int = 0,
    window: int | None = None,
    max_epochs: int | None = None,
    patience: int | None = None,
) -> tuple[Any, float, float]:
    """(model, temperature, seconds): a model trained on ``frames`` (a stratified 80/20 split
    validates the frame models) with its :func:`session_temperature`, both the same way."""
    import time

    start = time.perf_counter()
    temperature = session_temperature(
        arch, ds, frames, seed=seed, window=window, max_epochs=max_epochs, patience=patience
    )
    model, _ = _fit(arch, ds, frames, seed, window, max_epochs, patience)
    model.temperature = temperature
    return model, temperature, time.perf_counter() - start
