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
