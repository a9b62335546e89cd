"""Watchdogs of a cell run against the wall clock: perception that stops delivering.

``PerceptionWatchdog`` runs a perception source's ``observe`` in a worker thread and waits
for it at most ``budget`` seconds per tick. A source that is late, hangs, or keeps
delivering frames older than ``timeout`` yields an observation with **the hand unknown**
(and every stock count marked uncertain): the separation monitor then treats the hand as
unseen and holds or slows the arm (see ``cellbrain.safety``). An exception in ``observe`` is
raised in the tick, where the cell turns it into a fault. A hung call is never started
twice: the next ticks wait on the same call.

``lock`` (optional) is for sources that share a library which is not thread-safe with the
loop (the simulator's pybullet client): the loop holds it while it ticks, the watchdog
releases it only while it waits, and the source takes it around its own calls into that
library (``LockedPerception``), so that a source that hangs outside them never blocks the loop.
A source that hangs *inside* them keeps the lock: after ``budget + timeout`` s the tick raises
``PerceptionStuckError`` (the cell faults and the run ends) instead of waiting for ever.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from .errors import CellRuntimeError
from .logs import get_logger
from .observations import Observation, PerceptionSource

log = get_logger("cellbrain.watchdog")


class PerceptionStuckError(CellRuntimeError):
    """A perception source holds the shared library's lock and does not return."""


class _Call:
    """One ``observe`` call running in its own daemon thread."""

    def __init__(self, fn: Callable[[], Observation]) -> None:
        self.done = threading.Event()
        self.result: Observation | None = None
        self.error: BaseException | None = None
        self._fn = fn
        threading.Thread(target=self._run, name="cellbrain-perception", daemon=True).start()

    def _run(self) -> None:
        try:
            self.result = self._fn()
        except BaseException as exc:  # handed to the tick, which faults on it
            self.error = exc
        finally:
            self.done.set()


class PerceptionWatchdog:
    """A perception source that never makes a tick wait longer than ``budget`` seconds.

    ``timeout``: an observation whose hand was captured more than ``timeout`` s before the
    tick (``hand_t``) counts as stale; so does every tick while a call has not returned.
    """

    def __init__(
        self,
        source: PerceptionSource,
        *,
        budget: float,
        timeout: float,
        lock: threading.Lock | None = None,
    ) -> None:
        if not (budget > 0 and timeout > 0):
            raise ValueError(f"budget and timeout must be > 0 s, not {budget!r} and {timeout!r}")
        self.source = source
        self.budget = budget
        self.timeout = timeout
        self.lock = lock
        self.stale_ticks = 0  # ticks that ran with the hand unknown because of the watchdog
        self.late_calls = 0  # observe calls that did not return within the budget
        self._call: _Call | None = None
        self._last: Observation | None = None
        self._stale_logged = False

    def __getattr__(self, name: str) -> Any:  # report(), detections, ... of the source
        return getattr(self.source, name)

    def observe(self, t: float) -> Observation:
        """The source's observation at ``t``, or the last one with the hand unknown."""
        if self._call is None:
            self._call = _Call(lambda: self.source.observe(t))
        call = self._call
        if self.lock is not None:
            self.lock.release()
        try:
            arrived = call.done.wait(self.budget)
        finally:
            if self.lock is not None and not self.lock.acquire(timeout=self.budget + self.timeout):
                raise PerceptionStuckError(
                    f"perception has kept the simulator for over {self.budget + self.timeout:g} s "
                    "without returning; the cell cannot go on safely"
                )
        if not arrived:
            if not self._stale_logged:
                self.late_calls += 1
                log.warning("perception is late: the hand is unknown", budget_s=self.budget, t=round(t, 3))
                self._stale_logged = True
            return self._stale(t)
        self._call = None
        self._stale_logged = False
        if call.error is not None:
            raise call.error
        obs = call.result
        if not isinstance(obs, Observation):
            return obs  # type: ignore[return-value]  # the cell reports the wrong type
        self._last = obs
        hand_t = obs.hand_t if obs.hand_t is not None else obs.t
        if obs.hand is not None and t - hand_t > self.timeout:
            return self._stale(t)
        return obs

    def close(self, wait: float = 1.0) -> None:
        """Give up on a call still under way: a source that can be released from a hang
        (``release_hang()``, the injected ``hang:perception@T``) is, and its thread is given
        ``wait`` s to end; a source hung for real is left to its daemon thread."""
        call, self._call = self._call, None
        if call is None or call.done.is_set():
            return
        release = getattr(self.source, "release_hang", None)
        if callable(release):
            release()
            call.done.wait(wait)

    def _stale(self, t: float) -> Observation:
        """The last observation with the hand unknown and its stock uncertain."""
        self.stale_ticks += 1
        last = self._last or Observation(t=t)
        return last.model_copy(
            update={"t": t, "hand": None, "hand_t": None, "uncertain": tuple(sorted(last.stock))}
        )


class LockedPerception:
    """A perception source whose ``observe`` holds ``lock`` (see the module doc)."""

    def __init__(self, source: PerceptionSource, lock: threading.Lock) -> None:
        self.source = source
        self.lock = lock

    def __getattr__(self, name: str) -> Any:
        return getattr(self.source, name)

    def observe(self, t: float) -> Observation:
        """The source's observation, taken with the lock held."""
        with self.lock:
            return self.source.observe(t)


__all__ = ["LockedPerception", "PerceptionStuckError", "PerceptionWatchdog"]
