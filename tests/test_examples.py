from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested():
    tested = {"custom_cell", "decision_walkthrough"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_custom_cell(capsys):
    results = load("custom_cell").main()
    assert all(r["completed"] for r in results)
    by = {(r["flag"], r["extra_rule"], r["ready"]): r for r in results}
    for flag in ("Mongolia", "Guatemala", "Ivory Coast"):
        plain = by[(flag, False, False)]
        assert by[(flag, True, False)]["requests"] < plain["requests"]
        ready = by[(flag, False, True)]
        assert ready["ready_moves"] > 0 == plain["ready_moves"]
        assert ready["requests"] == plain["requests"] and ready["built"] == plain["built"]
    assert "Guatemala" in capsys.readouterr().out


def test_decision_walkthrough(capsys):
    report = load("decision_walkthrough").main()
    assert report["Peru/probability"] == [["dark_blue", "white"], ["red"]]
    assert report["Peru/probability"] == report["Peru/rules"]
    assert report["Portugal/engine"] == ["red", "red"]
    assert "France" in capsys.readouterr().out
