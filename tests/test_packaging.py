"""The wheel carries the defaults (flags, rules, sim assets, models) and finds them when installed elsewhere."""

from __future__ import annotations

import json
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


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """Run ``python ARGS`` with only the installed wheel (no checkout) importable, from another folder."""
    base = tmp_path_factory.mktemp("installed")
    target, elsewhere = base / "site", base / "elsewhere"
    elsewhere.mkdir()
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
        return subprocess.run([sys.executable, *args], cwd=elsewhere, env=env, capture_output=True, text=True)

    run.target = target  # type: ignore[attr-defined]
    return run


def test_wheel_contains_defaults(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    for asset in (
        "flags/default.yaml",
        "rules/default.yaml",
        "sim/ur10e.urdf",
        "sim/cell.yaml",
        "sim/operators.yaml",
        "models/grasp_cnn.pt",
        "models/grasp_cnn.json",
        "models/grasp_mlp.pt",
        "models/grasp_mlp.json",
    ):
        assert f"cellbrain/_assets/{asset}" in names, asset
    assert not any(n.startswith(("tests/", "sim/", "examples/")) for n in names)


def test_installed_wheel_finds_its_defaults(installed):
    code = (
        "import cellbrain, cellbrain.assets as a;"
        "f = cellbrain.load_flags(a.default_flags_path());"
        "r = cellbrain.load_rules(a.default_rules_path(), flags=f);"
        "print(a.default_flags_path().parent.parent.name, len(f.flags), len(r))"
    )
    proc = installed("-c", code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["_assets", "14", "30"]
    proc = installed(
        "-m", "cellbrain", "validate", str(installed.target / "cellbrain/_assets/flags/default.yaml")
    )
    assert proc.returncode == 0, proc.stderr


def test_installed_wheel_simulates_with_packaged_defaults(installed):
    proc = installed("-m", "cellbrain", "simulate", "--policy", "oracle", "--target", "Peru", "--json")
    assert proc.returncode == 0, proc.stderr
    (episode,) = json.loads(proc.stdout)["episodes"]
    assert episode["completed"] and episode["built"] == ["red", "white", "red"]


def test_importing_cellbrain_leaves_the_host_logging_alone():
    code = (
        "import structlog, logging\n"
        "structlog.configure(processors=[structlog.processors.JSONRenderer()])\n"
        "before = structlog.get_config()\n"
        "handlers = list(logging.getLogger().handlers)\n"
        "import cellbrain, cellbrain.cell, cellbrain.engine, cellbrain.statemachine\n"
        "cellbrain.Cell\n"
        "assert structlog.get_config() == before, 'structlog reconfigured'\n"
        "assert logging.getLogger().handlers == handlers, 'root handlers changed'\n"
        "assert logging.getLogger('cellbrain').handlers == [], 'cellbrain logger configured'\n"
        "print('ok')\n"
    )
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout == "ok\n", proc.stderr


@pytest.mark.slow
def test_a_fresh_venv_without_extras_simulates_outside_the_checkout(wheel, tmp_path):
    """pip install cellbrain (core dependencies only), then cellbrain simulate, from elsewhere."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)],
        capture_output=True,
        text=True,
    )
    assert pip.returncode == 0, pip.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cellbrain = str(venv / "bin" / "cellbrain")
    proc = subprocess.run(
        [cellbrain, "simulate", "--episodes", "1", "--json"], cwd=elsewhere, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["episodes"][0]["completed"]
    # issue 15, item 6: a plain install records (the Gantt chart needs matplotlib, a core dependency)
    rec = subprocess.run(
        [cellbrain, "simulate", "--physics", "kinematic", "--record", "rec"],
        cwd=elsewhere,
        capture_output=True,
        text=True,
    )
    assert rec.returncode == 0, rec.stderr
    assert (elsewhere / "rec" / "episode_000_gantt.png").stat().st_size > 0
    # ... and reports (a sweep in this process, no Ray, into SQLite; then its charts and table)
    grid = ["--policies", "reactive", "--seeds", "2", "--physics", "kinematic", "--workers", "0"]
    sweep = subprocess.run(
        [cellbrain, "sweep", *grid, "--out", "runs.db", "--json"],
        cwd=elsewhere,
        capture_output=True,
        text=True,
    )
    assert sweep.returncode == 0, sweep.stderr
    assert json.loads(sweep.stdout)["ran"] == 2
    report = subprocess.run(
        [cellbrain, "report", "runs.db", "--out", "report"], cwd=elsewhere, capture_output=True, text=True
    )
    assert report.returncode == 0, report.stderr
    assert "reactive" in (elsewhere / "report" / "report.md").read_text()
    assert list((elsewhere / "report").glob("*.png"))
    # issue 15, item 7: simulate --json says why the expected policy fetched what it fetched
    why = subprocess.run(
        [cellbrain, "simulate", "--policy", "expected", "--physics", "kinematic", "--seed", "1", "--json"],
        cwd=elsewhere,
        capture_output=True,
        text=True,
    )
    assert why.returncode == 0, why.stderr
    decisions = json.loads(why.stdout)["episodes"][0]["decisions"]
    assert any(d["why"].startswith("anticipated by expected: p=") for d in decisions), decisions
    grasp = subprocess.run(
        [cellbrain, "grasp", "evaluate", "--runs", "1"], cwd=elsewhere, capture_output=True, text=True
    )
    assert grasp.returncode == 2
    assert grasp.stderr.startswith(
        "cellbrain: error: grasp models need torch, which is not installed: pip install 'cellbrain[grasp]'"
    )
