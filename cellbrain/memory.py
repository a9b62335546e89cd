"""Task memory: the flag in progress, refusals since the last stripe, the operator's requests.

Memory changes only from decisions that need no machine (``Ask``, ``Decline``, ``Accept``)
and from what the machine reports it did (``Started``, ``Aborted``, ``Delivered``,
``Returned``, ``Failed``), never from a decision the machine may not carry out.

A request lives until it is *served* (a block of its colour is accepted as the next stripe),
*declined* with a reason (no usable block left), *superseded* (the operator accepts another
block or asks for something else) or *withdrawn* (the operator refuses the very block).
A later request supersedes only earlier ones, never one made in the same tick, nor the one
whose block is already on its way; an accepted block supersedes only the requests made
before its fetch started (one made while it was being put down is for the next stripe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ._experta import Fact
from .events import Aborted, Delivered, Failed, Started
from .facts import Accept, Ask, Decline

REJECTING_ABORTS = ("wrong_guess", "operator_requested")
EXHAUSTED = 1 << 30  # a colour whose blocks the machine could not find at all


@dataclass
class RequestRecord:
    """One operator request and how it ended (``outcome`` is empty while it is pending)."""

    color: str
    t: float
    outcome: str = ""  # served | declined | superseded | withdrawn
    reason: str = ""
    t_end: float | None = None

    def close(self, outcome: str, reason: str, t: float) -> None:
        """End the request."""
        self.outcome, self.reason, self.t_end = outcome, reason, t


@dataclass
class TaskMemory:
    """What the cell remembers about the current flag; see the module doc."""

    delivered: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)
    history: list[RequestRecord] = field(default_factory=list)
    unavailable: dict[str, int] = field(default_factory=dict)  # colour -> blocks out of use
    failures: dict[str, str] = field(default_factory=dict)  # colour -> last failure reason
    explicit_requests: int = 0
    t: float = 0.0  # time of the tick being applied
    in_flight: tuple[str, float] | None = None  # (colour, start time) of the fetch under way
    last_started: float | None = None  # start time of the last fetch (under way or done)

    @property
    def requests(self) -> list[str]:
        """Colours of the pending requests, oldest first."""
        return [r.color for r in self.history if not r.outcome]

    def pending(self) -> list[RequestRecord]:
        """The requests not yet served, declined, superseded or withdrawn."""
        return [r for r in self.history if not r.outcome]

    def unanswered(self) -> list[RequestRecord]:
        """The pending requests that the robot passed over: not those for the colour whose
        block is on its way (being answered), nor those made after the last fetch started
        (they wait their turn behind it; when its block ends the flag, they are moot)."""
        coming = self.in_flight[0] if self.in_flight else None
        since = self.last_started if self.last_started is not None else math.inf
        return [r for r in self.pending() if r.color != coming and r.t < since]

    def new_flag(self) -> None:
        """Forget the previous flag (pending requests are superseded by it)."""
        self._close(lambda r: True, "superseded", "a new flag started")
        self.delivered.clear()
        self.rejected.clear()
        self.history.clear()
        self.unavailable.clear()
        self.failures.clear()
        self.explicit_requests = 0
        self.in_flight = None  # a delivery still under way belongs to the previous flag
        self.last_started = None

    def finish_flag(self) -> None:
        """The flag is complete: requests still pending (made after its last block came) are moot."""
        self._close(lambda r: True, "superseded", "the flag was finished")

    def longest_wait(self, now: float) -> float:
        """The longest time a request waited for its answer (pending ones: until ``now``)."""
        return max((((r.t_end if r.t_end is not None else now) - r.t) for r in self.history), default=0.0)

    def accept(self, color: str, since: float | None = None) -> None:
        """``color`` is the next stripe: its requests are served, others made before ``since``
        (the start of its fetch; default: now) superseded."""
        self.delivered.append(color)
        self.rejected.clear()
        self._close(lambda r: r.color == color, "served", f"{color} accepted")
        self._close(lambda r: since is None or r.t < since, "superseded", f"{color} accepted instead")

    def stock(self, seen: dict[str, int]) -> dict[str, int]:
        """Usable blocks per colour: what perception sees minus blocks a failed fetch took out."""
        return {c: max(0, n - self.unavailable.get(c, 0)) for c, n in seen.items()}

    def apply(self, decision: Fact) -> None:
        """Record a memory decision (``Ask``, ``Decline``, ``Accept``); others are ignored here."""
        if isinstance(decision, Ask):
            color = decision["color"]
            coming = self.in_flight[0] if self.in_flight else None
            self._close(
                lambda r: r.color not in (color, coming) and r.t < self.t, "superseded", f"asked for {color}"
            )
            if color not in self.requests:
                self.history.append(RequestRecord(color, self.t))
                self.explicit_requests += 1
            if color in self.rejected:
                self.rejected.remove(color)
        elif isinstance(decision, Decline):
            color, reason = decision["color"], str(decision["reason"])
            if color in self.failures:
                reason = f"{reason} (last fetch failed: {self.failures[color]})"
            self._close(lambda r: r.color == color, "declined", reason)
        elif isinstance(decision, Accept):
            self.accept(decision["color"])

    def record(self, event: Any) -> None:
        """Record what the machine reports it did (events of ``cellbrain.statemachine``)."""
        if isinstance(event, Started):
            self.in_flight = (event.color, self.t)
            self.last_started = self.t
        elif isinstance(event, Delivered):
            if self.in_flight is None:  # started before new_flag(): the previous flag's block
                return
            started, self.in_flight = self.in_flight[1], None
            self.accept(event.color, since=started)
        elif isinstance(event, Aborted):
            self.in_flight = None
            color = event.color
            if event.reason in REJECTING_ABORTS and color and color not in self.rejected:
                self.rejected.append(color)
            if event.reason == "wrong_guess":
                self._close(lambda r: r.color == color, "withdrawn", f"the operator refused {color}")
            elif event.reason == "operator_requested":
                self._close(lambda r: r.color == color, "superseded", "the operator asked for another colour")
        elif isinstance(event, Failed) and event.color:
            self.in_flight = None
            if event.block:
                self.unavailable[event.color] = self.unavailable.get(event.color, 0) + 1
            else:
                self.unavailable[event.color] = EXHAUSTED
            self.failures[event.color] = event.reason

    def _close(self, which: Any, outcome: str, reason: str) -> None:
        for r in self.history:
            if not r.outcome and which(r):
                r.close(outcome, reason, self.t)
