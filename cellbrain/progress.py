"""Progress bars for long commands: tqdm with an ETA on a terminal, nothing otherwise."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any


class Progress:
    """A bar on stderr when ``enabled`` and stderr is a terminal; else every call does nothing."""

    def __init__(
        self, total: int | None, unit: str, *, enabled: bool = True, desc: str | None = None
    ) -> None:
        self._bar: Any = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True
            )

    @property
    def shown(self) -> bool:
        return self._bar is not None

    def update(self, n: int = 1, **postfix: Any) -> None:
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)
            self._bar.update(n)
            # tqdm redraws at most every ``mininterval``: the last step must always show
            if self._bar.total is not None and self._bar.n >= self._bar.total:
                self._bar.refresh()

    def total(self, total: int) -> None:
        """Set (or correct) the number of steps."""
        if self._bar is not None:
            self._bar.total = total
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
