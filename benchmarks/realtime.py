"""The rehearsal against the wall clock: tick work and period jitter against the 100 ms period.

Runs ``cellbrain run --arm sim --duration 10 --json`` (physics mode) in a subprocess and prints
one JSON document: the ticks and overruns, the tick work's median and p99 as fractions of the
period (how much of each period the cell uses), and the period's median and p99 jitter (ms).
"""

from __future__ import annotations

import json
import subprocess
import sys

DURATION = 10.0
RATE = 10.0


def main() -> None:
    argv = ["run", "--arm", "sim", "--duration", str(DURATION), "--rate", str(RATE), "--json"]
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", *argv], capture_output=True, text=True, check=True
    )
    doc = json.loads(proc.stdout)
    period_ms = 1000.0 / RATE
    print(
        json.dumps(
            {
                "benchmark": "cellbrain run --arm sim, 10 s at 10 Hz (physics mode)",
                "ticks": doc["ticks"],
                "expected_ticks": round(DURATION * RATE),
                "overruns": doc["overruns"],
                "loop_s": doc["wall_s"],
                "tick_work_ms": doc["tick_ms"],
                "tick_work_median_over_period": round(doc["tick_ms"]["median"] / period_ms, 4),
                "tick_work_p99_over_period": round(doc["tick_ms"]["p99"] / period_ms, 4),
                "period_ms": doc["period_ms"],
                "jitter_ms": doc["jitter_ms"],
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
