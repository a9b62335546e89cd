"""Flag sets: the inventory of blocks and the flags (stripe sequences) built from it."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from . import _yaml
from ._validate import Problems
from .formats import WRONG_BLOCK as WRONG_BLOCK  # the signal colour "the block is wrong"
from .formats import FlagsFile, whole


@dataclass(frozen=True)
class Flag:
    """A flag: its stripes in assembly order and how often it is built (relative weight)."""

    name: str
    stripes: tuple[str, ...]
    weight: float = 1.0

    def needs(self) -> Counter[str]:
        """Blocks of each colour this flag uses."""
        return Counter(self.stripes)


@dataclass(frozen=True)
class FlagSet:
    """An inventory (colour -> count) and the flags that can be built from it."""

    inventory: Mapping[str, int]
    flags: Mapping[str, Flag]
    source: str = field(default="<memory>", compare=False)

    @property
    def colors(self) -> tuple[str, ...]:
        """Inventory colours, in file order."""
        return tuple(self.inventory)

    def flag(self, name: str) -> Flag:
        """The flag called ``name``; an unknown name raises ``UnknownNameError``."""
        from .errors import UnknownNameError

        if name not in self.flags:
            raise UnknownNameError("flag", name, self.flags)
        return self.flags[name]

    def to_yaml(self) -> str:
        """This flag set in the flags YAML format (loads back to an equal ``FlagSet``)."""
        flags: dict[str, object] = {}
        for name, f in self.flags.items():
            stripes = list(f.stripes)
            flags[name] = stripes if f.weight == 1 else {"stripes": stripes, "weight": f.weight}
        doc = {"inventory": dict(self.inventory), "flags": flags}
        return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, allow_unicode=True)


MAX_BLOCKS = 1000  # blocks of one colour: more than any cell's stock holds
MAX_WEIGHT = 1e12  # weights are relative: a larger one is a typo (and sums overflow)


def load_flags(path: str | Path) -> FlagSet:
    """Load and validate a flags YAML file; every problem is reported in one ``ConfigError``."""
    return parse_flags(_yaml.read_text(path), path)


def parse_flags(text: str, path: str | Path = "<string>") -> FlagSet:
    """Validate flags YAML text (see ``load_flags``)."""
    problems = Problems(path)
    root = _yaml.parse(text, path)
    expected = "a mapping with 'inventory' and 'flags'"
    if root is None:
        problems.fail((1, 1), f"file is empty; expected {expected}")
    if not isinstance(root.value, dict):
        problems.fail(root, f"expected {expected} at the top level, found {root.type_name()}")
    problems.check_keys(root, ("inventory", "flags"), "the flag file", required=("inventory", "flags"))
    inventory, names = _inventory(root.value.get("inventory"), problems)
    flags = _flags(root.value.get("flags"), inventory, names, problems)
    if not problems.items:
        problems.check_shape(root, FlagsFile, "the flag file")
    problems.raise_if_any()
    return FlagSet(inventory=inventory, flags=flags, source=str(path))


def _inventory(node: _yaml.Node | None, problems: Problems) -> tuple[dict[str, int], list[str]]:
    """The valid inventory entries, and every validly named colour (even with a bad count)."""
    inventory: dict[str, int] = {}
    names: list[str] = []
    if node is None:
        return inventory, names
    if not isinstance(node.value, dict) or not node.value:
        problems.add(node, f"expected 'inventory' as a mapping colour -> count, found {node.type_name()}")
        return inventory, names
    for color, count in node.value.items():
        at = node.key_pos[color]
        key = _yaml.Node(color, *at)
        if problems.check_name(key, "a colour") is None:
            continue
        if color == WRONG_BLOCK:
            problems.add(at, f"colour {WRONG_BLOCK!r} is reserved for the wrong-block signal; rename it")
            continue
        names.append(color)
        value = whole(count.value)
        if isinstance(value, bool) or not isinstance(value, int):
            problems.add(count, f"expected a whole number of {color!r} blocks, found {count.type_name()}")
        elif value < 0:
            problems.add(count, f"negative count {value} for {color!r}; use 0 or more")
        elif value > MAX_BLOCKS:
            problems.add(
                count, f"{value} {color!r} blocks is more than a cell holds (at most {MAX_BLOCKS} per colour)"
            )
        else:
            inventory[color] = value
    return inventory, names


def _flags(
    node: _yaml.Node | None, inventory: Mapping[str, int], names: list[str], problems: Problems
) -> dict[str, Flag]:
    flags: dict[str, Flag] = {}
    if node is None:
        return flags
    if not isinstance(node.value, dict) or not node.value:
        problems.add(node, f"expected 'flags' as a mapping name -> stripes, found {node.type_name()}")
        return flags
    seen: dict[tuple[str, ...], str] = {}  # stripes -> the first flag that has them
    for name, spec in node.value.items():
        flag = _flag(name, spec, inventory, names, problems)
        if flag is None:
            continue
        twin = seen.setdefault(flag.stripes, name)
        if twin != name:  # the cell tells flags apart by their stripes only
            problems.add(
                spec,
                f"flag {name!r} has the same stripes as {twin!r} ({', '.join(flag.stripes)}); the cell "
                "cannot tell them apart: keep one (with the weights added)",
            )
            continue
        flags[name] = flag
    return flags


def _flag(
    name: str, spec: _yaml.Node, inventory: Mapping[str, int], names: list[str], problems: Problems
) -> Flag | None:
    weight: float = 1.0
    stripes_node = spec
    if isinstance(spec.value, dict):
        problems.check_keys(spec, ("stripes", "weight"), f"flag {name!r}", required=("stripes",))
        if "stripes" not in spec.value:
            return None
        stripes_node = spec.value["stripes"]
        if "weight" in spec.value:
            w = spec.value["weight"]
            if (
                isinstance(w.value, bool)
                or not isinstance(w.value, (int, float))
                or not 0 < w.value <= MAX_WEIGHT
            ):
                problems.add(
                    w,
                    f"expected a positive weight of at most {MAX_WEIGHT:g} for flag {name!r}, "
                    f"found {w.type_name()}",
                )
            else:
                weight = float(w.value)
    if not isinstance(stripes_node.value, list):
        problems.add(
            stripes_node,
            f"expected flag {name!r} as a list of stripe colours, found {stripes_node.type_name()}",
        )
        return None
    if not stripes_node.value:
        problems.add(stripes_node, f"flag {name!r} has no stripes; list at least one colour")
        return None
    stripes: list[str] = []
    for item in stripes_node.value:
        color = problems.check_name(item, "a stripe colour")
        if color is None:
            return None
        if names and not problems.check_known(item, color, names, "colour"):
            return None
        stripes.append(color)
    flag = Flag(name, tuple(stripes), weight)
    for color, needed in sorted(flag.needs().items()):
        held = inventory.get(color)
        if held is not None and needed > held:
            problems.add(
                stripes_node,
                f"flag {name!r} needs {needed} {color!r} blocks but the inventory holds {held}; "
                "add blocks or drop the flag",
            )
            return None
    return flag
