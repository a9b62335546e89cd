"""Hot reload of the packaged rules into a running cell, against the 10 Hz tick period and
against building the cell's engine from scratch.

A cell with the packaged flags and rules runs a few ticks (fake arm, scripted operator); then
the rules file is "edited" (rewritten) and ``HotReload.apply`` loads, validates, builds and
swaps it in, ``REPEATS`` times. Prints one JSON document: the reload's median, p95 and max
(ms), its p95 as a fraction of the 100 ms period (the target: at most 0.5, so a reload fits in
the slack of a 5 ms tick), and the ratio to a cold engine build of the same rules.
"""

from __future__ import annotations

import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.cell import Cell, ManualClock
from cellbrain.engine import Engine
from cellbrain.reload import Definition, HotReload, swap_into
from cellbrain.rules import load_rules
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace

REPEATS = 60
PERIOD_MS = 100.0


class Target:
    def __init__(self, cell: Cell) -> None:
        self.cell = cell

    def swap(self, new: Definition) -> None:
        def build() -> object:
            return cellbrain.make_policy("rules", flags=new.flags, rules=new.rules)

        swap_into(self.cell, new, old_flags=new.flags, policy_name="rules", build_policy=build)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def main() -> None:
    flags = cellbrain.load_flags(default_flags_path())
    folder = Path(tempfile.mkdtemp())
    path = folder / "rules.yaml"
    shutil.copy(default_rules_path(), path)
    rules = load_rules(path, flags=flags)
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, flags.flag("Peru"))
    policy = cellbrain.make_policy("rules", flags=flags, rules=rules)
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=operator, clock=ManualClock(), workspace=ws
    )
    operator.machine = cell.machine
    cell.setup()
    cell.run(30, 0.1, step=[arm])
    reload = HotReload(
        Target(cell),
        current=Definition(flags, rules),
        load=lambda plugins: Definition(flags, load_rules(path, flags=flags), tuple(plugins)),
    )
    text = path.read_text(encoding="utf-8")
    for i in range(REPEATS):
        path.write_text(text + f"\n# edit {i}\n", encoding="utf-8")
        assert reload.apply([str(path)]) is True, reload.stats.last_error
        cell.run(1, 0.1, step=[arm])
    times = reload.stats.ms[5:]  # the first few warm caches
    cold = []
    for _ in range(10):
        start = time.perf_counter()
        Engine(cellbrain.make_policy("rules", flags=flags, rules=load_rules(path, flags=flags))).setup()
        cold.append((time.perf_counter() - start) * 1000.0)
    shutil.rmtree(folder)
    p95 = percentile(times, 0.95)
    print(
        json.dumps(
            {
                "benchmark": "hot reload of the packaged rules into a running cell",
                "rules": len(rules.rules),
                "reloads": len(times),
                "reload_ms": {
                    "median": round(statistics.median(times), 3),
                    "p95": round(p95, 3),
                    "max": round(max(times), 3),
                },
                "period_ms": PERIOD_MS,
                "reload_p95_over_period": round(p95 / PERIOD_MS, 4),
                "cold_build_ms": round(statistics.median(cold), 3),
                "reload_over_cold_build": round(statistics.median(times) / statistics.median(cold), 3),
                "working_memory_facts_kept": len(cell.engine.working_memory()),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
