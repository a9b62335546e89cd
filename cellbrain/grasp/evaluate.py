"""The thesis's evaluation protocols (chapter 4.6) over repeated seeded runs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dataset import GraspDataset
from .train import predict, scores, stratified_split, train

PROTOCOLS = ("full", "session", "user", "louo")
Split = tuple[str, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]


def splits(ds: GraspDataset, protocol: str, run: int) -> Iterator[Split]:
    """(name, train, val, test) index sets for one run of a protocol.

    full: stratified 60/20/20 of everything. session: one session of every user held out
    (session ``run mod n``), validation from the rest. user: each user alone, 60/20/20 within
    the user. louo: each user held out in turn, trained on the others.
    """
    idx = np.arange(len(ds))
    seed = 1000 + run
    if protocol == "full":
        tr, va, te = stratified_split(ds.labels, seed)
        yield "all", tr, va, te
    elif protocol == "session":
        sessions = np.unique(ds.sessions)
        held = sessions[run % len(sessions)]
        test = idx[ds.sessions == held]
        rest = idx[ds.sessions != held]
        tr, va, _ = stratified_split(ds.labels[rest], seed, (0.8, 0.2))
        yield f"session {held}", rest[tr], rest[va], test
    elif protocol == "user":
        for u in np.unique(ds.users):
            own = idx[ds.users == u]
            tr, va, te = stratified_split(ds.labels[own], seed)
            yield f"user {u}", own[tr], own[va], own[te]
    elif protocol == "louo":
        for u in np.unique(ds.users):
            test, rest = idx[ds.users == u], idx[ds.users != u]
            tr, va, _ = stratified_split(ds.labels[rest], seed, (0.8, 0.2))
            yield f"without user {u}", rest[tr], rest[va], test
    else:
        raise ValueError(f"unknown protocol {protocol!r}; expected one of {', '.join(PROTOCOLS)}")


def evaluate(
    ds: GraspDataset, arch: str, protocol: str, runs: int = 1, *, max_epochs: int = 300, patience: int = 30
) -> dict[str, Any]:
    """Metrics per split and run, and their means (``summary``)."""
    results: list[dict[str, Any]] = []
    for run in range(runs):
        for name, tr, va, te in splits(ds, protocol, run):
            fit = train(
                arch,
                ds.x[tr],
                ds.labels[tr],
                ds.x[va],
                ds.labels[va],
                seed=run,
                max_epochs=max_epochs,
                patience=patience,
                classes=len(ds.classes),
            )
            pred = predict(fit.model, ds.x[te]).argmax(axis=1)
            results.append(
                {
                    "run": run,
                    "split": name,
                    "epochs": fit.epochs,
                    "best_epoch": fit.best_epoch,
                    "train_seconds": round(fit.seconds, 2),
                    "test_frames": len(te),
                    **scores(ds.labels[te], pred, len(ds.classes)),
                }
            )
    keys = ("accuracy", "precision", "recall", "f1")
    summary: dict[str, Any] = {k: round(float(np.mean([r[k] for r in results])), 4) for k in keys}
    summary |= {
        "arch": arch,
        "protocol": protocol,
        "runs": runs,
        "classes": list(ds.classes),
        "confusion": np.sum([r["confusion"] for r in results], axis=0).tolist(),
    }
    return {"summary": summary, "runs": results}
