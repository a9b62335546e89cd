"""Soak test of the decision loop: many pybullet episodes over every operator profile, every
policy, with and without hand-detection noise.

Usage: ``python benchmarks/soak.py [--episodes N] [--workers W] [--seed S] [--json]``.
Episodes are spread round-robin over the grid (profiles x policies x noise) and run in W
processes. Prints ``{"episodes", "completed", "lost_blocks", "requests_unanswered",
"separation_violations", "failures": {reason: count}, ...}``; the extra keys compare the
grid cells (episodes per wall second, safety stops per profile).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from itertools import product
from typing import Any

PROFILES = ("default", "hasty", "careful", "erratic", "intruder")
POLICIES = ("reactive", "probability", "rules", "oracle")
NOISE = (False, True)
KEYS = ("completed", "lost_blocks", "requests_unanswered", "separation_violations", "safety_stops")


def run_cell(job: tuple[str, str, bool, list[int], int]) -> list[dict[str, Any]]:
    """Run the episodes of one grid cell in one process; return their metrics."""
    from cellbrain import load_flags, load_rules
    from cellbrain.assets import default_flags_path, default_rules_path
    from cellbrain.sim import SimConfig, Simulation, profile

    operator, policy, noise, indices, seed = job
    flags = load_flags(default_flags_path())
    rules = load_rules(default_rules_path(), flags=flags)
    config = SimConfig(flags=flags, rules=rules, policy=policy, operator=profile(operator), noise=noise)
    out = []
    with Simulation(config) as sim:
        for i in indices:
            m = sim.run_episode(i, seed)
            out.append({"operator": operator, "policy": policy, "noise": noise, **m})
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--json", action="store_true", help="print the JSON document only")
    args = parser.parse_args(argv)
    grid = list(product(PROFILES, POLICIES, NOISE))
    per_cell: dict[int, list[int]] = {c: [] for c in range(len(grid))}
    for i in range(args.episodes):
        per_cell[i % len(grid)].append(i)
    jobs = [(*grid[c], idx, args.seed) for c, idx in per_cell.items() if idx]
    start = time.perf_counter()
    results: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for chunk in pool.map(run_cell, jobs):
            results += chunk
            if not args.json:
                print(f"{len(results)}/{args.episodes} episodes", file=sys.stderr)
    wall = time.perf_counter() - start
    failures = Counter(r["failure"] for r in results if r["failure"])
    by_profile = {
        p: {
            "episodes": sum(r["operator"] == p for r in results),
            "mean_safety_stops": round(
                sum(r["safety_stops"] for r in results if r["operator"] == p)
                / max(1, sum(r["operator"] == p for r in results)),
                3,
            ),
            "mean_makespan_s": round(
                sum(r["makespan_s"] for r in results if r["operator"] == p)
                / max(1, sum(r["operator"] == p for r in results)),
                2,
            ),
        }
        for p in PROFILES
    }
    doc: dict[str, Any] = {
        "episodes": len(results),
        "completed": sum(r["completed"] for r in results),
        "lost_blocks": sum(r["lost_blocks"] for r in results),
        "requests_unanswered": sum(r["requests_unanswered"] for r in results),
        "separation_violations": sum(r["separation_violations"] for r in results),
        "failures": dict(sorted(failures.items())),
        "min_separation_margin_m": min(
            (r["min_separation_margin_m"] for r in results if r["min_separation_margin_m"] is not None),
            default=None,
        ),
        "worst_stop_latency_s": max((r["stop_latency_s"] for r in results), default=0.0),
        "max_request_wait_s": max((r["max_request_wait_s"] for r in results), default=0.0),
        "by_profile": by_profile,
        "problems": [
            {k: r[k] for k in ("operator", "policy", "noise", "episode", "seed", "failure")}
            | {"violations": r["separation_violations"], "unanswered": r["requests_unanswered"]}
            for r in results
            if not r["completed"]
            or r["separation_violations"]
            or r["requests_unanswered"]
            or r["lost_blocks"]
        ],
        "wall_s": round(wall, 1),
        "simulated_s_per_wall_s": round(sum(r["makespan_s"] for r in results) / wall, 2),
    }
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
