"""Counts of completed flags per operator and flag set, kept in any SQLAlchemy database.

The thesis kept built flags in a database and re-read them; ``FlagCounts`` does the same for
the ``learned`` policy. A count changes by one atomic statement when a flag is completed, so
concurrent writers lose nothing and an interrupted run leaves no half-written record.

The default store is a SQLite file, ``$XDG_DATA_HOME/cellbrain/flag_counts.db`` (else
``~/.local/share/cellbrain/flag_counts.db``); ``postgresql://user@host/db`` works with the
``[postgres]`` extra (psycopg).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from .errors import CellbrainError
from .flags import FlagSet

SCHEME_HINT = "expected a URL such as sqlite:///cell.db or postgresql://user@host/dbname"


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
        from sqlalchemy.engine import make_url
        from sqlalchemy.exc import ArgumentError

        self.url = url or default_store_url()
        try:
            self._url = make_url(self.url)
        except ArgumentError:
            raise CellbrainError(f"malformed store URL {self.url!r}; {SCHEME_HINT}") from None
        self._engine: Any = None
        self._table: Any = None

    @property
    def shown(self) -> str:
        """The URL without its password, for messages."""
        return str(self._url.render_as_string(hide_password=True))

    def setup(self) -> None:
        import sqlalchemy as sa
        from sqlalchemy.exc import NoSuchModuleError, SQLAlchemyError

        if self._url.get_backend_name() == "sqlite" and self._url.database not in (None, "", ":memory:"):
            Path(self._url.database).expanduser().parent.mkdir(parents=True, exist_ok=True)
        try:
            kwargs: dict[str, Any] = (
                {"connect_args": {"timeout": 60}} if self._url.get_backend_name() == "sqlite" else {}
            )
            self._engine = sa.create_engine(self._url, **kwargs)
        except NoSuchModuleError:
            raise CellbrainError(f"no database driver for {self.shown}; {SCHEME_HINT}") from None
        except (ImportError, ModuleNotFoundError) as exc:
            raise CellbrainError(
                f"the driver for {self.shown} is not installed ({exc.name}): "
                "pip install 'cellbrain[postgres]'"
            ) from None
        meta = sa.MetaData()
        self._table = sa.Table(
            "flag_counts",
            meta,
            sa.Column("operator", sa.String(200), primary_key=True),
            sa.Column("flag_set", sa.String(64), primary_key=True),
            sa.Column("flag", sa.String(200), primary_key=True),
            sa.Column("count", sa.Integer, nullable=False),
        )
        try:
            meta.create_all(self._engine)
        except SQLAlchemyError as exc:
            if not self._has_table():  # else another writer created it at the same moment
                cause = getattr(exc, "orig", None) or exc
                reason = str(cause).strip().splitlines()[0]
                raise CellbrainError(f"store {self.shown} is unreachable: {reason}") from None

    def _has_table(self) -> bool:
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        try:
            return bool(sa.inspect(self._engine).has_table("flag_counts"))
        except SQLAlchemyError:
            return False

    def counts(self, operator: str, flag_set: str) -> dict[str, int]:
        """Completed flags by name."""
        import sqlalchemy as sa

        t = self._table
        query = sa.select(t.c.flag, t.c.count).where(t.c.operator == operator, t.c.flag_set == flag_set)
        with self._engine.connect() as conn:
            return {flag: int(n) for flag, n in conn.execute(query)}

    def record(self, operator: str, flag_set: str, flag: str) -> None:
        """One more completed ``flag``: a single atomic upsert (no lost update under concurrency)."""
        t = self._table
        backend = self._url.get_backend_name()
        keys = {"operator": operator, "flag_set": flag_set, "flag": flag}
        if backend in ("sqlite", "postgresql"):
            from sqlalchemy.dialects import postgresql, sqlite

            insert: Any = sqlite.insert if backend == "sqlite" else postgresql.insert
            stmt = insert(t).values(**keys, count=1)
            stmt = stmt.on_conflict_do_update(index_elements=list(keys), set_={"count": t.c.count + 1})
            with self._engine.begin() as conn:
                conn.execute(stmt)
            return
        self._record_generic(keys)

    def _record_generic(self, keys: dict[str, str]) -> None:
        import sqlalchemy as sa
        from sqlalchemy.exc import IntegrityError

        t = self._table
        where = [t.c[k] == v for k, v in keys.items()]
        for _ in range(5):
            try:
                with self._engine.begin() as conn:
                    done = conn.execute(sa.update(t).where(*where).values(count=t.c.count + 1)).rowcount
                    if not done:
                        conn.execute(sa.insert(t).values(**keys, count=1))
                return
            except IntegrityError:  # another writer inserted it first: update instead
                continue

    def close(self) -> None:
        if self._engine is not None:
            self._engine.dispose()
            self._engine = None
