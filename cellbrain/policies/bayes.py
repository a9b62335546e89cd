"""The Bayes-optimal anticipation policy over the flag prior, and the bound it implies.

At every decision point the robot may fetch a colour c or wait to be asked. Over the posterior
on flags (the flag weights, or the learnt counts when a store is given) given the accepted
stripes, P(c) is the chance that c is the next stripe among the colours not refused yet. With
the measured costs (``cellbrain.policies.costs``) the expected extra time of the stripe is

    V(refused) = min( request,  min_c (1 - P(c)) * (wrong + V(refused + c)) )

where ``request`` is ``request_after_wrong`` once a fetch was refused: a wrong guess costs its
abort and return and leaves the same choice one colour narrower. While the operator's hand is
on its way to a signal block, the motion's evidence (``cellbrain.intent``) is fused with the
prior and the robot starts on the asked colour as soon as that beats waiting for the ask
(``read_intent``). The policy takes the minimum;
``expected`` is the one-step version of it (it never looks past one refusal) with typed-in
costs. The action for the stripe does not change later stripes' costs (the posterior after a
delivery is the same whatever the robot did), so the per-stripe minimum is the whole-flag one.

``prior_bound`` sums V over the flag set's prefixes, weighted by how often each is reached:
the least expected extra time any policy that sees only the prior can have, under these costs,
and the share of the reactive -> oracle gap it can close at most.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..counts import FlagCounts
from ..flags import FlagSet
from .base import Candidate, prior_strength
from .costs import Costs
from .learned import LearnedPolicy


@dataclass(frozen=True)
class Choice:
    """The best action for a stripe: fetch ``color`` (``None``: wait to be asked), and the
    expected extra seconds of that action and of waiting."""

    color: str | None
    expected: float
    wait: float


def choose(
    dist: Mapping[str, float],
    stripe: int,
    costs: Costs,
    rejected: Collection[str] = (),
    fetchable: Collection[str] | None = None,
) -> Choice:
    """The Bayes action for stripe index ``stripe`` given P(next) ``dist`` (before refusals).

    ``fetchable``: colours with a block in stock (default: every colour of ``dist``).
    """
    colors = tuple(sorted(c for c, p in dist.items() if p > 0 and (fetchable is None or c in fetchable)))
    memo: dict[frozenset[str], tuple[float, str | None]] = {}

    def value(refused: frozenset[str]) -> tuple[float, str | None]:
        if refused in memo:
            return memo[refused]
        left = {c: p for c, p in dist.items() if c not in refused and p > 0}
        total = sum(left.values())
        wait = costs.of("request_after_wrong" if refused else "request", stripe)
        best: tuple[float, str | None] = (wait, None)
        if total > 0:
            for c in colors:
                if c in refused:
                    continue
                miss = 1.0 - left[c] / total
                v = 0.0 if miss <= 1e-12 else miss * (costs.of("wrong", stripe) + value(refused | {c})[0])
                if v < best[0] - 1e-12:
                    best = (v, c)
        memo[refused] = best
        return best

    start = frozenset(rejected)
    v, color = value(start)
    return Choice(color, v, costs.of("request_after_wrong" if start else "request", stripe))


class BayesPolicy:
    """Fetches the colour that minimises the stripe's expected extra time, or waits."""

    name = "bayes"
    anticipates_first = True
    reads_intent = True  # the engine hands it the reach's evidence (intent_evidence, intent_progress)

    def __init__(
        self,
        flags: FlagSet,
        costs: Costs,
        *,
        store: FlagCounts | None = None,
        operator: str = "default",
        strength: float = 10.0,
        prepare: bool = True,
    ) -> None:
        """``prepare``: while waiting, have the arm wait above the likely next blocks."""
        self.model = LearnedPolicy(flags, store=store, operator=operator, strength=strength)
        self.costs = costs
        self.prepares = prepare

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
        """The Bayes action as one candidate, or none (wait to be asked)."""
        dist = self.model.table.distribution(delivered)
        fetchable = None if stock is None else {c for c, n in stock.items() if n > 0}
        early = self.read_intent(dist, len(delivered), rejected, fetchable, context)
        if early is not None:
            return [early]
        best = choose(dist, len(delivered), self.costs, rejected, fetchable)
        if best.color is None:
            return []
        why = f"bayes: expected extra {best.expected:.2f} s < waiting {best.wait:.2f} s"
        return [Candidate(best.color, round(best.wait - best.expected, 4), why)]

    def standby(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> dict[str, float]:
        """While it waits: P(next colour) over the colours not refused and in stock."""
        if not self.prepares:
            return {}
        dist = self.model.table.distribution(delivered, exclude=rejected)
        kept = {c: p for c, p in dist.items() if p > 0 and (stock is None or stock.get(c, 0) > 0)}
        total = sum(kept.values())
        return {c: round(p / total, 4) for c, p in sorted(kept.items())} if total else {}

    def read_intent(
        self,
        dist: Mapping[str, float],
        stripe: int,
        rejected: Collection[str],
        fetchable: Collection[str] | None,
        context: Mapping[str, Any],
    ) -> Candidate | None:
        """Fetch what a reaching hand is about to ask for, when that beats waiting for the ask.

        The motion's evidence (``intent_evidence``: P(goal | the reach so far), uniform prior)
        is fused with the prior over the next colour: P(c) = P(the reach is an ask) x prior(c)
        x evidence(c) / sum over colours. Waiting costs what is left of asking once the hand
        has set off (``request - request_with_intent``, times the share of the reach to come);
        fetching c risks (1 - P(c)) x ``wrong``."""
        evidence = context.get("intent_evidence") or {}
        asks = {c: q for c, q in evidence.items() if c in dist and c not in rejected}
        saving = self.costs.of("request", stripe) - self.costs.of("request_with_intent", stripe)
        if not asks or saving <= 0:
            return None
        fused = {c: dist[c] * q for c, q in asks.items() if fetchable is None or c in fetchable}
        total = sum(dist[c] * q for c, q in asks.items())
        if not fused or total <= 0:
            return None
        color = max(sorted(fused), key=lambda c: fused[c])
        p = min(1.0, sum(asks.values())) * fused[color] / total
        progress = context.get("intent_progress")
        left = saving * (1 - min(max(float(progress or 0.0), 0.0), 1.0))
        risk = (1 - p) * self.costs.of("wrong", stripe)
        if risk >= left:
            return None
        why = f"bayes: the reach asks for {color} (p={p:.2f}): risks {risk:.2f} s < saves {left:.2f} s"
        return Candidate(color, round(left - risk, 4), why)


def prior_bound(
    flags: FlagSet, costs: Costs, weights: Mapping[str, float] | None = None, *, intent: bool = False
) -> dict[str, float]:
    """The least expected extra seconds per flag of any prior-only policy under ``costs``
    (full stock), the reactive baseline's (``costs.reactive``), and the share of the gap the
    bound closes.

    ``intent``: the bound of a policy that also knows each request the moment the operator's
    hand sets off to make it (waiting costs ``request_with_intent``): what no reading of the
    moving hand can beat."""
    choice_costs = costs.with_intent() if intent else costs
    w = {n: (f.weight if weights is None else weights.get(n, 0.0)) for n, f in flags.flags.items()}
    total = sum(w.values())
    if total <= 0:
        raise ValueError("the flag weights sum to 0")
    reach: dict[tuple[str, ...], float] = defaultdict(float)  # P(a prefix is reached)
    nxt: dict[tuple[str, ...], dict[str, float]] = defaultdict(lambda: defaultdict(float))
    reactive = 0.0
    for name, f in flags.flags.items():
        p = w[name] / total
        for i, color in enumerate(f.stripes):
            reach[f.stripes[:i]] += p
            nxt[f.stripes[:i]][color] += p
            reactive += p * costs.of("reactive", i)
    best = 0.0
    for prefix, mass in reach.items():
        dist = {c: q / mass for c, q in nxt[prefix].items()}
        best += mass * choose(dist, len(prefix), choice_costs).expected
    return {
        "extra_s": round(best, 4),
        "reactive_extra_s": round(reactive, 4),
        "gap_closed": round(1 - best / reactive, 4) if reactive > 0 else 1.0,
    }


def make_bayes(flags: FlagSet | None = None, **options: Any) -> BayesPolicy:
    if flags is None:
        raise TypeError("the bayes policy needs flags=")
    costs = options.get("costs")
    if not isinstance(costs, Costs):
        raise TypeError(
            "the bayes policy needs costs= (a cellbrain.policies.costs.Costs): measure them with "
            "`cellbrain costs --out FILE` (then Costs.load(FILE), or --costs FILE) or "
            "cellbrain.sim.cost_calibration.measured_costs(config)"
        )
    return BayesPolicy(
        flags,
        costs,
        store=options.get("store"),
        operator=options.get("operator_id", "default"),
        strength=prior_strength(options),
        prepare=bool(options.get("prepare", True)),
    )


__all__ = ["BayesPolicy", "Choice", "choose", "make_bayes", "prior_bound"]
