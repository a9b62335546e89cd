"""Kinematic against physics mode on the same seeds: decisions, makespan and real-time factor.

Usage: ``python benchmarks/kinematic.py [--seeds N]``. Every (policy, seed) episode runs in both
modes; prints one JSON document: per mode the real-time factor (simulated / wall seconds),
whether every episode's outcome (completion, flag, stripes built, requests, wrong fetches)
is identical, the mean makespan of each mode and their relative difference, and the speed-up.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim import SimConfig, Simulation

POLICIES = ("rules", "probability", "reactive")
SAME = ("completed", "flag", "built", "explicit_requests", "wrong_fetches")


def run_mode(mode: str, seeds: range) -> tuple[dict[tuple[str, int], dict[str, Any]], float, float]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    out, simulated, wall = {}, 0.0, 0.0
    for policy in POLICIES:
        with Simulation(SimConfig(flags=flags, rules=rules, policy=policy, physics=mode)) as sim:
            t0 = time.perf_counter()
            for seed in seeds:
                out[(policy, seed)] = sim.run_episode(0, seed)
                simulated += sim.world.t
            wall += time.perf_counter() - t0
    return out, simulated, wall


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    seeds = range(args.seeds)
    results, doc = {}, {"episodes_per_mode": len(POLICIES) * len(seeds), "modes": {}}
    for mode in ("physics", "kinematic"):
        episodes, simulated, wall = run_mode(mode, seeds)
        results[mode] = episodes
        spans = [e["makespan_s"] for e in episodes.values()]
        doc["modes"][mode] = {
            "real_time_factor": round(simulated / wall, 1),
            "wall_s": round(wall, 2),
            "completed": sum(e["completed"] for e in episodes.values()),
            "mean_makespan_s": round(sum(spans) / len(spans), 3),
        }
    phys, kin = results["physics"], results["kinematic"]
    differ = [f"{p}/{s}" for (p, s) in phys if any(phys[(p, s)][k] != kin[(p, s)][k] for k in SAME)]
    m_p, m_k = doc["modes"]["physics"]["mean_makespan_s"], doc["modes"]["kinematic"]["mean_makespan_s"]
    doc["outcomes_identical"] = not differ
    doc["episodes_that_differ"] = differ
    doc["makespan_difference"] = round(abs(m_k - m_p) / m_p, 4)
    doc["speed_up"] = round(
        doc["modes"]["kinematic"]["real_time_factor"] / doc["modes"]["physics"]["real_time_factor"], 1
    )
    doc["targets"] = {"kinematic_real_time_factor": 300, "makespan_difference": 0.05}
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
