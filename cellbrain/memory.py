"""Task memory: the flag in progress, refusals since the last stripe, pending requests."""

from __future__ import annotations

from dataclasses import dataclass, field

from ._experta import Fact
from .facts import Abort, Accept, Ask, Decline, Fetch

REJECTING_ABORTS = ("wrong_guess", "operator_requested")


@dataclass
class TaskMemory:
    """What the cell remembers about the current flag; updated from decisions and events."""

    delivered: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    explicit_requests: int = 0

    def new_flag(self) -> None:
        """Forget the previous flag."""
        self.delivered.clear()
        self.rejected.clear()
        self.requests.clear()
        self.explicit_requests = 0

    def accept(self, color: str) -> None:
        """``color`` is the next stripe: refusals and requests for it are cleared."""
        self.delivered.append(color)
        self.rejected.clear()
        if color in self.requests:
            self.requests.remove(color)

    def apply(self, decision: Fact) -> None:
        """Record the memory effect of one decision."""
        if isinstance(decision, Ask):
            if decision["color"] not in self.requests:
                self.requests.append(decision["color"])
                self.explicit_requests += 1
            if decision["color"] in self.rejected:
                self.rejected.remove(decision["color"])
        elif isinstance(decision, Decline):
            if decision["color"] in self.requests:
                self.requests.remove(decision["color"])
        elif isinstance(decision, Abort):
            color = decision["color"]
            if decision["reason"] in REJECTING_ABORTS and color and color not in self.rejected:
                self.rejected.append(color)
        elif isinstance(decision, Accept):
            self.accept(decision["color"])
        elif isinstance(decision, Fetch) and decision["color"] in self.requests:
            self.requests.remove(decision["color"])
