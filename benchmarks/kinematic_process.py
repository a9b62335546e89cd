"""Whole-process speed of kinematic episodes: ``cellbrain simulate --physics kinematic
--episodes 10 --json`` as a user runs it (interpreter start, imports, files, the episodes),
on each rule backend, in one run.

Usage: ``python benchmarks/kinematic_process.py [--episodes N] [--repeats R]``. Prints one JSON
document: per backend the best wall time of R runs, the simulated seconds (the episodes'
makespans) per wall second, and the process's fixed cost (a 0.1 s episode: start, imports, files,
the scene);
whether both backends' episode JSON is identical; and the clips/experta speed-up.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from typing import Any


def run(args: list[str], check: bool = True) -> tuple[float, str]:
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", *args], capture_output=True, text=True, check=check
    )
    return time.perf_counter() - t0, done.stdout


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    a = parser.parse_args(argv)
    short = ["simulate", "--physics", "kinematic", "--episodes", "1", "--max-time", "0.1", "--json"]
    startup = min(run(short, check=False)[0] for _ in range(a.repeats))
    doc: dict[str, Any] = {"episodes": a.episodes, "startup_s": round(startup, 3), "backends": {}}
    outputs = {}
    for backend in ("experta", "clips"):
        cmd = [
            "simulate",
            "--physics",
            "kinematic",
            "--episodes",
            str(a.episodes),
            "--json",
            "--engine",
            backend,
        ]
        runs = [run(cmd) for _ in range(a.repeats)]
        wall = min(w for w, _ in runs)
        episodes = json.loads(runs[0][1])["episodes"]
        outputs[backend] = episodes
        simulated = sum(e["makespan_s"] for e in episodes)
        doc["backends"][backend] = {
            "wall_s": round(wall, 3),
            "simulated_s": round(simulated, 1),
            "real_time_factor": round(simulated / wall, 1),
            "real_time_factor_after_startup": round(simulated / max(wall - startup, 1e-9), 1),
        }
    b = doc["backends"]
    doc["identical_episodes"] = outputs["clips"] == outputs["experta"]
    doc["clips_speedup"] = round(b["experta"]["wall_s"] / b["clips"]["wall_s"], 2)
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
