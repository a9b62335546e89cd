"""Rule files: anticipation rules ("when this situation, fetch that") as data."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import _yaml, formats
from ._validate import Problems, control_character
from .conditions import CONDITIONS, Range
from .errors import suggest
from .flags import FlagSet
from .formats import SALIENCE_RANGE, SIDES, keys, required, whole

WHEN_KEYS = keys(formats.When)  # the built-in conditions
RULE_KEYS = keys(formats.Rule)
RULE_REQUIRED = required(formats.Rule)
THEN_KEYS = keys(formats.Then)
MAX_RULES = 100_000


@dataclass(frozen=True)
class When:
    """The situation a rule matches; ``None`` means "any".

    ``extra`` holds the registered conditions that are not built-in, as sorted
    ``(name, value)`` pairs (a ``float`` condition's value may be a ``Range``).
    """

    delivered: tuple[str, ...] | None = None
    rejected: tuple[str, ...] | None = None  # sorted: matched as a set
    grasped: str | None = None
    min_confidence: float | None = None
    user_side: str | None = None
    holding: str | None = None
    extra: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class RuleSpec:
    """One anticipation rule: when ``when`` holds, propose fetching ``fetch``; with ``fetch``
    empty (``then: {anticipate: false}``), propose nothing: no rule of lower salience anticipates
    and the robot waits to be asked; with ``decline`` (``then: {decline: REASON}``), decline the
    pending requests with that reason."""

    name: str
    when: When
    fetch: str
    salience: int = 0
    line: int = field(default=0, compare=False)
    decline: str = ""  # ``then: {decline: REASON}``: pending requests are declined with it

    @property
    def holds_back(self) -> bool:
        """True for a ``then: {anticipate: false}`` rule."""
        return not self.fetch and not self.decline


@dataclass(frozen=True)
class RuleSet:
    """The rules of one file, in file order."""

    rules: tuple[RuleSpec, ...]
    source: str = field(default="<memory>", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rules", tuple(self.rules))  # a list given is kept as a tuple

    def __len__(self) -> int:
        return len(self.rules)

    def first_stripe_signals(self) -> list[RuleSpec]:
        """The rules that match only at a flag's first stripe (``delivered: []``) on a signal
        besides the task (``grasped``, ``user_side``, ``holding`` or a registered condition):
        written for a first stripe the robot anticipates, which a policy does only when told
        (``anticipate_first``); the operator asks for it otherwise."""
        return [r for r in self.rules if r.when.delivered == () and _reads_signal(r.when)]

    def to_yaml(self) -> str:
        """These rules in the rules YAML format."""
        return yaml.safe_dump(
            {"rules": [_rule_doc(r) for r in self.rules]},
            sort_keys=False,
            default_flow_style=None,
            width=100,
        )


def never_matching(rules: RuleSet, flags: FlagSet) -> list[tuple[RuleSpec, str]]:
    """The rules that cannot match or cannot fetch in a cell stocked with ``flags``' inventory,
    each with why: a ``delivered`` list that takes more blocks of a colour than the inventory
    holds, or a ``fetch`` of a colour whose every block ``delivered`` already took."""
    out = []
    for rule in rules.rules:
        used = Counter(rule.when.delivered or ())
        short = sorted(c for c, n in used.items() if n > flags.inventory.get(c, 0))
        if short:
            c = short[0]
            held = flags.inventory.get(c, 0)
            why = f"'delivered' takes {used[c]} {c!r} blocks and the inventory holds {held}"
        elif rule.fetch and used[rule.fetch] >= flags.inventory.get(rule.fetch, 0):
            why = f"it fetches {rule.fetch!r} once 'delivered' has taken every {rule.fetch!r} block"
        else:
            continue
        out.append((rule, why))
    return out


def _reads_signal(when: When) -> bool:
    """Does a rule read something besides the task (delivered, rejected)?"""
    return bool(when.extra) or any(v is not None for v in (when.grasped, when.user_side, when.holding))


def _yaml_value(v: Any) -> Any:
    if isinstance(v, Range):
        return {k: b for k, b in (("min", v.min), ("max", v.max)) if b is not None}
    return list(v) if isinstance(v, tuple) else v


def _rule_doc(rule: RuleSpec) -> dict[str, Any]:
    fields = {k: v for k, v in vars(rule.when).items() if k != "extra"}
    when = {k: _yaml_value(v) for k, v in [*fields.items(), *rule.when.extra] if v is not None}
    doc: dict[str, Any] = {"name": rule.name, "when": when}
    if rule.decline:
        doc["then"] = {"decline": rule.decline}
    else:
        doc["then"] = {"fetch": rule.fetch} if rule.fetch else {"anticipate": False}
    if rule.salience:
        doc["salience"] = rule.salience
    return doc


def load_rules(path: str | Path, flags: FlagSet | None = None) -> RuleSet:
    """Load and validate a rules YAML file; with ``flags``, colours are checked against it."""
    return parse_rules(_yaml.read_text(path), path, flags=flags)


def parse_rules(text: str, path: str | Path = "<string>", flags: FlagSet | None = None) -> RuleSet:
    """Validate rules YAML text (see ``load_rules``)."""
    problems = Problems(path)
    root = _yaml.parse(text, path)
    if root is None:
        problems.fail((1, 1), "file is empty; expected a mapping with a 'rules' list")
    if not isinstance(root.value, dict):
        problems.fail(
            root, f"expected a mapping with a 'rules' list at the top level, found {root.type_name()}"
        )
    problems.check_keys(root, ("rules",), "the rule file", required=("rules",))
    items = root.value.get("rules")
    rules: list[RuleSpec] = []
    if items is not None and not isinstance(items.value, list):
        problems.add(items, f"expected 'rules' as a list of rules, found {items.type_name()}")
    elif items is not None:
        seen: dict[str, int] = {}
        colors = flags.colors if flags is not None else None
        for item in items.value:
            rule = _rule(item, problems, colors)
            name_node = item.value.get("name") if isinstance(item.value, dict) else None
            name = name_node.value if name_node is not None else None
            if name_node is not None and isinstance(name, str):
                if name in seen:
                    problems.add(
                        name_node,
                        f"duplicate rule name {name!r} (first used at line {seen[name]}); "
                        "rule names must be unique",
                    )
                    continue
                seen[name] = name_node.line
            if rule is not None:
                rules.append(rule)
        if len(items.value) > MAX_RULES:
            problems.add(items, f"{len(items.value)} rules; at most {MAX_RULES} fit in one file")
    if not problems.items:
        problems.check_shape(root, formats.RulesFile, "the rule file")
    problems.raise_if_any()
    return RuleSet(tuple(rules), source=str(path))


def _rule(item: _yaml.Node, problems: Problems, colors: tuple[str, ...] | None) -> RuleSpec | None:
    if not isinstance(item.value, dict):
        problems.add(
            item, f"expected a rule (a mapping with 'name', 'when', 'then'), found {item.type_name()}"
        )
        return None
    raw_name = item.value.get("name")
    label = (
        f"rule {raw_name.value!r}" if raw_name is not None and isinstance(raw_name.value, str) else "a rule"
    )
    before = len(problems.items)
    problems.check_keys(item, RULE_KEYS, label, required=RULE_REQUIRED)
    name = _rule_name(raw_name, problems)
    when = _when(item.value.get("when"), problems, colors, label)
    then = _then(item.value.get("then"), problems, colors, label)
    fetch, decline = then if then is not None else (None, "")
    salience = 0
    if "salience" in item.value:
        node = item.value["salience"]
        lo, hi = SALIENCE_RANGE
        value = whole(node.value)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            problems.add(
                node,
                f"expected salience of {label} as a whole number from {lo} to {hi}, found {node.type_name()}",
            )
        else:
            salience = value
    if when is not None and fetch and when.rejected and fetch in when.rejected:
        problems.add(item.value["then"], f"{label} fetches {fetch!r}, which its 'rejected' list refuses")
    if len(problems.items) > before or name is None or when is None or fetch is None:
        return None
    return RuleSpec(name, when, fetch, salience, line=item.line, decline=decline)


def _rule_name(node: _yaml.Node | None, problems: Problems) -> str | None:
    if node is None:
        return None
    if isinstance(node.value, str) and node.value.strip():
        if bad := control_character(node.value):
            what = f"found the control character {bad} in it"
            problems.add(node, f"expected the rule name as printable text, {what}")
            return None
        return node.value
    problems.add(node, f"expected the rule name as text, found {node.type_name()}")
    return None


def _color(node: _yaml.Node, problems: Problems, colors: tuple[str, ...] | None, what: str) -> str | None:
    color = problems.check_name(node, what)
    if color is None:
        return None
    if colors is not None and not problems.check_known(node, color, colors, "colour"):
        return None
    return color


def _color_list(
    node: _yaml.Node, problems: Problems, colors: tuple[str, ...] | None, key: str
) -> tuple[str, ...] | None:
    if not isinstance(node.value, list):
        problems.add(node, f"expected '{key}' as a list of colours, found {node.type_name()}")
        return None
    out = [_color(item, problems, colors, f"a colour in '{key}'") for item in node.value]
    if any(c is None for c in out):
        return None
    return tuple(c for c in out if c is not None)


def _extra(node: _yaml.Node, name: str, kind: type, problems: Problems) -> tuple[bool, Any]:
    """Validate the value of a registered (non built-in) condition."""
    v = node.value
    if kind is float:
        if isinstance(v, dict):
            problems.check_keys(node, ("min", "max"), f"'{name}'")
            bounds: dict[str, float] = {}
            for key in ("min", "max"):
                b = v.get(key)
                if b is not None and (isinstance(b.value, bool) or not isinstance(b.value, (int, float))):
                    problems.add(b, f"expected '{name}' {key} as a number, found {b.type_name()}")
                    return False, None
                if b is not None:
                    bounds[key] = float(b.value)
            if not bounds:
                problems.add(node, f"expected '{name}' as {{min: a, max: b}} with at least one bound")
                return False, None
            if "min" in bounds and "max" in bounds and bounds["min"] > bounds["max"]:
                problems.add(node, f"'{name}' has min {bounds['min']:g} above max {bounds['max']:g}")
                return False, None
            return True, Range(bounds.get("min"), bounds.get("max"))
        if not isinstance(v, bool) and isinstance(v, (int, float)):
            return True, float(v)
        problems.add(node, f"expected '{name}' as a number or {{min: a, max: b}}, found {node.type_name()}")
        return False, None
    ok = isinstance(v, kind) and (kind is bool or not isinstance(v, bool))
    if not ok:
        problems.add(node, f"expected '{name}' as {kind.__name__}, found {node.type_name()}")
        return False, None
    return True, v


def _when(
    node: _yaml.Node | None, problems: Problems, colors: tuple[str, ...] | None, label: str
) -> When | None:
    if node is None:
        return None
    if node.value is None:
        return When()
    if not isinstance(node.value, dict):
        problems.add(node, f"expected 'when' of {label} as a mapping, found {node.type_name()}")
        return None
    known = CONDITIONS.names()
    for key in node.value:
        if key not in known:
            hint = suggest(key, known)
            tip = (
                f"did you mean {hint!r}?"
                if hint
                else f"known: {', '.join(known)}; if it is a plugin's condition, load the plugin (--plugin)"
            )
            problems.add(node.key_pos[key], f"unknown key {key!r} in 'when' of {label}; {tip}")
    v = node.value
    fields: dict[str, Any] = {}
    ok = True
    extra = []
    for key, value in v.items():
        if key in CONDITIONS and not CONDITIONS.get(key).builtin:
            good, parsed = _extra(value, key, CONDITIONS.get(key).type, problems)
            ok &= good
            extra.append((key, parsed))
    fields["extra"] = tuple(sorted(extra, key=lambda kv: kv[0]))
    if "delivered" in v:
        fields["delivered"] = _color_list(v["delivered"], problems, colors, "delivered")
        ok &= fields["delivered"] is not None
    if "rejected" in v:
        rejected = _color_list(v["rejected"], problems, colors, "rejected")
        fields["rejected"] = tuple(sorted(set(rejected))) if rejected is not None else None
        ok &= rejected is not None
    if "holding" in v:
        fields["holding"] = _color(v["holding"], problems, colors, "the colour in 'holding'")
        ok &= fields["holding"] is not None
    if "grasped" in v:
        fields["grasped"] = problems.check_name(v["grasped"], "the object in 'grasped'")
        ok &= fields["grasped"] is not None
    if "min_confidence" in v:
        c = v["min_confidence"]
        if isinstance(c.value, bool) or not isinstance(c.value, (int, float)) or not 0 <= c.value <= 1:
            problems.add(c, f"expected 'min_confidence' between 0 and 1, found {c.type_name()}")
            ok = False
        elif "grasped" not in v:
            problems.add(c, "'min_confidence' needs 'grasped' beside it (the object it applies to)")
            ok = False
        else:
            fields["min_confidence"] = float(c.value)
    if "user_side" in v:
        s = v["user_side"]
        if s.value not in SIDES:
            problems.add(s, f"expected 'user_side' to be 'left' or 'right', found {s.type_name()}")
            ok = False
        else:
            fields["user_side"] = s.value
    return When(**fields) if ok else None


def _then(
    node: _yaml.Node | None, problems: Problems, colors: tuple[str, ...] | None, label: str
) -> tuple[str, str] | None:
    """(colour to fetch, decline reason) of a rule's ``then``: ("", "") holds back; None if bad."""
    if node is None:
        return None
    if not isinstance(node.value, dict):
        problems.add(
            node, f"expected 'then' of {label} as a mapping like {{fetch: red}}, found {node.type_name()}"
        )
        return None
    problems.check_keys(node, THEN_KEYS, f"'then' of {label}")
    given = [k for k in THEN_KEYS if k in node.value]
    if len(given) != 1:
        what = "nothing" if not given else " and ".join(repr(k) for k in given)
        problems.add(
            node,
            f"'then' of {label} needs one of fetch: COLOUR, anticipate: false or decline: REASON, "
            f"found {what}",
        )
        return None
    if given == ["decline"]:
        reason = node.value["decline"]
        if not isinstance(reason.value, str) or not reason.value.strip():
            problems.add(reason, f"'decline' of {label} needs the reason as text, found {reason.type_name()}")
            return None
        if bad := control_character(reason.value):
            what = f"found the control character {bad}"
            problems.add(reason, f"'decline' of {label} needs the reason as printable text, {what}")
            return None
        return "", reason.value.strip()
    if given == ["anticipate"]:
        value = node.value["anticipate"]
        if value.value is not False:
            problems.add(
                value,
                f"'anticipate' of {label} can only be false (anticipating is what happens when no "
                f"rule holds back); found {value.type_name()}",
            )
            return None
        return "", ""
    color = _color(node.value["fetch"], problems, colors, "the colour to fetch")
    return (color, "") if color is not None else None
