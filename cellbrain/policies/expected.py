"""The decision-theoretic policy: anticipate a colour only when the expected gain beats the risk.

With P(c) the probability that colour c is the next stripe (the flag weights, or the learnt
counts when a store is given), anticipating c gains, when right, the time the operator would
otherwise spend waiting, asking and being answered (``patience + hover_time +
reaction_time``), and costs, when wrong, the time to notice and signal it (``reaction_time +
hover_time``) plus the arm's abort and return (``return_time``). With the default operator
that is 3.6 s against 4.6 s: anticipate above P = 0.56. (Measured on 10 episodes: a request
saved is worth 4.4 s and a wrong fetch costs 5.3 s, a threshold of 0.54.) The best colour
is fetched unasked when ``P * gain > (1 - P) * cost``; otherwise the robot waits to be asked.
Every candidate's source says the numbers weighed, and so does the trace's ``why``.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..counts import FlagCounts
from ..flags import FlagSet
from .base import Candidate, eligible, prior_strength, rank
from .learned import LearnedPolicy


@dataclass(frozen=True)
class Timing:
    """Seconds the decision weighs (defaults: the default operator profile; the arm's measured
    mean time to abort a fetch and put its block back)."""

    patience: float = 2.0
    hover_time: float = 0.8
    reaction_time: float = 0.8
    return_time: float = 3.0

    @property
    def gain(self) -> float:
        """Saved when right: the operator's wait, ask and the robot's reaction to it."""
        return self.patience + self.hover_time + self.reaction_time

    @property
    def cost(self) -> float:
        """Lost when wrong: noticing, signalling, and the arm's abort and return."""
        return self.reaction_time + self.hover_time + self.return_time


class ExpectedPolicy:
    """Fetches the most likely colour only when its expected saving beats its expected cost."""

    name = "expected"
    anticipates_first = True

    def __init__(
        self,
        flags: FlagSet,
        *,
        timing: Timing | None = None,
        store: FlagCounts | None = None,
        operator: str = "default",
        strength: float = 10.0,
    ) -> None:
        self.model = LearnedPolicy(flags, store=store, operator=operator, strength=strength)
        self.timing = timing or Timing()

    @property
    def learned_from(self) -> int:
        return self.model.learned_from

    def completed(self, stripes: Sequence[str]) -> str | None:
        """Learn from a completed flag (counted in the store when one is given)."""
        return self.model.completed(stripes)

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """The colours worth fetching unasked, best first (often none: then the robot waits)."""
        dist = self.model.table.distribution(delivered)
        kept = eligible([Candidate(c, p) for c, p in dist.items()], rejected, stock)
        total = sum(c.score for c in kept)
        if not total:
            return []
        g, k = self.timing.gain, self.timing.cost
        out = []
        for c in kept:
            p = c.score / total
            if p * g > (1 - p) * k:
                why = f"expected: p={p:.2f}, saves {p * g:.1f} s > risks {(1 - p) * k:.1f} s"
                out.append(Candidate(c.color, round(p * g - (1 - p) * k, 4), why))
        return rank(out)


def make_expected(flags: FlagSet | None = None, **options: Any) -> ExpectedPolicy:
    if flags is None:
        raise TypeError("the expected policy needs flags=")
    timing = options.get("timing")
    return ExpectedPolicy(
        flags,
        timing=timing if isinstance(timing, Timing) else None,
        store=options.get("store"),
        operator=options.get("operator_id", "default"),
        strength=prior_strength(options),
    )
