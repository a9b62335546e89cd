"""The learning policy: the probability table over Bayesian counts of the flags built so far."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..counts import FlagCounts, flag_set_id
from ..flags import FlagSet
from .base import prior_strength
from .probability import ProbabilityPolicy, ProbabilityTable


def posterior(flags: FlagSet, counts: Mapping[str, int], strength: float) -> dict[str, float]:
    """Dirichlet posterior mean weight of every flag: the file's weights as a prior worth
    ``strength`` completed flags, plus the flags completed."""
    total = sum(f.weight for f in flags.flags.values())
    return {name: strength * f.weight / total + counts.get(name, 0) for name, f in flags.flags.items()}


class LearnedPolicy(ProbabilityPolicy):
    """P(next | accepted prefix) with flag weights learnt from the flags this operator built.

    ``store`` (a set-up ``FlagCounts``) persists them per operator and flag set; each
    ``completed`` flag adds one there and to the table in use.
    """

    name = "learned"

    def __init__(
        self,
        flags: FlagSet,
        *,
        store: FlagCounts | None = None,
        operator: str = "default",
        strength: float = 10.0,
        anticipate_first: bool = False,
    ) -> None:
        super().__init__(flags, anticipate_first=anticipate_first)
        self.flags, self.store, self.operator, self.strength = flags, store, operator, strength
        self.flag_set = flag_set_id(flags)
        self.counts: dict[str, int] = store.counts(operator, self.flag_set) if store is not None else {}
        self.learned_from = sum(self.counts.values())
        self._rebuild()

    def _rebuild(self) -> None:
        self.table = ProbabilityTable(self.flags, posterior(self.flags, self.counts, self.strength))

    def completed(self, stripes: Sequence[str]) -> str | None:
        """Count the flag with these stripes (if exactly one has them); its name, or ``None``."""
        names = [n for n, f in self.flags.flags.items() if tuple(f.stripes) == tuple(stripes)]
        if len(names) != 1:
            return None
        self.counts[names[0]] = self.counts.get(names[0], 0) + 1
        if self.store is not None:
            self.store.record(self.operator, self.flag_set, names[0])
        self._rebuild()
        return names[0]


def make_learned(flags: FlagSet | None = None, **options: Any) -> LearnedPolicy:
    if flags is None:
        raise TypeError("the learned policy needs flags=")
    return LearnedPolicy(
        flags,
        store=options.get("store"),
        operator=options.get("operator_id", "default"),
        strength=prior_strength(options),
        anticipate_first=options.get("anticipate_first", False),
    )
