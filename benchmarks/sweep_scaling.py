"""Throughput of ``cellbrain sweep`` on a local Ray cluster: 1 worker against 2, same 64 episodes.

Usage: ``python benchmarks/sweep_scaling.py [--physics physics|kinematic] [--seeds 16]``. The grid
is 2 policies x 2 operator profiles x seeds; each worker count sweeps it into a fresh SQLite
store, and then once more into the same store (a resume: it must rerun nothing). Wall time
includes starting and stopping the cluster, as a user sees it. Prints one JSON document.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from cellbrain.sweep import Grid, ResultStore, run_sweep


def sweep(grid: Grid, db: Path, workers: int) -> dict[str, Any]:
    store = ResultStore(str(db))
    store.setup()
    try:
        t0 = time.perf_counter()
        result = run_sweep(grid, store, workers=workers)
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        resumed = run_sweep(grid, store, workers=workers)
        resume_wall = time.perf_counter() - t0
    finally:
        store.close()
    return {
        "ran": result.ran,
        "failed": result.failed,
        "wall_s": round(wall, 2),
        "episodes_per_s": round(result.ran / wall, 3),
        "resume_reran": resumed.ran,
        "resume_wall_s": round(resume_wall, 2),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physics", choices=("physics", "kinematic"), default="physics")
    parser.add_argument("--seeds", type=int, default=16)
    args = parser.parse_args(argv)
    grid = Grid(
        policies=("rules", "probability"),
        operators=("default", "hasty"),
        seeds=range(args.seeds),
        physics=args.physics,
    )
    doc: dict[str, Any] = {"episodes": len(list(grid.runs())), "physics": args.physics, "workers": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            doc["workers"][str(workers)] = sweep(grid, Path(tmp) / f"w{workers}.db", workers)
    one, two = doc["workers"]["1"], doc["workers"]["2"]
    doc["throughput_ratio_2_to_1"] = round(two["episodes_per_s"] / one["episodes_per_s"], 2)
    doc["targets"] = {"throughput_ratio_2_to_1": 1.7, "resume_reran": 0}
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
