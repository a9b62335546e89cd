"""``cellbrain run``: the cell against the wall clock, on the simulated arm or a UR robot."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from ..arguments import bounded_float
from ..errors import CellbrainError

PHYSICS_RATE = 240  # Hz, the simulator's (cellbrain.sim.world.PHYSICS_HZ; checked by a test)


RATE = bounded_float(0.0, 1000.0, "a rate in Hz")
DURATION = bounded_float(0.0, 7 * 24 * 3600.0, "seconds")
TIMEOUT = bounded_float(0.0, 60.0, "seconds")


def add_parser(sub: Any, add_cell_options: Callable[[argparse.ArgumentParser], None]) -> None:
    """Add ``run`` with ``simulate``'s cell options."""
    p = sub.add_parser(
        "run",
        help="run the cell against the wall clock: the simulated arm (a rehearsal) or a UR robot",
        description=(
            "Tick the cell at --rate Hz on a monotonic clock until --duration or Ctrl-C. --arm sim "
            "steps the pybullet UR10e and the simulated operator in real time; --arm ur drives a "
            "UR controller through ur_rtde (pip install 'cellbrain[ur]'). Exit 0 when the duration "
            "ended, 1 on a fault, 2 for bad input (an unreachable robot too), 130/143 on SIGINT/SIGTERM."
        ),
    )
    add_cell_options(p)
    p.add_argument("--arm", choices=("sim", "ur"), default="sim", help="sim (default: the rehearsal) or ur")
    p.add_argument("--host", metavar="H", help="--arm ur: the controller's address")
    p.add_argument("--rate", type=RATE, default=10.0, metavar="HZ", help="ticks per second (default 10)")
    p.add_argument("--duration", type=DURATION, metavar="S", help="stop after S seconds (default: at Ctrl-C)")
    p.add_argument(
        "--perception-timeout",
        type=TIMEOUT,
        default=0.5,
        metavar="S",
        help="a hand seen longer ago than S s, or perception late, is unknown (default 0.5)",
    )
    p.add_argument(
        "--source",
        metavar="SOURCE",
        help="--arm ur --perception camera: the camera (opencv:N, realsense or a video file)",
    )
    p.add_argument(
        "--camera",
        metavar="FILE",
        help="with --source: the camera's intrinsics and pose (default: the layout's)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")
    p.set_defaults(func=cmd_run)


def safety_for_rate(safety: Any, rate: float) -> Any:
    """The layout's safety terms for ticks every ``1/rate`` s: the monitor samples once a tick,
    so neither its lookahead nor the reaction time may be shorter than the period."""
    import dataclasses

    period = 1.0 / rate
    if safety.lookahead >= period and safety.reaction_time >= period:
        return safety
    return dataclasses.replace(
        safety, lookahead=max(safety.lookahead, period), reaction_time=max(safety.reaction_time, period)
    )


def plugin_files(args: argparse.Namespace) -> list[str]:
    """The ``--plugin`` files (module names are not watched: their source is not ours to edit)."""
    return [p for p in args.plugin or () if p.endswith(".py")]


def watched_files(args: argparse.Namespace) -> list[str]:
    """The flag, rule and plugin files ``--watch`` watches (``CellbrainError`` if one is missing)."""
    from ..assets import default_flags_path, default_rules_path

    files = [str(args.flags or default_flags_path())]
    if args.rules or not args.flags:
        files.append(str(args.rules or default_rules_path()))
    files += plugin_files(args)
    for path in files:
        if not Path(path).is_file():
            raise CellbrainError(f"--watch: {path}: no such file")
    return files


def hot_reload(args: argparse.Namespace, driver: Any, config: Any) -> Any:
    """The ``--watch`` reloader of the files ``args`` name, into ``driver`` (a ``ReloadTarget``)."""
    from ..flags import load_flags
    from ..reload import Definition, FileWatcher, HotReload
    from ..sim.config import simulation_rules

    files = watched_files(args)
    flags_file = files[0]

    def load(plugins: Any) -> Definition:
        flags = load_flags(flags_file)
        rules = simulation_rules(flags, flags_file=args.flags, rules_file=args.rules, policy=args.policy)
        return Definition(flags, rules, tuple(plugins))

    def report(applied: bool, message: str) -> None:
        if applied:
            print(f"cellbrain: reload {message}", file=sys.stderr, flush=True)  # "applied: FILES in MS ms"
        else:
            line = f"cellbrain: reload rejected: {message}; the cell goes on as it was"
            print(line, file=sys.stderr, flush=True)

    return HotReload(
        driver,
        current=Definition(config.flags, config.rules, tuple(config.plugins)),
        load=load,
        plugin_files=plugin_files(args),
        watcher=FileWatcher(files),
        on_result=report,
    )


