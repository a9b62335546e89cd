"""Real-time factor of headless episodes (oracle perception): simulated seconds / wall seconds.

Also splits the wall time into physics stepping and everything else (engine, state machine,
operator, perception) over the same episodes. Prints one JSON document.
"""

from __future__ import annotations

import json
import time
from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim import SimConfig, Simulation

EPISODES = 6
SEED = 3


def main() -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    out: dict[str, Any] = {"episodes": EPISODES, "policies": {}}
    for policy in ("rules", "oracle"):
        with Simulation(SimConfig(flags=flags, rules=rules, policy=policy)) as sim:
            physics = [0.0]
            step = sim.world.step

            def timed_step(step: Any = step, physics: list[float] = physics) -> None:
                t0 = time.perf_counter()
                step()
                physics[0] += time.perf_counter() - t0

            sim.world.step = timed_step  # type: ignore[method-assign]
            sim_seconds = 0.0
            t0 = time.perf_counter()
            for i in range(EPISODES):
                m = sim.run_episode(i, SEED)
                sim_seconds += sim.world.t
                assert m["completed"], m
            wall = time.perf_counter() - t0
        out["policies"][policy] = {
            "simulated_s": round(sim_seconds, 1),
            "wall_s": round(wall, 2),
            "real_time_factor": round(sim_seconds / wall, 1),
            "physics_fraction_of_wall": round(physics[0] / wall, 3),
            "physics_steps_per_wall_s": round(sim_seconds * 240 / physics[0]),
        }
    out["target_real_time_factor"] = 20
    out["meets_target"] = all(p["real_time_factor"] >= 20 for p in out["policies"].values())
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
