"""Grasp recognition on real operators' MediaPipe recordings (the shared LARCC folder).

Leave-one-operator-out between the two shared operators: every method is trained on one
operator and scored on the other, beside the thesis CNN on the same split. Also: the stream
decision on the held-out operator's recordings (preprocessed and raw, with its dropouts),
enrolment (accuracy on the operator's sessions 2-4 against seconds per object of session 1),
training time, and the shipped synthetic-only models on real frames. Prints one JSON document;
when the recordings are absent it prints the reason and exits 0.

    python benchmarks/grasp_real.py [--data DIR] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from cellbrain.assets import asset
from cellbrain.grasp import GraspDataset, load_dataset, write_dataset
from cellbrain.grasp.enroll import choose, enroll
from cellbrain.grasp.store import load_model
from cellbrain.grasp.stream import replay, stream_accuracy
from cellbrain.grasp.synth import generate
from cellbrain.grasp.train import predict, scores, stratified_split, train

SHARED = Path(
    os.environ.get("CELLBRAIN_LARCC", Path(__file__).resolve().parents[2] / "shared/data/larcc-grasps")
)
TARGETS = {"frame": 0.80, "stream": 0.90, "enrolled": 0.95, "synthetic_base": 0.50, "train_s": 60.0}


def fit(method: str, ds: GraspDataset, idx: np.ndarray, seed: int = 0) -> tuple[Any, float]:
    """(model, seconds) of one method trained on frames ``idx``."""
    tr, va, _ = stratified_split(ds.labels[idx], seed, (0.8, 0.2))
    a, b = idx[tr], idx[va]
    start = time.perf_counter()
    if method == "thesis cnn":
        model = train("cnn", ds.x[a], ds.labels[a], ds.x[b], ds.labels[b], seed=seed).model
    elif method == "mlp features":
        model = train("mlp", ds.x[a], ds.labels[a], ds.x[b], ds.labels[b], seed=seed, augment=0).model
    elif method == "mlp features + restyle (default)":
        model = train("mlp", ds.x[a], ds.labels[a], ds.x[b], ds.labels[b], seed=seed).model
    elif method == "mlp + synthetic hands mixed in":
        with tempfile.TemporaryDirectory() as tmp:
            write_dataset(tmp, generate(users=8, sessions=2, frames=40, seed=seed))
            syn = load_dataset(tmp)
        x = np.concatenate([ds.x[a], syn.x])
        y = np.concatenate([ds.labels[a], syn.labels])
        model = train("mlp", x, y, ds.x[b], ds.labels[b], seed=seed).model
    else:
        raise ValueError(method)
    return model, time.perf_counter() - start


def stream_figures(model: Any, ds: GraspDataset) -> dict[str, Any]:
    judged = replay(model, ds.classes, ds)
    firsts = [j["first_correct_s"] for j in judged]
    return {
        "stream_accuracy": stream_accuracy(judged),
        "median_first_correct_s": float(np.median([f for f in firsts if f is not None]))
        if any(firsts)
        else None,
        "never_correct": sum(f is None for f in firsts),
        "dropout_frames": sum(j["dropouts"] for j in judged),
    }


def main() -> dict[str, Any]:
    parser = argparse.ArgumentParser()
    parser.add_argument("--data", type=Path, default=SHARED)
    parser.add_argument("--quick", action="store_true", help="fewer methods and enrolment points")
    args = parser.parse_args()
    if not args.data.is_dir():
        return {"skipped": f"no LARCC recordings at {args.data} (see ../shared/data/larcc-grasps/README.md)"}
    ds = load_dataset(args.data)
    raw = load_dataset(args.data, layout="larcc-raw") if any((args.data / "raw").glob("*.json")) else None
    methods = ["thesis cnn", "mlp features + restyle (default)"]
    if not args.quick:
        methods[1:1] = ["mlp features", "mlp + synthetic hands mixed in"]
    doc: dict[str, Any] = {"operators": list(ds.user_names), "frames": len(ds), "louo": {}}
    defaults: dict[str, Any] = {}
    for method in methods:
        rows = {}
        for held in ds.user_names:
            model, seconds = fit(method, ds, np.flatnonzero(~ds.user(held)))
            test = ds.user(held)
            s = scores(ds.labels[test], predict(model, ds.x[test]).argmax(1), len(ds.classes))
            rows[held] = {"accuracy": s["accuracy"], "f1": s["f1"], "train_s": round(seconds, 1)}
            if method.endswith("(default)"):
                defaults[held] = model
                rows[held] |= stream_figures(model, ds.subset(test))
                if raw is not None:
                    rows[held]["raw_stream"] = stream_figures(model, raw.subset(raw.user(held)))
        mean = {
            k: round(float(np.mean([r[k] for r in rows.values()])), 4) for k in ("accuracy", "f1", "train_s")
        }
        if method.endswith("(default)"):
            mean["stream_accuracy"] = round(float(np.mean([r["stream_accuracy"] for r in rows.values()])), 4)
        doc["louo"][method] = {"held_out": rows, "mean": mean}
        print(f"{method}: {mean}", file=sys.stderr)
    curve = []
    for seconds in (1.0, 2.0, 5.0) if args.quick else (0.5, 1.0, 2.0, 5.0, 10.0):
        point: dict[str, Any] = {"seconds_per_object": seconds}
        for held, base in defaults.items():
            plan = choose(ds, held, 1, seconds)
            adapted = enroll(base, "mlp", ds, plan.enrol)
            y = ds.labels[plan.test]
            point[held] = {
                "frames": len(plan.enrol),
                "before": round(float(np.mean(predict(base, ds.x[plan.test]).argmax(1) == y)), 4),
                "after": round(float(np.mean(predict(adapted, ds.x[plan.test]).argmax(1) == y)), 4),
            }
        point["mean_after"] = round(float(np.mean([point[h]["after"] for h in defaults])), 4)
        curve.append(point)
        print(f"enrolment {seconds:g} s/object: {point['mean_after']}", file=sys.stderr)
    doc["enrolment"] = {"enrol_session": 1, "test_sessions": [2, 3, 4], "curve": curve}
    shipped = {}
    for name in ("grasp_mlp.pt", "grasp_cnn.pt", "grasp_transformer.pt"):
        model, classes, card = load_model(asset("models", name))
        s = scores(ds.labels, predict(model, ds.x).argmax(1), len(classes))
        shipped[name] = {"accuracy": s["accuracy"], "f1": s["f1"], "trained_on": card["data"]["source"]}
    doc["shipped_synthetic_only"] = shipped
    best = doc["louo"]["mlp features + restyle (default)"]["mean"]
    ten = [p for p in curve if p["seconds_per_object"] <= 10][-1]
    doc["thesis_cnn_same_split"] = doc["louo"]["thesis cnn"]["mean"]
    doc["targets"] = {
        "frame_accuracy_new_operator": {"value": best["accuracy"], "target": TARGETS["frame"]},
        "stream_accuracy_new_operator": {"value": best["stream_accuracy"], "target": TARGETS["stream"]},
        "enrolled_accuracy_other_sessions": {"value": ten["mean_after"], "target": TARGETS["enrolled"]},
        "synthetic_only_base_on_real": {
            "value": shipped["grasp_mlp.pt"]["accuracy"],
            "target": TARGETS["synthetic_base"],
        },
        "train_seconds_one_model": {"value": best["train_s"], "target": TARGETS["train_s"], "at_most": True},
    }
    for t in doc["targets"].values():
        t["met"] = t["value"] <= t["target"] if t.pop("at_most", False) else t["value"] >= t["target"]
    return doc


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
