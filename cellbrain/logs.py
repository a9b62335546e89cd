"""structlog set-up: key-value lines to stderr by default, JSON lines when asked."""

from __future__ import annotations

import logging
import sys

import structlog

LEVELS = ("debug", "info", "warning", "error")


def _stderr_logger(*args: object) -> structlog.PrintLogger:
    """A logger printing to whatever ``sys.stderr`` is now (it may be replaced, e.g. by tests)."""
    return structlog.PrintLogger(sys.stderr)


def configure(level: str = "warning", *, json: bool = False) -> None:
    """Configure cellbrain's logging once (the CLI calls this; libraries may call it too)."""
    processors: list[structlog.typing.Processor] = [
        structlog.processors.add_log_level,
        structlog.processors.TimeStamper(fmt="iso"),
    ]
    renderer: structlog.typing.Processor = (
        structlog.processors.JSONRenderer(sort_keys=True)
        if json
        else structlog.dev.ConsoleRenderer(colors=False)
    )
    structlog.configure(
        processors=[*processors, renderer],
        wrapper_class=structlog.make_filtering_bound_logger(getattr(logging, level.upper())),
        logger_factory=_stderr_logger,
        cache_logger_on_first_use=False,
    )


def configure_default() -> None:
    """Quiet default for library use (warnings and errors to stderr), unless already configured."""
    if not structlog.is_configured():
        configure("warning")
