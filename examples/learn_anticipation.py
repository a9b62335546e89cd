"""Learn when to anticipate: train a tabular agent on cellbrain/FlagAssembly-v0, save it, and
run it in the cell as a policy beside the probability table.

    python examples/learn_anticipation.py [EPISODES]
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path
from typing import Any

import gymnasium

import cellbrain
import cellbrain.gym
from cellbrain.assets import default_flags_path
from cellbrain.sim import SimConfig, Simulation


def main(episodes: int = 40, seeds: range = range(1000, 1005)) -> dict[str, Any]:
    env = gymnasium.make("cellbrain/FlagAssembly-v0")
    agent = cellbrain.gym.train_tabular(env.unwrapped, episodes, seed=7)
    env.close()
    out: dict[str, Any] = {"states_learned": len(agent.cost)}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "agent.json"
        agent.save(path)
        flags = cellbrain.load_flags(default_flags_path())
        for policy in ("probability", f"gym:{path}"):
            with Simulation(SimConfig(flags=flags, policy=policy, physics="kinematic")) as sim:
                runs = [sim.run_episode(0, seed) for seed in seeds]
            name = "agent" if policy.startswith("gym:") else policy
            out[name] = {
                "completed": sum(r["completed"] for r in runs),
                "mean_makespan_s": round(statistics.fmean(r["makespan_s"] for r in runs), 2),
                "mean_wrong_fetches": statistics.fmean(r["wrong_fetches"] for r in runs),
            }
            print(f"{name:12s} {out[name]}")
    return out


if __name__ == "__main__":
    import argparse

    from cellbrain.arguments import whole_number

    ap = argparse.ArgumentParser(description="Learn an operator's flags, then anticipate them.")
    ap.add_argument("episodes", nargs="?", type=whole_number(1, most=10_000), default=40, help="default 40")
    main(ap.parse_args().episodes)
