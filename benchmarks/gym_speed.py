"""How fast a random agent runs on ``cellbrain/FlagAssembly-v0``: one environment against
Gymnasium's asynchronous vector environment of ``--copies`` (one process each), in one run.

Usage: ``python benchmarks/gym_speed.py [--episodes N] [--copies K] [--seed S]``. Each side
plays at least N whole episodes with uniformly random actions (seeded); the clock runs from
the first ``reset`` to the end of the N-th episode, so starting the processes is not counted.
Prints one JSON document: per side the episodes, simulated seconds, wall seconds and simulated
seconds per wall second, and the vector environment's speed-up over one environment.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium
import numpy as np

import cellbrain.gym  # noqa: F401 - registers cellbrain/FlagAssembly-v0

ENV_ID = "cellbrain/FlagAssembly-v0"


def one_environment(episodes: int, seed: int) -> dict[str, Any]:
    env = gymnasium.make(ENV_ID)
    rng = np.random.default_rng(seed)
    simulated, t0 = 0.0, time.perf_counter()
    try:
        for e in range(episodes):
            env.reset(seed=seed + e)
            done = False
            while not done:
                _, reward, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
                simulated -= float(reward)
                done = terminated or truncated
        wall = time.perf_counter() - t0
    finally:
        env.close()
    return summary(episodes, simulated, wall)


def vector_environment(episodes: int, copies: int, seed: int) -> dict[str, Any]:
    envs = gymnasium.make_vec(ENV_ID, num_envs=copies, vectorization_mode="async")
    rng = np.random.default_rng(seed)
    try:
        envs.reset(seed=seed)
        simulated, finished, t0 = 0.0, 0, time.perf_counter()
        while finished < episodes:
            actions = rng.integers(envs.single_action_space.n, size=copies)
            _, reward, terminated, truncated, _ = envs.step(actions)
            simulated -= float(np.sum(reward))
            finished += int(np.sum(terminated | truncated))
        wall = time.perf_counter() - t0
    finally:
        envs.close()
    return summary(finished, simulated, wall) | {"copies": copies}


def summary(episodes: int, simulated: float, wall: float) -> dict[str, Any]:
    return {
        "episodes": episodes,
        "simulated_s": round(simulated, 1),
        "wall_s": round(wall, 2),
        "simulated_s_per_wall_s": round(simulated / wall, 1),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--copies", type=int, default=2)
    parser.add_argument("--seed", type=int, default=5)
    a = parser.parse_args(argv)
    one = one_environment(a.episodes, a.seed)
    vector = vector_environment(a.episodes, a.copies, a.seed)
    doc = {
        "one_environment": one,
        "vector_environment": vector,
        "speed_up": round(vector["simulated_s_per_wall_s"] / one["simulated_s_per_wall_s"], 2),
    }
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
