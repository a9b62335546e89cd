"""What a simulation runs: its configuration, and the rules it runs by default."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import _yaml
from ..arguments import MAX_SECONDS
from ..errors import ConfigError, UnknownNameError, described
from ..faults import FaultSpec
from ..flags import FlagSet
from ..layout import Layout
from ..plugins import Plugin, plugin_machine, plugin_rules
from ..policies.base import is_number
from ..policies.costs import Costs
from ..rules import RuleSet
from ..statemachine import StateMachine
from .operator import Profile

PERCEPTIONS = ("oracle", "camera")
LEARNING_POLICIES = ("learned", "expected", "bayes")  # policies that read and write the flag-count store
FIRST_STRIPE_POLICIES = ("probability", "rules", "learned")  # told whether to anticipate a first stripe


def section_node(source: str, key: str) -> _yaml.Node | None:
    """The ``key`` mapping of a flag file, for positions in messages (None if unreadable)."""
    if not Path(source).is_file():
        return None
    try:
        root = _yaml.load(source)
    except ConfigError:
        return None
    node = root.value.get(key) if root is not None and isinstance(root.value, dict) else None
    return node if node is not None and isinstance(node.value, dict) else None


def colour_hint(color: str, known: Sequence[str], layout: str) -> str:
    """The message for an inventory colour the simulator cannot draw, and how to give it one."""
    from ..assets import asset

    message = str(UnknownNameError("colour", color, known))
    if Path(layout).resolve() == asset("sim", "cell.yaml").resolve():
        return (
            f"{message}; or copy the packaged layout ({layout}), give {color!r} an RGB in its "
            "palette and pass --layout COPY"
        )
    return f"{message}; or give it an RGB in the palette of {layout}"


def with_plugin_palettes(layout: Layout, plugins: Sequence[Plugin]) -> Layout:
    """``layout`` with the colours the plugins name (their parts, tools, ...) in its palette."""
    extra = {k: v for p in plugins for k, v in p.palette.items()}
    return dataclasses.replace(layout, palette={**layout.palette, **extra}) if extra else layout


def check_colours(flags: FlagSet, layout: Layout) -> None:
    """Every inventory colour must be a named colour or in the layout's palette: ``ConfigError``
    naming each one that is not, at its place in the flag file."""
    from .._validate import Problems

    known = layout.block_colours()
    unknown = [c for c in flags.inventory if c not in known]
    if not unknown:
        return
    problems = Problems(flags.source)
    inventory = section_node(flags.source, "inventory")
    for color in unknown:
        where = inventory.key_pos.get(color, (1, 1)) if inventory is not None else (1, 1)
        problems.add(where, colour_hint(color, known, layout.source))
    problems.raise_if_any()


def simulation_rules(
    flags: FlagSet, *, flags_file: str | None, rules_file: str | None, policy: str
) -> RuleSet | None:
    """The rules a simulation runs: ``rules_file``; else with the packaged flags the packaged
    rules; else, for the ``rules`` policy, rules generated from the flags; else none."""
    from ..assets import default_rules_path
    from ..generate import rules_from_flags
    from ..rules import load_rules

    if rules_file:
        return load_rules(rules_file, flags=flags)
    if not flags_file:
        return load_rules(default_rules_path(), flags=flags)
    return rules_from_flags(flags) if policy == "rules" else None


@dataclass
class SimConfig:
    """What to simulate; building it does no I/O."""

    flags: FlagSet
    rules: RuleSet | None = None
    policy: str = "rules"
    perception: str = "oracle"
    layout: Layout | None = None
    operator: Profile | None = None
    noise: bool = False
    gui: bool = False
    max_time: float = 240.0
    speed_scale: float = 0.6
    realism: str | None = None  # camera perception: "lighting,noise,occlusion"
    plugins: Sequence[Plugin] = ()  # see cellbrain.plugins: rules, machine, policies, ...
    store: str | None = None  # learned policy: SQLAlchemy URL of the flag counts (None: in memory, this run)
    operator_id: str = "default"  # learned policy: whose counts
    prior_strength: float = 10.0  # learned policy: the flag file's weights count as this many flags
    anticipate_first: bool = False  # probability, rules and learned policies: fetch a flag's first stripe too
    operator_flags: FlagSet | None = None  # the simulated operator draws its flags from these weights
    physics: str = "physics"  # or "kinematic": the arm follows its trajectories exactly, no dynamics
    faults: FaultSpec | None = None  # injected faults (``cellbrain.faults``)
    costs: Costs | None = None  # the bayes policy's (``cellbrain.sim.cost_calibration``)
    engine: str = "auto"  # the rules' backend: "clips", "experta" or "auto" (``cellbrain.networks``)

    @property
    def machine(self) -> type[StateMachine]:
        """The state machine class: the last plugin's ``machine``, else the default."""
        return plugin_machine(self.plugins) or StateMachine

    def extra_rules(self) -> dict[str, Any]:
        """The plugins' rules, in plugin order (a later plugin's rule of the same name wins)."""
        return plugin_rules(self.plugins)

    def perception_factories(self) -> dict[str, Callable[..., Any]]:
        """Perception sources the plugins add, by name."""
        out: dict[str, Callable[..., Any]] = {}
        for p in self.plugins:
            out.update(p.perception)
        return out


