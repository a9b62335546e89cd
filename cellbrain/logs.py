"""Logging: cellbrain logs key-value events through stdlib ``logging`` loggers named ``cellbrain.*``.

A library never configures logging on import: cellbrain's loggers are structlog loggers
wrapped around stdlib loggers with their own processors, so the host application's
structlog configuration is never touched and its ``logging`` set-up decides what is shown
(with none, warnings reach stderr, as for any library). The CLI calls ``configure``.
"""

from __future__ import annotations

import datetime
import json as _json
import logging
import sys
from collections.abc import MutableMapping
from typing import Any

import structlog

LEVELS = ("debug", "info", "warning", "error")
_STATE = {"json": False}


def _render(logger: Any, method: str, event: MutableMapping[str, Any]) -> str:
    """One line: ``event key=value ...``, or a JSON object when configured with ``json=True``."""
    if _STATE["json"]:
        stamped = {"level": method, "timestamp": datetime.datetime.now(datetime.UTC).isoformat(), **event}
        return _json.dumps(stamped, sort_keys=True, default=str)
    text = str(event.pop("event", ""))
    return " ".join([text, *(f"{k}={v!r}" for k, v in sorted(event.items()))])


def get_logger(name: str) -> Any:
    """A structlog logger for ``name`` (a ``cellbrain.*`` stdlib logger underneath)."""
    return structlog.wrap_logger(
        logging.getLogger(name),
        processors=[_render],
        wrapper_class=structlog.stdlib.BoundLogger,
        cache_logger_on_first_use=True,
    )


class _Stderr(logging.StreamHandler):  # type: ignore[type-arg,unused-ignore]
    """A handler writing to whatever ``sys.stderr`` is now (tests replace it)."""

    @property  # type: ignore[override,unused-ignore]
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass


def configure(level: str = "warning", *, json: bool = False) -> None:
    """Show cellbrain's log lines of ``level`` and above on stderr (for applications: the CLI)."""
    _STATE["json"] = json
    root = logging.getLogger("cellbrain")
    root.setLevel(getattr(logging, level.upper()))
    for handler in [h for h in root.handlers if isinstance(h, _Stderr)]:
        root.removeHandler(handler)
    handler = _Stderr()
    handler.setFormatter(
        logging.Formatter("%(message)s" if json else "%(levelname)-7s %(name)s: %(message)s")
    )
    root.addHandler(handler)
    root.propagate = False
