"""Run several policies over the same seeds and compare their summaries."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from ..flags import FlagSet
from ..rules import RuleSet
from .config import SimConfig
from .episode import Simulation
from .summary import summarize

POLICIES = ("reactive", "probability", "rules", "oracle")


def compare_policies(
    flags: FlagSet,
    rules: RuleSet | None,
    seeds: Iterable[int],
    episodes: int = 1,
    policies: Sequence[str] = POLICIES,
    **config: Any,
) -> dict[str, dict[str, Any]]:
    """Summary per policy (same seeds, hence the same flags and operator draws for each).

    ``gap_closed`` is the fraction of the reactive -> oracle makespan gap a policy closes.
    """
    seeds = list(seeds)
    out: dict[str, dict[str, Any]] = {}
    for policy in policies:
        with Simulation(SimConfig(flags=flags, rules=rules, policy=policy, **config)) as sim:
            results = [sim.run_episode(i, seed) for seed in seeds for i in range(episodes)]
        out[policy] = summarize(results) | {"flags": [r["flag"] for r in results]}
    if "reactive" in out and "oracle" in out:
        slow, fast = out["reactive"]["mean_makespan_s"], out["oracle"]["mean_makespan_s"]
        for s in out.values():
            s["gap_closed"] = round((slow - s["mean_makespan_s"]) / (slow - fast), 3) if slow != fast else 0.0
    return out
