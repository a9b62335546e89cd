from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested():
    tested = {
        "cell_gif",
        "custom_cell",
        "decision_walkthrough",
        "flag_assembly",
        "learn_anticipation",
        "policy_sweep",
        "tool_handover",
    }
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_custom_cell(capsys):
    results = load("custom_cell").main()
    assert [r["policy"] for r in results] == ["fits", "rules"]
    assert all(r["completed"] and r["requests_unanswered"] == 0 for r in results)
    assert all(r["waiting_ready"] > 0 for r in results)  # the plugin's own state ran
    assert "waiting_ready=" in capsys.readouterr().out


def test_decision_walkthrough(capsys):
    report = load("decision_walkthrough").main()
    assert report["Peru/probability"] == [["dark_blue", "white"], ["red"]]
    assert report["Peru/probability"] == report["Peru/rules"]
    assert report["Portugal/engine"] == ["red", "red"]
    assert "France" in capsys.readouterr().out


def test_flag_assembly(capsys):
    out = load("flag_assembly").main(range(1), episodes=1)
    assert set(out) == {"reactive", "probability", "rules", "oracle"}
    assert all(s["completed"] == 1 for s in out.values())
    assert out["reactive"]["flags"] == out["oracle"]["flags"]  # same flags for every policy
    assert out["oracle"]["mean_explicit_requests"] == 0 < out["reactive"]["mean_explicit_requests"]
    assert out["oracle"]["gap_closed"] == 1 and out["reactive"]["gap_closed"] == 0
    assert "gap closed" in capsys.readouterr().out


def test_cell_gif(tmp_path, capsys):
    from PIL import Image

    out = load("cell_gif").main([str(tmp_path / "cell.gif"), "--max-time", "6", "--every", "10"])
    im = Image.open(out)
    assert im.size == (320, 240) and im.n_frames >= 2  # identical frames are merged
    assert "wrote" in capsys.readouterr().out


def test_tool_handover(capsys):
    results = load("tool_handover").main()
    assert [r["built"] for r in results] == [["screws"], ["funnel"], ["charger"], ["lid"]]
    assert all(
        r["wrong_fetches"] == 0 and r["explicit_requests"] == 0 for r in results
    )  # from the grasp alone
    assert "robot brought screws" in capsys.readouterr().out


def test_policy_sweep(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))  # the learning policies' counts
    lines = load("policy_sweep").main(["--seeds", "1", "--out", str(tmp_path)])
    by = {(line["policy"], line["operator"]): line for line in lines}
    assert len(by) == 12 and all(line["n"] == 1 and line["failed"] == 0 for line in lines)
    assert by[("oracle", "default")]["explicit_requests"][0] == 0
    assert by[("reactive", "default")]["explicit_requests"][0] > 0
    assert (tmp_path / "report" / "report.md").is_file()
    assert "12 runs ran, 0 were already stored" in capsys.readouterr().out
    load("policy_sweep").main(["--seeds", "1", "--out", str(tmp_path)])
    assert "0 runs ran, 12 were already stored" in capsys.readouterr().out


def test_learn_anticipation(capsys):
    out = load("learn_anticipation").main(episodes=6, seeds=range(1000, 1002))
    assert out["states_learned"] > 0
    assert out["agent"]["completed"] == out["probability"]["completed"] == 2
    assert out["agent"]["mean_makespan_s"] > 0
    assert "agent" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("name", "argv", "message"),
    [
        (
            "flag_assembly",
            ["abc"],
            "flag_assembly.py: error: argument seeds: expected a whole number, found 'abc'",
        ),
        (
            "learn_anticipation",
            ["0"],
            "learn_anticipation.py: error: argument episodes: expected at least 1, found 0",
        ),
        (
            "cell_gif",
            ["cell.png"],
            "cell_gif.py: error: the animation is written as a GIF: give a path ending in .gif, not 'cell.png'",
        ),
    ],
)
def test_an_example_given_a_bad_argument_says_so_in_one_line(name, argv, message):
    """They ended in a ValueError traceback (cell_gif's after rendering the whole episode)."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), *argv], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2 and done.stderr.splitlines()[-1] == message
