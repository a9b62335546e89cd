"""Camera perception: per-tick time by stage (render, segment, events), the real-time factor of
camera episodes against oracle episodes of the same seeds, and the quality figures with and
without the realism options (lighting, noise, occlusion), against the targets. Prints one JSON
document.
"""

from __future__ import annotations

import json
import time
from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim import SimConfig, Simulation, summarize

EPISODES = 4
SEED = 5


def run(flags: Any, rules: Any, **config: Any) -> dict[str, Any]:
    with Simulation(SimConfig(flags=flags, rules=rules, policy="rules", max_time=120.0, **config)) as sim:
        t0 = time.perf_counter()
        results, simulated = [], 0.0
        for i in range(EPISODES):
            results.append(sim.run_episode(i, SEED))
            simulated += sim.world.t
        wall = time.perf_counter() - t0
    s = summarize(results)
    return {
        "real_time_factor": round(simulated / wall, 2),
        "completed": s["completed"],
        "mean_makespan_s": s["mean_makespan_s"],
        "mean_explicit_requests": s["mean_explicit_requests"],
        **({"perception": s["perception"]} if "perception" in s else {}),
    }


def main() -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    oracle = run(flags, rules)
    clean = run(flags, rules, perception="camera")
    degraded = run(flags, rules, perception="camera", realism="lighting,noise,occlusion")
    p = degraded.get("perception", {})
    targets = {
        "realism_hover_precision": (p.get("hover_precision", 0.0), 0.90),
        "realism_hover_recall": (p.get("hover_recall", 0.0), 0.90),
        "realism_block_detection_f1": (p.get("block_detection_f1", 0.0), 0.95),
        "realism_side_accuracy": (p.get("side_accuracy", 0.0), 0.95),
        "realism_completed": (degraded["completed"], 1.0),
        "clean_completed": (clean["completed"], 1.0),
        "clean_camera_real_time_factor": (clean["real_time_factor"], 2.0),
    }
    out = {
        "episodes": EPISODES,
        "oracle": oracle,
        "camera_clean": clean,
        "camera_realism": degraded,
        "camera_vs_oracle_speed": round(clean["real_time_factor"] / oracle["real_time_factor"], 3),
        "targets": {k: {"value": v, "target": t, "met": v >= t} for k, (v, t) in targets.items()},
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
