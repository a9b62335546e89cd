"""The anticipation-policy interface: ranked candidates for the next stripe."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable


@dataclass(frozen=True, order=True)
class Candidate:
    """A colour a policy proposes to fetch next, with its score and who proposed it."""

    color: str
    score: float
    source: str = ""


def rank(candidates: Sequence[Candidate]) -> list[Candidate]:
    """Best first: higher score, then colour name (ties break the same way every time)."""
    return sorted(candidates, key=lambda c: (-c.score, c.color))


def eligible(
    candidates: Sequence[Candidate],
    rejected: Collection[str],
    stock: Mapping[str, int] | None,
) -> list[Candidate]:
    """Drop rejected colours and colours with no block left."""
    return [c for c in candidates if c.color not in rejected and (stock is None or stock.get(c.color, 0) > 0)]


@runtime_checkable
class Policy(Protocol):
    """Proposes what to fetch next. ``context`` may carry grasped, confidence, user_side, holding."""

    name: str
    anticipates_first: bool

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """Ranked proposals for the next stripe, best first."""
