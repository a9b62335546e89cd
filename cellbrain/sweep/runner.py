"""Running a sweep's runs: in this process, or on Ray actors (a local cluster or ``address``)."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import CellbrainError, raised_at
from .grid import Grid, Run, sim_config
from .store import ResultStore, StoreWriteError

KEEP_SIMULATIONS = 4  # per worker: open simulations (one per run group), the oldest closed first
Outcome = tuple[Run, dict[str, Any] | None, str, float]  # run, metrics, error ("" if none), wall s


class Worker:
    """Runs runs one at a time; keeps a ``Simulation`` per run group (set up once, reused)."""

    def __init__(self) -> None:
        self._sims: dict[tuple[Any, ...], Any] = {}

    def run(self, run: Run) -> Outcome:
        """``(run, metrics, error, wall seconds)``; an exception becomes the error, not a crash."""
        t0 = time.perf_counter()
        try:
            sim = self._simulation(run)
            metrics: dict[str, Any] | None = sim.run_episode(run.episode, run.seed)
            error = ""
            fault = sim.last_episode.cell.fault if sim.last_episode is not None else None
            if fault is not None:  # the cell stopped the arm on a fault: the run failed
                error = f"{fault.error}: {fault.detail}" if fault.error else fault.detail
                metrics = None
        except Exception as exc:  # a failing run is recorded and the sweep goes on
            metrics = None
            error = f"{type(exc).__name__}: {exc}{raised_at(exc)}"
            self._drop(run.group)
        return run, metrics, error, time.perf_counter() - t0

    def _simulation(self, run: Run) -> Any:
        from ..sim import Simulation

        sim = self._sims.pop(run.group, None)
        if sim is None:
            if len(self._sims) >= KEEP_SIMULATIONS:
                self._drop(next(iter(self._sims)))
            sim = Simulation(sim_config(run))
            try:
                sim.setup()
            except BaseException:
                sim.close()
                raise
        self._sims[run.group] = sim  # most recently used last
        return sim

    def _drop(self, group: tuple[Any, ...]) -> None:
        sim = self._sims.pop(group, None)
        if sim is not None:
            sim.close()

    def close(self) -> None:
        for group in list(self._sims):
            self._drop(group)


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """File descriptor 1 points at stderr inside (also for child processes started inside)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


UNSAVED = "cellbrain-unsaved-runs.jsonl"


def keep_unsaved(row: dict[str, Any]) -> Path:
    """Append a row the store could not take to ``UNSAVED`` in the current folder."""
    path = Path.cwd() / UNSAVED
    with path.open("a", encoding="utf-8") as f:
        f.write(json.dumps(row, sort_keys=True) + "\n")
    return path


@dataclass
class SweepResult:
    """What ``--json`` prints: counts of this invocation, and rows in the store."""

    ran: int
    skipped: int
    failed: int
    rows: int

    def as_dict(self) -> dict[str, int]:
        return {"ran": self.ran, "skipped": self.skipped, "failed": self.failed, "rows": self.rows}


def _inline(runs: list[Run]) -> Iterator[Outcome]:
    worker = Worker()
    try:
        for run in runs:
            yield worker.run(run)
    finally:
        worker.close()


def import_ray() -> Any:
    """Ray, or a one-line error naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise CellbrainError(
            "sweeps on Ray need ray: pip install 'cellbrain[ray]' (or --workers 0)"
        ) from None
    return ray


def check_address(address: str) -> None:
    """A ``host:port`` cluster address must accept a connection (else one line, before anything runs)."""
    if address == "auto":
        return
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise CellbrainError(f"--address {address!r}: expected host:port (or ray://host:port, or auto)")
    try:
        with socket.create_connection((host, int(port)), timeout=3):
            pass
    except OSError as exc:
        raise CellbrainError(
            f"--address {address}: no Ray cluster answers there ({exc.strerror or exc})"
        ) from None


def _on_ray(runs: list[Run], workers: int, address: str | None) -> Iterator[Outcome]:
    """Each of ``workers`` actors runs one run at a time; a lost actor's run is a failure and the
    actor is replaced."""
    ray = import_ray()

    started = not ray.is_initialized()
    if started:
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        with stdout_to_stderr():  # Ray and the processes it starts never write to our stdout (--json)
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(num_cpus=workers, **options)
    try:
        actor = ray.remote(num_cpus=1, max_restarts=0)(Worker)
        actors = [actor.remote() for _ in range(workers)]
        queue = iter(runs)
        pending: dict[Any, tuple[Run, int]] = {}

        def submit(i: int) -> None:
            run = next(queue, None)
            if run is not None:
                pending[actors[i].run.remote(run)] = (run, i)

        for i in range(workers):
            submit(i)
        while pending:
            [ref], _ = ray.wait(list(pending), num_returns=1)
            run, i = pending.pop(ref)
            try:
                outcome: Outcome = ray.get(ref)
            except ray.exceptions.RayError as exc:  # the worker process died (crash, out of memory)
                reason = str(exc).strip().splitlines()[0][:300]
                outcome = (run, None, f"{type(exc).__name__}: {reason}", 0.0)
                actors[i] = actor.remote()
            yield outcome
            submit(i)
    finally:
        if started:
            ray.shutdown()


def run_sweep(
    grid: Grid,
    store: ResultStore,
    *,
    workers: int = 2,
    address: str | None = None,
    progress: Callable[[int], Callable[[Run, str], object] | None] | None = None,
) -> SweepResult:
    """Run every run of ``grid`` not already finished in ``store``; store each as it completes.

    ``workers=0`` runs in this process (no Ray). ``progress(total)`` is called once with the
    number of runs to do; what it returns (if not None) is called as ``tick(run, error)``
    after each run is stored.
    """
    runs = list(grid.runs())
    done = store.finished(r.key for r in runs)
    todo = [r for r in runs if r.key not in done]
    tick = progress(len(todo)) if progress is not None else None
    failed = 0
    if not todo:  # nothing to do: no cluster to start
        results: Iterator[Outcome] = iter(())
    else:
        results = _inline(todo) if workers == 0 else _on_ray(todo, workers, address)
    for run, metrics, error, wall in results:
        try:
            store.put(run, metrics, error, wall)
        except StoreWriteError as exc:  # keep the finished run, say where, stop
            kept = keep_unsaved(exc.row)
            raise CellbrainError(f"{exc}; the run is kept in {kept}; the sweep stopped") from None
        failed += bool(error)
        if tick is not None:
            tick(run, error)
    return SweepResult(ran=len(todo), skipped=len(runs) - len(todo), failed=failed, rows=store.count())
