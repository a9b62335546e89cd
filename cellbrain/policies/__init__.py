"""Anticipation policies behind one interface, registered by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from ..errors import PluginError, defined_at, described, unknown_message
from ..flags import FlagSet
from ..registry import Registry, summary
from ..rules import RuleSet
from .base import Candidate, Policy, eligible, missing_parts, rank
from .probability import ProbabilityPolicy, ProbabilityTable
from .rulebased import RulePolicy, compile_rule, compile_rules
from .simple import OraclePolicy, ReactivePolicy

PolicyFactory = Callable[..., Policy]
F = TypeVar("F", bound=PolicyFactory)
POLICIES: Registry[PolicyFactory] = Registry("policy")
POLICY_HELP: dict[str, str] = {}
POLICY_SOURCES: dict[str, str] = {}  # name -> "built-in", a plugin, or "python"


def register_policy(name: str, help: str = "", source: str = "python") -> Callable[[F], F]:
    """Decorator registering a policy factory ``f(flags=..., rules=..., **options)``."""

    def add(factory: F) -> F:
        POLICIES.register(name)(factory)
        POLICY_HELP[name] = help or summary(factory.__doc__)
        POLICY_SOURCES[name] = source
        return factory

    return add


@register_policy(
    "reactive", source="built-in", help="never anticipates: every stripe is requested by the operator"
)
def _reactive(flags: FlagSet | None = None, **options: Any) -> ReactivePolicy:
    return ReactivePolicy(flags)


@register_policy(
    "probability", source="built-in", help="P(next | accepted prefix) from the flag set's weights"
)
def _probability(flags: FlagSet | None = None, **options: Any) -> ProbabilityPolicy:
    if flags is None:
        raise TypeError("the probability policy needs flags=")
    return ProbabilityPolicy(flags, anticipate_first=options.get("anticipate_first", False))


@register_policy("rules", "the YAML rules (compiled into Experta rules)", "built-in")
def _rules(flags: FlagSet | None = None, rules: RuleSet | None = None, **options: Any) -> RulePolicy:
    if rules is None:
        raise TypeError(
            "the rules policy needs rules=, a rule set: cellbrain.load_rules(FILE, flags=flags) "
            "(SimConfig(rules=...) in a simulation; the packaged rules are "
            "cellbrain.default_path('rules')), or choose another policy"
        )
    return RulePolicy(rules, flags, anticipate_first=options.get("anticipate_first", False))


@register_policy(
    "learned",
    source="built-in",
    help="the probability table over counts of the flags this operator built (--store)",
)
def _learned(flags: FlagSet | None = None, **options: Any) -> Policy:
    from .learned import make_learned

    return make_learned(flags, **options)


@register_policy(
    "expected",
    source="built-in",
    help="anticipates only when the expected time saved beats the expected cost of a wrong guess",
)
def _expected(flags: FlagSet | None = None, **options: Any) -> Policy:
    from .expected import make_expected

    return make_expected(flags, **options)


@register_policy(
    "bayes",
    source="built-in",
    help="the Bayes action over the flag posterior, weighing costs measured in the simulator (--costs)",
)
def _bayes(flags: FlagSet | None = None, **options: Any) -> Policy:
    from .bayes import make_bayes

    return make_bayes(flags, **options)


@register_policy("oracle", "knows the target flag (upper bound for comparisons)", "built-in")
def _oracle(flags: FlagSet | None = None, **options: Any) -> OraclePolicy:
    return OraclePolicy(flags, target=options.get("target"))


GYM_PREFIX = "gym:"  # ``gym:FILE``: an agent trained on cellbrain/FlagAssembly-v0 (cellbrain.gym)


# every option a built-in policy reads (and the context the simulator and `run` pass to any)
BUILTIN_OPTIONS = (
    "anticipate_first",
    "costs",
    "flags",
    "operator_id",
    "prepare",
    "prior_strength",
    "rules",
    "store",
    "target",
    "timing",
)


def make_policy(name: str, **kwargs: Any) -> Policy:
    """Build the policy registered as ``name`` (``reactive``, ``probability``, ``rules``,
    ``oracle``, ...), or the trained agent of ``gym:FILE`` (``cellbrain.gym``)."""
    if not isinstance(name, str):
        raise TypeError(
            f"a policy name is a string (registered: {', '.join(POLICIES.names())}), found {described(name)}"
        )
    if name.startswith(GYM_PREFIX):
        from ..gym.agent import load_agent_policy

        flags = kwargs.get("flags")
        if flags is None:
            raise TypeError("a gym: policy needs flags=")
        agent: Policy = load_agent_policy(name[len(GYM_PREFIX) :], flags)
        return agent
    factory = POLICIES.get(name)
    if POLICY_SOURCES.get(name) == "built-in":  # a plugin's factory may read options of its own
        unknown = sorted(set(kwargs) - set(BUILTIN_OPTIONS))
        if unknown:
            raise TypeError(f"policy {name!r}: {unknown_message('option', unknown[0], BUILTIN_OPTIONS)}")
    policy: Policy = factory(**kwargs)
    missing = missing_parts(policy)
    if missing:
        where = defined_at(factory)
        raise PluginError(
            f"{where + ': ' if where else ''}policy {name!r}: its factory returned a {type(policy).__name__} "
            f"without {' and '.join(missing)}; give it those (see cellbrain.Policy)"
        )
    return policy


__all__ = [
    "GYM_PREFIX",
    "POLICIES",
    "Candidate",
    "OraclePolicy",
    "Policy",
    "ProbabilityPolicy",
    "ProbabilityTable",
    "ReactivePolicy",
    "RulePolicy",
    "compile_rule",
    "compile_rules",
    "eligible",
    "make_policy",
    "rank",
    "register_policy",
]
