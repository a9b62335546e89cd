"""The rule policy: YAML rules compiled into Experta rules (built from data, no source code)."""

from __future__ import annotations

import functools
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from .._experta import MATCH, NOT, Fact, P, Rule, build_engine
from ..conditions import Range
from ..facts import (
    Decline,
    Grasped,
    InHand,
    Proposal,
    Rejected,
    Request,
    Situation,
    Stock,
    Task,
    UserSide,
    Value,
)
from ..flags import FlagSet
from ..formats import SALIENCE_RANGE
from ..rules import MAX_RULES, RuleSet, RuleSpec
from .base import Candidate, eligible

_in_stock = P(lambda n: n > 0)


def engine_salience(spec: RuleSpec, index: int) -> int:
    """Experta salience ordering rules by (YAML salience desc, file order), above built-ins."""
    return (spec.salience - SALIENCE_RANGE[0] + 1) * MAX_RULES + (MAX_RULES - 1 - index)


def _when_patterns(spec: RuleSpec) -> list[Any]:
    """The Experta patterns of a rule's ``when``."""
    when = spec.when
    patterns: list[Any] = []
    task: dict[str, tuple[str, ...]] = {}
    if when.delivered is not None:
        task["delivered"] = when.delivered
    if when.rejected is not None:
        task["rejected"] = when.rejected
    if task:
        patterns.append(Task(**task))
    if when.grasped is not None:
        threshold = when.min_confidence or 0.0
        patterns.append(
            Grasped(object=when.grasped, confidence=P(lambda c, m=threshold: c >= m), unsure=False)
        )
    if when.user_side is not None:
        patterns.append(UserSide(side=when.user_side))
    if when.holding is not None:
        patterns.append(InHand(color=when.holding))
    for name, value in when.extra:
        if isinstance(value, Range):
            patterns.append(Value(name=name, value=P(lambda x, r=value: x in r)))
        else:
            patterns.append(Value(name=name, value=value))
    return patterns


def compile_rule(spec: RuleSpec, index: int, *, exclusive: bool = True) -> Rule:
    """One YAML rule as an Experta rule that declares a ``Proposal`` fact (of no colour for a
    rule that holds back: the built-in ``fetch_candidate`` finds no stock of it, so nothing is
    fetched unasked, and no exclusive rule of lower salience fires).

    ``exclusive`` rules also require the colour to be in stock and not refused, and fire
    only while no candidate exists: the first to fire (highest salience) is the best.
    """
    patterns = _when_patterns(spec)
    if exclusive and not spec.holds_back:
        patterns += [Stock(color=spec.fetch, count=_in_stock), NOT(Rejected(color=spec.fetch))]
    if exclusive:
        patterns.append(NOT(Proposal()))
    # Last: the joins above stay cached; the rule re-evaluates when the situation changes.
    patterns.append(Situation())
    candidate = Proposal(
        color=spec.fetch,
        score=float(spec.salience),
        source=f"rule:{spec.name}",
        rank=(-spec.salience, index),
    )

    def propose(engine: Any) -> None:
        engine.declare(candidate.copy())

    propose.__name__ = propose.__qualname__ = spec.name
    return Rule(*patterns, salience=engine_salience(spec, index))(propose)


def compile_decline(spec: RuleSpec, index: int) -> Rule:
    """A ``then: {decline: REASON}`` rule: each pending request is declined with the reason."""
    patterns = [*_when_patterns(spec), Request(color=MATCH.color), Situation()]
    reason = spec.decline

    def decline(engine: Any, color: str) -> None:
        engine.declare(Decline(color=color, reason=reason))

    decline.__name__ = decline.__qualname__ = spec.name
    return Rule(*patterns, salience=engine_salience(spec, index))(decline)


def compile_rules(rules: RuleSet, *, exclusive: bool = True) -> dict[str, Rule]:
    """All rules of a file, keyed by engine attribute name.

    Compiled once per rule set (a ``RuleSet`` is immutable), so every policy over the same file
    hands the engine the same rule objects and the engine can keep its Rete network.
    """
    return dict(_compiled(rules, exclusive))


@functools.lru_cache(maxsize=64)
def _compiled(rules: RuleSet, exclusive: bool) -> tuple[tuple[str, Rule], ...]:
    out = []
    for i, r in enumerate(rules.rules):
        if r.decline:
            if exclusive:  # in a cell's engine only: a policy asked outside one proposes fetches
                out.append((f"yaml_rule_{i}", compile_decline(r, i)))
        else:
            out.append((f"yaml_rule_{i}", compile_rule(r, i, exclusive=exclusive)))
    return tuple(out)


class RulePolicy:
    """Proposes what the YAML rules say; the best is the highest salience, then file order."""

    name = "rules"

    def __init__(
        self, rules: RuleSet, flags: FlagSet | None = None, *, anticipate_first: bool = False
    ) -> None:
        self.rules = rules
        self.flags = flags
        self.anticipates_first = anticipate_first
        self.compiled = compile_rules(rules)
        self._all = compile_rules(rules, exclusive=False)
        self._engine: Any = None

    def engine_rules(self) -> dict[str, Rule]:
        """The compiled rules, to be run inside a cell's engine."""
        return self.compiled

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """What the rules propose in this situation, best first (run outside a cell's engine)."""
        if self._engine is None:
            self._engine = build_engine(self._all)
        engine = self._engine
        engine.reset()
        facts: list[Fact] = [
            Situation(n=0),
            Task(delivered=tuple(delivered), rejected=tuple(sorted(set(rejected)))),
        ]
        if context.get("grasped"):
            facts.append(
                Grasped(
                    object=context["grasped"],
                    confidence=float(context.get("confidence", 1.0)),
                    unsure=bool(context.get("unsure", False)),
                )
            )
        if context.get("user_side"):
            facts.append(UserSide(side=context["user_side"]))
        if context.get("holding"):
            facts.append(InHand(color=context["holding"]))
        names = {name for spec in self.rules.rules for name, _ in spec.when.extra}
        facts += [Value(name=n, value=context[n]) for n in sorted(names) if context.get(n) is not None]
        engine.declare(*facts)
        engine.run()
        found = sorted((f for f in engine.facts.values() if isinstance(f, Proposal)), key=lambda f: f["rank"])
        out = []
        for f in found:
            if not f["color"]:  # a rule that holds back: nothing of lower rank is proposed
                break
            out.append(Candidate(f["color"], f["score"], f["source"]))
        return eligible(out, rejected, stock)
