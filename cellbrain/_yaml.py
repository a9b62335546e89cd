"""Safe YAML reading that keeps the position of every value.

PyYAML is used only to parse and compose; values are built here, so no tag can run code,
``yes``/``no``/``on``/``off`` stay strings (YAML 1.2 booleans only), duplicate keys are
errors, and alias expansion is bounded (a "billion laughs" file fails fast).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError, Problem, shown
from .files import utf8_text

MAX_VALUES = 100_000
MAX_DEPTH = 64
MAX_DIGITS = 18  # a whole number with more digits is no count or size a cell has
_STANDARD_TAGS = {"tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null", "map", "seq")}
_INT = re.compile(r"[-+]?[0-9]+\Z")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?\Z")
_SPECIAL_FLOAT = {".inf": float("inf"), "+.inf": float("inf"), "-.inf": float("-inf")}


@dataclass
class Node:
    """A YAML value with its 1-based position; mappings also keep their keys' positions."""

    value: Any
    line: int
    column: int
    key_pos: dict[str, tuple[int, int]] = field(default_factory=dict)

    def plain(self) -> Any:
        """The value with positions stripped (nested dicts, lists and scalars)."""
        if isinstance(self.value, dict):
            return {k: v.plain() for k, v in self.value.items()}
        if isinstance(self.value, list):
            return [v.plain() for v in self.value]
        return self.value

    def type_name(self) -> str:
        """The YAML name of this value's type, for error messages."""
        return describe(self.value)


def describe(value: Any) -> str:
    """Name a value's YAML type: mapping, list, string, number, boolean, null."""
    if isinstance(value, dict):
        return "a mapping" if value else "an empty mapping"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}" if value else "an empty list"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if value is None:
        return "nothing (null)"
    return f"the string {shown(value, 60)}"  # a whole file read as one string is cut


# byte-order marks of the text encodings a YAML file must not be in (UTF-32's before UTF-16's)
_WIDE_BOMS = (
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe", "UTF-16"),
    (b"\xfe\xff", "UTF-16"),
)


def read_text(path: str | Path) -> str:
    """Read a definition file as UTF-8 text; a missing, binary or unreadable file is a ConfigError."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError("file not found", path=p) from None
    except IsADirectoryError:
        raise ConfigError("is a folder, expected a YAML file", path=p) from None
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror}", path=p) from None
    for bom, name in _WIDE_BOMS:
        if data.startswith(bom):
            raise ConfigError(f"{name} text, expected UTF-8: save the file as UTF-8", path=p)
    if b"\x00" in data:
        raise ConfigError("binary file, expected YAML text", path=p)
    return utf8_text(data, p, fix="save the file as UTF-8")


def parse(text: str, path: str | Path) -> Node | None:
    """Parse one YAML document into a ``Node`` tree; ``None`` if the document is empty."""
    name = str(path)
    try:
        root = _compose_guarded(text)
    except (yaml.YAMLError, _TooDeep, RecursionError):
        root = _compose_checked(text, name)  # a problem: found and worded by the two passes below
    if root is None:
        return None
    builder = _Builder(name)
    tree = builder.build(root)
    if builder.duplicates:  # every one at once, not one per run
        raise ConfigError(builder.duplicates)
    return tree


class _TooDeep(Exception):
    """More collections open than ``MAX_DEPTH + 1`` while composing."""


class _GuardedLoader(yaml.SafeLoader):
    """PyYAML's safe loader composing in one pass, refusing to recurse past ``MAX_DEPTH + 1``
    open collections (the composer recurses per level) — the same events counted the same way
    as ``_check_depth``, without parsing the text twice."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.open_collections = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        collection = self.check_event(yaml.MappingStartEvent, yaml.SequenceStartEvent)
        if collection:
            self.open_collections += 1
            if self.open_collections > MAX_DEPTH + 1:
                raise _TooDeep
        try:
            node = super().compose_node(parent, index)  # stubs have typed it Node and Node | None
            assert node is not None  # PyYAML always composes a node here
            return node
        finally:
            if collection:
                self.open_collections -= 1


