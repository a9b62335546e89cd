"""What every command shares: argparse with one-line errors and the exit statuses."""

from __future__ import annotations

import argparse
from typing import NoReturn

from ..arguments import whole_number

EXIT_BAD_INPUT = 2
EXIT_INCOMPLETE = 1  # simulate: some episode did not complete


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of a usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


positive_int = whole_number(1)
