"""Grasp classifiers on the synthetic set: training time CNN vs Transformer on the same data
(the thesis saw about 10x on a GPU), inference latency per frame and per batch, and accuracy
per protocol (full vs session vs leave-one-user-out). Prints one JSON document.
"""

from __future__ import annotations

import json
import tempfile
import time
from typing import Any

import numpy as np
import torch

from cellbrain.grasp import load_dataset, write_dataset
from cellbrain.grasp.evaluate import evaluate
from cellbrain.grasp.synth import generate
from cellbrain.grasp.train import predict, stratified_split, train

MAX_EPOCHS, PATIENCE = 150, 20


def main() -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        write_dataset(tmp, generate(seed=0))
        ds = load_dataset(tmp)
    tr, va, _ = stratified_split(ds.labels, 0)
    out: dict[str, Any] = {"frames": len(ds), "max_epochs": MAX_EPOCHS, "patience": PATIENCE, "models": {}}
    for arch in ("cnn", "transformer"):
        fit = train(
            arch, ds.x[tr], ds.labels[tr], ds.x[va], ds.labels[va], max_epochs=MAX_EPOCHS, patience=PATIENCE
        )
        one = ds.x[:1]
        predict(fit.model, one)
        t0 = time.perf_counter()
        for _ in range(200):
            predict(fit.model, one)
        per_frame = (time.perf_counter() - t0) / 200
        batch = ds.x[:1024]
        t0 = time.perf_counter()
        for _ in range(10):
            predict(fit.model, batch)
        per_batch = (time.perf_counter() - t0) / 10
        out["models"][arch] = {
            "train_seconds": round(fit.seconds, 2),
            "epochs": fit.epochs,
            "seconds_per_epoch": round(fit.seconds / fit.epochs, 4),
            "inference_ms_per_frame": round(per_frame * 1000, 3),
            "inference_ms_per_1024_batch": round(per_batch * 1000, 2),
        }
    m = out["models"]
    out["transformer_vs_cnn_train_time"] = round(
        m["transformer"]["train_seconds"] / m["cnn"]["train_seconds"], 2
    )
    out["transformer_vs_cnn_time_per_epoch"] = round(
        m["transformer"]["seconds_per_epoch"] / m["cnn"]["seconds_per_epoch"], 2
    )
    out["accuracy"] = {
        p: evaluate(ds, "cnn", p, runs=1, max_epochs=MAX_EPOCHS, patience=PATIENCE)["summary"]["accuracy"]
        for p in ("full", "session", "louo")
    }
    out["torch_threads"] = torch.get_num_threads()
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