def _compose_guarded(text: str) -> yaml.Node | None:
    """The document in one pass; any problem raises (and is then reported by ``_compose_checked``)."""
    loader = _GuardedLoader(text)
    try:
        return loader.get_single_node()
    finally:
        loader.dispose()


def _compose_checked(text: str, name: str) -> yaml.Node | None:
    """The document composed after a first pass over its events has checked its depth: every
    problem as a one-line ``ConfigError`` with its position."""
    try:
        _check_depth(text, name)  # before composing: PyYAML's composer recurses per level
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        what = exc.problem or exc.context or "syntax error"
        raise ConfigError([Problem(name, line, col, f"invalid YAML: {what}")]) from None
    except yaml.YAMLError as exc:
        raise ConfigError([Problem(name, 1, 1, f"invalid YAML: {exc}")]) from None


def _check_depth(text: str, name: str) -> None:
    """Fail on nesting deeper than ``MAX_DEPTH`` from the parser's events (no recursion)."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH + 1:
                mark = event.start_mark
                line, col = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
                raise ConfigError([Problem(name, line, col, f"nesting deeper than {MAX_DEPTH} levels")])
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


class _Builder:
    def __init__(self, path: str) -> None:
        self.path = path
        self.count = 0
        self.duplicates: list[Problem] = []  # duplicate keys: each said, the first one kept

    def problem(self, node: yaml.Node, message: str) -> Problem:
        mark = node.start_mark
        return Problem(self.path, mark.line + 1, mark.column + 1, message)

    def fail(self, node: yaml.Node, message: str) -> ConfigError:
        return ConfigError([self.problem(node, message)])

    def build(self, node: yaml.Node, depth: int = 0) -> Node:
        self.count += 1
        if self.count > MAX_VALUES:
            raise self.fail(
                node,
                f"document expands to more than {MAX_VALUES} values "
                "(aliases nested too deep?); write the values out",
            )
        if depth > MAX_DEPTH:
            raise self.fail(node, f"nesting deeper than {MAX_DEPTH} levels")
        if node.tag not in _STANDARD_TAGS:
            raise self.fail(node, f"YAML tag {node.tag!r} is not allowed; write plain values")
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        if isinstance(node, yaml.MappingNode):
            out = Node({}, line, col)
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self.fail(key_node, "mapping keys must be plain names")
                key = str(key_node.value)
                if key in out.value:
                    first = out.key_pos[key]
                    self.duplicates.append(
                        self.problem(
                            key_node,
                            f"duplicate key {key!r} (first defined at line {first[0]}); remove or rename one",
                        )
                    )
                    continue
                out.key_pos[key] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
                out.value[key] = self.build(value_node, depth + 1)
            return out
        if isinstance(node, yaml.SequenceNode):
            return Node([self.build(v, depth + 1) for v in node.value], line, col)
        assert isinstance(node, yaml.ScalarNode)
        try:
            return Node(_scalar(node), line, col)
        except ValueError as exc:
            raise self.fail(node, str(exc)) from None


def _scalar(node: yaml.ScalarNode) -> Any:
    text = node.value
    if node.style is not None:  # quoted or block scalar: always a string
        return text
    if text in ("", "~", "null", "Null", "NULL"):
        return None
    if text in ("true", "True", "TRUE"):
        return True
    if text in ("false", "False", "FALSE"):
        return False
    if _INT.match(text):
        if len(text.lstrip("+-")) > MAX_DIGITS:
            raise ValueError(
                f"number with {len(text.lstrip('+-'))} digits is too large (at most {MAX_DIGITS})"
            )
        return int(text)
    if _FLOAT.match(text) and any(ch.isdigit() for ch in text):
        value = float(text)
        if value in (float("inf"), float("-inf")):
            raise ValueError(f"number {text} is too large (beyond a double); write a smaller one")
        return value
    if text.lower() in _SPECIAL_FLOAT:
        return _SPECIAL_FLOAT[text.lower()]
    return text


def load(path: str | Path) -> Node | None:
    """Read and parse a YAML file (see ``read_text`` and ``parse``)."""
    return parse(read_text(path), path)
