"""A cell around a real robot, ticked against the wall clock (``cellbrain run --arm ur``).

``LiveCell`` is the ``cellbrain.runner.Driver`` for a ``Cell`` whose arm and perception are
real: time is the monotonic clock, perception runs under a ``PerceptionWatchdog`` in its own
thread, and a flag counts as completed when the accepted stripes are a whole flag that no
other flag of the set continues (the operator then clears the flag and restocks).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from .cell import Cell, new_decisions
from .flags import FlagSet
from .logs import get_logger
from .observations import Observation
from .policies import make_policy
from .reload import Definition, swap_into
from .watchdog import PerceptionWatchdog

log = get_logger("cellbrain.live")
AT_REST = 0.05  # m/s
DECISIONS_KEPT = 500  # the summary's decisions: the last ones only


class WallClock:
    """Monotonic seconds since construction (the cell's clock in a real cell)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        """Seconds since the clock was made."""
        return time.monotonic() - self.t0


class NoPerception:
    """Sees nothing: every hand is unknown, so the separation monitor holds the arm near it.

    What ``--perception none`` gives a real cell before a camera is wired in: the arm moves
    only where an unseen person could not reach it in time (see ``cellbrain.safety``).
    """

    def observe(self, t: float) -> Observation:
        """An observation with nothing in it."""
        return Observation(t=t)


def completed_flag(delivered: list[str], flags: FlagSet) -> str | None:
    """The flag ``delivered`` completes, if it is a whole flag no other flag continues."""
    stripes = tuple(delivered)
    if not stripes:
        return None
    n = len(stripes)
    if any(len(f.stripes) > n and tuple(f.stripes[:n]) == stripes for f in flags.flags.values()):
        return None
    return next((f.name for f in flags.flags.values() if tuple(f.stripes) == stripes), None)


class LiveCell:
    """A ``Driver`` over ``cell``; ``setup()`` builds the engine and starts the watchdog."""

    def __init__(
        self,
        cell: Cell,
        *,
        flags: FlagSet,
        policy: str,
        policy_options: dict[str, Any] | None = None,
        budget: float = 0.05,
        timeout: float = 0.5,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.cell = cell
        self.on_close = on_close
        self.flags = flags
        self.policy = policy
        self.policy_options = dict(policy_options or {})
        self.watchdog = PerceptionWatchdog(cell.perception, budget=budget, timeout=timeout)
        self.flags_completed = 0
        self.decisions: deque[dict[str, Any]] = deque(maxlen=DECISIONS_KEPT)
        self._seen: frozenset[Any] = frozenset()

    def setup(self) -> None:
        """Build the engine; perception from now on runs under the watchdog."""
        self.cell.setup()
        self.cell.perception = self.watchdog

    def close(self) -> None:
        """Give up a late perception call, disconnect the arm (``on_close``), then release the
        perception source (its ``close()``, if it has one: a camera device, a video)."""
        self.watchdog.close()
        try:
            if self.on_close is not None:
                self.on_close()
        finally:
            close = getattr(self.watchdog.source, "close", None)
            if callable(close):
                close()

    def tick(self, elapsed: float) -> None:
        """One cell tick; a completed flag starts the next."""
        record = self.cell.tick()
        entries, self._seen = new_decisions(record, self._seen)
        self.decisions.extend(entries)
        memory = self.cell.memory
        name = completed_flag(memory.delivered, self.flags)
        if name is not None:
            self.flags_completed += 1
            log.info("flag completed", flag=name, flags_completed=self.flags_completed)
            self.cell.count_completed_flag()  # the learning policies count it (and store it)
            memory.finish_flag()
            self.cell.new_flag(restocked=True)

    def stop(self) -> None:
        """A controlled stop (logged, not raised, if the robot cannot take it)."""
        try:
            self.cell.machine.arm.stop("controlled")
        except Exception as exc:
            log.error("the arm did not take the stop", error=f"{type(exc).__name__}: {exc}")

    def settle(self, elapsed: float) -> bool:
        """True once the arm reports rest (False while it cannot be asked)."""
        try:
            status = self.cell.machine.arm.status()
        except Exception:
            return False
        velocity = status.tool_velocity
        return not status.busy and (velocity is None or math.hypot(*velocity) < AT_REST)

    def stops(self) -> int:
        """Protective stops so far."""
        return sum(tr.target == "protective_stop" for tr in self.cell.machine.transitions)

    def fault(self) -> str | None:
        """The cell's fault message."""
        return self.cell.fault.message if self.cell.fault is not None else None

    def report(self) -> dict[str, Any]:
        """The perception watchdog's counts and the last ``DECISIONS_KEPT`` decisions."""
        return {"perception_stale_ticks": self.watchdog.stale_ticks, "decisions": list(self.decisions)}

    def swap(self, new: Definition) -> None:
        """Take new flags, rules and plugins (``cellbrain.reload.ReloadTarget``)."""

        def build() -> Any:
            return make_policy(self.policy, flags=new.flags, rules=new.rules, **self.policy_options)

        swap_into(self.cell, new, old_flags=self.flags, policy_name=self.policy, build_policy=build)
        self.flags = new.flags


__all__ = ["LiveCell", "NoPerception", "WallClock", "completed_flag"]