# field -> (the types it takes, what it is and how a script makes one); the names checked against
# their registries (perception, physics, engine) are said with the valid ones instead
FIELD_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "flags": ((FlagSet,), "a FlagSet: cellbrain.load_flags(PATH)"),
    "rules": ((RuleSet, type(None)), "a RuleSet or None: cellbrain.load_rules(PATH, flags=flags)"),
    "policy": ((str,), "a policy name (cellbrain.policies.POLICIES) or 'gym:FILE'"),
    "layout": ((Layout, type(None)), "a Layout or None: cellbrain.layout.load_layout(PATH)"),
    "noise": ((bool,), "True or False"),
    "gui": ((bool,), "True or False"),
    "realism": ((str, type(None)), "None or a string such as 'lighting,noise'"),
    "store": ((str, type(None)), "None or an SQLAlchemy URL"),
    "operator_id": ((str,), "a string"),
    "anticipate_first": ((bool,), "True or False"),
    "operator_flags": ((FlagSet, type(None)), "a FlagSet or None: cellbrain.load_flags(PATH)"),
    "faults": ((FaultSpec, type(None)), "a FaultSpec or None: cellbrain.faults.parse_faults('noise:0.01')"),
    "costs": ((Costs, type(None)), "Costs or None: cellbrain.policies.costs.Costs.load(PATH)"),
}


def check_types(config: SimConfig) -> None:
    """``TypeError`` naming every field of ``config`` that is not of its type (``FIELD_TYPES``;
    ``plugins`` a sequence of ``Plugin``), all at once: a string where a parsed value belongs
    (``faults="noise:0.01"``) failed later with an ``AttributeError``, or not at all."""
    wrong = []
    for name, (types, what) in FIELD_TYPES.items():
        value = getattr(config, name)
        if not isinstance(value, types):
            wrong.append(f"{name} must be {what}, found {described(value)}")
    plugins = config.plugins
    if (
        isinstance(plugins, (str, bytes))
        or not isinstance(plugins, Sequence)
        or not all(isinstance(p, Plugin) for p in plugins)
    ):
        wrong.append(
            "plugins must be a sequence of Plugin: (cellbrain.plugins.load_plugin(PATH),), "
            f"found {described(plugins)}"
        )
    if wrong:
        raise TypeError(f"SimConfig: {'; '.join(wrong)}")


def check_numbers(config: SimConfig) -> None:
    """``max_time`` and ``speed_scale`` within what a simulation can run: ``ValueError`` naming
    each that is not (a negative ``max_time`` ended every episode at once, unfinished)."""
    wrong = []
    if not is_number(config.max_time) or not 0 < float(config.max_time) <= MAX_SECONDS:
        wrong.append(
            f"max_time must be seconds above 0 and at most {MAX_SECONDS:g}, "
            f"found {described(config.max_time)}"
        )
    if not is_number(config.speed_scale) or not 0 < float(config.speed_scale) <= 1:
        wrong.append(
            "speed_scale must be a fraction of the UR10e's joint speeds above 0 and at most 1, "
            f"found {described(config.speed_scale)}"
        )
    if wrong:
        raise ValueError(f"SimConfig: {'; '.join(wrong)}")


__all__ = [
    "FIRST_STRIPE_POLICIES",
    "LEARNING_POLICIES",
    "PERCEPTIONS",
    "SimConfig",
    "check_colours",
    "check_numbers",
    "check_types",
    "colour_hint",
    "section_node",
    "simulation_rules",
    "with_plugin_palettes",
]
