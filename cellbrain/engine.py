"""The knowledge engine of a cell: snapshot in, rules fire, decisions out."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from ._experta import Fact, Rule, build_engine, freeze
from .conditions import CONDITIONS, Condition
from .errors import PolicyError, described
from .events import RobotSnapshot
from .facts import (
    Accepted,
    Anticipate,
    Ask,
    Decline,
    Fetch,
    Grasped,
    Halt,
    Hover,
    InHand,
    Intent,
    Prepare,
    Proposal,
    Rejected,
    Request,
    Robot,
    Safety,
    Stock,
    Task,
    Tick,
    Uncertain,
    UserSide,
    Value,
    decision_order,
)
from .logs import get_logger
from .memory import TaskMemory
from .networks import BackendError, ExpertaNetwork, Network, check_backend, clips_network
from .observations import Observation
from .orchestration import BUILTIN_RULES
from .policies.base import Candidate, Policy, RuleCompiledPolicy, checked, checked_standby, eligible
from .safety import CLEAR, SafetyStatus

log = get_logger("cellbrain.engine")
FactKey = tuple[str, frozenset[tuple[Any, Any]]]
FactSpec = tuple[type[Fact], tuple[tuple[str, Any], ...]]  # a fact's class and field items
SITUATION_FACTS = frozenset(
    {"Task", "Accepted", "Rejected", "Stock", "Grasped", "UserSide", "InHand", "Anticipate", "Value"}
)


UNORDERED = (Ask, Decline)  # several of one tick come from one rule's activations: by content


def canonical_order(decision: Fact) -> tuple[int, tuple[str, ...]]:
    """Sort key of a tick's decisions: a built-in decision's place (``decision_order``); asks
    and declines among themselves by content, so that no backend's agenda order shows."""
    if isinstance(decision, UNORDERED):
        return decision_order(decision), tuple(sorted(f"{k}={v}" for k, v in decision.items()))
    return decision_order(decision), ()


def value_names(pattern: object) -> set[str] | None:
    """The condition names a rule's ``Value`` patterns match (``None``: a name that is not a
    literal, so any condition may be read)."""
    if isinstance(pattern, Value):
        name = pattern.get("name")
        return {name} if isinstance(name, str) else None
    names: set[str] = set()
    if isinstance(pattern, tuple):
        for p in pattern:
            found = value_names(p)
            if found is None:
                return None
            names |= found
    return names


def reads_tick(pattern: object) -> bool:
    """True if a rule (or pattern) constrains or binds a ``Tick`` fact's values."""
    if isinstance(pattern, Tick):
        return len(pattern) > 0
    if isinstance(pattern, tuple):  # Rule, NOT, AND, OR, ... are tuples of patterns
        return any(reads_tick(p) for p in pattern)
    return False


def _rules_by_name(extra_rules: object) -> dict[str, Rule]:
    """``extra_rules`` (a mapping name -> rule, or rules) by name; ``TypeError`` naming what is
    not an Experta rule (a rule the engine was given but never ran would be a silent no-op)."""
    what = "extra_rules must be Experta rules (cellbrain.experta.Rule), in a list or by name"
    if isinstance(extra_rules, Mapping):
        items = [(str(k), r) for k, r in extra_rules.items()]
    elif isinstance(extra_rules, Iterable) and not isinstance(extra_rules, (str, bytes)):
        items = [(getattr(r, "__name__", f"extra_{i}"), r) for i, r in enumerate(extra_rules)]
    else:
        raise TypeError(f"{what}, found {described(extra_rules)}")
    bad = [f"{name!r} is {described(rule)}" for name, rule in items if not isinstance(rule, Rule)]
    if bad:
        raise TypeError(f"{what}: {'; '.join(bad)}")
    return dict(items)


