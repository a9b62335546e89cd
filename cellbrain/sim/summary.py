"""Running episodes and summarizing them (the JSON of ``cellbrain simulate``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..logs import get_logger
from .config import SimConfig
from .episode import Simulation

log = get_logger("cellbrain.sim")


def summarize(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over episodes (completed fraction, makespan, requests, fluency)."""
    if not episodes:
        return {"episodes": 0}
    keys = (
        "makespan_s",
        "explicit_requests",
        "wrong_fetches",
        "aborts",
        "side_switches",
        "safety_stops",
        "human_idle",
        "robot_idle",
        "concurrent_activity",
        "functional_delay",
    )
    out: dict[str, Any] = {
        "episodes": len(episodes),
        "completed": round(sum(e["completed"] for e in episodes) / len(episodes), 4),
    }
    for k in keys:
        out[f"mean_{k}"] = round(float(np.mean([e[k] for e in episodes])), 4)
    stripes = sum(len(e["built"]) for e in episodes) or 1
    out["explicit_requests_per_stripe"] = round(sum(e["explicit_requests"] for e in episodes) / stripes, 4)
    out["requests_unanswered"] = sum(e["requests_unanswered"] for e in episodes)
    out["max_request_wait_s"] = max(e["max_request_wait_s"] for e in episodes)
    out["separation_violations"] = sum(e["separation_violations"] for e in episodes)
    margins = [e["min_separation_margin_m"] for e in episodes if e["min_separation_margin_m"] is not None]
    out["min_separation_margin_m"] = min(margins) if margins else None
    out["stop_latency_s"] = max(e["stop_latency_s"] for e in episodes)
    failures: dict[str, int] = {}
    for e in episodes:
        if e["failure"]:
            failures[e["failure"]] = failures.get(e["failure"], 0) + 1
    out["failures"] = dict(sorted(failures.items()))
    reports = [e["perception"] for e in episodes if "perception" in e]
    if reports:
        out["perception"] = {k: round(float(np.mean([r[k] for r in reports])), 4) for k in reports[0]}
    return out


def run(
    config: SimConfig,
    episodes: int,
    seed: int,
    target: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes; the JSON document of ``cellbrain simulate --json``."""
    results = []
    with Simulation(config) as sim:
        for i in range(episodes):
            m = sim.run_episode(i, seed, target)
            results.append(m)
            log.info("episode", **{k: v for k, v in m.items() if k not in ("built", "decisions")})
            if progress is not None:
                progress(m)
    return {"episodes": results, "summary": summarize(results)}


__all__ = ["run", "summarize"]
