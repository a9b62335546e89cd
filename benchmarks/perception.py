"""Camera perception measured on scenes nobody tuned for: ``SEEDS`` (never used while the
pipeline was developed: development used seeds 0-9 and 200-229; 1000-1009 were the held-out
seeds until stop 35, 6000-6009, 7000-7009 and 8000-8009 were each run once on the code of their
time, 9000-9009, 9500-9509 and 9700-9709 once each in stop 36, 9800-9809 once in stop 37;
9505 became a development seed once diagnosed) x two flag sets (the default and
``close_flags.yaml``, with gold/yellow/orange/red and black/blue) x clean and all realism
options (lighting, noise, occlusion). Each flag set's colours are calibrated first into a copy
of the layout (``cellbrain perception calibrate --out``), as a user would.

Figures are pooled over the episodes (hovers matched / detected, blocks, side ticks), with 95 %
intervals from a bootstrap over episodes (the episode is the unit that varies); completion
has a Wilson interval. Also the camera's cost per tick beside the oracle's (a ratio, same run).
Prints one JSON document. ``--quick`` runs 3 seeds of the default set (a smoke run);
``--set NAME`` one flag set (two processes can share the work); ``--seeds A-B`` other seeds.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import default_flags_path
from cellbrain.layout import load_layout
from cellbrain.sim import SimConfig, Simulation

HERE = Path(__file__).parent
SEEDS = list(range(9800, 9810))
FLAG_SETS = {"default": default_flags_path(), "close_colours": HERE / "close_flags.yaml"}
REALISM = "lighting,noise,occlusion"
TARGET = 0.95
BOOTSTRAP = 2000


def calibrated_layout(flags_path: Path, folder: Path) -> Any:
    out = folder / f"cell_{flags_path.stem}.yaml"
    cmd = [sys.executable, "-m", "cellbrain", "perception", "calibrate", "--flags", str(flags_path)]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True)
    if proc.returncode != 0:
        return proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}"
    return load_layout(out)


def episodes(flags: Any, layout: Any, seeds: list[int], **config: Any) -> tuple[list[dict[str, Any]], float]:
    cfg = SimConfig(flags=flags, rules=None, policy="probability", max_time=150.0, layout=layout, **config)
    rows, simulated = [], 0.0
    t0 = time.perf_counter()
    with Simulation(cfg) as sim:
        for seed in seeds:
            rows.append(sim.run_episode(0, seed))
            simulated += sim.world.t
    return rows, simulated / (time.perf_counter() - t0)


def wilson(k: int, n: int) -> list[float]:
    if n == 0:
        return [0.0, 1.0]
    z, p = 1.96, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4)]


def pooled(rows: list[dict[str, Any]], num: str, den: str | tuple[str, ...], seed: int = 0) -> dict[str, Any]:
    """sum(num) / sum(den) over episodes, and its bootstrap 95 % interval over episodes."""
    dens = (den,) if isinstance(den, str) else den
    a = np.array([r["perception"][num] for r in rows], dtype=float)
    b = np.array([sum(r["perception"][d] for d in dens) for r in rows], dtype=float)
    if b.sum() == 0:
        return {"value": 1.0, "ci95": [1.0, 1.0], "n": 0}
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(rows), (BOOTSTRAP, len(rows)))
    sa, sb = a[idx].sum(axis=1), b[idx].sum(axis=1)
    boot = np.where(sb > 0, sa / np.maximum(sb, 1e-12), 1.0)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {
        "value": round(float(a.sum() / b.sum()), 4),
        "ci95": [round(float(lo), 4), round(float(hi), 4)],
        "n": int(b.sum()),
    }


def figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    done = sum(bool(r["completed"]) for r in rows)
    f1_rows = [{"perception": {"two_tp": 2 * r["perception"]["blocks_tp"], **r["perception"]}} for r in rows]
    for r in f1_rows:
        r["perception"]["f1_den"] = (
            2 * r["perception"]["blocks_tp"] + r["perception"]["blocks_fp"] + r["perception"]["blocks_fn"]
        )
    return {
        "episodes": len(rows),
        "completed": {"value": round(done / len(rows), 4), "ci95": wilson(done, len(rows))},
        "hover_precision": pooled(rows, "hovers_matched", "hovers_detected"),
        "hover_recall": pooled(rows, "hovers_matched", "hovers_true"),
        "block_detection_f1": pooled(f1_rows, "two_tp", "f1_den"),
        "side_accuracy": pooled(rows, "side_ok", "side_n"),
        "mean_time_ms": round(float(np.mean([r["perception"]["mean_time_ms"] for r in rows])), 2),
        "failures": [f"seed {r['seed']}: {r.get('failure')}" for r in rows if not r["completed"]],
    }


def main(quick: bool = False, only: str | None = None, seeds: list[int] | None = None) -> dict[str, Any]:
    seeds = seeds or (SEEDS[:3] if quick else SEEDS)
    sets = {"default": FLAG_SETS["default"]} if quick else FLAG_SETS
    if only is not None:
        sets = {only: FLAG_SETS[only]}
    out: dict[str, Any] = {"seeds": seeds, "realism": REALISM, "flag_sets": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in sets.items():
            flags = cellbrain.load_flags(path)
            layout = calibrated_layout(Path(path), Path(tmp))
            if isinstance(layout, str):
                out["flag_sets"][name] = {"calibration_failed": layout}
                continue
            entry: dict[str, Any] = {}
            for cond, realism in (("clean", None), ("realism", REALISM)):
                rows, rtf = episodes(flags, layout, seeds, perception="camera", realism=realism)
                entry[cond] = {**figures(rows), "real_time_factor": round(rtf, 2)}
            _, oracle_rtf = episodes(flags, layout, seeds[:2], perception="oracle")
            entry["camera_vs_oracle_speed"] = round(entry["clean"]["real_time_factor"] / oracle_rtf, 3)
            out["flag_sets"][name] = entry
    checks = {}
    for name, entry in out["flag_sets"].items():
        if "realism" not in entry:
            checks[f"{name}_calibrates"] = False
            continue
        r = entry["realism"]
        for key in ("hover_precision", "hover_recall", "block_detection_f1", "side_accuracy"):
            checks[f"{name}_realism_{key}"] = r[key]["value"] >= TARGET
        checks[f"{name}_realism_completed"] = r["completed"]["value"] == 1.0
        checks[f"{name}_clean_completed"] = entry["clean"]["completed"]["value"] == 1.0
    out["targets_met"] = checks
    out["all_met"] = all(checks.values())
    print(json.dumps(out, indent=2))
    return out


def option(name: str) -> str | None:
    return sys.argv[sys.argv.index(name) + 1] if name in sys.argv[:-1] else None


if __name__ == "__main__":
    span = option("--seeds")
    lo, hi = (int(x) for x in span.split("-")) if span else (0, -1)
    main(quick="--quick" in sys.argv, only=option("--set"), seeds=list(range(lo, hi + 1)) or None)
