"""Sweep results in any SQLAlchemy database: one row per run, written the moment it completes."""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..database import Database
from ..errors import CellbrainError
from ..files import why_not_readable
from .grid import Run

TABLE = "sweep_results"
COLUMNS = ("policy", "operator", "flags", "perception", "physics", "seed", "episode")  # the grid's axes


def store_url(spec: str) -> str:
    """A URL for ``spec``: a URL as it is, a path as a SQLite file."""
    return spec if "://" in spec else f"sqlite:///{Path(spec).expanduser().resolve()}"


class ResultStore:
    """The results table at ``url`` (``setup()`` connects; errors are one line)."""

    def __init__(self, url: str) -> None:
        self._db = Database(store_url(url))
        self._table: Any = None

    @property
    def shown(self) -> str:
        return self._db.shown

    def setup(self, *, create: bool = True) -> bool:
        """Connect and create the table; with ``create=False`` write nothing and say whether the
        table exists (the store's other methods need it)."""
        import sqlalchemy as sa

        meta = sa.MetaData()
        self._table = sa.Table(
            TABLE,
            meta,
            sa.Column("key", sa.String(64), primary_key=True),
            *(
                sa.Column(c, sa.Integer if c in ("seed", "episode") else sa.String(300), nullable=False)
                for c in COLUMNS
            ),
            sa.Column("status", sa.String(16), nullable=False),  # "ok" or "failed"
            sa.Column("error", sa.Text, nullable=False),
            sa.Column("config", sa.Text, nullable=False),
            sa.Column("metrics", sa.Text, nullable=False),
            sa.Column("wall_s", sa.Float, nullable=False),
            sa.Column("finished", sa.Float, nullable=False),  # Unix time the row was written
        )
        return self._db.connect(meta, create=create)

    def put(self, run: Run, metrics: dict[str, Any] | None, error: str, wall_s: float) -> None:
        """Store one run's outcome (replacing an earlier failure of the same run)."""
        row = {
            "key": run.key,
            **{c: getattr(run, c) for c in COLUMNS},
            "status": "failed" if error else "ok",
            "error": error,
            "config": json.dumps(run.config(), sort_keys=True),
            "metrics": json.dumps(metrics or {}, sort_keys=True),
            "wall_s": round(wall_s, 4),
            "finished": time.time(),
        }
        update = {k: v for k, v in row.items() if k != "key"}
        from sqlalchemy.exc import SQLAlchemyError

        try:
            self._db.upsert(self._table, ["key"], row, update)
        except SQLAlchemyError as exc:
            raise StoreWriteError(str(self._db.failure(exc, "storing a run")), row) from None

    def finished(self, keys: Iterable[str] | None = None) -> set[str]:
        """Keys of the runs that completed without an error (of ``keys``, if given)."""
        import sqlalchemy as sa

        t = self._table
        from sqlalchemy.exc import SQLAlchemyError

        query = sa.select(t.c.key).where(t.c.status == "ok")
        try:
            with self._db.engine.connect() as conn:
                done = {k for (k,) in conn.execute(query)}
        except SQLAlchemyError as exc:
            raise self._db.failure(exc, "reading the finished runs") from None
        return done if keys is None else done & set(keys)

    def count(self) -> int:
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        try:
            with self._db.engine.connect() as conn:
                return int(conn.execute(sa.select(sa.func.count()).select_from(self._table)).scalar_one())
        except SQLAlchemyError as exc:
            raise self._db.failure(exc, "counting the runs") from None

    def rows(self) -> list[dict[str, Any]]:
        """Every row, metrics flattened into columns (``perception.<name>`` for a perception report)."""
        import sqlalchemy as sa
        from sqlalchemy.exc import SQLAlchemyError

        try:
            with self._db.engine.connect() as conn:
                order = (self._table.c[c] for c in COLUMNS)
                result = conn.execute(sa.select(self._table).order_by(*order))
                raw = [dict(r._mapping) for r in result]
        except SQLAlchemyError as exc:
            raise self._db.failure(exc, "reading the runs") from None
        return [flatten(r, self.shown) for r in raw]

    def close(self) -> None:
        self._db.close()


class StoreWriteError(CellbrainError):
    """A run's row could not be stored; ``row`` is what was to be written."""

    def __init__(self, message: str, row: dict[str, Any]) -> None:
        super().__init__(message)
        self.row = row


def flatten(row: dict[str, Any], store: str = "the store") -> dict[str, Any]:
    """A stored row with its metrics as columns (lists as JSON text)."""
    out = {k: v for k, v in row.items() if k not in ("metrics", "config")}
    try:
        metrics = json.loads(row["metrics"])
    except (TypeError, ValueError):
        metrics = None
    if not isinstance(metrics, dict):
        raise CellbrainError(
            f"{store}: run {row.get('key')!r} has metrics that are not a JSON object; "
            "it was not written by cellbrain sweep"
        )
    for k, v in metrics.items():
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        elif isinstance(v, list):
            out[k] = json.dumps(v)
        elif k not in out:
            out[k] = v
    return out


def parquet_modules(what: str) -> tuple[Any, Any]:
    """``pyarrow`` and ``pyarrow.parquet``, or a one-line error naming the extra for ``what``."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise CellbrainError(f"{what} needs pyarrow: pip install 'cellbrain[parquet]'") from None
    return pa, pq


def export_parquet(rows: list[dict[str, Any]], path: Path) -> None:
    """Write the rows to a Parquet file (atomically; needs the ``parquet`` extra)."""
    pa, pq = parquet_modules("--export .parquet")
    names: list[str] = []
    for r in rows:
        names += [k for k in r if k not in names]
    table = pa.table({n: [r.get(n) for r in rows] for n in names})
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def read_results(spec: str) -> list[dict[str, Any]]:
    """Rows of a results store (URL or SQLite path) or of an exported Parquet file."""
    path = Path(spec)
    if spec.endswith(".parquet"):
        if not path.is_file():
            raise CellbrainError(f"results file {spec} {why_not_readable(path)}")
        _, pq = parquet_modules("reading .parquet")
        try:
            return list(pq.read_table(path).to_pylist())
        except Exception as exc:  # pyarrow raises its own error types
            raise CellbrainError(f"{spec}: not a readable Parquet file ({exc})") from None
    if "://" not in spec and not path.is_file():
        raise CellbrainError(f"results store {spec} {why_not_readable(path)} (give a sweep's --out)")
    store = ResultStore(spec)
    try:
        if not store.setup(create=False):
            raise CellbrainError(f"{store.shown} holds no sweep results (give a sweep's --out)")
        return store.rows()
    finally:
        store.close()
