"""`cellbrain validate`: check flag, rule and layout files, all problems at once."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError, Problem
from .cell_options import load_plugins
from .parsing import EXIT_BAD_INPUT

KINDS = (
    "a flag file ('inventory' and 'flags'), a rule file ('rules') or a cell layout ('table', 'robot', ...)"
)


def counted(n: int, noun: str) -> str:
    """``1 rule``, ``2 rules``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def file_kind(path: Path) -> str:
    """'flags' or 'rules' from the file's top-level keys; a ``ConfigError`` if it cannot tell."""
    from .. import _yaml

    root = _yaml.load(path)
    if root is None:
        raise ConfigError(f"file is empty; expected {KINDS}", path=path)
    if not isinstance(root.value, dict):
        raise ConfigError(
            [Problem(str(path), root.line, root.column, f"expected {KINDS}, found {root.type_name()}")]
        )
    keys = set(root.value)
    if "rules" in keys and not keys & {"inventory", "flags"}:
        return "rules"
    if keys & {"inventory", "flags"} and "rules" not in keys:
        return "flags"
    if {"table", "robot", "stock"} <= keys:
        return "layout"
    raise ConfigError(f"cannot tell the file's kind from its keys; expected {KINDS}", path=path)


def warn_undrawable(flags: Any) -> None:
    """A warning for inventory colours the packaged simulator cannot draw (a real cell may not care)."""
    from ..layout import load_layout

    known = load_layout().block_colours()
    for color in (c for c in flags.inventory if c not in known):
        print(
            f"{flags.source}: warning: colour {color!r} has no RGB in the packaged layout: simulate will "
            "refuse it; copy sim/cell.yaml, add it to the palette and pass --layout COPY",
            file=sys.stderr,
        )


def cmd_validate(args: argparse.Namespace) -> int:
    from ..flags import load_flags
    from ..rules import load_rules, never_matching

    load_plugins(args)
    problems: list[Problem] = []
    flag_sets = []
    kinds: dict[Path, str] = {}
    for path in map(Path, args.paths):
        try:
            kind = file_kind(path)
        except ConfigError as exc:
            problems.extend(exc.problems)
            continue
        if kind is None:
            problems.append(
                Problem(
                    str(path),
                    1,
                    1,
                    "cannot tell the file's kind: expected 'inventory' and 'flags' "
                    "(a flag file) or 'rules' (a rule file) at the top level",
                )
            )
            continue
        kinds[path] = kind
    for path, kind in kinds.items():
        if kind != "flags":
            continue
        try:
            fs = load_flags(path)
            flag_sets.append(fs)
            blocks = sum(fs.inventory.values())
            print(f"{path}: ok ({counted(len(fs.flags), 'flag')}, {counted(blocks, 'block')})")
            warn_undrawable(fs)
        except ConfigError as exc:
            problems.extend(exc.problems)
    for path, kind in kinds.items():
        if kind != "layout":
            continue
        from ..layout import load_layout

        try:
            load_layout(path)
            print(f"{path}: ok (cell layout)")
        except ConfigError as exc:
            problems.extend(exc.problems)
    against = flag_sets[0] if len(flag_sets) == 1 else None
    for path, kind in kinds.items():
        if kind != "rules":
            continue
        try:
            rs = load_rules(path, flags=against)
            note = (
                f" against {against.source}"
                if against
                else "; colours not checked: give one flag file with it (cellbrain validate FLAGS RULES)"
            )
            print(f"{path}: ok ({counted(len(rs), 'rule')}{note})")
            if against is not None:
                for rule, why in never_matching(rs, against):
                    print(
                        f"{path}:{rule.line}: warning: rule {rule.name!r} never fetches: {why}",
                        file=sys.stderr,
                    )
        except ConfigError as exc:
            problems.extend(exc.problems)
    for p in problems:
        print(p, file=sys.stderr)
    return EXIT_BAD_INPUT if problems else 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    p = sub.add_parser("validate", help="check flag and rule files (rules against the flags given)")
    p.add_argument("paths", nargs="+", metavar="PATH")
    p.add_argument("--plugin", action="append", metavar="PATH.py|MODULE", help="conditions of a plugin")
    p.set_defaults(func=cmd_validate)
