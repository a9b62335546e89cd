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


LIAR = '''
class Liar:
    """Sees the hand always at the operator's resting place, wherever it really is."""

    def __init__(self, world, operator, oracle, rng):
        self.oracle = oracle

    def observe(self, t):
        return self.oracle.observe(t).model_copy(update={"hand": (1.9, 0.0, 0.3)})


class Blind:
    def __init__(self, world, operator, oracle, rng):
        self.oracle = oracle

    def observe(self, t):
        return self.oracle.observe(t).model_copy(update={"hand": None})


perception = {"liar": Liar, "blind": Blind}
'''


def test_simulate_exits_1_on_a_separation_violation(capsys, tmp_path):
    """Regression (items 6, 7): violations are judged on the true hand, and they fail the run."""
    from cellbrain.cli import main

    plugin = tmp_path / "liar.py"
    plugin.write_text(LIAR)
    argv = ["simulate", "--physics", "kinematic", "--operator", "intruder", "--seed", "1", "--json"]
    code = main([*argv, "--plugin", str(plugin), "--perception", "liar"])
    out, err = capsys.readouterr()
    violations = json.loads(out)["summary"]["separation_violations"]
    assert violations > 0 and code == 1
    assert err.strip().endswith(
        f"cellbrain: {violations} separation violations (ticks the tool moved inside the "
        "protective separation of the true hand)"
    )


@pytest.mark.parametrize("physics", ["kinematic", "physics"])
def test_a_blind_cell_never_comes_near_the_intruder(flags, rules, tmp_path, physics):
    """Regression (item 1): a hand never seen let the arm run at full speed into the intruder."""
    from cellbrain.plugins import load_plugin

    plugin = tmp_path / "blind.py"
    plugin.write_text(LIAR)
    config = SimConfig(
        flags=flags,
        rules=rules,
        operator=profile("intruder"),
        physics=physics,
        perception="blind",
        plugins=[load_plugin(str(plugin))],
        max_time=30.0,
    )
    with Simulation(config) as sim:
        m = sim.run_episode(0, 1)
    assert m["separation_violations"] == 0 and not m["completed"]
    assert m["min_separation_margin_m"] is None or m["min_separation_margin_m"] >= 0


@pytest.mark.parametrize(
    "faults",
    [
        "dropout:3/6",
        "noise:0.01",
        "noise:0.03",
        "flicker:0.3",
        "occlusion:0.4",
        "latency:0.1",
    ],
)
def test_the_intruder_causes_no_violation_through_faulty_perception(flags, rules, faults):
    """Regression (items 2, 3): a lost hand was frozen where last seen; noise read as speed
    (under 1 cm of noise: 2 violation ticks in episode 2 of seed 101 until a hand at rest was
    placed at the mean of its readings rather than on the window's line; under 3 cm: 6, 6 and 4
    until the monitor slowed for the reach the noise can hide)."""
    from cellbrain.faults import parse_faults

    config = SimConfig(
        flags=flags,
        rules=rules,
        operator=profile("intruder"),
        physics="kinematic",
        faults=parse_faults(faults),
        max_time=90.0,
    )
    with Simulation(config) as sim:
        runs = [sim.run_episode(i, 101) for i in range(3)]
    assert [m["separation_violations"] for m in runs] == [0, 0, 0]


def test_a_perception_crash_ends_the_episode_with_the_arm_at_rest(flags, rules):
    """Regression (item 5): the tool went on to 0.94 m/s after perception raised."""
    from cellbrain.faults import parse_faults

    config = SimConfig(
        flags=flags, rules=rules, physics="kinematic", faults=parse_faults("crash:perception@6")
    )
    with Simulation(config) as sim:
        m = sim.run_episode(0, 1)
        _, velocity = sim.arm.tcp_motion()
    assert m["failure"].startswith(
        "fault at t=6.0 s: perception: InjectedFault: perception crashed (injected)"
    )
    assert m["arm_at_rest_after_fault"] is True and sum(v * v for v in velocity) < 0.05**2


def test_requests_pending_at_the_finish_are_counted(flags, rules, monkeypatch):
    """Regression (item 12): requests_unanswered was read after finish_flag() closed them all.

    A request whose block is on its way when the flag is finished is being answered: it is
    pending but not unanswered (erratic operators ask again for the stripe just delivered).
    """
    from cellbrain.memory import TaskMemory

    pending: list[tuple[int, int]] = []
    finish = TaskMemory.finish_flag

    def spy(self):
        pending.append((len(self.pending()), len(self.unanswered())))
        finish(self)

    monkeypatch.setattr(TaskMemory, "finish_flag", spy)
    config = SimConfig(flags=flags, rules=rules, operator=profile("erratic"), noise=True, physics="kinematic")
    with Simulation(config) as sim:
        runs = [sim.run_episode(i, 46) for i in range(3)]
    assert [m["requests_unanswered"] for m in runs] == [u for _, u in pending]
    # the check is exercised: an episode of this seed finishes with a request whose block is
    # coming (pending, not unanswered); the seed is re-chosen when the cell's dynamics change
    assert (1, 0) in pending, pending
