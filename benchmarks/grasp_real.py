"""Grasp recognition on real operators' MediaPipe recordings, chosen by a nested protocol.

Outer loop: each shared operator is held out entirely; everything is trained on the other.
Inner loop: the method, and the stream's commit threshold, are chosen on session-level
splits of the **training** operator only (train on three sessions, judge on the fourth, four
times). A method replaces the incumbent (the issue-10 ``mlp``) only when it wins on every
inner split; the threshold is the lowest whose pooled inner commit precision reaches 0.95.
The held-out operator is looked at once, after the choice, so its figures are not fitted to.
Every candidate's outer figures are printed too (for reading, never for choosing), with the
thesis CNN trained on the same folds beside them.

Also: the stream on the held-out operator's continuous raw recordings (real dropouts) per
recording (commit precision, coverage, time to first commit), enrolment (sessions 2-4 after
seconds of session 1), training time, and the shipped synthetic-only models on real frames.
Prints one JSON document; when the recordings are absent it prints the reason and exits 0.

    python benchmarks/grasp_real.py [--data DIR] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cellbrain.assets import asset
from cellbrain.grasp import GraspDataset, load_dataset
from cellbrain.grasp.calibration import calibrated_fit, expected_calibration_error
from cellbrain.grasp.enroll import choose, enroll
from cellbrain.grasp.inference import probabilities
from cellbrain.grasp.store import load_model
from cellbrain.grasp.stream import commit_summary, replay, stream_accuracy
from cellbrain.grasp.train import predict, scores, stratified_split, train

SHARED = Path(
    os.environ.get("CELLBRAIN_LARCC", Path(__file__).resolve().parents[2] / "shared/data/larcc-grasps")
)
TARGETS = {"frame": 0.80, "stream": 0.90, "precision": 0.95, "coverage": 0.80, "enrolled": 0.95}
# name -> (architecture, window); the first is the incumbent, the others challenge in turn
METHODS = {"mlp": ("mlp", None), "gru": ("gru", None), "gru 40 frames": ("gru", 40)}
CANDIDATES = tuple(METHODS)
THRESHOLDS = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
PRECISION = 0.95


def frames_of(ds: GraspDataset, mask: np.ndarray) -> np.ndarray:
    return np.flatnonzero(mask)


def judge(model: Any, ds: GraspDataset, mask: np.ndarray, thresholds: tuple[float, ...]) -> dict[str, Any]:
    """Frame accuracy, calibration and the stream at each threshold on the frames ``mask``."""
    idx = frames_of(ds, mask)
    p = probabilities(model, ds, idx)
    sub = ds.subset(mask)
    out: dict[str, Any] = {
        "accuracy": round(float(np.mean(p.argmax(1) == ds.labels[idx])), 4),
        "ece": expected_calibration_error(p, ds.labels[idx]),
        "stream": {},
    }
    for thr in thresholds:
        judged = replay(model, ds.classes, sub, probabilities=p, threshold=thr)
        out["stream"][thr] = {"stream_accuracy": stream_accuracy(judged), **commit_summary(judged)}
    return out


def pick_threshold(inner: list[dict[str, Any]]) -> float:
    """The lowest threshold whose commit precision, pooled over the inner splits, is >= 0.95."""
    for thr in THRESHOLDS:
        precisions = [s["stream"][thr]["commit_precision"] for s in inner]
        if all(p is not None for p in precisions) and float(np.mean(precisions)) >= PRECISION:
            return thr
    return THRESHOLDS[-1]


def outer_fold(ds: GraspDataset, raw: GraspDataset | None, trainer: str, held: str) -> dict[str, Any]:
    own = ds.user(trainer)
    sessions = sorted(set(ds.sessions[own].tolist()))
    inner: dict[str, list[dict[str, Any]]] = {m: [] for m in CANDIDATES}
    for s in sessions:
        fit_mask, judge_mask = own & (ds.sessions != s), own & (ds.sessions == s)
        for method in CANDIDATES:
            arch, window = METHODS[method]
            model, _, _ = calibrated_fit(arch, ds, frames_of(ds, fit_mask), window=window)
            inner[method].append({"session": s, **judge(model, ds, judge_mask, THRESHOLDS)})
        print(f"  inner, {trainer} without session {s}: done", file=sys.stderr)
    chosen = CANDIDATES[0]
    for method in CANDIDATES[1:]:
        if all(c["accuracy"] > i["accuracy"] for c, i in zip(inner[method], inner[chosen], strict=True)):
            chosen = method
    threshold = pick_threshold(inner[chosen])
    fold: dict[str, Any] = {
        "train_operator": trainer,
        "held_out": held,
        "inner": {
            m: {
                "accuracy": [r["accuracy"] for r in rows],
                "mean": round(float(np.mean([r["accuracy"] for r in rows])), 4),
            }
            for m, rows in inner.items()
        },
        "chosen": chosen,
        "threshold": threshold,
        "outer": {},
    }
    test = ds.user(held)
    models = {}
    for method in CANDIDATES:
        start = time.perf_counter()
        arch, window = METHODS[method]
        model, temperature, _ = calibrated_fit(arch, ds, frames_of(ds, own), window=window)
        seconds = time.perf_counter() - start
        models[method] = model
        got = judge(model, ds, test, (threshold,))
        row: dict[str, Any] = {
            "accuracy": got["accuracy"],
            "ece": got["ece"],
            "temperature": temperature,
            "train_s_with_calibration": round(seconds, 1),
            **got["stream"][threshold],
        }
        if raw is not None:
            sub = raw.subset(raw.user(held))
            judged = replay(model, raw.classes, sub, threshold=threshold)
            row["raw"] = {"stream_accuracy": stream_accuracy(judged), **commit_summary(judged)}
            if method == chosen:
                row["raw"]["per_recording"] = [
                    {
                        k: j[k]
                        for k in (
                            "file",
                            "stream_accuracy",
                            "commit_precision",
                            "commit_coverage",
                            "first_commit_s",
                            "dropouts",
                        )
                    }
                    for j in judged
                ]
        fold["outer"][method] = row
    fold["enrolment"] = enrolment(ds, models[chosen], METHODS[chosen][0], held)
    return fold


def enrolment(ds: GraspDataset, base: Any, arch: str, held: str) -> list[dict[str, Any]]:
    curve = []
    for seconds in (2.0, 5.0, 10.0):
        plan = choose(ds, held, 1, seconds)
        y = ds.labels[plan.test]
        before = probabilities(base, ds, plan.test).argmax(1)
        after = probabilities(enroll(base, arch, ds, plan.enrol), ds, plan.test).argmax(1)
        curve.append(
            {
                "seconds_per_object": seconds,
                "frames": len(plan.enrol),
                "before": round(float(np.mean(before == y)), 4),
                "after": round(float(np.mean(after == y)), 4),
            }
        )
    return curve


def thesis_cnn(ds: GraspDataset, trainer: str, held: str) -> dict[str, Any]:
    idx = frames_of(ds, ds.user(trainer))
    tr, va, _ = stratified_split(ds.labels[idx], 0, (0.8, 0.2))
    start = time.perf_counter()
    model = train("cnn", ds.x[idx[tr]], ds.labels[idx[tr]], ds.x[idx[va]], ds.labels[idx[va]]).model
    seconds = time.perf_counter() - start
    test = ds.user(held)
    sub = ds.subset(test)
    judged = replay(model, ds.classes, sub)
    return {
        "accuracy": scores(ds.labels[test], predict(model, ds.x[test]).argmax(1))["accuracy"],
        "stream_accuracy": stream_accuracy(judged),
        "train_s": round(seconds, 1),
    }


def spread(values: list[float]) -> dict[str, float]:
    return {"mean": round(float(np.mean(values)), 4), "min": min(values), "max": max(values)}


def main() -> dict[str, Any]:
    parser = argparse.ArgumentParser()
    parser.add_argument("--data", type=Path, default=SHARED)
    parser.add_argument("--quick", action="store_true", help="without the thesis CNN (slow to train)")
    args = parser.parse_args()
    if not args.data.is_dir():
        return {"skipped": f"no LARCC recordings at {args.data} (see ../shared/data/larcc-grasps/README.md)"}
    ds = load_dataset(args.data)
    raw = load_dataset(args.data, layout="larcc-raw") if any((args.data / "raw").glob("*.json")) else None
    doc: dict[str, Any] = {
        "operators": list(ds.user_names),
        "frames": len(ds),
        "protocol": __doc__.split("\n\n")[1],
    }
    folds = []
    for held in ds.user_names:
        trainer = next(u for u in ds.user_names if u != held)
        print(f"outer fold: train on {trainer}, hold out {held}", file=sys.stderr)
        fold = outer_fold(ds, raw, trainer, held)
        if not args.quick:
            fold["outer"]["thesis cnn (reference)"] = thesis_cnn(ds, trainer, held)
        folds.append(fold)
        print(
            f"  chosen {fold['chosen']} at {fold['threshold']}: {fold['outer'][fold['chosen']]['accuracy']}",
            file=sys.stderr,
        )
    doc["folds"] = folds
    chosen = [f["outer"][f["chosen"]] for f in folds]
    doc["chosen_per_fold"] = [f["chosen"] for f in folds]
    doc["summary"] = {
        "frame_accuracy": spread([c["accuracy"] for c in chosen]),
        "stream_accuracy": spread([c["stream_accuracy"] for c in chosen]),
        "commit_precision": spread([c["commit_precision"] or 0.0 for c in chosen]),
        "commit_coverage": spread([c["commit_coverage"] for c in chosen]),
        "enrolled_10s": spread([f["enrolment"][-1]["after"] for f in folds]),
    }
    if raw is not None:
        doc["summary"]["raw_stream_accuracy"] = spread([c["raw"]["stream_accuracy"] for c in chosen])
        doc["summary"]["raw_commit_precision"] = spread([c["raw"]["commit_precision"] or 0.0 for c in chosen])
        doc["summary"]["raw_commit_coverage"] = spread([c["raw"]["commit_coverage"] for c in chosen])
    doc["candidates_outer"] = {
        m: spread([f["outer"][m]["accuracy"] for f in folds]) for m in folds[0]["outer"]
    }
    shipped = {}
    for name in ("grasp_mlp.pt", "grasp_gru.pt", "grasp_cnn.pt", "grasp_transformer.pt"):
        try:
            model, classes, card = load_model(asset("models", name))
        except Exception:  # a model not shipped (yet) is reported, not fatal
            continue
        p = probabilities(model, ds)
        shipped[name] = {
            "accuracy": scores(ds.labels, p.argmax(1), len(classes))["accuracy"],
            "trained_on": card["data"]["source"],
        }
    doc["shipped_synthetic_only"] = shipped
    s = doc["summary"]
    doc["targets"] = {
        "frame_accuracy_new_operator": {"value": s["frame_accuracy"]["mean"], "target": TARGETS["frame"]},
        "stream_accuracy_new_operator": {"value": s["stream_accuracy"]["mean"], "target": TARGETS["stream"]},
        "commit_precision": {"value": s["commit_precision"]["mean"], "target": TARGETS["precision"]},
        "commit_coverage": {"value": s["commit_coverage"]["mean"], "target": TARGETS["coverage"]},
        "enrolled_accuracy_other_sessions": {
            "value": s["enrolled_10s"]["mean"],
            "target": TARGETS["enrolled"],
        },
    }
    for t in doc["targets"].values():
        t["met"] = t["value"] >= t["target"]
    return doc


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