class Engine:
    """Wraps an Experta engine: syncs facts from snapshots, runs rules, returns decisions.

    Perception and memory facts that stop being true are retracted; facts derived during a
    tick (candidates, decisions) are retracted after it, so nothing stale can fire a rule.

    Each tick: working memory is made equal to the snapshot, a new ``Tick`` is declared and
    the rules run. When working memory did not change and no rule reads ``Tick``'s values
    (``reads_tick``), running again would fire the same rules on the same facts, so the
    previous decisions are returned instead (``skip_unchanged=False`` turns this off; rule
    actions are assumed to depend only on what they matched and on working memory).
    """

    def __init__(
        self,
        policy: Policy | None = None,
        *,
        extra_rules: Mapping[str, Rule] | Iterable[Rule] = (),
        builtin_rules: bool = True,
        skip_unchanged: bool = True,
        conditions: Iterable[Condition] | None = None,
        backend: str = "auto",
    ) -> None:
        self.policy = policy
        self.backend = check_backend(backend)
        self.extra_rules = _rules_by_name(extra_rules)
        self.builtin_rules = builtin_rules
        self.skip_unchanged = skip_unchanged
        self.conditions = list(conditions) if conditions is not None else None  # None: the registry's
        self._policy_key: object = None
        self._embeds: tuple[object, bool] = (object(), False)
        self._policy_best: list[FactSpec] = []
        self._policy_standby: dict[str, float] = {}
        self.time_rules: list[str] = []  # rules reading Tick values: no tick is skipped
        self.value_names: set[str] | None = None  # conditions the rules read (None: any)
        self._engine: Network | None = None
        self._built: tuple[str, dict[str, Rule]] = ("", {})  # what self._engine was built from
        self._fresh = False  # the network is as a reset left it: nothing declared, nothing run
        self._synced: dict[FactKey, tuple[object, FactSpec]] = {}  # key -> (handle, spec)
        self._ticks = 0
        self._last: list[Fact] | None = None
        self._last_inputs: tuple[object, ...] | None = None  # what the last snapshot was built from
        self._situation: frozenset[FactKey] | None = None
        self._situation_n = 0
        self._warned: set[str] = set()
        self.skipped = 0

    # -- lifecycle ----------------------------------------------------------------------

    def rules(self) -> dict[str, Rule]:
        """Every rule the engine runs: built-in, policy (if it embeds rules), then extra."""
        rules: dict[str, Rule] = dict(BUILTIN_RULES) if self.builtin_rules else {}
        if isinstance(self.policy, RuleCompiledPolicy):
            rules.update(self.policy.engine_rules())
        rules.update(self.extra_rules)
        return rules

    def setup(self) -> None:
        """Build the Rete network (done on first tick if not called).

        The network of the last setup is kept when the rules are the same objects (building it
        is most of an episode's set-up); a reset network starts exactly as a new one does.
        """
        rules = self.rules()
        self.time_rules = sorted(name for name, rule in rules.items() if reads_tick(rule))
        read: set[str] | None = set()
        for rule in rules.values():
            found = value_names(rule)
            read = None if found is None or read is None else read | found
        self.value_names = read  # None: every condition may be read
        backend, built = self._built
        if (
            self._engine is None
            or backend != self.backend
            or rules.keys() != built.keys()
            or any(rules[k] is not built[k] for k in rules)
        ):
            self._engine = self._network(rules)
            self._built = (self.backend, rules)
            self._engine.reset()
        elif not self._fresh:  # a network just reset (nothing declared since) needs no other reset
            self._engine.reset()
        snapshot = list(self._synced.items())
        self._synced = {}
        self._last = self._last_inputs = None
        self._situation = None
        for key, (_, spec) in snapshot:
            declared = self._engine.declare(*spec)
            if declared is not None:
                self._synced[key] = (declared, spec)
        self._fresh = not self._synced

    def _network(self, rules: dict[str, Rule]) -> Network:
        """The match network for these rules, of the backend asked for (see ``networks``)."""
        if self.backend != "experta":
            extra = [name for name in self.extra_rules if name in rules]
            network, why = clips_network(rules, self.policy, extra)
            if network is not None:
                return network
            if self.backend == "clips":
                raise BackendError(
                    f"the clips backend cannot run this cell: {why}; use backend 'experta' or 'auto'"
                )
        return ExpertaNetwork(rules)

    @property
    def network(self) -> str:
        """The backend the rules run on (``clips`` or ``experta``; set up on first use)."""
        if self._engine is None:
            self.setup()
        assert self._engine is not None
        return self._engine.backend

    def restart(self, policy: Policy | None = None) -> None:
        """Start over with an empty working memory (a new episode), optionally with a new policy."""
        if policy is not None:
            self.policy = policy
        self._synced, self._ticks, self._situation_n, self.skipped = {}, 0, 0, 0
        self._policy_key, self._policy_best, self._policy_standby = None, [], {}
        self.setup()

    def reload(self, policy: Policy | None = None) -> None:
        """Hot reload: rebuild the engine (optionally with a new policy), keep working memory."""
        if policy is not None:
            self.policy = policy
        # the policy's last answer and the last decisions were the old policy's and rules'
        self._policy_key, self._policy_best, self._last, self._situation = None, [], None, None
        self._policy_standby = {}
        self._last_inputs = None
        self.setup()
        log.info("engine reloaded", rules=len(self.rules()), facts=len(self._synced))

    @property
    def reads_intent(self) -> bool:
        """Does the policy read the reach's evidence (``reads_intent = True``)? Only then is
        it handed ``intent_evidence`` and ``intent_progress``, and asked again as they change."""
        return bool(getattr(self.policy, "reads_intent", False))

    @property
    def embeds_policy(self) -> bool:
        """True if the policy contributes Experta rules instead of ranked candidates."""
        policy = self.policy
        if self._embeds[0] is not policy:  # a Protocol isinstance check is slow: once per policy
            self._embeds = (policy, isinstance(policy, RuleCompiledPolicy))
        return self._embeds[1]

    @property
    def skips(self) -> bool:
        """True if an unchanged tick may return the previous decisions (see the class doc)."""
        return self.skip_unchanged and not self.time_rules

    # -- one tick -----------------------------------------------------------------------

    def snapshot_facts(
        self, obs: Observation, memory: TaskMemory, robot: RobotSnapshot, safety: SafetyStatus = CLEAR
    ) -> list[Fact]:
        """The perception and task-memory facts that are true now."""
        return [cls(**dict(values)) for cls, values in self._snapshot(obs, memory, robot, safety)]

    def _reads(self, name: str) -> bool:
        """True if some rule may read the condition ``name``."""
        return self.value_names is None or name in self.value_names

    def _values(self, obs: Observation, memory: TaskMemory) -> dict[str, object]:
        """The registered conditions' values now (those rules or policies may read)."""
        values: dict[str, object] = {}
        for cond in self.conditions if self.conditions is not None else CONDITIONS.extras():
            if CONDITIONS.sources.get(cond.name) == "cellbrain" and not self._reads(cond.name):
                continue  # cellbrain's own extra keys (``waited``) cost a tick only for rules reading them
            value = cond.accept(cond.value(obs, memory))
            if value is not None:
                values[cond.name] = value
        return values

    @staticmethod
    def _inputs(
        obs: Observation,
        memory: TaskMemory,
        robot: RobotSnapshot,
        safety: SafetyStatus,
        values: dict[str, object],
    ) -> tuple[object, ...]:
        """Everything ``_snapshot`` reads, cheap to compare: equal inputs, equal snapshot."""
        return (
            tuple(obs.stock.items()),
            obs.uncertain,
            obs.intent,
            obs.hovers,
            obs.user_side,
            obs.grasped,
            obs.in_hand,
            tuple(memory.delivered),
            tuple(memory.rejected),
            tuple(memory.requests),
            tuple(memory.unavailable.items()),
            robot,
            safety.clear,
            "" if safety.clear else safety.reason,
            tuple(values.items()),
        )

    def _snapshot(
        self,
        obs: Observation,
        memory: TaskMemory,
        robot: RobotSnapshot,
        safety: SafetyStatus,
        values: dict[str, object] | None = None,
    ) -> list[FactSpec]:
        """What ``snapshot_facts`` returns, as (fact class, field items): cheap to compare."""
        stock = memory.stock(obs.stock)
        specs: list[FactSpec] = [(Stock, (("color", c), ("count", n))) for c, n in sorted(stock.items())]
        specs += [(Uncertain, (("color", c),)) for c in obs.uncertain]
        if obs.intent:
            specs.append((Intent, (("color", obs.intent),)))
        specs += [(Hover, (("color", h.color), ("seq", h.seq))) for h in obs.hovers]
        if obs.user_side:
            specs.append((UserSide, (("side", obs.user_side),)))
        if obs.grasped is not None:
            g = obs.grasped
            specs.append(
                (Grasped, (("object", g.object), ("confidence", g.confidence), ("unsure", g.unsure)))
            )
        if obs.in_hand:
            specs.append((InHand, (("color", obs.in_hand),)))
        specs.append(
            (Safety, (("clear", safety.clear), ("reason", safety.reason if not safety.clear else "")))
        )
        if values is None:
            values = self._values(obs, memory)
        specs += [(Value, (("name", name), ("value", freeze(value)))) for name, value in values.items()]
        delivered = tuple(memory.delivered)
        specs.append((Task, (("delivered", delivered), ("rejected", tuple(sorted(set(memory.rejected)))))))
        specs += [(Accepted, (("color", c), ("position", i))) for i, c in enumerate(delivered)]
        specs += [(Rejected, (("color", c),)) for c in memory.rejected]
        specs += [(Request, (("color", c),)) for c in memory.requests]
        specs.append((Robot, tuple(vars(robot).items())))
        if self.policy is not None and (delivered or self.policy.anticipates_first):
            specs.append((Anticipate, ()))
            if not self.embeds_policy:
                context = {
                    "grasped": obs.grasped.object if obs.grasped else None,
                    "confidence": obs.grasped.confidence if obs.grasped else 0.0,
                    "user_side": obs.user_side,
                    "holding": obs.in_hand,
                    "intent": obs.intent,
                    **values,
                }
                if self.reads_intent:  # the reach's evidence changes every tick the hand moves
                    context["intent_evidence"] = obs.intent_evidence
                    context["intent_progress"] = obs.intent_progress
                rejected = tuple(memory.rejected)
                key = (delivered, rejected, tuple(sorted(stock.items())), tuple(sorted(context.items())))
                if key != self._policy_key:  # re-derive only when the situation changed
                    try:
                        ranked, self._policy_standby = self._ask_policy(
                            self.policy, delivered=delivered, rejected=rejected, stock=stock, **context
                        )
                    except Exception as exc:
                        what = f"{type(exc).__name__}: {exc}"
                        raise PolicyError(f"policy {self.policy.name!r}: {what}") from exc
                    self._warn_unknown_colours([c.color for c in ranked], stock)
                    self._warn_unknown_colours(self._policy_standby, stock)
                    self._policy_key = key
                    self._policy_best = [
                        (
                            Proposal,
                            (
                                ("color", c.color),
                                ("score", float(c.score)),
                                ("source", c.source or self.policy.name),
                                ("rank", (0,)),
                            ),
                        )
                        for c in eligible(ranked, rejected, stock)[:1]
                    ]
                specs += self._policy_best
        else:
            self._policy_standby = {}  # no anticipation now: nowhere to prepare for
        return specs

    @staticmethod
    def _ask_policy(policy: Policy, **context: Any) -> tuple[list[Candidate], dict[str, float]]:
        """The policy's checked ranking and, when it ranks nothing, its checked standby weights."""
        ranked = checked(policy.name, policy.candidates(**context))
        standby = getattr(policy, "standby", None)
        if standby is None or ranked:
            return ranked, {}
        return ranked, checked_standby(policy.name, standby(**context))

    def _warn_unknown_colours(self, colors: Iterable[str], stock: dict[str, int]) -> None:
        """A candidate (or standby) colour the stock does not know (a typo, another flag set's
        colour) can never be fetched: the policy then anticipates nothing, which looks like
        ``reactive``. Said once a colour, as a warning."""
        for color in colors:
            if stock and color not in stock and f"candidate:{color}" not in self._warned:
                self._warned.add(f"candidate:{color}")
                log.warning(
                    "policy proposed a colour the stock does not have (ignored)",
                    policy=self.policy.name if self.policy is not None else "",
                    color=color,
                    stock=", ".join(sorted(stock)),
                )

    def _sync(self, specs: list[FactSpec]) -> bool:
        """Make working memory hold exactly these facts; True if anything changed.

        A fact is built only when it is not already in working memory (most ticks build none);
        when the keys differ, something is retracted or declared.
        """
        network = self._engine
        assert network is not None
        wanted = {(cls.__name__, frozenset(items)): (cls, items) for cls, items in specs}
        if wanted.keys() == self._synced.keys():
            return False
        for key in [k for k in self._synced if k not in wanted]:
            network.retract(self._synced.pop(key)[0])
        for key, spec in wanted.items():
            if key not in self._synced:
                declared = network.declare(*spec)
                if declared is not None:
                    self._synced[key] = (declared, spec)
        return True

    def tick(
        self,
        obs: Observation,
        memory: TaskMemory,
        robot: RobotSnapshot | None = None,
        safety: SafetyStatus = CLEAR,
    ) -> list[Fact]:
        """Sync working memory to this snapshot, run the rules, return the decisions made."""
        if self._engine is None:
            self.setup()
        engine = self._engine
        assert engine is not None
        self._fresh = False
        self._ticks += 1
        robot = robot or RobotSnapshot()
        values = self._values(obs, memory)
        inputs = self._inputs(obs, memory, robot, safety, values)
        if self.reads_intent:
            inputs += (tuple(obs.intent_evidence.items()), obs.intent_progress)
        if inputs == self._last_inputs and self._last is not None and self.skips:
            self.skipped += 1  # the same snapshot as last tick, not even built again
            return [d.copy() for d in self._last]
        self._last_inputs = None  # until this tick has decided
        changed = self._sync(self._snapshot(obs, memory, robot, safety, values))
        if not changed and self._last is not None and self.skips:
            # Same working memory as last tick: the rules would decide the same again.
            self.skipped += 1
            self._last_inputs = inputs
            return [d.copy() for d in self._last]
        situation = frozenset(k for k in self._synced if k[0] in SITUATION_FACTS)
        synced = [handle for handle, _ in self._synced.values()]
        if situation != self._situation:
            # Anticipation rules re-derive their candidates from the new situation.
            self._situation = situation
            self._situation_n += 1
            engine.new_situation(self._situation_n, synced)
        decisions, others = engine.fire(Tick(n=self._ticks, t=float(obs.t)), synced)
        for name in others:
            if name not in self._warned:
                self._warned.add(name)
                log.warning(
                    "derived fact retracted after the tick",
                    fact=name,
                    hint="subclass cellbrain.facts.Decision to hand it to the state machine",
                )
        decisions += self._prepare(decisions, memory, robot, safety)
        decisions.sort(key=canonical_order)
        self._last, self._last_inputs = decisions, inputs
        return [d.copy() for d in decisions]

    def _prepare(
        self, decisions: list[Fact], memory: TaskMemory, robot: RobotSnapshot, safety: SafetyStatus
    ) -> list[Fact]:
        """A ``Prepare`` from the policy's ``standby()`` when the machine waits with nothing
        to do: it takes requests, fetches nothing, nothing is asked or decided to be fetched."""
        weights = self._policy_standby
        if (
            not weights
            or not robot.takes_requests
            or robot.fetching
            or memory.requests
            or not safety.clear
            or any(isinstance(d, (Fetch, Halt)) for d in decisions)
        ):
            return []
        colors = tuple(sorted(weights))
        best = max(colors, key=lambda c: (weights[c], c))
        why = f"standby by {self.policy.name if self.policy is not None else '?'}"
        return [Prepare(color=best, colors=colors, weights=tuple(weights[c] for c in colors), why=why)]

    def working_memory(self) -> list[Fact]:
        """Copies of the perception and task-memory facts in working memory."""
        return [cls(**dict(items)) for _, (cls, items) in self._synced.values()]


__all__ = ["Engine", "RobotSnapshot", "build_engine", "reads_tick"]
