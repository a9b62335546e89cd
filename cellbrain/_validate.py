"""Collects every problem of a definition before raising, with positions and suggestions."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NoReturn

from ._yaml import Node
from .errors import ConfigError, Problem, suggest
from .formats import CONTROL, NAME_PATTERN, shape_errors

IDENTIFIER = re.compile(NAME_PATTERN.removesuffix("$") + r"\Z")  # "$" would let "red\n" through
_CONTROL = re.compile(f"[{CONTROL}]")


def control_character(text: str) -> str:
    """The first control character in ``text`` as ``U+XXXX`` ("" when there is none)."""
    found = _CONTROL.search(text)
    return f"U+{ord(found.group()):04X}" if found else ""


class Problems:
    """A list of problems in one file, raised together as one ``ConfigError``."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        self.items: list[Problem] = []

    def add(self, at: Node | tuple[int, int], message: str) -> None:
        line, col = (at.line, at.column) if isinstance(at, Node) else at
        self.items.append(Problem(self.path, line, col, message))

    def fail(self, at: Node | tuple[int, int], message: str) -> NoReturn:
        self.add(at, message)
        self.raise_if_any()
        raise AssertionError("unreachable")

    def raise_if_any(self) -> None:
        if self.items:
            ordered = sorted(self.items, key=lambda p: (p.line, p.column))
            raise ConfigError(ordered)

    def check_keys(self, node: Node, allowed: Iterable[str], what: str, required: Iterable[str] = ()) -> None:
        """Report keys of mapping ``node`` not in ``allowed`` and ``required`` keys it lacks."""
        allowed = list(allowed)
        for key in node.value:
            if key not in allowed:
                hint = suggest(key, allowed)
                tip = f"did you mean {hint!r}?" if hint else f"expected one of: {', '.join(allowed)}"
                self.add(node.key_pos[key], f"unknown key {key!r} in {what}; {tip}")
        for key in required:
            if key not in node.value:
                self.add(node, f"{what} has no {key!r}; add it")

    def check_shape(self, root: Node, model: Any, what: str) -> None:
        """Report each way the whole document breaks the format's model (``cellbrain.formats``).

        The loaders' own checks say more and come first; this is what keeps them and the
        JSON Schema from disagreeing: a file a loader passes always has its format's shape.
        """
        for loc, message in shape_errors(model, root.plain()):
            node, path = root, []
            for part in loc:
                value = node.value
                inner = value.get(str(part)) if isinstance(value, dict) else None
                if isinstance(value, list) and isinstance(part, int) and 0 <= part < len(value):
                    inner = value[part]
                if inner is None:
                    break
                node = inner
                path.append(f"[{part}]" if isinstance(part, int) else str(part))
            where = ".".join(path).replace(".[", "[") or "the top level"
            self.add(node, f"{what} does not fit its format at {where}: {message}; see `cellbrain schema`")

    def check_name(self, node: Node, what: str) -> str | None:
        """A snake_case identifier, or ``None`` after reporting what was found instead."""
        value = node.value
        if isinstance(value, str) and IDENTIFIER.match(value):
            return value
        self.add(node, f"expected {what} as a snake_case name, found {node.type_name()}")
        return None

    def check_known(self, node: Node, name: str, known: Iterable[str], what: str) -> bool:
        """Report ``name`` if it is not in ``known``, suggesting the closest."""
        known = list(known)
        if name in known:
            return True
        hint = suggest(name, known)
        tip = f"did you mean {hint!r}?" if hint else f"known: {', '.join(sorted(known))}"
        self.add(node, f"unknown {what} {name!r}; {tip}")
        return False


def numbers(node: Node | None, n: int, problems: Problems, what: str) -> tuple[float, ...] | None:
    if node is None:
        return None
    v = node.value
    if (
        not isinstance(v, list)
        or len(v) != n
        or any(
            isinstance(x.value, bool) or not isinstance(x.value, (int, float)) or not math.isfinite(x.value)
            for x in v
        )
    ):
        problems.add(node, f"expected {what} as a list of {n} finite numbers, found {node.type_name()}")
        return None
    return tuple(float(x.value) for x in v)


def number(node: Node | None, problems: Problems, what: str, positive: bool = True) -> float | None:
    if node is None:
        return None
    v = node.value
    if (
        isinstance(v, bool)
        or not isinstance(v, (int, float))
        or not math.isfinite(v)
        or (positive and v <= 0)
    ):
        kind = "a positive number" if positive else "a finite number"
        problems.add(node, f"expected {what} as {kind}, found {node.type_name()}")
        return None
    return float(v)
