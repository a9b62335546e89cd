"""``cellbrain run``'s loop: a cell ticked against the wall clock until a duration, a fault or
a signal, then brought to rest, with the summary a person (or a script) reads afterwards.

The loop knows nothing of what it drives: a ``Driver`` is the simulated cell stepped in real
time (``cellbrain.sim.rehearsal.Rehearsal``) or a cell around a real robot
(``cellbrain.live.LiveCell``). Between ticks it applies a pending hot reload
(``cellbrain.reload``); a reload that makes a period overrun is counted like a slow tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from .logs import get_logger
from .realtime import Pacer, ShutdownSignals
from .reload import HotReload

log = get_logger("cellbrain.runner")
SETTLE_LIMIT = 2.0  # s: how long a stop may take before the run gives up waiting for rest


class Driver(Protocol):
    """What the loop ticks: one cell, however its arm and world are made."""

    flags_completed: int

    def tick(self, elapsed: float) -> None:
        """One tick; ``elapsed``: wall seconds since the previous tick started."""

    def stop(self) -> None:
        """Command a controlled stop of the arm (a signal, the end of the run)."""

    def settle(self, elapsed: float) -> bool:
        """After ``stop``: one period of waiting; True once the arm is at rest."""
        ...

    def stops(self) -> int:
        """Protective stops so far."""
        ...

    def fault(self) -> str | None:
        """The fault that stopped the cell, if any."""
        ...

    def report(self) -> dict[str, Any]:
        """Anything else the summary should carry (perception watchdog counts, ...)."""
        ...


@dataclass
class RunResult:
    """The summary of a run (``document()`` is ``--json``'s) and its exit status."""

    doc: dict[str, Any]
    exit_code: int


def run_cell(
    driver: Driver,
    *,
    rate: float,
    duration: float | None,
    signals: ShutdownSignals,
    reload: HotReload | None = None,
    clock: Callable[[], float] = time.monotonic,
    wait: Callable[[float], object] | None = None,
    on_tick: Callable[[int], None] | None = None,
) -> RunResult:
    """Tick ``driver`` at ``rate`` Hz until ``duration`` s (None: until a signal) or a fault.

    Exit status: 0 the duration ended, 1 a fault, 130/143 SIGINT/SIGTERM. After the loop the
    arm is stopped and waited for (up to ``SETTLE_LIMIT`` s); a second signal ends the
    waiting at once, with the stop already commanded.
    """
    pacer = Pacer(rate, clock=clock, wait=wait or signals.wait)
    try:
        reason = _loop(driver, pacer, duration, rate, signals, reload, on_tick)
    except Exception as exc:  # a defect: the arm is brought to rest before anything else
        log.error("run failed: stopping the arm", error=f"{type(exc).__name__}: {exc}")
        _bring_to_rest(driver, pacer, signals)
        raise
    wall = pacer.elapsed()
    at_rest = _bring_to_rest(driver, pacer, signals)
    stats = pacer.stats.report()
    fault = driver.fault()
    doc: dict[str, Any] = {
        "ticks": stats["ticks"],
        "overruns": stats["overruns"],
        "tick_ms": stats["tick_ms"],
        "period_ms": stats["period_ms"],
        "jitter_ms": stats["jitter_ms"],
        "stops": driver.stops(),
        "faults": int(fault is not None),
        "fault": fault,
        "reloads": reload.stats.report() if reload is not None else {"applied": 0, "rejected": 0},
        "flags_completed": driver.flags_completed,
        "exit_reason": reason,
        "wall_s": round(wall, 3),
        "rate_hz": rate,
        "arm_at_rest": at_rest,
        **driver.report(),
    }
    code = {"duration": 0, "fault": 1}.get(reason, signals.exit_code or 1)
    log.info("run ended", reason=reason, ticks=doc["ticks"], overruns=doc["overruns"], wall_s=doc["wall_s"])
    return RunResult(doc, code)


def _loop(
    driver: Driver,
    pacer: Pacer,
    duration: float | None,
    rate: float,
    signals: ShutdownSignals,
    reload: HotReload | None,
    on_tick: Callable[[int], None] | None,
) -> str:
    """Tick until the duration, a fault or a signal; the reason the loop ended."""
    total = None if duration is None else max(1, round(duration * rate))
    reason = "duration"
    start = pacer.start()
    last = start - pacer.period
    while True:
        if signals.requested:
            reason = signals.requested
            break
        if total is not None and pacer.stats.ticks >= total:
            break
        now = pacer.tick_started()
        signals.in_tick = True
        try:
            driver.tick(now - last)
        except KeyboardInterrupt:  # a second signal while a tick was stuck (the cell stopped the arm)
            reason = signals.requested or "SIGINT"
            break
        finally:
            signals.in_tick = False
        last = now
        pacer.tick_done()
        if on_tick is not None:
            on_tick(pacer.stats.ticks)
        if driver.fault() is not None:
            reason = "fault"
            break
        if reload is not None and not signals.requested:
            changed = reload.pending()
            if changed:
                reload.apply(changed)
        if total is not None and duration is not None and pacer.stats.ticks >= total:
            pacer.wait_until(start + duration)  # the last period ends with the duration, not after
            break
        pacer.wait_next()
    return reason


def _bring_to_rest(driver: Driver, pacer: Pacer, signals: ShutdownSignals) -> bool:
    """Stop the arm and keep ticking the world (not the cell) until it is at rest."""
    seen = signals.count
    signals.acknowledge()  # the waits below sleep again, until a further signal
    driver.stop()
    last = pacer.clock()
    give_up = last + SETTLE_LIMIT
    while pacer.clock() <= give_up:
        if signals.count > seen:  # a second Ctrl-C: the stop is commanded again, no more waiting
            driver.stop()
            return False
        now = pacer.clock()
        if driver.settle(now - last):
            return True
        last = now
        pacer.wait_next()
    log.error("the arm did not come to rest after the stop", waited_s=SETTLE_LIMIT)
    return False


__all__ = ["SETTLE_LIMIT", "Driver", "RunResult", "run_cell"]
