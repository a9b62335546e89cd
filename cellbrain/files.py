"""Files the commands read and write: paths checked before any work is done, and writes that
never leave a half-written or lost file."""

from __future__ import annotations

import os
import tempfile
from codecs import BOM_UTF8 as BOM
from pathlib import Path
from typing import Any


def utf8_text(data: bytes, path: str | Path, *, fix: str = "") -> str:
    """``data`` decoded (a leading byte-order mark, as Windows editors write, dropped), or a
    one-line ``ConfigError`` at the line and column of the first byte that is not UTF-8
    (``fix``, if given, is said after it)."""
    mark = len(BOM) if data.startswith(BOM) else 0
    body = data[mark:]
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as exc:
        from .errors import ConfigError, Problem

        line = body.count(b"\n", 0, exc.start) + 1
        before = body[body.rfind(b"\n", 0, exc.start) + 1 : exc.start]
        column = len(before.decode("utf-8", "replace")) + 1
        message = f"not UTF-8 text (byte {mark + exc.start})" + (f"; {fix}" if fix else "")
        raise ConfigError([Problem(str(path), line, column, message)]) from None


def json_document(path: Path, *, invalid: str = "invalid JSON", fix: str = "") -> Any:
    """The JSON value in the file ``path`` (read by :func:`utf8_text`), or a one-line
    ``ConfigError`` at the line and column where it is not JSON (``invalid``: what the message
    calls that; ``fix`` as in ``utf8_text``). ``OSError`` if the file cannot be read."""
    import json

    from .errors import ConfigError, Problem

    try:
        return json.loads(utf8_text(path.read_bytes(), path, fix=fix))
    except json.JSONDecodeError as exc:
        raise ConfigError([Problem(str(path), exc.lineno, exc.colno, f"{invalid}: {exc.msg}")]) from None


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8) to ``path`` via a temporary file renamed over it, so a
    failure leaves the old file intact. A path that is already something other than a regular
    file (``/dev/null``, ``/dev/stdout``, a FIFO) is written into, never replaced.

    ``cellbrain.errors.OutputError`` (an ``OSError``; one line: "cannot write PATH: why") when
    the file cannot be written, e.g. into a folder that cannot be made."""
    try:
        _write_atomic(path, data)
    except OSError as exc:
        from .errors import OutputError

        if isinstance(exc, OutputError):
            raise
        where = f" ({exc.filename})" if exc.filename and str(exc.filename) != str(path) else ""
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}{where}") from exc


def _write_atomic(path: Path, data: str | bytes) -> None:
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if path.exists() and not path.is_file():
        with open(path, "wb") as f:
            f.write(raw)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; keep the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def blocking_file(path: Path) -> Path | None:
    """The first existing ancestor of ``path`` if it is a file, not a directory (else None)."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def why_not_readable(path: Path) -> str:
    """Why ``path``, not a regular file, cannot be read as one: "does not exist", "is a folder,
    not a file" or "is not a regular file" (a device, a FIFO)."""
    if path.is_dir():
        return "is a folder, not a file"
    return "is not a regular file" if path.exists() else "does not exist"


def check_output_file(path: str | Path, what: str, *, folder_exists: bool = False) -> Path:
    """A file path the command may write: not a folder, not under a file, writable (and, with
    ``folder_exists``, in a folder that is already there: for commands that work long first).

    Raises ``CellbrainError`` (one line naming ``what``, e.g. ``--out``) before any work is done.
    """
    from .errors import CellbrainError

    p = Path(path)
    if p.is_dir():
        raise CellbrainError(f"{what} {p}: is a folder; give a file path")
    blocker = blocking_file(p)
    if blocker is not None:
        raise CellbrainError(f"{what} {p}: {blocker} is a file, not a folder")
    existing = next((a for a in (p, *p.parents) if a.exists()), None)
    target = p if p.exists() else existing
    if target is not None and not os.access(target, os.W_OK):
        raise CellbrainError(f"{what} {p}: {target} is not writable")
    if not p.exists() and existing is not None and (why := cannot_create_in(existing)):
        raise CellbrainError(f"{what} {p}: nothing can be created in {existing} ({why})")
    if folder_exists and not p.parent.is_dir():
        raise CellbrainError(f"cannot write {p}: the folder {p.parent} does not exist; create it first")
    return p


def check_output_dir(path: str | Path, what: str) -> Path:
    """A folder the command may create and write into (``CellbrainError`` if it cannot)."""
    from .errors import CellbrainError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CellbrainError(f"{what} {p}: is a file; give a folder")
    blocker = blocking_file(p)
    if blocker is not None:
        raise CellbrainError(f"{what} {p}: {blocker} is a file, not a folder")
    existing = next((a for a in (p, *p.parents) if a.exists()), None)
    if existing is not None and not os.access(existing, os.W_OK | os.X_OK):
        raise CellbrainError(f"{what} {p}: {existing} is not writable")
    if existing is not None and (why := cannot_create_in(existing)):
        raise CellbrainError(f"{what} {p}: nothing can be created in {existing} ({why})")
    return p


def cannot_create_in(folder: Path) -> str | None:
    """Why nothing can be created in ``folder``, or ``None``: tried with an empty folder, made and
    removed at once. ``os.access`` says yes to root everywhere, ``/proc`` and ``/sys`` included."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".cellbrain-probe-", dir=folder))
    except OSError as exc:
        return exc.strerror or str(exc)
    return None
