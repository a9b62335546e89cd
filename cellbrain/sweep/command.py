"""The ``cellbrain sweep`` and ``cellbrain report`` commands."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..arguments import MAX_TIME, SEED
from ..errors import CellbrainError
from ..files import check_output_dir, check_output_file

DEFAULT_STORE = "sweep_results.db"
PHYSICS_CHOICES = (
    "physics",
    "kinematic",
)  # cellbrain.sim.world.PHYSICS_MODES, without importing the simulator


def _listed(values: list[str] | None, default: str, option: str) -> list[str]:
    """Repeatable, comma-separated option values, in order, without repeats (at least one)."""
    out: list[str] = []
    for value in values or [default]:
        out += [v.strip() for v in value.split(",") if v.strip() and v.strip() not in out]
    if not out:
        given = ",".join(values or [])
        raise CellbrainError(f"{option} {given!r}: no name given; give at least one")
    return out


def _absolute(path: str) -> str:
    """Files are named absolutely in a run (Ray workers may start elsewhere)."""
    return (
        str(Path(path).expanduser().resolve())
        if path.endswith(".py") or "/" in path or Path(path).exists()
        else path
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import Grid, ResultStore, export_parquet, run_sweep
    from .runner import check_address, import_ray

    if args.export and not args.export.endswith(".parquet"):
        raise CellbrainError(f"--export {args.export}: expected a .parquet file")
    if args.export:
        check_output_file(args.export, "--export")
    if args.address and args.workers == 0:
        raise CellbrainError("--address runs on a Ray cluster; --workers 0 runs in this process: give one")
    grid = Grid(
        policies=_listed(args.policy, "rules", "--policies"),
        operators=_listed(args.operator, "default", "--operators"),
        flags=[_absolute(f) for f in args.flags] if args.flags else [""],
        perceptions=_listed(args.perception, "oracle", "--perceptions"),
        seeds=range(args.first_seed, args.first_seed + args.seeds),
        episodes=args.episodes,
        physics=args.physics,
        rules=_absolute(args.rules) if args.rules else "",
        max_time=args.max_time,
        noise=args.noise,
        realism=args.realism or "",
        plugins=[_absolute(p) for p in args.plugin or ()],
        faults=args.faults or "",
        layout=_absolute(args.layout) if args.layout else "",
    )
    grid.validate()
    if args.dry_run:
        return _dry_run(grid, args)
    if args.workers > 0:
        import_ray()
    if args.address:
        check_address(args.address)
    store = ResultStore(args.store)
    store.setup()
    try:
        from ..progress import Progress

        with Progress(None, "run", enabled=not args.json) as bar:
            failures = [0]

            def progress(total: int) -> Any:
                bar.total(total)

                def tick(run: Any, error: str) -> None:
                    failures[0] += bool(error)
                    bar.update(failed=failures[0])

                return tick

            result = run_sweep(grid, store, workers=args.workers, address=args.address, progress=progress)
        if args.export:
            export_parquet(store.rows(), Path(args.export))
    finally:
        store.close()
    if args.json:
        print(json.dumps(result.as_dict()))
    else:
        print(
            f"{result.ran} runs ran ({result.failed} failed), {result.skipped} already in {store.shown}; "
            f"{result.rows} rows there"
        )
    if result.failed:
        print(f"cellbrain: {result.failed} runs failed; their errors are in the store", file=sys.stderr)
    return 1 if result.failed else 0


def _dry_run(grid: Any, args: argparse.Namespace) -> int:
    """How many runs the grid has and how many of them the store already holds (writes nothing)."""
    from . import ResultStore

    keys = [r.key for r in grid.runs()]
    done = 0
    if "://" in args.store or Path(args.store).is_file():  # a file not yet there holds nothing
        store = ResultStore(args.store)
        try:
            if store.setup(create=False):
                done = len(store.finished(keys))
        finally:
            store.close()
    doc = {"runs": len(keys), "finished": done, "to_run": len(keys) - done}
    print(json.dumps(doc) if args.json else f"{doc['runs']} runs, {done} finished, {doc['to_run']} to run")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from . import read_results, write_report

    check_output_dir(args.out, "--out")
    written = write_report(read_results(args.results), Path(args.out))
    if args.json:
        print(json.dumps({"written": [str(p) for p in written]}))
    else:
        print("\n".join(str(p) for p in written))
    return 0


def add_parsers(sub: Any, whole_number: Callable[..., Callable[[str], int]]) -> None:
    """Add ``sweep`` and ``report`` to the ``cellbrain`` sub-commands (``whole_number`` is the
    CLI's argparse type for bounded whole numbers)."""
    positive_int = whole_number(1)
    s = sub.add_parser("sweep", help="run a grid of episodes on Ray, each result stored as it completes")
    s.add_argument(
        "--policies", "--policy", dest="policy", action="append", metavar="P[,P]", help="default rules"
    )
    s.add_argument(
        "--operators",
        "--operator",
        dest="operator",
        action="append",
        metavar="O[,O]",
        help="operator profiles (default default)",
    )
    s.add_argument(
        "--flags", action="append", metavar="FILE", help="flag files (repeatable; default packaged)"
    )
    s.add_argument(
        "--perceptions",
        "--perception",
        dest="perception",
        action="append",
        metavar="P[,P]",
        help="default oracle",
    )
    s.add_argument("--seeds", type=positive_int, default=10, metavar="N", help="seeds per cell (default 10)")
    s.add_argument("--first-seed", type=SEED, default=0, metavar="S")
    s.add_argument(
        "--episodes", type=positive_int, default=1, metavar="K", help="episodes per seed (default 1)"
    )
    s.add_argument(
        "--physics", choices=PHYSICS_CHOICES, default="physics", help="physics (default) or kinematic"
    )
    s.add_argument("--rules", metavar="R", help="rule file (default: packaged, or generated from --flags)")
    s.add_argument("--layout", metavar="FILE", help="cell layout file (default: the packaged sim/cell.yaml)")
    s.add_argument("--max-time", type=MAX_TIME, default=240.0, metavar="S")
    s.add_argument("--noise", action="store_true", help="hand detection dropouts")
    s.add_argument("--realism", metavar="OPTS", help="camera perception: lighting,noise,occlusion")
    s.add_argument(
        "--faults",
        metavar="SPEC",
        help="inject faults into every run (the syntax of simulate --faults; see docs/faults.md)",
    )
    s.add_argument(
        "--plugin",
        action="append",
        metavar="PATH.py|MODULE",
        help="load a plugin for every run of the grid (its machine, rules and perception apply to "
        "every policy; sweep twice to compare with and without it)",
    )
    s.add_argument(
        "--out",
        "--store",
        dest="store",
        default=DEFAULT_STORE,
        metavar="URL|FILE",
        help=f"the results database (default {DEFAULT_STORE})",
    )
    s.add_argument(
        "--workers",
        type=whole_number(0, "0 (this process) or more"),
        default=2,
        metavar="N",
        help="Ray workers (0: in this process)",
    )
    s.add_argument(
        "--address", metavar="HOST:PORT", help="an existing Ray cluster (default: start a local one)"
    )
    s.add_argument("--export", metavar="FILE.parquet", help="also write every row of the store to Parquet")
    s.add_argument("--json", action="store_true", help='print {"ran", "skipped", "failed", "rows"}')
    s.add_argument("--dry-run", action="store_true", help="count the runs and those already stored; run none")
    s.set_defaults(func=cmd_sweep)

    r = sub.add_parser("report", help="charts (PNG) and a Markdown table of a sweep's results")
    r.add_argument(
        "results", metavar="RESULTS", help="a results store (URL or SQLite file) or a .parquet export"
    )
    r.add_argument("--out", required=True, metavar="DIR")
    r.add_argument("--json", action="store_true", help="print the files written as JSON")
    r.set_defaults(func=cmd_report)
