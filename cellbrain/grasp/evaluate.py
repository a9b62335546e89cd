"""The thesis's evaluation protocols (chapter 4.6) over repeated seeded runs."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dataset import GraspDataset
from .inference import probabilities
from .train import fit, scores, stratified_split

PROTOCOLS = ("full", "session", "user", "louo")
Split = tuple[str, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]


def check_protocol(ds: GraspDataset, protocol: str, source: str | Path = "<input>") -> None:
    """``ConfigError`` (placed at ``source``) if ``ds`` cannot be split by ``protocol``: holding a
    session or an operator out needs two of them."""
    from ..errors import ConfigError

    if protocol == "session" and len(sessions := np.unique(ds.sessions)) < 2:
        held = ", ".join(ds.session_name(int(s)) for s in sessions)
        raise ConfigError(
            "--protocol session holds one session out and needs two or more; "
            f"the data has only session {held}",
            path=source,
        )
    if protocol == "louo" and len(users := np.unique(ds.users)) < 2:
        held = ", ".join(ds.user_names[int(u)] for u in users)
        raise ConfigError(
            "--protocol louo holds each operator out in turn and needs two or more; "
            f"the data has only operator {held}",
            path=source,
        )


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
            yield f"user {ds.user_names[u]}", own[tr], own[va], own[te]
    elif protocol == "louo":
        for u in np.unique(ds.users):
            test, rest = idx[ds.users == u], idx[ds.users != u]
            tr, va, _ = stratified_split(ds.labels[rest], seed, (0.8, 0.2))
            yield f"without user {ds.user_names[u]}", rest[tr], rest[va], test
    else:
        raise ValueError(f"unknown protocol {protocol!r}; expected one of {', '.join(PROTOCOLS)}")


def evaluate(
    ds: GraspDataset,
    arch: str,
    protocol: str,
    runs: int = 1,
    *,
    max_epochs: int | None = None,
    patience: int | None = None,
    curves: dict[str, list[tuple[float, float]]] | None = None,
    on_split: Callable[[str], object] | None = None,
) -> dict[str, Any]:
    """Metrics per split and run, and their means (``summary``); learning curves into ``curves``.

    ``on_split(name)`` is called after each model is trained and scored (progress bars).
    """
    results: list[dict[str, Any]] = []
    for run in range(runs):
        for name, tr, va, te in splits(ds, protocol, run):
            got = fit(arch, ds, tr, va, seed=run, max_epochs=max_epochs, patience=patience)
            pred = probabilities(got.model, ds, te).argmax(axis=1)
            if curves is not None:
                curves[f"run {run}, {name}"] = got.curve
            results.append(
                {
                    "run": run,
                    "split": name,
                    "epochs": got.epochs,
                    "best_epoch": got.best_epoch,
                    "train_seconds": round(got.seconds, 2),
                    "test_frames": len(te),
                    **scores(ds.labels[te], pred, len(ds.classes)),
                }
            )
            if on_split is not None:
                on_split(name)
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


def table(doc: dict[str, Any]) -> str:
    """Per-split rows and the mean, in the shape of the thesis's result tables."""
    lines = [
        f"{'split':<22} {'run':>3} {'accuracy':>8} {'precision':>9} {'recall':>7} {'F1':>6} {'epochs':>6}"
    ]
    for r in doc["runs"]:
        lines.append(
            f"{r['split']:<22} {r['run']:>3} {r['accuracy']:>8.3f} {r['precision']:>9.3f} "
            f"{r['recall']:>7.3f} {r['f1']:>6.3f} {r['epochs']:>6}"
        )
    s = doc["summary"]
    lines.append(
        f"{'mean':<22} {'':>3} {s['accuracy']:>8.3f} {s['precision']:>9.3f} {s['recall']:>7.3f} "
        f"{s['f1']:>6.3f}"
    )
    return "\n".join(lines)


def plot(curves: dict[str, list[tuple[float, float]]], doc: dict[str, Any], folder: Path) -> list[Path]:
    """Learning curves (train and validation loss per epoch) and the summed confusion matrix as PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    s = doc["summary"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, curve in curves.items():
        ep = range(1, len(curve) + 1)
        line = ax.plot(ep, [c[0] for c in curve], lw=1, label=f"{name} train")[0]
        ax.plot(ep, [c[1] for c in curve], lw=1, ls="--", color=line.get_color(), label=f"{name} val")
    ax.set(xlabel="epoch", ylabel="cross-entropy", title=f"{s['arch']}, {s['protocol']}")
    ax.legend(fontsize=6)
    fig.tight_layout()
    curves_png = folder / f"{s['arch']}_{s['protocol']}_learning_curves.png"
    fig.savefig(curves_png, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.2, 3.8))
    cm = np.array(s["confusion"])
    ax.imshow(cm, cmap="Blues")
    ax.set_xticks(range(len(s["classes"])), s["classes"], rotation=45, fontsize=8)
    ax.set_yticks(range(len(s["classes"])), s["classes"], fontsize=8)
    for (i, j), v in np.ndenumerate(cm):
        ax.text(j, i, str(v), ha="center", va="center", fontsize=8)
    ax.set(xlabel="predicted", ylabel="true", title=f"accuracy {s['accuracy']:.3f}")
    fig.tight_layout()
    cm_png = folder / f"{s['arch']}_{s['protocol']}_confusion.png"
    fig.savefig(cm_png, dpi=110)
    plt.close(fig)
    return [curves_png, cm_png]
