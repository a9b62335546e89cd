"""Progress bars: with an ETA on a terminal, silent with --json or when not a terminal."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import re
import struct
import subprocess
import sys
import termios

import pytest

from cellbrain.progress import Progress

SWEEP = ["sweep", "--seeds", "2", "--physics", "kinematic", "--workers", "0"]
SIMULATE = ["simulate", "--physics", "kinematic", "--episodes", "2", "--seed", "1"]


def _on_a_terminal(args: list[str]) -> str:
    """What a command writes to a terminal (stdout and stderr both on a pty)."""
    main, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))  # a 120-column terminal
    proc = subprocess.Popen([sys.executable, "-m", "cellbrain", *args], stdout=child, stderr=child)
    os.close(child)
    out = b""
    while True:
        try:
            chunk = os.read(main, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    proc.wait(timeout=300)
    os.close(main)
    assert proc.returncode == 0, out.decode(errors="replace")
    return out.decode(errors="replace")


@pytest.mark.parametrize(("args", "unit"), [(SWEEP, "run"), (SIMULATE, "episode")])
def test_a_terminal_gets_a_bar_with_an_eta(tmp_path, args, unit):
    extra = ["--out", str(tmp_path / "s.db")] if args is SWEEP else []
    out = _on_a_terminal([*args, *extra])
    assert re.search(rf"2/2 \[[0-9:]+<[0-9:]+, [ 0-9.?]+(s/{unit}|{unit}/s)", out), out


@pytest.mark.parametrize(("arch", "shown"), [("mlp", "val_loss="), ("gru", " loss=")])
def test_grasp_training_shows_its_epochs(tmp_path, arch, shown):
    from cellbrain.grasp import write_dataset
    from cellbrain.grasp.synth import generate

    write_dataset(tmp_path / "data", generate(users=2, sessions=2, frames=40, seed=3))
    args = ["grasp", "train", "--arch", arch, "--data", str(tmp_path / "data"), "--max-epochs", "2"]
    args += ["--out", str(tmp_path / "m.pt")]
    out = _on_a_terminal(args)
    assert re.search(r"2/2 \[[0-9:]+<[0-9:]+, [ 0-9.?]+(s/epoch|epoch/s)", out), out
    assert shown in out


@pytest.mark.parametrize("args", [SWEEP, SIMULATE])
def test_json_output_has_no_bar(tmp_path, args):
    extra = ["--out", str(tmp_path / "s.db")] if args is SWEEP else []
    out = _on_a_terminal([*args, *extra, "--json"])
    assert "it/s" not in out and "/2 [" not in out, out


def test_no_bar_when_not_a_terminal(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", *SWEEP, "--out", str(tmp_path / "s.db")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and proc.stderr == ""


def test_a_disabled_bar_does_nothing():
    with Progress(3, "x", enabled=False) as bar:
        bar.update(val=1)
        assert not bar.shown


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_last_step_is_always_drawn(monkeypatch):
    """Steps faster than tqdm's redraw interval still end on the final frame (no timing)."""
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with Progress(3, "episode") as bar:
        for _ in range(3):
            bar.update()
        assert bar.shown
    assert "3/3 [" in term.getvalue(), term.getvalue()
