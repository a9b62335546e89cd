"""The one exception hierarchy of cellbrain, and did-you-mean suggestions."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path


class CellbrainError(Exception):
    """Root of every error cellbrain raises on purpose."""


@dataclass(frozen=True)
class Problem:
    """One problem found in a definition file, at a 1-based line and column."""

    path: str
    line: int
    column: int
    message: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.column}: {self.message}"


class ConfigError(CellbrainError, ValueError):
    """A definition (flags, rules, layout, model or dataset file) is invalid.

    Carries every problem found; ``.path``, ``.line`` and ``.column`` are the first one's.
    """

    def __init__(self, problems: Sequence[Problem] | str, *, path: str | Path = "<input>") -> None:
        if isinstance(problems, str):
            problems = [Problem(str(path), 1, 1, problems)]
        if not problems:
            raise ValueError("ConfigError needs at least one problem")
        self.problems: tuple[Problem, ...] = tuple(problems)
        first = self.problems[0]
        self.path = first.path
        self.line = first.line
        self.column = first.column
        super().__init__("\n".join(str(p) for p in self.problems))


class UnknownNameError(CellbrainError, LookupError):
    """A name (policy, perception source, state, ...) is not in its registry."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(unknown_message(kind, name, self.valid))

    def __str__(self) -> str:
        return str(self.args[0])


class MachineDefinitionError(CellbrainError, TypeError):
    """A ``StateMachine`` subclass is defined wrongly (raised when the class is created)."""


class PluginError(CellbrainError):
    """A plugin module could not be loaded or defines a name of the wrong kind."""


class CellRuntimeError(CellbrainError, RuntimeError):
    """Something went wrong while a cell was running (not a definition problem)."""


class PolicyError(CellRuntimeError):
    """A policy failed inside a tick: its ``candidates()`` or ``standby()`` raised, or answered
    out of contract. ``__cause__`` is the policy's own exception; a cell's fault names the stage
    ``policy`` and that exception (``fault at t=3.9 s: policy: ZeroDivisionError: ...``)."""


class ArmError(CellRuntimeError):
    """The arm backend could not do what it was asked (unreachable target, lost block)."""


class OutputError(CellbrainError, OSError):
    """A file could not be written; the file that was there, if any, is as it was."""


def suggest(name: str, valid: Iterable[str]) -> str | None:
    """The closest valid name to ``name``, if one is close enough (none for a value that is
    not a string: ``None`` where a name was expected)."""
    if not isinstance(name, str):
        return None
    matches = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return matches[0] if matches else None


def shown(value: object, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters (``...`` at the end): a found value in a message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def described(value: object) -> str:
    """``shown(value)`` and its type: ``'far' (a str)``, ``1 (an int)``."""
    kind = type(value).__name__
    return f"{shown(value)} ({'an' if kind[0] in 'aeiou' else 'a'} {kind})"


def defined_at(function: object) -> str:
    """``file.py:LINE`` where a Python function was defined ("" for other callables)."""
    code = getattr(function, "__code__", None)
    return f"{code.co_filename}:{code.co_firstlineno}" if code is not None else ""


def unknown_message(kind: str, name: str, valid: Iterable[str]) -> str:
    """``unknown policy 'probabilty'; did you mean 'probability'? (valid: ...)``."""
    valid = sorted(valid)
    hint = suggest(name, valid)
    text = f"unknown {kind} {name!r}"
    if hint:
        text += f"; did you mean {hint!r}?"
    return f"{text} (valid: {', '.join(valid)})"


def raised_at(exc: BaseException) -> str:
    """`` (file.py:LINE)`` of the innermost frame an exception was raised in ("" if none)."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    return f" ({frames[-1].filename.rsplit('/', 1)[-1]}:{frames[-1].lineno})" if frames else ""
