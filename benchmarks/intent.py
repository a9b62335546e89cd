"""How early the intent estimate names the signal block a reaching hand is heading to.

Over simulated episodes, every reach toward a signal block (the operator asking for a colour)
is followed tick by tick: the fraction of the reach done (of its duration for human-like
reaches, of its distance for straight ones) and whether the estimator's likeliest goal is that
block, from the motion alone (``evidence``, a uniform prior over every goal: signal blocks,
mats, flag) and fused with the probability table's prior over the next colour. Operators:
``human`` (minimum-jerk, bowed, varying reaches) and ``default`` (straight, constant speed).
The anchor (Pérez-D'Arpino & Shah 2015): >= 70 % correct after the first third of the reach.
Prints one JSON document.

    python benchmarks/intent.py [EPISODES]
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import default_flags_path
from cellbrain.intent import min_jerk_phase
from cellbrain.policies import ProbabilityTable
from cellbrain.sim import SimConfig, Simulation, profile

BINS = 10


def follow(operator_name: str, episodes: int, first_seed: int) -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    table = ProbabilityTable(flags)
    samples: list[tuple[float, bool, bool]] = []  # (fraction, motion-only right, fused right)
    reach: dict[str, Any] = {}
    config = SimConfig(
        flags=flags, rules=None, policy="reactive", operator=profile(operator_name), physics="kinematic"
    )
    with Simulation(config) as sim:
        targets = sim.layout.signal_positions(flags)

        def hook(ep: Any, record: Any) -> None:
            op = ep.operator
            task = op.doing
            step = op._task[0] if op._task else None
            if not task.startswith("hover ") or step is None or step[0] not in ("reach", "path"):
                return
            color = task.split(" ", 1)[1]
            goal = targets.get(color)
            end = step[1].target if step[0] == "path" else step[1]
            if goal is None or end is None or math.dist(end[:2], goal) > 1e-6:
                return  # the hand is on its way back
            if reach.get("task") != (op._task_start, color):
                reach.update(task=(op._task_start, color), start=op.hand)
            total = math.dist(reach["start"][:2], goal)
            if total < 0.05:
                return
            seen = record.observation.hand or op.hand  # where the hand was when perceived
            sx, sy = reach["start"][:2]
            ux, uy = (goal[0] - sx) / total, (goal[1] - sy) / total
            s = min(max(((seen[0] - sx) * ux + (seen[1] - sy) * uy) / total, 0.0), 1.0)
            done = min_jerk_phase(s) if step[0] == "path" else s  # of the reach's duration
            ev = record.observation.intent_evidence
            if not ev:
                samples.append((done, False, False))
                return
            motion = max(ev, key=lambda g: ev[g])
            prior = table.distribution(op.placed)
            fused = {c: prior.get(c, 0.0) * ev.get(c, 0.0) for c in targets}
            top = max(fused, key=lambda c: fused[c]) if any(fused.values()) else None
            samples.append((done, motion == color, top == color))

        sim.on_tick.append(hook)
        for i in range(episodes):
            sim.run_episode(i, first_seed + i)

    def accuracy(k: int) -> float | None:
        got = [s[k] for s in samples if s[0] >= 1 / 3]
        return round(float(np.mean(got)), 4) if got else None

    bins: dict[str, dict[str, float | None]] = {}
    for b in range(BINS):
        got = [s for s in samples if b / BINS <= s[0] < (b + 1) / BINS]
        bins[f"{b / BINS:.1f}-{(b + 1) / BINS:.1f}"] = {
            "motion": round(float(np.mean([s[1] for s in got])), 4) if got else None,
            "fused": round(float(np.mean([s[2] for s in got])), 4) if got else None,
        }
    third = [s for s in samples if 1 / 3 <= s[0] < 1 / 3 + 0.1]
    return {
        "ticks": len(samples),
        "accuracy_by_fraction_of_reach": bins,
        "at_one_third": {
            "motion": round(float(np.mean([s[1] for s in third])), 4) if third else None,
            "fused": round(float(np.mean([s[2] for s in third])), 4) if third else None,
        },
        "after_one_third": {"motion": accuracy(1), "fused": accuracy(2)},
    }


def main(episodes: int = 30) -> dict[str, Any]:
    out = {name: follow(name, episodes, 2000) for name in ("human", "default")}
    h = out["human"]["at_one_third"]
    out["target"] = {"at_one_third_human": h, "target": 0.7, "met": (h["fused"] or 0) >= 0.7}
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 30), indent=2))
