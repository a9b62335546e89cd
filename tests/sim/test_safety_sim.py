"""The decision loop in the pybullet cell: interlock, failures that end, unreachable stock."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cellbrain.errors import ConfigError
from cellbrain.flags import parse_flags
from cellbrain.generate import rules_from_flags
from cellbrain.sim import SimConfig, Simulation, profile

THIRTEEN = """\
inventory: {red: 3, dark_blue: 2, light_blue: 2, white: 2, yellow: 1, green: 2, orange: 1}
flags:
  France: [dark_blue, white, red]
  Nigeria: [green, white, green]
"""


def test_unreachable_stock_is_rejected_before_any_episode(tmp_path):
    """Regression (item 4): 13 blocks filled slots out of reach; simulate retried them forever."""
    path = tmp_path / "thirteen.yaml"
    path.write_text(THIRTEEN)
    flags = parse_flags(THIRTEEN, path)
    sim = Simulation(SimConfig(flags=flags, rules=rules_from_flags(flags), policy="probability"))
    with pytest.raises(ConfigError) as err:
        sim.setup()
    sim.close()
    assert [(p.line, p.column) for p in err.value.problems] == [(1, 71), (1, 71), (1, 81)]
    first = err.value.problems[0]
    assert first.message.startswith(
        "stock slot 11 (green#1) at (-0.360, 1.243, 0.175) is out of the arm's reach (no IK solution); "
        "10 of the 13 slots of the stock grid in "
    )
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--flags", str(path), "--policy", "reactive"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines()[0].startswith(f"{path}:1:71: stock slot 11 (green#1)")


@pytest.mark.parametrize("operator", ["intruder", "erratic"])
def test_interlock_and_requests_hold_for_hard_operators(flags, rules, operator):
    sim = Simulation(SimConfig(flags=flags, rules=rules, operator=profile(operator)))
    with sim:
        runs = [sim.run_episode(i, 11) for i in range(2)]
    for m in runs:
        assert m["completed"], m["failure"]
        assert m["separation_violations"] == 0
        assert m["requests_unanswered"] == 0
        assert m["lost_blocks"] == 0
    if operator == "intruder":
        assert all(m["safety_stops"] >= 1 for m in runs)
        assert 0 < max(m["stop_latency_s"] for m in runs) <= 0.5


def test_simulate_exits_1_when_an_episode_does_not_complete():
    cmd = [sys.executable, "-m", "cellbrain", "simulate", "--max-time", "3", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 1
    doc = json.loads(proc.stdout)
    assert doc["summary"]["failures"] == {"not finished within 3 s": 1}
    assert proc.stderr.strip() == "cellbrain: episode 0 did not complete: not finished within 3 s"
