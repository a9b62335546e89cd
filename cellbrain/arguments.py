"""Argument types for the command line: whole numbers and finite numbers within bounds."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def whole_number(least: int, expected: str | None = None, most: int = 2**32 - 1) -> Callable[[str], int]:
    """An argparse type: a whole number from ``least`` to ``most`` (``expected`` words the bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text) if len(text) < 30 else None
        except ValueError:
            value = None
        if value is None:
            raise argparse.ArgumentTypeError(f"expected a whole number, found {text[:30]!r}")
        if value < least:
            raise argparse.ArgumentTypeError(f"expected {expected or f'at least {least}'}, found {value}")
        if value > most:
            raise argparse.ArgumentTypeError(f"expected at most {most}, found {value}")
        return value

    return parse


def bounded_float(least: float, most: float, what: str = "a number") -> Callable[[str], float]:
    """An argparse type: a finite number above ``least`` and at most ``most`` (``what`` words it)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, found {text[:30]!r}") from None
        if not (math.isfinite(value) and least < value <= most):
            raise argparse.ArgumentTypeError(
                f"expected {what} above {least:g} and at most {most:g}, found {text}"
            )
        return value

    return parse


SEED = whole_number(0, "a seed of 0 or more")
MAX_SECONDS = 86_400.0  # the longest episode a simulation runs, in simulated seconds: a day
MAX_TIME = bounded_float(0.0, MAX_SECONDS)  # --max-time
