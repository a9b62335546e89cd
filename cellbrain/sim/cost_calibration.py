"""Measuring what anticipation outcomes cost, in the simulator, for a layout and an operator.

Counterfactual runs over the same seeds (so the same flags, operator draws where the runs
agree, and layout): a *probe* policy knows the target flag (like the oracle) and, per stripe,
does one scripted thing: fetch the right block (``right``), wait to be asked (``wait``), fetch
a wrong block and then the right one (``wrong-right``), or a wrong block and then wait
(``wrong-wait``), or wait until the operator's hand sets off to ask and fetch the right block
that instant (``intent``: what a perfect reader of the moving hand could do). The wrong block
is the most likely wrong colour under the flag prior (the
mistake a prior-driven policy makes). Seven runs, as (first stripe, later stripes):

    A  = (right, right)              B1 = (wait, right)        Ba = (wait, wait)
    C1 = (wrong-right, right)        Ca = (wrong-right, wrong-right)
    D1 = (wrong-wait, right)         Da = (wrong-wait, wrong-wait)
    E1 = (intent, right)             Ea = (intent, intent)
    R1 = (wait, right), Ra = (wait, wait), never preparing

give, per episode of n stripes, ``request`` = (B1 - A, (Ba - B1) / (n - 1)), ``wrong`` =
(C1 - A, (Ca - C1) / (n - 1)) and ``request_after_wrong`` = (D1 - C1, ((Da - D1) - (Ca -
C1)) / (n - 1)), in makespan seconds; the costs are their means over the episodes (each at
least 0), with 95 % intervals kept in the file's ``measured``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

import numpy as np

from ..counts import flag_set_id
from ..errors import CellbrainError
from ..flags import Flag, FlagSet
from ..observations import Observation
from ..policies.base import Candidate, eligible
from ..policies.costs import OUTCOMES, Costs
from ..policies.probability import ProbabilityTable
from .config import SimConfig
from .episode import Episode, Simulation
from .operator import Operator

ACTIONS = ("right", "wait", "wrong-right", "wrong-wait", "intent")
RUNS: dict[str, tuple[str, str]] = {
    "A": ("right", "right"),
    "B1": ("wait", "right"),
    "Ba": ("wait", "wait"),
    "C1": ("wrong-right", "right"),
    "Ca": ("wrong-right", "wrong-right"),
    "D1": ("wrong-wait", "right"),
    "Da": ("wrong-wait", "wrong-wait"),
    "E1": ("intent", "right"),
    "Ea": ("intent", "intent"),
    "R1": ("wait", "right"),  # these two never prepare: the reactive baseline's asking
    "Ra": ("wait", "wait"),
}
UNPREPARED = ("R1", "Ra")


class ProbePolicy:
    """Knows the target flag and does the scripted ``actions`` (first stripe, later stripes)."""

    anticipates_first = True

    def __init__(
        self, flags: FlagSet, target: Flag, actions: tuple[str, str], *, prepare: bool = True
    ) -> None:
        self.name = f"probe {actions[0]}/{actions[1]}"
        self.table = ProbabilityTable(flags)
        self.target, self.actions, self.prepare = target, actions, prepare

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """The scripted proposal for the stripe under way."""
        n, stripes = len(delivered), self.target.stripes
        if n >= len(stripes) or tuple(delivered) != stripes[:n]:
            return []
        need, action = stripes[n], self.actions[0 if n == 0 else 1]
        right = eligible([Candidate(need, 1.0, self.name)], rejected, stock)
        if action == "wait" or (action == "wrong-wait" and rejected):
            return []
        if action == "intent":  # the context's intent is the true one here (TrueIntent)
            return right if context.get("intent") == need else []
        if action == "right" or rejected:
            return right
        return self.wrong(delivered, need, stock) or right

    def standby(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> dict[str, float]:
        """Wait where the ``bayes`` policy would (above the likely next blocks), so that the
        costs are those of the cell the policy runs."""
        if not self.prepare:
            return {}
        dist = self.table.distribution(delivered, exclude=rejected)
        return {c: p for c, p in sorted(dist.items()) if p > 0 and (stock is None or stock.get(c, 0) > 0)}

    def wrong(self, delivered: Sequence[str], need: str, stock: Mapping[str, int] | None) -> list[Candidate]:
        """The most likely colour that is not the one needed (then any other in stock)."""
        prior = self.table.distribution(delivered)
        colors = sorted(self.table.flags.colors, key=lambda c: (-prior.get(c, 0.0), c))
        wrong = [Candidate(c, 1.0, self.name) for c in colors if c != need]
        return eligible(wrong, (), stock)[:1]


class _ProbeSimulation(Simulation):
    def __init__(self, config: SimConfig, actions: tuple[str, str], prepare: bool) -> None:
        super().__init__(config)
        self.actions, self.prepare = actions, prepare

    def make_policy(self, flag: Flag, config: SimConfig | None = None) -> Any:
        return ProbePolicy((config or self.config).flags, flag, self.actions, prepare=self.prepare)

    def start(self, index: int, seed: int, target: str | None = None) -> Episode:
        ep = super().start(index, seed, target)
        ep.cell.perception = TrueIntent(ep.cell.perception, ep.operator)
        return ep


class TrueIntent:
    """Perception whose ``intent`` is the colour the operator's hand has set off to ask for,
    from the first instant of the reach (the simulator's truth: a perfect reader of motion)."""

    def __init__(self, inner: Any, operator: Operator) -> None:
        self.inner, self.operator = inner, operator

    def observe(self, t: float) -> Observation:
        obs: Observation = self.inner.observe(t)
        task = self.operator.doing
        return obs.model_copy(update={"intent": task.split(" ", 1)[1] if task.startswith("hover ") else None})

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _ci(values: Sequence[float]) -> list[float]:
    a = np.asarray(values, dtype=float)
    half = 1.96 * float(a.std(ddof=1)) / math.sqrt(len(a)) if len(a) > 1 else 0.0
    return [round(float(a.mean()), 4), round(half, 4)]


def calibrate_costs(
    config: SimConfig,
    *,
    episodes: int = 10,
    seed: int = 0,
    prepare: bool = True,
    on_run: Callable[[str], None] | None = None,
) -> Costs:
    """Measure the costs for ``config``'s flags, layout and operator profile (9 x ``episodes``
    episodes on the kinematic cell, same seeds for every run). ``prepare``: while a probe
    waits, the arm waits above the likely next blocks, as the ``bayes`` policy has it."""
    if episodes < 2:
        raise ValueError("calibrating costs needs at least 2 episodes")
    cfg = dataclasses.replace(config, physics="kinematic", policy="oracle", perception="oracle", gui=False)
    spans: dict[str, list[float]] = {}
    lengths: list[int] = []
    operator = ""
    for run, actions in RUNS.items():
        with _ProbeSimulation(cfg, actions, prepare and run not in UNPREPARED) as sim:
            rows = [sim.run_episode(i, seed + i) for i in range(episodes)]
            operator = sim.profile.name
        failed = [r["seed"] for r in rows if not r["completed"]]
        if failed:
            raise CellbrainError(
                f"cannot measure costs: run {run} ({actions[0]} / {actions[1]}) did not complete the "
                f"episodes of seeds {failed}; check that the cell completes them with --policy oracle"
            )
        spans[run] = [float(r["makespan_s"]) for r in rows]
        lengths = [len(r["built"]) for r in rows]
        if on_run is not None:
            on_run(run)
    first: dict[str, list[float]] = {k: [] for k in OUTCOMES}
    later: dict[str, list[float]] = {k: [] for k in first}
    s = spans
    for i, n in enumerate(lengths):
        first["request"].append(s["B1"][i] - s["A"][i])
        first["wrong"].append(s["C1"][i] - s["A"][i])
        first["request_after_wrong"].append(s["D1"][i] - s["C1"][i])
        first["request_with_intent"].append(s["E1"][i] - s["A"][i])
        first["reactive"].append(s["R1"][i] - s["A"][i])
        if n > 1:
            later["request"].append((s["Ba"][i] - s["B1"][i]) / (n - 1))
            later["wrong"].append((s["Ca"][i] - s["C1"][i]) / (n - 1))
            later["request_after_wrong"].append(
                ((s["Da"][i] - s["D1"][i]) - (s["Ca"][i] - s["C1"][i])) / (n - 1)
            )
            later["request_with_intent"].append((s["Ea"][i] - s["E1"][i]) / (n - 1))
            later["reactive"].append((s["Ra"][i] - s["R1"][i]) / (n - 1))
    for k in later:  # flags of one stripe only: the later stripes cost what the first does
        later[k] = later[k] or first[k]
    intervals = {k: {"first": _ci(first[k]), "next": _ci(later[k])} for k in first}
    pairs = {k: (max(0.0, intervals[k]["first"][0]), max(0.0, intervals[k]["next"][0])) for k in first}
    measured = {
        "by": "cellbrain.sim.cost_calibration",
        "layout": config.layout.source if config.layout is not None else "packaged",
        "operator": operator,
        "episodes": episodes,
        "seed": seed,
        "prepare": prepare,
        "mean_and_95ci": intervals,
        "makespan_s": {run: _ci(v) for run, v in spans.items()},
    }
    return Costs(**pairs, measured=measured)


_MEASURED: dict[tuple[Any, ...], Costs] = {}


def measured_costs(config: SimConfig, *, episodes: int = 10, seed: int = 0) -> Costs:
    """``calibrate_costs`` once per flag set, layout and operator profile in this process
    (a sweep's runs of one cell share it); a note on stderr says it is being measured."""
    key = (flag_set_id(config.flags), repr(config.layout), config.operator, episodes, seed)
    if key not in _MEASURED:
        print(
            f"cellbrain: measuring the bayes policy's costs for operator "
            f"{config.operator.name if config.operator else 'default'!r} "
            f"({len(RUNS) * episodes} kinematic episodes; keep them with `cellbrain costs --out FILE` "
            "and give --costs FILE)",
            file=sys.stderr,
        )
        _MEASURED[key] = calibrate_costs(config, episodes=episodes, seed=seed)
    return _MEASURED[key]


__all__ = ["ACTIONS", "RUNS", "ProbePolicy", "calibrate_costs", "measured_costs"]