def _live(args: argparse.Namespace, config: Any, budget: float) -> Any:
    """The cell around a UR controller (connects: UnreachableRobotError if nothing answers)."""
    import numpy as np

    from ..cell import Cell
    from ..counts import MEMORY_STORE, FlagCounts
    from ..engine import Engine
    from ..live import LiveCell, NoPerception, WallClock
    from ..plugins import activate
    from ..policies import make_policy
    from ..safety import SeparationMonitor
    from ..sim.config import LEARNING_POLICIES
    from ..ur import URArm

    activate(config.plugins)
    factories = config.perception_factories()
    clock = WallClock()
    if config.perception == "none":
        perception: Any = NoPerception()
    elif config.perception == "camera":
        from ..vision.perception import CameraPerception
        from .perception import camera_source

        perception = CameraPerception(
            config.layout, config.flags, camera_source(args, config.layout, clock.now)
        )
    elif config.perception in factories:
        perception = factories[config.perception](
            world=None, operator=None, oracle=None, rng=np.random.default_rng(args.seed)
        )
    else:
        from ..errors import UnknownNameError

        raise UnknownNameError("perception for --arm ur", config.perception, ("none", *factories))
    options: dict[str, Any] = {"costs": config.costs} if config.costs is not None else {}
    if config.policy == "oracle":
        options["target"] = args.target  # told, as a lab tells its operator which flag to build
    if config.anticipate_first:
        options["anticipate_first"] = True
    counts = None
    if config.policy in LEARNING_POLICIES:  # they read, and add to, the flags built so far
        counts = FlagCounts(config.store or MEMORY_STORE)
        counts.setup()  # an unreachable store is bad input before the robot is connected
        options |= {
            "store": counts,
            "operator_id": config.operator_id,
            "prior_strength": config.prior_strength,
        }
    arm = URArm(args.host)
    try:
        arm.setup()
    except BaseException:
        if counts is not None:
            counts.close()
        raise
    policy = make_policy(config.policy, flags=config.flags, rules=config.rules, **options)
    cell = Cell(
        engine=Engine(policy, extra_rules=config.extra_rules(), backend=config.engine),
        machine=config.machine(arm, config.layout.workspace(config.flags)),
        perception=perception,
        clock=clock,
        monitor=SeparationMonitor(config.layout.safety),
    )
    return LiveCell(
        cell,
        flags=config.flags,
        policy=config.policy,
        policy_options=options,
        budget=budget,
        timeout=args.perception_timeout,
        on_close=arm.close if counts is None else partial(_close_both, arm, counts),
    )


def _close_both(arm: Any, counts: Any) -> None:
    """Disconnect the robot, then the flag-count store."""
    try:
        arm.close()
    finally:
        counts.close()


def _table(doc: dict[str, Any]) -> str:
    ms = doc["tick_ms"]
    jitter = doc["jitter_ms"]
    lines = [
        f"ran {doc['wall_s']:.1f} s at {doc['rate_hz']:g} Hz: "
        f"{doc['ticks']} ticks, {doc['overruns']} overruns",
        f"tick work (ms): median {ms['median']}, p99 {ms['p99']}, max {ms['max']}; "
        f"period jitter (ms): median {jitter['median']}, p99 {jitter['p99']}",
        f"flags completed {doc['flags_completed']}, protective stops {doc['stops']}, faults {doc['faults']}",
        f"reloads applied {doc['reloads']['applied']}, rejected {doc['reloads']['rejected']}",
        *(
            [f"separation violations {doc['separation_violations']} (the simulated operator's true hand)"]
            if "separation_violations" in doc
            else []
        ),
        f"ended by: {doc['exit_reason']}" + (f" ({doc['fault']})" if doc.get("fault") else ""),
    ]
    return "\n".join(lines)


def _announce(name: str) -> None:
    """Say on stderr that a signal arrived (from the handler: one unbuffered write)."""
    import os

    text = f"cellbrain: {name}: stopping the arm (again: interrupt a stuck tick)\n"
    os.write(sys.stderr.fileno(), text.encode())


def rehearsal_options(args: argparse.Namespace) -> list[str]:
    """The options given that only the simulated cell reads (``--arm ur`` would ignore them)."""
    given = {
        "--operator": args.operator != "default",
        "--operator-flags": bool(args.operator_flags),
        "--target": args.target is not None and args.policy != "oracle",  # the oracle's flag
        "--noise": args.noise,
        "--faults": bool(args.faults),
        "--realism": bool(args.realism),
        "--physics": args.physics != "physics",
        "--gui": args.gui,
    }
    return [option for option, on in given.items() if on]


