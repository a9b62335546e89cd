"""Compare every built-in policy over two operator profiles with a sweep, then report.

Usage: ``python examples/policy_sweep.py [--seeds N] [--workers W] [--out DIR]``. Runs the grid
in kinematic mode into ``DIR/sweep.db`` (rerunning skips what is stored), writes
``DIR/report/`` (``report.md`` and PNG charts) and prints the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cellbrain.sweep import Grid, ResultStore, run_sweep, write_report
from cellbrain.sweep.report import markdown, summarize

POLICIES = ("reactive", "probability", "rules", "learned", "expected", "oracle")


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--workers", type=int, default=0, help="0: this process; N: a local Ray cluster")
    parser.add_argument("--out", default="policy_sweep")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    grid = Grid(
        policies=POLICIES, operators=("default", "hasty"), seeds=range(args.seeds), physics="kinematic"
    )
    store = ResultStore(str(out / "sweep.db"))
    store.setup()
    try:
        result = run_sweep(grid, store, workers=args.workers)
        rows = store.rows()
    finally:
        store.close()
    print(f"{result.ran} runs ran, {result.skipped} were already stored")
    write_report(rows, out / "report")
    lines = summarize(rows)
    print(markdown(lines))
    return lines


if __name__ == "__main__":
    main()
