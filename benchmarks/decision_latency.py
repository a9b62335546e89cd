"""Tick latency of the knowledge engine, on each backend (clips, experta): default rules vs 10x
and 100x larger rule sets, against the probability policy's pure-Python lookup, over the same
recorded tick stream.

The stream is recorded from scripted flag-assembly episodes (fake arm, scripted operator),
so ticks where nothing changed (the common case while the arm moves) are included; the
figures for ticks whose working memory changed, which run the Rete network, are given too.
Prints one JSON document.
"""

from __future__ import annotations

import copy
import json
import random
import statistics
import time
from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.cell import Cell, ManualClock
from cellbrain.engine import Engine, RobotSnapshot
from cellbrain.memory import TaskMemory
from cellbrain.observations import Observation
from cellbrain.rules import RuleSet, RuleSpec, When
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace

SEED = 7
FLAGS_RUN = ("Peru", "France", "Guinea", "Mongolia", "Ireland", "Romania")


def record_stream(
    flags: cellbrain.FlagSet, rules: RuleSet
) -> list[tuple[Observation, TaskMemory, RobotSnapshot]]:
    """Snapshots (observation, memory, robot) of every tick of a few rule-policy episodes."""
    stream = []
    for name in FLAGS_RUN:
        ws = Workspace.grid(flags)
        arm = FakeArm(ws)
        op = ScriptedOperator(arm, ws, flags.flag(name))
        cell = Cell.build(
            flags=flags,
            policy=cellbrain.make_policy("rules", flags=flags, rules=rules),
            arm=arm,
            perception=op,
            clock=ManualClock(),
            workspace=ws,
        )
        op.machine = cell.machine
        while not op.done:
            robot = cell.machine.snapshot()
            memory = copy.deepcopy(cell.memory)
            record = cell.tick()
            stream.append((record.observation, memory, robot))
            arm.advance(0.1)
            cell.clock.advance(0.1)  # type: ignore[attr-defined]
    return stream


def padded(rules: RuleSet, flags: cellbrain.FlagSet, factor: int) -> RuleSet:
    """The rules plus (factor - 1) x as many plausible rules over the same colours."""
    rng = random.Random(SEED)
    colors = list(flags.colors)
    extra = []
    for i in range((factor - 1) * len(rules)):
        delivered = tuple(rng.choice(colors) for _ in range(rng.randint(1, 3)))
        rejected = tuple(sorted(set(rng.sample(colors, rng.randint(0, 3)))))
        fetch = rng.choice([c for c in colors if c not in rejected])
        extra.append(
            RuleSpec(
                f"pad-{i}",
                When(delivered=delivered, rejected=rejected),
                fetch,
                salience=rng.randint(-5, -1),
            )
        )
    return RuleSet(rules.rules + tuple(extra))


def percentiles(samples: list[float]) -> dict[str, float]:
    ms = sorted(s * 1000 for s in samples)
    return {
        "median_ms": round(statistics.median(ms), 4),
        "p99_ms": round(ms[int(0.99 * (len(ms) - 1))], 4),
        "mean_ms": round(statistics.fmean(ms), 4),
    }


def time_engine(
    policy: cellbrain.Policy, stream: list[Any], skip: bool = True, backend: str = "clips"
) -> dict[str, Any]:
    engine = Engine(policy, skip_unchanged=skip, backend=backend)
    engine.setup()
    all_t, changed_t = [], []
    for obs, memory, robot in stream:
        skipped = engine.skipped
        t0 = time.perf_counter()
        engine.tick(obs, memory, robot)
        dt = time.perf_counter() - t0
        all_t.append(dt)
        if engine.skipped == skipped:
            changed_t.append(dt)
    return {
        "all_ticks": percentiles(all_t),
        "changed_ticks": percentiles(changed_t),
        "changed_fraction": round(len(changed_t) / len(all_t), 3),
    }


def time_lookup(policy: cellbrain.Policy, stream: list[Any]) -> dict[str, float]:
    samples = []
    for obs, memory, _ in stream:
        t0 = time.perf_counter()
        policy.candidates(delivered=tuple(memory.delivered), rejected=tuple(memory.rejected), stock=obs.stock)
        samples.append(time.perf_counter() - t0)
    return percentiles(samples)


def main() -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    stream = record_stream(flags, rules)
    lookup = time_lookup(cellbrain.make_policy("probability", flags=flags), stream)
    result: dict[str, Any] = {"ticks": len(stream), "probability_lookup": lookup, "engine": {}}
    for backend in ("clips", "experta"):
        runs: dict[str, Any] = {}
        for factor in (1, 10, 100):
            rs = padded(rules, flags, factor)
            policy = cellbrain.make_policy("rules", flags=flags, rules=rs)
            t = time_engine(policy, stream, backend=backend)
            t["rules"] = len(rs)
            t["ratio_vs_lookup_median"] = round(t["all_ticks"]["median_ms"] / lookup["median_ms"], 1)
            t["ratio_vs_lookup_changed_median"] = round(
                t["changed_ticks"]["median_ms"] / lookup["median_ms"], 1
            )
            t["changed_p99_over_median"] = round(
                t["changed_ticks"]["p99_ms"] / t["changed_ticks"]["median_ms"], 1
            )
            runs[f"rules_x{factor}"] = t
        runs["probability_policy"] = time_engine(
            cellbrain.make_policy("probability", flags=flags), stream, backend=backend
        )
        result["engine"][backend] = runs
    clips, experta = result["engine"]["clips"], result["engine"]["experta"]
    result["clips_speedup_changed_median"] = {
        k: round(experta[k]["changed_ticks"]["median_ms"] / clips[k]["changed_ticks"]["median_ms"], 1)
        for k in clips
    }
    # The skip of unchanged ticks (valid because no default rule reads Tick values):
    no_skip = time_engine(cellbrain.make_policy("rules", flags=flags, rules=rules), stream, skip=False)
    with_skip = clips["rules_x1"]
    result["skip_unchanged"] = {
        "mean_ms_with_skip": with_skip["all_ticks"]["mean_ms"],
        "mean_ms_without_skip": no_skip["all_ticks"]["mean_ms"],
        "speedup": round(no_skip["all_ticks"]["mean_ms"] / with_skip["all_ticks"]["mean_ms"], 2),
        "skipped_fraction": round(1 - with_skip["changed_fraction"], 3),
    }
    result["targets"] = {"changed_median_vs_lookup_max": 35, "p99_over_median_3000_rules_max": 10}
    result["meets_targets"] = (
        clips["rules_x1"]["ratio_vs_lookup_changed_median"] <= 35
        and clips["rules_x100"]["changed_p99_over_median"] <= 10
    )
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
