"""Counts of completed flags per operator and flag set, kept in any SQLAlchemy database.

The thesis kept built flags in a database and re-read them; ``FlagCounts`` does the same for
the ``learned`` policy. A count changes by one atomic statement when a flag is completed, so
concurrent writers lose nothing and an interrupted run leaves no half-written record.

A simulation without a store counts in memory (``MEMORY_STORE``): it learns across its own
episodes and forgets at exit, so the same command gives the same result twice. The default
store of ``FlagCounts()`` is a SQLite file, ``$XDG_DATA_HOME/cellbrain/flag_counts.db`` (else
``~/.local/share/cellbrain/flag_counts.db``); ``postgresql://user@host/db`` works with the
``[postgres]`` extra (psycopg).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from .database import Database
from .flags import FlagSet

MEMORY_STORE = "sqlite://"  # an in-memory SQLite database, gone with the process


def default_store_url() -> str:
    """``sqlite:///`` + the documented default file (its folder is created on setup)."""
    base = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return f"sqlite:///{base / 'cellbrain' / 'flag_counts.db'}"


def flag_set_id(flags: FlagSet) -> str:
    """A key for a flag set: its flags and stripes (not its file name or weights)."""
    content = json.dumps(sorted((name, list(f.stripes)) for name, f in flags.flags.items()))
    return hashlib.sha256(content.encode()).hexdigest()[:16]


class FlagCounts:
    """Completed flags per (operator, flag set) in the database at ``url``.

    Construction only parses the URL (a malformed one is a ``CellbrainError``); ``setup()``
    connects and creates the table, and an unreachable database is a ``CellbrainError`` there.
    """

    def __init__(self, url: str | None = None) -> None:
        self.url = url or default_store_url()
        self._db = Database(self.url)
        self._table: Any = None

    @property
    def shown(self) -> str:
        """The URL without its password, for messages."""
        return self._db.shown

    def setup(self) -> None:
        import sqlalchemy as sa

        meta = sa.MetaData()
        self._table = sa.Table(
            "flag_counts",
            meta,
            sa.Column("operator", sa.String(200), primary_key=True),
            sa.Column("flag_set", sa.String(64), primary_key=True),
            sa.Column("flag", sa.String(200), primary_key=True),
            sa.Column("count", sa.Integer, nullable=False),
        )
        self._db.connect(meta)

    def counts(self, operator: str, flag_set: str) -> dict[str, int]:
        """Completed flags by name."""
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        from .errors import CellbrainError

        t = self._table
        query = sa.select(t.c.flag, t.c.count).where(t.c.operator == operator, t.c.flag_set == flag_set)
        try:
            with self._db.engine.connect() as conn:
                rows = list(conn.execute(query))
        except SQLAlchemyError as exc:
            raise self._db.failure(exc, "reading the flag counts") from None
        out: dict[str, int] = {}
        for flag, n in rows:
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise CellbrainError(
                    f"store {self.shown}: flag {flag!r} has the count {n!r}; counts are whole numbers "
                    "of 0 or more: the store was not written by cellbrain (give another --store)"
                )
            out[flag] = n
        return out

    def record(self, operator: str, flag_set: str, flag: str) -> None:
        """One more completed ``flag``: a single atomic upsert (no lost update under concurrency)."""
        t = self._table
        from sqlalchemy.exc import SQLAlchemyError

        keys = {"operator": operator, "flag_set": flag_set, "flag": flag}
        try:
            self._db.upsert(t, list(keys), {**keys, "count": 1}, {"count": t.c.count + 1})
        except SQLAlchemyError as exc:
            raise self._db.failure(exc, f"recording a completed {flag}") from None

    def close(self) -> None:
        self._db.close()
