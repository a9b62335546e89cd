"""SQLAlchemy databases named by URL, with one-line errors (the flag counts and sweep results)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .errors import CellbrainError
from .files import blocking_file

SCHEME_HINT = "expected a URL such as sqlite:///cell.db or postgresql://user@host/dbname"


class Database:
    """A database at ``url``. Construction parses the URL; ``connect(meta)`` creates the tables.

    A malformed URL, a missing driver and an unreachable database are ``CellbrainError``s
    (one line, password hidden).
    """

    def __init__(self, url: str) -> None:
        from sqlalchemy.engine import make_url
        from sqlalchemy.exc import ArgumentError

        self.url = url
        try:
            self.parsed = make_url(url)
        except ArgumentError:
            raise CellbrainError(f"malformed store URL {url!r}; {SCHEME_HINT}") from None
        self.engine: Any = None

    @property
    def shown(self) -> str:
        """The URL without its password, for messages."""
        return str(self.parsed.render_as_string(hide_password=True))

    @property
    def backend(self) -> str:
        return str(self.parsed.get_backend_name())

    def connect(self, meta: Any, *, create: bool = True) -> bool:
        """Connect and create ``meta``'s tables (a writer racing to create them is fine).

        With ``create=False`` nothing is written; the result says whether the tables exist.
        """
        import sqlalchemy as sa
        from sqlalchemy.exc import NoSuchModuleError, SQLAlchemyError

        name = self.parsed.database
        is_file = self.backend == "sqlite" and name not in (None, "", ":memory:")
        if is_file and not create and not Path(str(name)).expanduser().is_file():
            return False  # reading: a file that is not there holds nothing (and is not made)
        if is_file:
            folder = Path(str(name)).expanduser().parent
            blocker = blocking_file(Path(str(name)).expanduser())
            if blocker is not None:
                raise CellbrainError(f"store {self.shown}: {blocker} is a file, not a folder")
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                why = exc.strerror or exc
                raise CellbrainError(f"store {self.shown}: cannot create {folder} ({why})") from None
        try:
            kwargs: dict[str, Any] = {"connect_args": {"timeout": 60}} if self.backend == "sqlite" else {}
            self.engine = sa.create_engine(self.parsed, **kwargs)
        except NoSuchModuleError:
            raise CellbrainError(f"no database driver for {self.shown}; {SCHEME_HINT}") from None
        except (ImportError, ModuleNotFoundError) as exc:
            fix = (
                "pip install 'cellbrain[postgres]'"
                if str(exc.name).split(".")[0] == "psycopg"  # the extra's driver, the default one
                else f"install the Python package that provides {exc.name!r} (the driver SQLAlchemy uses)"
            )
            raise CellbrainError(
                f"the driver for {self.shown} is not installed ({exc.name}): {fix}"
            ) from None
        try:
            with self.engine.connect():
                pass
            present = set(sa.inspect(self.engine).get_table_names())  # a corrupt file fails here
        except SQLAlchemyError as exc:
            raise self._unreachable(exc) from None
        if not create:
            self._check_columns(meta, present)
            return all(name in present for name in meta.tables)
        try:
            meta.create_all(self.engine)
        except SQLAlchemyError as exc:
            if not all(self._has_table(name) for name in meta.tables):  # else another writer won
                raise self._unreachable(exc) from None
        self._check_columns(meta, set(meta.tables))
        for table in meta.tables.values():  # found now, not after the first result is lost
            try:
                with self.engine.begin() as conn:
                    conn.execute(sa.delete(table).where(sa.false()))
            except SQLAlchemyError as exc:
                cause = getattr(exc, "orig", None) or exc
                reason = str(cause).strip().splitlines()[0]
                raise CellbrainError(f"store {self.shown} cannot be written: {reason}") from None
        return True

    def _check_columns(self, meta: Any, present: set[str]) -> None:
        """A table that exists must have the columns cellbrain writes (else a one-line error)."""
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        for name, table in meta.tables.items():
            if name not in present:
                continue
            try:
                found = {c["name"] for c in sa.inspect(self.engine).get_columns(name)}
            except SQLAlchemyError as exc:
                raise self._unreachable(exc) from None
            missing = sorted(set(table.columns.keys()) - found)
            if missing:
                raise CellbrainError(
                    f"store {self.shown}: table {name!r} lacks the columns {', '.join(missing)}; "
                    "it was not written by this version of cellbrain: give another store"
                )

    def failure(self, exc: Exception, doing: str) -> CellbrainError:
        """A one-line error for a database error while ``doing`` something."""
        cause = getattr(exc, "orig", None) or exc
        reason = str(cause).strip().splitlines()[0]
        return CellbrainError(f"store {self.shown}: {doing} failed: {reason}")

    def _unreachable(self, exc: Exception) -> CellbrainError:
        cause = getattr(exc, "orig", None) or exc
        reason = str(cause).strip().splitlines()[0]
        return CellbrainError(f"store {self.shown} is unreachable: {reason}")

    def _has_table(self, name: str) -> bool:
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        try:
            return bool(sa.inspect(self.engine).has_table(name))
        except SQLAlchemyError:
            return False

    def upsert(self, table: Any, keys: list[str], values: dict[str, Any], update: dict[str, Any]) -> None:
        """Insert ``values``, or on a key conflict set ``update``: one atomic statement."""
        if self.backend in ("sqlite", "postgresql"):
            from sqlalchemy.dialects import postgresql, sqlite

            insert: Any = sqlite.insert if self.backend == "sqlite" else postgresql.insert
            stmt = insert(table).values(**values).on_conflict_do_update(index_elements=keys, set_=update)
            with self.engine.begin() as conn:
                conn.execute(stmt)
            return
        self._upsert_generic(table, keys, values, update)

    def _upsert_generic(
        self, table: Any, keys: list[str], values: dict[str, Any], update: dict[str, Any]
    ) -> None:
        import sqlalchemy as sa
        from sqlalchemy.exc import IntegrityError

        where = [table.c[k] == values[k] for k in keys]
        for _ in range(5):
            try:
                with self.engine.begin() as conn:
                    if not conn.execute(sa.update(table).where(*where).values(**update)).rowcount:
                        conn.execute(sa.insert(table).values(**values))
                return
            except IntegrityError:  # another writer inserted it first: update instead
                continue

    def close(self) -> None:
        if self.engine is not None:
            self.engine.dispose()
            self.engine = None
