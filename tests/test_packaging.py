"""The wheel carries the default flags and rules and finds them when installed elsewhere."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (whl,) = out.glob("cellbrain-*.whl")
    return whl


def test_wheel_contains_defaults(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "cellbrain/_assets/flags/default.yaml" in names
    assert "cellbrain/_assets/rules/default.yaml" in names
    assert "cellbrain/_assets/sim/ur10e.urdf" in names
    assert "cellbrain/_assets/sim/cell.yaml" in names
    assert not any(n.startswith(("tests/", "sim/", "examples/")) for n in names)


def test_installed_wheel_finds_its_defaults(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    code = (
        "import cellbrain, cellbrain.assets as a;"
        "f = cellbrain.load_flags(a.default_flags_path());"
        "r = cellbrain.load_rules(a.default_rules_path(), flags=f);"
        "print(a.default_flags_path().parent.parent.name, len(f.flags), len(r))"
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["_assets", "14", "30"]
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "validate", str(target / "cellbrain/_assets/flags/default.yaml")],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


def test_installed_wheel_simulates_with_packaged_defaults(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--policy", "oracle", "--target", "Peru", "--json"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    import json

    (episode,) = json.loads(proc.stdout)["episodes"]
    assert episode["completed"] and episode["built"] == ["red", "white", "red"]
