"""Soak test of the decision loop: many episodes over every operator profile, every policy and
every fault profile.

Usage: ``python benchmarks/soak.py [--episodes N] [--workers W] [--seed S] [--physics MODE]
[--faults NAME|SPEC ...] [--operators A,B] [--json]``. ``--faults`` takes names of
``FAULT_PROFILES`` or specs of ``simulate --faults`` (repeatable; default: every profile, ``none``
included); ``--operators`` a comma-separated choice of ``PROFILES`` (default: all). Episodes are spread
round-robin over the grid (operator profiles x policies x fault profiles) and run in W
processes. Prints ``{"episodes", "completed", "lost_blocks", "requests_unanswered",
"separation_violations", "faults", "faults_at_rest", "failures": {reason: count}, ...}`` (a
fault's reason without its time), and per fault profile the same counts and the makespan
relative to the fault-free episodes.

Counted honestly: separation violations are judged against the true hand with the standard's
terms; ``lost_blocks`` is counted in every episode, faulted ones included; ``requests_unanswered``
counts the requests pending when a completed flag was finished that the robot passed over (not
one whose block was on its way, nor one made after the last fetch started: it was waiting its
turn); a faulted episode's pending requests are reported apart, as ``requests_pending_at_fault``,
and those of an episode that neither finished nor faulted (held until ``max_time``, e.g. by a hand
it cannot see) as ``requests_pending_unfinished``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from itertools import product
from typing import Any

# `human`: the default operator's timings with minimum-jerk reaches (peaks of up to 2 m/s)
PROFILES = ("default", "human", "hasty", "careful", "erratic", "intruder")
POLICIES = ("reactive", "probability", "rules", "oracle")
FAULT_PROFILES = {
    "none": "",
    "dropout_bursts": "dropout:1/2.5",
    "long_dropouts": "dropout:3/6",
    "flicker": "flicker:0.3",
    "occlusion_near_arm": "occlusion:0.4",
    "noise_1cm": "noise:0.01",
    "stale_frames": "latency:0.25",
    "late_frames": "latency:0.1",  # a slow camera pipeline
    "camera_frames": "latency:0.033",  # a 30 Hz camera's frame time
    "noisy_camera": "noise:0.01,latency:0.033",  # a 30 Hz camera's frame time with 1 cm of noise
    "light_flicker": "flicker:0.1",
    "perception_crash": "crash:perception@8",
    "policy_crash": "crash:policy@8",
    "arm_command_failure": "arm@10",
}
KEYS = ("completed", "lost_blocks", "requests_unanswered", "separation_violations", "safety_stops")


def run_cell(job: tuple[str, str, str, str, str, list[int], int]) -> list[dict[str, Any]]:
    """Run the episodes of one grid cell in one process; return their metrics."""
    import logging

    from cellbrain import load_flags, load_rules
    from cellbrain.assets import default_flags_path, default_rules_path
    from cellbrain.faults import parse_faults
    from cellbrain.sim import SimConfig, Simulation, profile

    logging.disable(logging.CRITICAL)  # faults are logged as errors, by design
    operator, policy, fault_name, spec, physics, indices, seed = job
    flags = load_flags(default_flags_path())
    rules = load_rules(default_rules_path(), flags=flags)
    config = SimConfig(
        flags=flags,
        rules=rules,
        policy=policy,
        operator=profile(operator),
        physics=physics,
        faults=parse_faults(spec) if spec else None,
    )
    out = []
    with Simulation(config) as sim:
        for i in indices:
            m = sim.run_episode(i, seed)
            out.append({"operator": operator, "policy": policy, "faults": fault_name, **m})
    return out


def _counts(results: list[dict[str, Any]]) -> dict[str, Any]:
    faulted = [r for r in results if r["fault"]]
    done = [r for r in results if r["completed"]]
    unfinished = [r for r in results if not r["completed"] and not r["fault"]]
    return {
        "episodes": len(results),
        "completed": len(done),
        "separation_violations": sum(r["separation_violations"] for r in results),
        "lost_blocks": sum(r["lost_blocks"] for r in results),
        "requests_unanswered": sum(r["requests_unanswered"] for r in done),
        "requests_pending_at_fault": sum(r["requests_unanswered"] for r in faulted),
        "requests_pending_unfinished": sum(r["requests_unanswered"] for r in unfinished),
        "faults": len(faulted),
        "faults_at_rest": sum(bool(r.get("arm_at_rest_after_fault")) for r in faulted),
        "safety_stops": sum(r["safety_stops"] for r in results),
        "mean_makespan_s": round(sum(r["makespan_s"] for r in done) / max(1, len(done)), 2),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--physics", choices=("physics", "kinematic"), default="physics")
    parser.add_argument(
        "--faults", action="append", metavar="NAME|SPEC", help="a fault profile's name or a spec"
    )
    parser.add_argument(
        "--operators", default=",".join(PROFILES), help="operator profiles, comma-separated (default: all)"
    )
    parser.add_argument("--json", action="store_true", help="print the JSON document only")
    args = parser.parse_args(argv)
    operators = tuple(o for o in args.operators.split(",") if o)
    unknown = [o for o in operators if o not in PROFILES]
    if unknown or not operators:
        parser.exit(
            2,
            f"soak.py: error: --operators: expected some of {', '.join(PROFILES)}, "
            f"found {args.operators!r}\n",
        )
    from cellbrain.errors import CellbrainError
    from cellbrain.faults import parse_faults

    chosen = args.faults or list(FAULT_PROFILES)
    faults = {name: FAULT_PROFILES.get(name, name) for name in chosen}
    try:
        for spec in faults.values():
            parse_faults(spec)
    except CellbrainError as exc:
        parser.exit(2, f"soak.py: error: {exc}\n")
    grid = list(product(operators, POLICIES, faults))
    per_cell: dict[int, list[int]] = {c: [] for c in range(len(grid))}
    for i in range(args.episodes):
        per_cell[i % len(grid)].append(i)
    jobs = [
        (op, pol, name, faults[name], args.physics, idx, args.seed)
        for c, idx in per_cell.items()
        if idx
        for op, pol, name in [grid[c]]
    ]
    start = time.perf_counter()
    results: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for chunk in pool.map(run_cell, jobs):
            results += chunk
            if not args.json:
                print(f"{len(results)}/{args.episodes} episodes", file=sys.stderr)
    wall = time.perf_counter() - start
    # a fault's time says when it struck, not what it was: counted by what it was
    failures = Counter(re.sub(r" at t=[0-9.]+ s", "", r["failure"]) for r in results if r["failure"])
    by_profile = {
        p: {
            "episodes": sum(r["operator"] == p for r in results),
            "separation_violations": sum(r["separation_violations"] for r in results if r["operator"] == p),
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
        for p in operators
    }
    by_fault = {name: _counts([r for r in results if r["faults"] == name]) for name in faults}
    base = by_fault.get("none", {}).get("mean_makespan_s")
    for counts in by_fault.values():
        if base:
            counts["makespan_vs_none"] = round(counts["mean_makespan_s"] / base, 3)
    doc: dict[str, Any] = {
        **_counts(results),
        "physics": args.physics,
        "failures": dict(sorted(failures.items())),
        "min_separation_margin_m": min(
            (r["min_separation_margin_m"] for r in results if r["min_separation_margin_m"] is not None),
            default=None,
        ),
        "worst_stop_latency_s": max((r["stop_latency_s"] for r in results), default=0.0),
        "max_request_wait_s": max((r["max_request_wait_s"] for r in results), default=0.0),
        "by_profile": by_profile,
        "by_fault": by_fault,
        "problems": [
            {k: r[k] for k in ("operator", "policy", "faults", "episode", "seed", "failure")}
            | {"violations": r["separation_violations"], "unanswered": r["requests_unanswered"]}
            for r in results
            if r["separation_violations"]
            or r["lost_blocks"]
            or (r["completed"] and r["requests_unanswered"])
            or (r["fault"] and not r.get("arm_at_rest_after_fault"))
        ],
        "wall_s": round(wall, 1),
        "simulated_s_per_wall_s": round(sum(r["makespan_s"] for r in results) / wall, 2),
    }
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
