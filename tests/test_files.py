from __future__ import annotations

import os
import stat
import threading

import pytest

from cellbrain.cli import main
from cellbrain.files import write_atomic


def test_a_file_is_replaced_whole_and_keeps_usual_permissions(tmp_path):
    path = tmp_path / "out.yaml"
    path.write_text("old")
    write_atomic(path, "new\n")
    assert path.read_text() == "new\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~_umask()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.yaml"]  # no temporary file left


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "out.yaml"
    path.write_text("old")

    def refuse(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="disk full"):
        write_atomic(path, b"new")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.yaml"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_special_file_is_written_into_not_replaced(tmp_path):
    """`-o /dev/null` (or a FIFO, or /dev/stdout) must stay what it is: renaming a temporary
    file over it replaced the system's /dev/null with a regular file when run as root."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as f:
            got.append(f.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    from cellbrain.assets import default_flags_path

    assert main(["rules", "generate", str(default_flags_path()), "-o", str(fifo)]) == 0
    reader.join(timeout=10)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and b"rules:" in got[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_write_that_cannot_make_its_folder_is_one_line_and_an_oserror(tmp_path):
    from cellbrain.errors import CellbrainError, OutputError

    blocker = tmp_path / "plain.txt"
    blocker.write_text("a file, not a folder")
    with pytest.raises(OutputError) as err:
        write_atomic(blocker / "sub" / "out.yaml", "new\n")
    assert isinstance(err.value, OSError) and isinstance(err.value, CellbrainError)
    assert str(err.value).startswith(f"cannot write {blocker / 'sub' / 'out.yaml'}: ")
    assert blocker.read_text() == "a file, not a folder"


def test_a_folder_nothing_can_be_created_in_is_refused_before_the_work(tmp_path, monkeypatch, capsys):
    """`os.access` says yes to root everywhere: `-o /proc/nope/x.yaml` passed the checks and
    ended in a traceback from mkdir; so did `--record`, `report --out` and `grasp synth --out`."""
    import errno
    import tempfile

    from cellbrain.assets import default_flags_path

    def read_only(*_args, **_kw):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    out = tmp_path / "new" / "rules.yaml"
    assert main(["rules", "generate", str(default_flags_path()), "-o", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"cellbrain: error: -o {out}: nothing can be created in {tmp_path} (Read-only file system)\n"
    )
    record = tmp_path / "rec"
    assert main(["simulate", "--physics", "kinematic", "--episodes", "1", "--record", str(record)]) == 2
    assert capsys.readouterr().err == (
        f"cellbrain: error: --record {record}: nothing can be created in {tmp_path} (Read-only file system)\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_store_whose_folder_cannot_be_made_is_one_line(tmp_path, monkeypatch, capsys):
    """The sqlite store's folder was made without a check: a traceback from mkdir."""
    import errno
    import pathlib

    def refuse(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(pathlib.Path, "mkdir", refuse)
    url = f"sqlite:///{tmp_path}/sub/s.db"
    assert main(["sweep", "--physics", "kinematic", "--seeds", "1", "--workers", "0", "--out", url]) == 2
    assert capsys.readouterr().err == (
        f"cellbrain: error: store {url}: cannot create {tmp_path / 'sub'} (Permission denied)\n"
    )
