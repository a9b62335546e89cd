"""The anticipation-policy interface: ranked candidates for the next stripe."""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from ..errors import described


@dataclass(frozen=True, order=True)
class Candidate:
    """A colour a policy proposes to fetch next, with its score and who proposed it."""

    color: str
    score: float
    source: str = ""


def rank(candidates: Sequence[Candidate]) -> list[Candidate]:
    """Best first: higher score, then colour name (ties break the same way every time)."""
    return sorted(candidates, key=lambda c: (-c.score, c.color))


def checked(policy: str, answer: object) -> list[Candidate]:
    """A policy's ``candidates()`` answer as a list, each one a ``Candidate`` with a colour name
    and a score that is a number (not NaN); ``TypeError`` naming the policy and what it returned
    otherwise (a cell then stops the arm and faults)."""
    expected = f"policy {policy!r}: candidates() must return a list of Candidate(color, score), best first"
    if isinstance(answer, (str, bytes, Mapping)) or not isinstance(answer, Iterable):
        raise TypeError(f"{expected}; found {described(answer)}")
    out = list(answer)
    for i, c in enumerate(out):
        if not isinstance(c, Candidate):
            raise TypeError(f"{expected}; found {described(c)} among them")
        if not isinstance(c.color, str):
            raise TypeError(f"{expected}; found a Candidate whose color is {described(c.color)}")
        if not is_number(c.score) or math.isnan(c.score):
            found = f"a Candidate for {c.color!r} whose score is {described(c.score)}"
            raise TypeError(f"{expected}; found {found}")
        if type(c.score) not in (int, float):  # numpy's and other real numbers: a float from here on
            out[i] = Candidate(c.color, float(c.score), c.source)
    return out


def checked_standby(policy: str, answer: object) -> dict[str, float]:
    """A policy's ``standby()`` answer as a dict colour -> weight, each weight a finite number
    of at least 0; ``TypeError`` naming the policy and what it returned otherwise (a cell then
    stops the arm and faults: a weight of NaN or infinity would send the arm to no place)."""
    expected = f"policy {policy!r}: standby() must return a mapping colour -> weight (a finite number >= 0)"
    if not isinstance(answer, Mapping):
        raise TypeError(f"{expected}; found {described(answer)}")
    out: dict[str, float] = {}
    for color, weight in answer.items():
        if not isinstance(color, str):
            raise TypeError(f"{expected}; found the colour {described(color)}")
        if not is_number(weight) or not math.isfinite(weight) or weight < 0:
            raise TypeError(f"{expected}; found {described(weight)} for {color!r}")
        out[color] = weight if type(weight) in (int, float) else float(weight)
    return out


def is_number(value: object) -> bool:
    """A real number that is not a truth value (numpy's numbers are; ``True`` is not)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def prior_strength(options: Mapping[str, Any]) -> float:
    """The ``prior_strength`` option of the policies that learn (default 10): how many built
    flags the flag file's weights count as; ``ValueError`` unless a finite number above 0 (NaN
    or infinity made every score NaN, a negative one a prior that subtracts)."""
    value = options.get("prior_strength", 10.0)
    if not is_number(value) or not (0 < float(value) < math.inf):
        raise ValueError(
            "prior_strength must be a finite number above 0 (the flag file's weights count as that "
            f"many built flags), found {described(value)}"
        )
    return float(value)


def missing_parts(policy: object) -> list[str]:
    """What of the ``Policy`` protocol ``policy`` lacks (empty when it has it all)."""
    out = []
    if not isinstance(getattr(policy, "name", None), str):
        out.append("a str 'name'")
    if not isinstance(getattr(policy, "anticipates_first", None), bool):
        out.append("a bool 'anticipates_first' (may it propose a flag's first stripe?)")
    if not callable(getattr(policy, "candidates", None)):
        out.append("a candidates(*, delivered, rejected, stock, **context) method")
    return out


def eligible(
    candidates: Sequence[Candidate],
    rejected: Collection[str],
    stock: Mapping[str, int] | None,
) -> list[Candidate]:
    """Drop rejected colours and colours with no block left."""
    return [c for c in candidates if c.color not in rejected and (stock is None or stock.get(c.color, 0) > 0)]


@runtime_checkable
class Policy(Protocol):
    """Proposes what to fetch next: the one contract of every anticipation policy.

    ``candidates`` gets the accepted stripes (``delivered``), the colours refused since the
    last one (``rejected``), the usable stock, and keyword context: ``grasped``,
    ``confidence``, ``user_side``, ``holding``, ``intent`` (the signal colour perception
    says the hand is heading to, or ``None``), for a policy with ``reads_intent = True`` also
    ``intent_evidence`` and ``intent_progress`` (``Observation``'s), and the value of every
    registered condition (see ``cellbrain.conditions``); it must accept keys it does not know. It returns
    ``Candidate``s best first. The engine calls it only when the situation changed and keeps
    the best *eligible* one (not refused, in stock: ``eligible``), so a policy need not
    filter. ``anticipates_first``: may it propose a flag's first stripe?

    A policy may instead run inside the engine as Experta rules (``RuleCompiledPolicy``):
    it then also has ``engine_rules()``, whose rules declare ``facts.Candidate`` facts.
    ``cellbrain.testing.check_policy`` checks an implementation.
    """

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


@runtime_checkable
class StandbyPolicy(Policy, Protocol):
    """A policy that also says where the arm should wait while it proposes nothing.

    ``standby`` takes what ``candidates`` takes and returns the likely next colours with
    their weights (empty: stay where it is). The engine turns it into a ``Prepare`` decision
    when the machine takes requests, fetches nothing and nothing was asked; the machine moves
    above the weighted mean of those colours' slots (``preparing``).
    """

    def standby(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> Mapping[str, float]:
        """Colour -> weight of where the next fetch is likely to go."""


@runtime_checkable
class RuleCompiledPolicy(Policy, Protocol):
    """A policy whose proposals are Experta rules run inside the cell's engine."""

    def engine_rules(self) -> Mapping[str, Any]:
        """Rules (name -> Experta rule) that declare ``cellbrain.facts.Candidate`` facts."""
