"""How early the intent estimate names the signal block a reaching hand is heading to.

Over simulated episodes (the erratic operator hovers often), every reach toward a signal
block is followed tick by tick: the fraction of the reach done (distance covered / distance
from its start) and whether the perceived ``Observation.intent`` names that block. Prints the
accuracy per tenth of the reach and the earliest fraction from which it is right at least
70 % of the time. One JSON document.

    python benchmarks/intent.py [EPISODES]
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim import SimConfig, Simulation, profile


def main(episodes: int = 6) -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    samples: list[tuple[float, bool]] = []
    reach: dict[str, Any] = {}
    config = SimConfig(flags=flags, rules=rules, policy="reactive", operator=profile("erratic"), max_time=120)
    with Simulation(config) as sim:
        lay = sim.layout
        targets = lay.signal_positions(flags)

        def hook(ep: Any, record: Any) -> None:
            op = ep.operator
            task = op._task_name if op._task else ""
            step = op._task[0] if op._task else None
            if task.startswith("hover ") and step is not None and step[0] == "reach" and step[1] is not None:
                color = task.split(" ", 1)[1]
                goal = targets.get(color)
                if goal is None or math.dist(step[1][:2], goal) > 1e-6:
                    return
                if reach.get("task") != (op._task_start, color):
                    reach.update(task=(op._task_start, color), start=record.observation.hand or op.hand)
                start = reach["start"]
                total = math.dist(start[:2], goal)
                if total < 0.05:
                    return
                done = 1 - math.dist(op.hand[:2], goal) / total
                samples.append((done, record.observation.intent == color))

        sim.on_tick.append(hook)
        for i in range(episodes):
            sim.run_episode(i, 11)
    bins = {}
    for k in range(10):
        got = [ok for f, ok in samples if k / 10 <= f < (k + 1) / 10]
        bins[f"{k / 10:.1f}-{(k + 1) / 10:.1f}"] = round(float(np.mean(got)), 4) if got else None
    earliest = next((float(k.split("-")[0]) for k, v in bins.items() if v is not None and v >= 0.7), None)
    return {
        "reach_samples": len(samples),
        "accuracy_by_fraction_of_reach": bins,
        "earliest_fraction_right_70pct": earliest,
    }


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 6), indent=2))
