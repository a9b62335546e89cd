"""Learning anticipation on cellbrain/FlagAssembly-v0: a tabular agent against the built-in
policies, on held-out seeds of the same kinematic cell.

Usage: ``python benchmarks/learn.py [--episodes N] [--eval-seeds N]``. Trains two agents with
``cellbrain.gym.train_tabular`` (every-visit Monte Carlo, ε-greedy; training seeds drawn from
``--seed``): one choosing among wait and fetch, one also among the prepare actions (wait with
the arm above a colour's slots). Then runs every policy — the agents as ``--policy gym:FILE``,
``bayes`` with its costs measured first on seeds 0-9 — on the same held-out episode seeds
(from 100000, never used in training or in measuring costs) with ``Simulation``. Prints one
JSON document: per policy the mean makespan, wrong fetches and requests with 95 % intervals
(t distribution), the gap to the oracle closed relative to reactive, the training wall time,
and a random agent's speed in simulated seconds per wall second (the same run).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.gym import FlagAssemblyEnv, train_tabular
from cellbrain.gym.agent import legal_actions
from cellbrain.sim import SimConfig, Simulation
from cellbrain.sim.cost_calibration import measured_costs

POLICIES = ("reactive", "probability", "expected", "bayes", "oracle")
EVAL_FROM = 100_000
T95 = {
    n: t
    for n, t in (
        (5, 2.776),
        (10, 2.262),
        (15, 2.145),
        (20, 2.093),
        (30, 2.045),
        (40, 2.023),
        (50, 2.010),
        (100, 1.984),
    )
}


def interval(xs: list[float]) -> dict[str, float]:
    """Mean and the half-width of its 95 % interval (t distribution)."""
    n = len(xs)
    t = next((T95[k] for k in sorted(T95) if k >= n), 1.96)
    half = t * statistics.stdev(xs) / n**0.5 if n > 1 else float("nan")
    return {"mean": round(statistics.fmean(xs), 3), "ci95": round(half, 3)}


def random_speed(env: FlagAssemblyEnv, episodes: int, seed: int) -> float:
    """Simulated seconds per wall second of a random agent (legal actions, uniformly)."""
    rng = np.random.default_rng(seed)
    simulated, t0 = 0.0, time.perf_counter()
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(int(rng.choice(legal_actions(obs))))
            simulated -= reward
            done = terminated or truncated
    return simulated / (time.perf_counter() - t0)


def evaluate(policy: str, seeds: range, flags: Any, rules: Any, store: str) -> list[dict[str, Any]]:
    """The policy's episodes on ``seeds`` (``expected`` counts flags into ``store``, fresh)."""
    config = SimConfig(flags=flags, rules=rules, policy=policy, physics="kinematic", store=store)
    if policy == "bayes":
        config = dataclasses.replace(config, costs=measured_costs(config))
    with Simulation(config) as sim:
        return [sim.run_episode(0, s) for s in seeds]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=600, help="training episodes (default 600)")
    parser.add_argument(
        "--eval-seeds", type=int, default=30, help="held-out episodes per policy (default 30)"
    )
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    env = FlagAssemblyEnv(flags)
    agents, train_s = {}, {}
    for name, prepare in (("tabular agent", False), ("tabular agent, prepare", True)):
        t0 = time.perf_counter()
        agents[name] = train_tabular(env, args.episodes, seed=args.seed, prepare=prepare)
        train_s[name] = round(time.perf_counter() - t0, 1)
    speed = random_speed(env, 5, seed=args.seed)
    env.close()
    seeds = range(EVAL_FROM, EVAL_FROM + args.eval_seeds)
    results: dict[str, list[dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for i, (name, agent) in enumerate(agents.items()):
            files[name] = Path(tmp) / f"agent_{i}.json"
            agent.save(files[name])
        runs = [(name, name) for name in POLICIES] + [(name, f"gym:{path}") for name, path in files.items()]
        for label, name in runs:
            store = f"sqlite:///{tmp}/{label.replace(' ', '_').replace(',', '')}.db"
            results[label] = evaluate(name, seeds, flags, rules, store)
    mean = {k: statistics.fmean(e["makespan_s"] for e in v) for k, v in results.items()}
    gap = mean["reactive"] - mean["oracle"]
    doc: dict[str, Any] = {
        "training": {
            "episodes": args.episodes,
            "wall_s": train_s,
            "states": {name: len(agent.cost) for name, agent in agents.items()},
            "seed": args.seed,
        },
        "random_agent_sim_s_per_wall_s": round(speed, 1),
        "held_out_seeds": [seeds.start, seeds.stop - 1],
        "policies": {},
    }
    for name, episodes in results.items():
        doc["policies"][name] = {
            "completed": sum(e["completed"] for e in episodes),
            "makespan_s": interval([e["makespan_s"] for e in episodes]),
            "wrong_fetches": interval([float(e["wrong_fetches"]) for e in episodes]),
            "requests": interval([float(e["explicit_requests"]) for e in episodes]),
            "gap_closed": round((mean["reactive"] - mean[name]) / gap, 3) if gap > 0 else None,
        }
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
