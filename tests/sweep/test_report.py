"""cellbrain report: the summary statistics, the Markdown table and the charts."""

from __future__ import annotations

import math
import subprocess
import sys

import cv2
import pytest

from cellbrain.sweep import Grid, ResultStore, run_sweep
from cellbrain.sweep.report import markdown, mean_ci, summarize, t95


def test_mean_and_95_percent_interval():
    mean, ci = mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert ci == pytest.approx(4.303 / math.sqrt(3))
    assert math.isnan(mean_ci([4.0])[1])
    assert t95(200) == 1.96 and t95(11) == 2.228


def _rows():
    rows = []
    for policy, spans in (("rules", [40.0, 44.0]), ("reactive", [50.0, 52.0, 54.0])):
        for i, span in enumerate(spans):
            rows.append(
                {"policy": policy, "operator": "default", "status": "ok", "seed": i, "makespan_s": span,
                 "explicit_requests": 1, "wrong_fetches": 0, "completed": True, "human_idle": 0.8,
                 "robot_idle": 0.1, "concurrent_activity": 0.2, "functional_delay": 0.0}
            )  # fmt: skip
    rows.append({"policy": "rules", "operator": "default", "status": "failed", "seed": 9})
    return rows


def test_summary_groups_by_policy_and_operator_and_counts_failures():
    lines = {line["policy"]: line for line in summarize(_rows())}
    assert lines["rules"]["n"] == 2 and lines["rules"]["failed"] == 1
    assert lines["reactive"]["makespan_s"][0] == 52.0
    table = markdown(summarize(_rows()))
    assert "| reactive | default | 3 | 0 | 52 ± 5 |" in table
    assert "| rules | default | 2 | 1 | 42 ± 25 |" in table


def test_report_cli_writes_charts_and_table(tmp_path):
    store = ResultStore(str(tmp_path / "r.db"))
    store.setup()
    grid = Grid(
        policies=("rules", "reactive"), operators=("default", "hasty"), seeds=range(2), physics="kinematic"
    )
    run_sweep(grid, store, workers=0)
    store.close()
    out = tmp_path / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "report", str(tmp_path / "r.db"), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    md = (out / "report.md").read_text()
    for policy in ("rules", "reactive"):
        for operator in ("default", "hasty"):
            assert f"| {policy} | {operator} | 2 | 0 |" in md
    for name in ("makespan_s", "explicit_requests", "wrong_fetches", "human_idle"):
        image = cv2.imread(str(out / f"{name}.png"))
        assert image is not None and image.shape[0] > 200 and image.std() > 10  # a drawn chart
        assert f"({name}.png)" in md


def test_report_of_nothing_is_an_error(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "report",
            str(tmp_path / "none.db"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr
        == f"cellbrain: error: results store {tmp_path / 'none.db'} does not exist (give a sweep's --out)\n"
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["results", "results.parquet"])
def test_report_of_a_folder_says_it_is_a_folder(tmp_path, capsys, name):
    """Regression: a folder given as the results was reported as not existing."""
    from cellbrain.cli import main

    (tmp_path / name).mkdir()
    assert main(["report", str(tmp_path / name), "--out", str(tmp_path / "o")]) == 2
    what = "results file" if name.endswith(".parquet") else "results store"
    hint = "" if name.endswith(".parquet") else " (give a sweep's --out)"
    assert (
        capsys.readouterr().err
        == f"cellbrain: error: {what} {tmp_path / name} is a folder, not a file{hint}\n"
    )
    assert not (tmp_path / "o").exists()


def test_report_of_another_database_is_an_error_and_writes_nothing_there(tmp_path):
    import sqlite3

    from cellbrain.counts import FlagCounts

    db = tmp_path / "counts.db"
    counts = FlagCounts(f"sqlite:///{db}")
    counts.setup()
    counts.close()
    before = db.read_bytes()
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "report", str(db), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr == f"cellbrain: error: sqlite:///{db} holds no sweep results (give a sweep's --out)\n"
    assert db.read_bytes() == before
    with sqlite3.connect(db) as conn:
        assert conn.execute("select name from sqlite_master where type = 'table'").fetchall() == [
            ("flag_counts",)
        ]


def test_intervals_are_clipped_to_what_a_metric_can_take():
    """issue 15, item 10: "1 ± 13 wrong fetches" was drawn below zero."""
    from cellbrain.sweep.report import interval

    rows = [
        {"policy": "rules", "operator": "default", "status": "ok", "wrong_fetches": w, "completed": c}
        for w, c in ((0, True), (2, False))
    ]
    (line,) = summarize(rows)
    assert interval("wrong_fetches", line["wrong_fetches"]) == (0.0, pytest.approx(13.706))
    assert interval("completed", line["completed"]) == (0.0, 1.0)
    table = markdown([line])
    assert "| rules | default | 2 | 0 | – | – | 1 [0, 14] | 0.5 [0, 1] |" in table
