"""The conditional-probability policy: P(next stripe | accepted prefix) over the flag set."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from ..flags import FlagSet
from .base import Candidate, eligible, rank


class ProbabilityTable:
    """Weighted counts of next stripes per prefix; repeated colours count like any other."""

    def __init__(self, flags: FlagSet, weights: Mapping[str, float] | None = None) -> None:
        """``weights`` (flag name -> weight) replace the flag file's weights when given."""
        self.flags = flags
        self._next: dict[tuple[str, ...], dict[str, float]] = defaultdict(lambda: defaultdict(float))
        for name, flag in flags.flags.items():
            weight = flag.weight if weights is None else weights.get(name, 0.0)
            for i, color in enumerate(flag.stripes):
                self._next[flag.stripes[:i]][color] += weight

    def prefixes(self) -> list[tuple[str, ...]]:
        """Every prefix that has a next stripe, shortest first, then alphabetically."""
        return sorted(self._next, key=lambda p: (len(p), p))

    def distribution(self, prefix: Sequence[str], exclude: Collection[str] = ()) -> dict[str, float]:
        """P(next | prefix), renormalised over the colours not in ``exclude``."""
        counts = self._next.get(tuple(prefix), {})
        kept = {c: w for c, w in counts.items() if c not in exclude}
        total = sum(kept.values())
        return {c: w / total for c, w in kept.items()} if total else {}


class ProbabilityPolicy:
    """Ranks the next stripe by its conditional probability given the accepted prefix."""

    name = "probability"

    def __init__(self, flags: FlagSet, *, anticipate_first: bool = False) -> None:
        self.table = ProbabilityTable(flags)
        self.anticipates_first = anticipate_first

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """Colours by P(next | accepted prefix), best first; rejected and empty colours left out."""
        dist = self.table.distribution(delivered)
        out = [Candidate(c, p, self.name) for c, p in dist.items()]
        kept = eligible(out, rejected, stock)
        total = sum(c.score for c in kept)
        return rank([Candidate(c.color, c.score / total, c.source) for c in kept]) if total else []
