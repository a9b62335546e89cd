"""Match networks: what runs a cell's rules once the engine has synced working memory.

The engine (``cellbrain.engine``) decides *what* working memory holds each tick; a network
matches the rules against it. Two backends give the same decisions:

- ``experta``: experta's Rete network in Python. It runs every rule, the Python rules of
  plugins (the ``cellbrain.experta`` DSL) included.
- ``clips``: the CLIPS 6.4 engine through ``clipspy``, for the rules cellbrain can write as
  CLIPS itself: the built-in orchestration rules and YAML rule files (``cellbrain.clips_network``).
  About 20x faster per changed tick (``benchmarks/decision_latency.py``).

``auto`` (the default) takes ``clips`` when every rule of the cell can run there (no Python
rules of a plugin, no plugin policy embedding its own rules, clipspy installed), else
``experta``. ``Engine(backend=...)``, ``simulate --engine`` and ``SimConfig.engine`` choose one
explicitly.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any, Protocol

from ._experta import Fact, Rule, build_engine
from .errors import CellbrainError, UnknownNameError
from .facts import Decision, Proposal, Situation
from .policies.base import RuleCompiledPolicy

BACKENDS = ("auto", "clips", "experta")
QUIET_MODULES = frozenset({"cellbrain.facts", "experta.fact"})  # derived vocabulary facts, InitialFact


class Network(Protocol):
    """What the engine needs of a match network (handles are the network's own fact objects)."""

    backend: str

    def reset(self) -> None:
        """Empty working memory."""

    def declare(self, cls: type[Fact], items: tuple[tuple[str, Any], ...]) -> object | None:
        """Add a fact of ``cls`` with these field items; its handle, or ``None`` when an
        equal fact is already there."""

    def retract(self, handle: object) -> None:
        """Take a declared fact away again."""

    def new_situation(self, n: int, keep: Collection[object]) -> None:
        """Retract the last ``Situation`` and the candidates derived from it (those not in
        ``keep``, the synced facts), then declare ``Situation(n=n)``."""

    def fire(self, tick: Fact, keep: Collection[object]) -> tuple[list[Decision], list[str]]:
        """Declare ``tick``, run the rules; the decisions derived (in the order they were
        declared) and the class names of other derived facts. Every derived fact but
        ``Situation`` and ``Proposal`` is retracted again."""


class BackendError(CellbrainError):
    """A backend was asked for that cannot run this cell's rules."""


def check_backend(name: str) -> str:
    """``name`` if it is a backend, else an ``UnknownNameError`` with the closest one."""
    if name not in BACKENDS:
        raise UnknownNameError("rule engine backend", name, BACKENDS)
    return name


class ExpertaNetwork:
    """experta's Rete network over ``rules`` (name -> experta rule)."""

    backend = "experta"

    def __init__(self, rules: Mapping[str, Rule]) -> None:
        self._engine: Any = build_engine(rules)

    def reset(self) -> None:
        """Empty working memory."""
        self._engine.reset()

    def declare(self, cls: type[Fact], items: tuple[tuple[str, Any], ...]) -> object | None:
        """Add a fact; its handle, or ``None`` when an equal fact is already there."""
        # FactList-level changes are matched in one Rete pass when ``run()`` starts.
        declared: object | None = self._engine.facts.declare(cls(**dict(items)))
        return declared

    def retract(self, handle: object) -> None:
        """Take a declared fact away again."""
        self._engine.facts.retract(handle)

    def new_situation(self, n: int, keep: Collection[object]) -> None:
        """Retract the last ``Situation`` and its derived candidates; declare ``Situation(n=n)``."""
        facts = self._engine.facts
        kept = {id(f) for f in keep}
        for fact in [f for f in facts.values() if isinstance(f, (Situation, Proposal))]:
            if id(fact) not in kept:
                facts.retract(fact)
        facts.declare(Situation(n=n))

    def fire(self, tick: Fact, keep: Collection[object]) -> tuple[list[Decision], list[str]]:
        """Declare ``tick`` and run; the decisions derived, and other derived classes' names."""
        engine = self._engine
        engine.facts.declare(tick)
        engine.run()
        kept = {id(f) for f in keep}
        decisions: list[Decision] = []
        others: list[str] = []
        for fact in list(engine.facts.values()):
            if id(fact) in kept or isinstance(fact, (Situation, Proposal)):
                continue
            if isinstance(fact, Decision):
                decisions.append(fact.copy())
            elif type(fact).__module__ not in QUIET_MODULES:
                others.append(type(fact).__name__)
            engine.facts.retract(fact)
        return decisions, others


def clips_network(
    rules: Mapping[str, Rule], policy: object, extra: Collection[str]
) -> tuple[Network | None, str]:
    """A CLIPS network running ``rules`` (the engine's: built-in, the policy's, ``extra``
    names a plugin's), or ``None`` and why it cannot."""
    from .orchestration import BUILTIN_RULES
    from .policies.rulebased import RulePolicy

    if extra:
        return None, f"Python rules ({', '.join(sorted(extra))}) run on experta only"
    yaml = None
    if isinstance(policy, RuleCompiledPolicy):
        if not isinstance(policy, RulePolicy) or type(policy).engine_rules is not RulePolicy.engine_rules:
            return None, f"policy {getattr(policy, 'name', policy)!r} embeds Python rules"
        yaml = policy.rules
    builtin = [name for name in rules if name in BUILTIN_RULES and rules[name] is BUILTIN_RULES[name]]
    try:
        from .clips_network import ClipsNetwork
    except ImportError:  # pragma: no cover - clipspy is a dependency; a broken install
        return None, "clipspy is not installed (pip install clipspy)"
    try:
        return ClipsNetwork(yaml, builtin), ""
    except (TypeError, ValueError) as exc:
        return None, str(exc)


__all__ = ["BACKENDS", "BackendError", "ExpertaNetwork", "Network", "check_backend", "clips_network"]