def cmd_run(args: argparse.Namespace) -> int:
    """``cellbrain run`` (see ``add_parser``)."""
    from ..progress import Progress
    from ..realtime import ShutdownSignals
    from ..runner import run_cell
    from .cell_options import load_plugins, sim_config

    if args.arm == "ur" and not args.host:
        raise CellbrainError("--arm ur needs --host H, the address of the robot's controller")
    if args.arm == "sim" and args.host:
        raise CellbrainError("--host applies to --arm ur")
    if args.arm == "ur" and args.policy == "oracle" and args.target is None:
        raise CellbrainError(
            "--policy oracle knows the flag being built: with --arm ur name it with --target FLAG "
            "(the flag the operator builds), or choose another policy"
        )
    if args.arm == "ur" and (rehearsal := rehearsal_options(args)):
        raise CellbrainError(
            f"{', '.join(rehearsal)} {'shapes' if len(rehearsal) == 1 else 'shape'} the simulated cell "
            "(--arm sim); with --arm ur the robot, the person and the camera are real: drop "
            f"{'it' if len(rehearsal) == 1 else 'them'}"
        )
    if args.arm == "sim" and args.rate > PHYSICS_RATE:
        raise CellbrainError(
            f"--rate {args.rate:g}: the rehearsal's physics runs at {PHYSICS_RATE} Hz; "
            f"give --rate {PHYSICS_RATE} or less"
        )
    if args.perception is None:
        args.perception = "oracle" if args.arm == "sim" else "none"
    elif args.arm == "ur" and args.perception == "oracle":
        raise CellbrainError(
            "--perception oracle sees the simulated cell; with --arm ur give --perception none, "
            "camera (with --source) or a plugin's perception"
        )
    if args.arm == "ur" and args.perception == "camera" and not args.source:
        raise CellbrainError(
            "--perception camera with --arm ur needs --source opencv:N|realsense|VIDEO (and --camera FILE)"
        )
    if args.source and not (args.arm == "ur" and args.perception == "camera"):
        why = "the rehearsal renders its frames" if args.arm == "sim" else "give --perception camera too"
        raise CellbrainError(f"--source applies to --arm ur --perception camera ({why})")
    if args.camera and not args.source:
        raise CellbrainError(
            "--camera describes the --source camera (--arm ur --perception camera --source ...); "
            "the rehearsal's cameras are the layout's (--layout FILE)"
        )
    if args.watch:
        watched_files(args)  # a missing file is bad input before anything starts
    plugins = load_plugins(args)
    config = sim_config(args, plugins)
    import dataclasses

    safety = safety_for_rate(config.layout.safety, args.rate)
    config.layout = dataclasses.replace(config.layout, safety=safety)
    budget = min(0.5 / args.rate, args.perception_timeout)
    if args.arm == "sim":
        from ..sim.rehearsal import Rehearsal

        driver: Any = Rehearsal(
            config, seed=args.seed, target=args.target, budget=budget, timeout=args.perception_timeout
        )
        driver.setup()
    else:
        driver = _live(args, config, budget)
        driver.setup()
    reload = None
    try:
        if args.watch:
            reload = hot_reload(args, driver, config)
            reload.watcher.start()
            reload.watcher.ready.wait(2.0)
        with ShutdownSignals(announce=_announce) as signals:
            until = f"for {args.duration:g} s" if args.duration else "until Ctrl-C"
            line = f"cellbrain: running {until} at {args.rate:g} Hz (--arm {args.arm})"
            print(line, file=sys.stderr, flush=True)
            total = round(args.duration * args.rate) if args.duration else None
            with Progress(total, "tick", enabled=not args.json, desc="cellbrain run") as progress:

                def show(tick: int) -> None:
                    if tick % 10 == 0:  # a bar on a terminal: flags and stops so far
                        progress.update(10, flags=driver.flags_completed, stops=driver.stops())

                result = run_cell(
                    driver,
                    rate=args.rate,
                    duration=args.duration,
                    signals=signals,
                    reload=reload,
                    on_tick=show,
                )
            # the summary goes out before the arm is closed: closing a lost connection may not return
            print(json.dumps(result.doc, indent=2) if args.json else _table(result.doc), flush=True)
            if result.doc.get("fault"):
                print(f"cellbrain: {result.doc['fault']}", file=sys.stderr, flush=True)
    finally:
        if reload is not None and reload.watcher is not None:
            reload.watcher.close()
        driver.close()
    return result.exit_code


__all__ = ["add_parser", "cmd_run"]
