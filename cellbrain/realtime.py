"""Ticks against the wall clock: a monotonic schedule, overruns counted, signals turned into a
controlled stop.

``Pacer`` schedules ticks at ``t0 + k / rate`` on a monotonic clock. A tick (with the work
between ticks) that ends after the next deadline is an overrun: it is counted and logged,
and the next tick starts at once with the schedule re-anchored there (the loop never bursts
to catch up, and it never sleeps past a deadline). ``ShutdownSignals`` turns SIGINT and
SIGTERM into a request the loop reads between ticks, so the arm is stopped by the loop,
never left moving by an exception raised in the middle of a command. Both take their clock
and sleep as arguments: tests drive them with a fake clock; ``cellbrain run`` uses
``time.monotonic``.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

import numpy as np

from .logs import get_logger

log = get_logger("cellbrain.realtime")
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}


@dataclass
class TickStats:
    """What the pacing of a run looked like: tick durations and the periods between starts."""

    rate: float
    ticks: int = 0
    overruns: int = 0
    durations: list[float] = field(default_factory=list)  # s, each tick's own work
    periods: list[float] = field(default_factory=list)  # s, from one tick's start to the next

    def report(self) -> dict[str, Any]:
        """``ticks``, ``overruns``, ``tick_ms`` and ``period_ms`` (median, p99, max; ms)."""

        def ms(values: list[float]) -> dict[str, float | None]:
            if not values:
                return {"median": None, "p99": None, "max": None}
            a = np.asarray(values) * 1000.0
            return {
                "median": round(float(np.median(a)), 3),
                "p99": round(float(np.percentile(a, 99)), 3),
                "max": round(float(a.max()), 3),
            }

        period = 1.0 / self.rate
        jitter = [abs(p - period) for p in self.periods]
        return {
            "ticks": self.ticks,
            "overruns": self.overruns,
            "tick_ms": ms(self.durations),
            "period_ms": ms(self.periods),
            "jitter_ms": ms(jitter),
        }


class Pacer:
    """Ticks at ``rate`` Hz on ``clock`` (a monotonic seconds function), waiting with ``wait``.

    ``wait(seconds)`` returns early when it is woken (``ShutdownSignals.wait``); the default
    is ``time.sleep``. Call ``start()`` once, then ``tick_started()`` / ``tick_done()`` around
    each tick and ``wait_next()`` after the work between ticks.
    """

    def __init__(
        self,
        rate: float,
        *,
        clock: Callable[[], float] = time.monotonic,
        wait: Callable[[float], object] = time.sleep,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be > 0 Hz, not {rate!r}")
        self.period = 1.0 / rate
        self.clock = clock
        self._wait = wait
        self.stats = TickStats(rate)
        self._deadline = 0.0
        self._started: float | None = None
        self._last_start: float | None = None
        self.t0 = 0.0

    def start(self) -> float:
        """Anchor the schedule now; returns the start time."""
        self.t0 = self._deadline = self.clock()
        return self.t0

    def tick_started(self) -> float:
        """Mark the start of a tick; returns the clock's reading."""
        now = self.clock()
        if self._last_start is not None:
            self.stats.periods.append(now - self._last_start)
        self._last_start = self._started = now
        return now

    def tick_done(self) -> None:
        """Mark the end of a tick's own work (its duration is recorded)."""
        now = self.clock()
        started = self._started if self._started is not None else now
        self.stats.ticks += 1
        self.stats.durations.append(now - started)

    def wait_next(self) -> bool:
        """Wait for the next tick's deadline; True if the period overran (counted and logged).

        A period overruns when the tick and the work done after it (a reload) end after the
        next deadline: the next tick then starts at once and the schedule is re-anchored
        there, so no burst of ticks follows to catch up.
        """
        self._deadline += self.period
        now = self.clock()
        left = self._deadline - now
        if left >= 0:
            if left > 0:
                self._wait(left)
            return False
        self.stats.overruns += 1
        started = self._started if self._started is not None else now
        log.warning(
            "tick overran its period",
            tick=self.stats.ticks,
            work_ms=round((now - started) * 1000, 3),
            period_ms=round(self.period * 1000, 3),
            late_ms=round(-left * 1000, 3),
        )
        self._deadline = now
        return True

    def wait_until(self, when: float) -> None:
        """Wait until the clock reads ``when`` (at once if it already has), the deadline the
        schedule then goes on from (now, if that is later)."""
        now = self.clock()
        self._deadline = max(when, now)
        if when > now:
            self._wait(when - now)

    def elapsed(self) -> float:
        """Seconds since ``start()``."""
        return self.clock() - self.t0


class ShutdownSignals:
    """Within ``with``, SIGINT and SIGTERM request a stop instead of raising.

    ``requested`` is the first signal's name (``"SIGINT"``/``"SIGTERM"``), ``count`` how many
    arrived. A second signal while the loop is still in the tick under way at the first
    (``in_tick``, not yet ``acknowledge``d: the tick is stuck) raises ``KeyboardInterrupt`` in
    it, which the cell answers by stopping the arm; ``wait(seconds)`` sleeps until the time
    passes or a signal arrives. The previous handlers are restored on exit. Outside the main
    thread it installs nothing (signals only reach the main thread) and ``request()`` is the
    way to stop.
    """

    def __init__(self, announce: Callable[[str], object] | None = None) -> None:
        self.announce = announce  # called with the signal's name when one arrives (in the handler)
        self.requested: str | None = None
        self.count = 0
        self._event = threading.Event()
        self._previous: dict[int, Any] = {}
        self._acknowledged = False
        self.in_tick = False  # set by the loop around each tick (see the class doc)

    def request(self, name: str) -> None:
        """Ask the loop to stop, as a signal would."""
        self.count += 1
        if self.requested is None:
            self.requested = name
        self._event.set()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.request(signal.Signals(signum).name)
        if self.announce is not None:
            self.announce(signal.Signals(signum).name)
        if self.count > 1:
            log.warning("second stop request: stopping the arm now", signal=signal.Signals(signum).name)
            if self.in_tick and not self._acknowledged:  # the first went unseen: the tick is stuck
                raise KeyboardInterrupt

    def wait(self, seconds: float) -> None:
        """Sleep ``seconds`` or until a stop is requested (and not yet ``acknowledge``d)."""
        self._event.wait(max(0.0, seconds))

    def acknowledge(self) -> None:
        """The loop has acted on the requests so far: ``wait`` sleeps again until the next."""
        self._acknowledged = True
        self._event.clear()

    def __enter__(self) -> ShutdownSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM (0 if none arrived)."""
        return EXIT_SIGNAL.get(self.requested or "", 0)


__all__ = ["EXIT_SIGNAL", "Pacer", "ShutdownSignals", "TickStats"]
