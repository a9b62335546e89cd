from __future__ import annotations

import pytest

import cellbrain
from cellbrain.cell import Cell, ManualClock
from cellbrain.flags import parse_flags
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace


def build(flags, policy_name: str, flag: str, rules=None, side="right"):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, flags.flag(flag), side=side)
    policy = cellbrain.make_policy(policy_name, flags=flags, rules=rules, target=flag)
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=operator, clock=ManualClock(), workspace=ws
    )
    operator.machine = cell.machine
    cell.setup()
    for _ in range(4000):
        if operator.done:
            break
        cell.run(1, 0.1, step=[arm])
    return cell, operator


@pytest.mark.parametrize("policy", ["reactive", "probability", "rules", "oracle"])
@pytest.mark.parametrize("flag", ["Peru", "France", "Guinea"])
def test_three_stripe_flag_completes_under_each_policy(flags, rules, policy, flag):
    cell, operator = build(flags, policy, flag, rules)
    assert operator.done
    assert operator.placed == list(flags.flag(flag).stripes)
    requests = cell.memory.explicit_requests
    if policy == "reactive":
        assert requests == 3
    elif policy == "oracle":
        assert requests == 0
    else:
        assert 1 <= requests <= 3  # the operator asks for the first stripe


def test_anticipation_saves_requests_and_time(flags, rules):
    totals = {}
    for policy in ("reactive", "probability", "oracle"):
        res = [build(flags, policy, f, rules) for f in ("Portugal", "Guatemala", "Mongolia")]
        totals[policy] = (sum(c.memory.explicit_requests for c, _ in res), sum(c.clock.now() for c, _ in res))
    assert totals["oracle"][0] < totals["probability"][0] < totals["reactive"][0]
    assert totals["oracle"][1] < totals["reactive"][1]


def test_returned_blocks_are_back_in_stock_after_wrong_guesses(flags, rules):
    cell, _ = build(flags, "probability", "France")  # guesses yellow, orange before white
    aborted = [d["color"] for r in cell.records for d in r.decisions if type(d).__name__ == "Abort"]
    assert aborted == ["yellow", "orange"]
    counts = cell.machine.ledger.counts()
    assert counts["yellow"] == 1 and counts["orange"] == 1
    arm = cell.machine.arm
    for block in ("yellow#1", "orange#1"):
        assert arm.blocks[block] == cell.machine.workspace.slot(block).pose


def test_four_and_five_stripe_flags_with_new_colours():
    fs = parse_flags(
        "inventory: {teal: 3, mauve: 2, ochre: 1}\n"
        "flags:\n  Four: [teal, mauve, teal, ochre]\n  Five: [mauve, teal, teal, mauve, teal]\n"
    )
    for name in ("Four", "Five"):
        for policy in ("reactive", "probability", "oracle"):
            _, operator = build(fs, policy, name)
            assert operator.placed == list(fs.flag(name).stripes)


def test_records_link_decisions_to_transitions(flags, rules):
    cell, _ = build(flags, "rules", "Peru", rules)
    firsts = [r for r in cell.records if r.transitions]
    assert firsts[0].transitions[0].target == "picking_up"
    assert any(type(d).__name__ == "Fetch" for d in firsts[0].decisions)
