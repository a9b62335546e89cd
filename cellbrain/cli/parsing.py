"""What every command shares: argparse with one-line errors, did-you-mean for unknown options
and commands, the options of ``cellbrain`` itself after any command, and the exit statuses."""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from typing import Any, NoReturn

from ..arguments import whole_number
from ..errors import suggest
from ..logs import LEVELS

EXIT_BAD_INPUT = 2
EXIT_INCOMPLETE = 1  # simulate: some episode did not complete

_UNPLACED = "_cellbrain_unplaced_by"  # the innermost parser left with arguments it does not take
_CHOICE = re.compile(r"invalid choice: '(?P<found>[^']*)' \(choose from (?P<valid>.*)\)\Z")


def add_global_options(parser: argparse.ArgumentParser, *, defaults: bool) -> None:
    """``--log-level`` and ``--log-json``: with their defaults on ``cellbrain`` itself, and on
    every command without (``argparse.SUPPRESS``), so that one given after the command
    (``cellbrain simulate --log-level info``) sets it and one not given leaves it be."""
    keep: dict[str, Any] = {} if defaults else {"default": argparse.SUPPRESS}
    parser.add_argument(
        "--log-level",
        choices=LEVELS,
        help="log level (default: warning)" if defaults else argparse.SUPPRESS,
        **({"default": "warning"} if defaults else keep),
    )
    parser.add_argument(
        "--log-json",
        action="store_true",
        help="log JSON lines instead of key=value" if defaults else argparse.SUPPRESS,
        **keep,
    )


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of a usage block; an unknown option or
    command is told the closest one of the command it was given to."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {_with_hint(message)} (see {self.prog} --help)\n")

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        ns, extras = super().parse_known_args(args, namespace)
        if extras and getattr(ns, _UNPLACED, None) is None:
            setattr(ns, _UNPLACED, self)  # a command's own parser is asked first
        return ns, extras

    def parse_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> argparse.Namespace:
        ns, extras = self.parse_known_args(args, namespace)
        parser = getattr(ns, _UNPLACED, None) or self
        if hasattr(ns, _UNPLACED):
            delattr(ns, _UNPLACED)
        if extras:
            parser.error(f"unrecognized arguments: {' '.join(extras)}{parser.closest_options(extras)}")
        return ns

    def closest_options(self, extras: Sequence[str]) -> str:
        """``; did you mean --policy?`` for the first unknown option close to one of this parser's."""
        known = [s for action in self._actions for s in action.option_strings if s.startswith("--")]
        for extra in extras:
            if extra.startswith("--"):
                hint = suggest(extra.split("=", 1)[0], known)
                if hint is not None:
                    return f"; did you mean {hint}?"
        return ""


class CommandParser(OneLineParser):
    """The parser of a command (and of a command's command): it also takes ``cellbrain``'s own
    options (see ``add_global_options``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        add_global_options(self, defaults=False)


def _with_hint(message: str) -> str:
    """argparse's message, with a did-you-mean where it refused a choice."""
    m = _CHOICE.search(message)
    if m is None:
        return message
    hint = suggest(m["found"], re.findall(r"'([^']*)'", m["valid"]))
    return f"{message}; did you mean {hint!r}?" if hint is not None else message


positive_int = whole_number(1)
