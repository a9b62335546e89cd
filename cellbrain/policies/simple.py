"""The two reference policies: reactive (never anticipates) and oracle (knows the target)."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

from ..flags import Flag, FlagSet
from .base import Candidate, eligible


class ReactivePolicy:
    """The baseline: proposes nothing, so every stripe is requested by the operator."""

    name = "reactive"
    anticipates_first = False

    def __init__(self, flags: FlagSet | None = None) -> None:
        self.flags = flags

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """Nothing: the reactive baseline waits to be asked."""
        return []


class OraclePolicy:
    """Knows the flag being built (the upper bound a simulation compares against)."""

    name = "oracle"
    anticipates_first = True

    def __init__(self, flags: FlagSet | None = None, *, target: Flag | str | None = None) -> None:
        self.flags = flags
        self.target: Flag | None = None
        if target is not None:
            self.set_target(target)

    def set_target(self, target: Flag | str | None) -> None:
        """Tell the oracle which flag the operator builds next (by flag or by name)."""
        if isinstance(target, str):
            if self.flags is None:
                raise ValueError("a target given by name needs the flag set")
            target = self.flags.flag(target)
        self.target = target

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """The target flag's next stripe."""
        t = self.target
        n = len(delivered)
        if t is None or n >= len(t.stripes) or tuple(delivered) != t.stripes[:n]:
            return []
        return eligible([Candidate(t.stripes[n], 1.0, self.name)], rejected, stock)
