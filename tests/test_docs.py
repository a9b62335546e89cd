"""Every code block of the tutorials runs: Python is executed, files with a title are written,
shell lines are run with the installed ``cellbrain``, TOML is parsed."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
FENCE = re.compile(r'^```(\w+)(?:\s+title="([^"]+)")?\n(.*?)^```$', re.S | re.M)


def blocks(path: Path) -> list[tuple[str, str | None, str]]:
    return [(m.group(1), m.group(2), m.group(3)) for m in FENCE.finditer(path.read_text())]


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_code_runs(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": f"tutorial_{path.stem}"}
    found = blocks(path)
    assert found, f"{path} has no code blocks"
    for lang, title, code in found:
        if title is not None:
            (tmp_path / title).write_text(code)
        elif lang == "python":
            exec(compile(code, f"{path.name}", "exec"), namespace)  # our own docs
        elif lang == "sh":
            for line in code.splitlines():
                command = line.split("#")[0].strip()
                if not command:
                    continue
                args = shlex.split(command)
                assert args[0] == "cellbrain", f"{path.name}: only cellbrain commands run here: {line}"
                env = dict(os.environ, PYTHONPATH=str(ROOT))
                proc = subprocess.run(
                    [sys.executable, "-m", "cellbrain", *args[1:]], capture_output=True, text=True, env=env
                )
                assert proc.returncode == 0, f"{path.name}: {line}\n{proc.stderr}"
        elif lang == "toml":
            tomllib.loads(code)
        else:
            raise AssertionError(f"{path.name}: a {lang} block that the docs test cannot run")


def test_no_underscore_imports_in_examples_or_docs():
    pattern = re.compile(r"^\s*(from|import)\s+cellbrain(\.\w+)*\._\w+|\._[a-z]\w*\(", re.M)
    for path in [*ROOT.glob("examples/*.py"), *ROOT.glob("docs/**/*.md")]:
        assert not pattern.search(path.read_text()), f"{path} uses a private name"


def test_the_site_builds_strictly(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "site" / "reference" / "index.html").read_text().count("check_machine") >= 1
