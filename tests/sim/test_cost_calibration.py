from __future__ import annotations

import json

import pytest

from cellbrain.cli import main
from cellbrain.flags import parse_flags
from cellbrain.policies.costs import Costs
from cellbrain.sim import SimConfig, profile
from cellbrain.sim.cost_calibration import ProbePolicy, calibrate_costs

FLAGS = """
inventory: {red: 3, blue: 3, white: 3}
flags:
  A: {stripes: [red, blue, white], weight: 3}
  B: {stripes: [white, red, blue], weight: 1}
"""


def colors(cands):
    return [c.color for c in cands]


def test_the_probe_does_its_scripted_thing_per_stripe():
    flags = parse_flags(FLAGS)
    target = flags.flag("B")
    wrong_then_wait = ProbePolicy(flags, target, ("wrong-wait", "right"))
    assert colors(wrong_then_wait.candidates()) == ["red"]  # the likeliest wrong colour (A starts red)
    assert wrong_then_wait.candidates(rejected=("red",)) == []  # refused: now it waits to be asked
    assert colors(wrong_then_wait.candidates(delivered=("white",))) == ["red"]  # later: right at once
    wrong_then_right = ProbePolicy(flags, target, ("right", "wrong-right"))
    assert colors(wrong_then_right.candidates(delivered=("white",))) == ["blue"]
    assert colors(wrong_then_right.candidates(delivered=("white",), rejected=("blue",))) == ["red"]
    assert colors(wrong_then_right.candidates(delivered=("white",), stock={"blue": 0, "red": 1})) == ["red"]
    assert ProbePolicy(flags, target, ("wait", "wait")).candidates(delivered=("white",)) == []
    on_intent = ProbePolicy(flags, target, ("intent", "intent"))
    assert on_intent.candidates(intent=None) == on_intent.candidates(intent="red") == []
    assert colors(on_intent.candidates(intent="white")) == ["white"]  # the hand set off to ask for it


@pytest.fixture(scope="module")
def measured(flags):
    config = SimConfig(flags=flags, rules=None, policy="oracle", operator=profile("default"))
    return calibrate_costs(config, episodes=2, seed=3)


def test_calibration_measures_positive_costs(measured):
    for outcome in ("request", "wrong"):
        assert min(getattr(measured, outcome)) > 1.0  # seconds: asking and a wrong fetch both cost
    runs = measured.measured["makespan_s"]
    assert runs["A"][0] < runs["B1"][0] < runs["Ba"][0]  # waiting for more stripes costs more
    assert runs["C1"][0] < runs["Ca"][0] < runs["Da"][0]
    # knowing the request as the hand sets off saves part of asking, never all of it
    assert 0 < measured.request_with_intent[1] < measured.request[1]


def test_costs_command_writes_a_file_that_bayes_runs_on(capsys, tmp_path, measured):
    out = tmp_path / "costs.json"
    assert main(["costs", "--episodes", "2", "--seed", "3", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["out"] == str(out)
    assert 0 < doc["prior_bound"]["gap_closed"] < 1
    costs = Costs.load(out)
    assert costs == measured  # the same seeds measure the same costs
    argv = ["simulate", "--physics", "kinematic", "--policy", "bayes", "--costs", str(out)]
    assert main([*argv, "--episodes", "1", "--seed", "1", "--json"]) == 0
    decisions = json.loads(capsys.readouterr().out)["episodes"][0]["decisions"]
    assert any(d["why"].startswith("anticipated by bayes: expected extra") for d in decisions)


def test_costs_applies_only_to_bayes(capsys, tmp_path):
    assert main(["simulate", "--policy", "expected", "--costs", str(tmp_path / "c.json")]) == 2
    assert capsys.readouterr().err == "cellbrain: error: --costs applies to --policy bayes\n"
