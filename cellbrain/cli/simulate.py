"""`cellbrain simulate`: flag-assembly episodes in the pybullet cell, a table or one JSON document."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..arguments import MAX_TIME
from ..errors import CellbrainError
from ..files import check_output_dir
from .cell_options import add_cell_options, load_plugins, sim_config
from .parsing import EXIT_BAD_INPUT, EXIT_INCOMPLETE, positive_int

TABLE = (
    ("ep", "episode", "{:>3}"),
    ("flag", "flag", "{:<22}"),
    ("done", "completed", "{!s:<5}"),
    ("time s", "makespan_s", "{:>7.1f}"),
    ("asks", "explicit_requests", "{:>4}"),
    ("wrong", "wrong_fetches", "{:>5}"),
    ("side", "side_switches", "{:>4}"),
    ("stops", "safety_stops", "{:>5}"),
    ("h idle", "human_idle", "{:>6.2f}"),
    ("r idle", "robot_idle", "{:>6.2f}"),
    ("conc", "concurrent_activity", "{:>5.2f}"),
    ("delay", "functional_delay", "{:>5.2f}"),
)


def table(doc: dict[str, Any]) -> str:
    head = "  ".join(f"{h:<{len(fmt.format(0) if 'f' in fmt else fmt.format('x'))}}" for h, _, fmt in TABLE)
    lines = [head]
    for ep in doc["episodes"]:
        lines.append("  ".join(fmt.format(ep[key]) for _, key, fmt in TABLE))
    summary = doc["summary"]
    lines.append(
        "mean: {mean_makespan_s:.1f} s per flag, {mean_explicit_requests:.2f} requests, "
        "{mean_wrong_fetches:.2f} wrong fetches, completed {completed:.0%}; "
        "{requests_unanswered} requests unanswered, {separation_violations} separation "
        "violations".format(**summary)
    )
    return "\n".join(lines)


def cmd_simulate(args: argparse.Namespace) -> int:
    args.perception = args.perception or "oracle"
    plugins = load_plugins(args)
    if args.record and args.trace:
        raise CellbrainError("give --record DIR (with video) or --trace DIR (without), not both")
    if (args.rerun or args.timeline != "jsonl") and not (args.record or args.trace):
        raise CellbrainError("--rerun and --timeline apply to --record DIR or --trace DIR")
    args.video = not args.trace
    if args.frames and not (args.record or args.trace):
        raise CellbrainError("--frames applies to --record DIR or --trace DIR")
    if args.frames and args.perception != "camera":
        raise CellbrainError("--frames records camera frames: it needs --perception camera")
    args.record = args.record or args.trace
    if args.record:
        check_output_dir(args.record, "--trace" if args.trace else "--record")
    config = sim_config(args, plugins)
    if config.faults is not None and config.faults.hang_at is not None:
        raise CellbrainError(
            "--faults hang:perception@T needs cellbrain run (its watchdog); simulate would wait for ever"
        )
    from ..progress import Progress
    from ..sim import Simulation, summarize

    results = []
    interrupted: CellbrainError | None = None
    progress = Progress(args.episodes, "episode", enabled=not args.json)
    sim = Simulation(config)
    recorder = None
    reload = None
    if args.watch:
        from .run import hot_reload, watched_files

        watched_files(args)  # a missing file is bad input before anything starts
    try:
        sim.setup()
        if args.watch:
            reload = hot_reload(args, sim, config)
            reload.watcher.start()
            reload.watcher.ready.wait(2.0)

            def apply_pending(ep: Any, record: Any) -> None:
                changed = reload.pending()
                if changed:
                    reload.apply(changed)

            sim.on_tick.append(apply_pending)
        if args.record:
            from ..sim.record import Recorder

            recorder = Recorder(
                sim,
                Path(args.record),
                rerun=args.rerun,
                timeline=args.timeline,
                video=args.video,
                frames=args.frames,
            )
        for i in range(args.episodes):
            try:
                results.append(sim.run_episode(i, args.seed, args.target))
            except CellbrainError as exc:  # e.g. the store cannot take a count: keep what finished
                if not results:
                    raise
                interrupted = exc
                break
            progress.update()
    finally:
        if reload is not None:
            reload.watcher.close()
        if recorder is not None:
            recorder.close()
        sim.close()
        progress.close()
    doc: dict[str, Any] = {"episodes": results, "summary": summarize(results)}
    if reload is not None:
        doc["summary"]["reloads"] = reload.stats.report()
    if sim.learned_from is not None:
        doc["summary"]["learned_from"] = sim.learned_from
    if args.json:
        print(json.dumps(doc, indent=2, sort_keys=False))
    else:
        print(table(doc))
    if interrupted is not None:
        print(
            f"cellbrain: error: {interrupted}; the {len(results)} finished episodes are above",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    failed = [e for e in results if not e["completed"]]
    for e in failed:
        print(f"cellbrain: episode {e['episode']} did not complete: {e['failure']}", file=sys.stderr)
    violations = sum(e["separation_violations"] for e in results)
    if violations:
        print(
            f"cellbrain: {violations} separation violations (ticks the tool moved inside the "
            "protective separation of the true hand)",
            file=sys.stderr,
        )
    return EXIT_INCOMPLETE if failed or violations else 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    p = sub.add_parser("simulate", help="run flag-assembly episodes in the pybullet cell")
    add_cell_options(p)
    p.add_argument("--episodes", type=positive_int, default=1, metavar="N")
    p.add_argument(
        "--max-time", type=MAX_TIME, default=240.0, metavar="S", help="give up after S simulated seconds"
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument(
        "--record",
        metavar="DIR",
        help="per episode: a video, a JSONL command trace, a per-tick timeline and its Gantt chart",
    )
    p.add_argument(
        "--frames",
        action="store_true",
        help="with --record/--trace and --perception camera: also the camera frames per episode "
        "(episode_NNN_frames/: PNG colour and 16-bit depth, cameras.yaml, what perception saw), "
        "to replay with `cellbrain perception run --source DIR`",
    )
    p.add_argument(
        "--trace",
        metavar="DIR",
        help="per episode: the JSONL command trace, the per-tick timeline and its Gantt chart, no video",
    )
    p.add_argument("--rerun", action="store_true", help="with --record: also a Rerun recording (.rrd)")
    p.add_argument(
        "--timeline", choices=("jsonl", "parquet"), default="jsonl", help="with --record: timeline format"
    )
    p.set_defaults(func=cmd_simulate)
