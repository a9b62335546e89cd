from __future__ import annotations

import pytest

import cellbrain
from cellbrain.cell import Cell, ManualClock
from cellbrain.flags import parse_flags
from cellbrain.layout import load_workspace
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace


def wired(flags, policy_name: str, flag: str, rules=None, side="right"):
    """A set-up cell with a fake arm and a scripted operator building ``flag``: (cell, operator, arm)."""
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, flags.flag(flag), side=side)
    policy = cellbrain.make_policy(policy_name, flags=flags, rules=rules, target=flag)
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=operator, clock=ManualClock(), workspace=ws
    )
    operator.machine = cell.machine
    cell.setup()
    return cell, operator, arm


def build(flags, policy_name: str, flag: str, rules=None, side="right"):
    cell, operator, arm = wired(flags, policy_name, flag, rules, side)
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


class NoOrange(cellbrain.StateMachine):
    """A machine that never takes a Fetch of orange (its idle state ignores it)."""

    def idle(self, inp):
        if any(d["color"] == "orange" for d in inp.decisions if type(d).__name__ == "Fetch"):
            return
        super().idle(inp)


def _one_hover(flags, machine, color: str, unreachable=()):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    arm.unreachable.update(unreachable)
    sent = []

    class Operator:
        def observe(self, t):
            from cellbrain.observations import HoverEvent, Observation

            stock = {}
            for s in ws.slots:
                stock[s.color] = stock.get(s.color, 0) + int(arm.blocks[s.block] == s.pose)
            hovers = () if sent else (HoverEvent(color=color, seq=1),)
            sent.append(t)
            return Observation(t=t, stock=stock, hovers=hovers, user_side="right", hand=(1.5, -0.45, 0.3))

    cell = Cell.build(
        flags=flags,
        policy=cellbrain.make_policy("reactive"),
        arm=arm,
        perception=Operator(),
        clock=ManualClock(),
        workspace=ws,
        machine=machine,
    )
    cell.setup()
    return cell, arm, ws


def test_memory_keeps_a_request_the_machine_did_not_take(flags):
    """Regression (item 3): a Fetch removed the request even when the machine ignored it."""
    cell, arm, _ = _one_hover(flags, NoOrange, "orange")
    cell.run(30, 0.1, step=[arm])
    assert cell.machine.state == "idle"
    assert cell.memory.requests == ["orange"]
    assert cell.memory.pending()[0].t == 0.0


def test_a_failed_fetch_is_declined_with_its_reason_and_not_retried(flags):
    """Regression (item 4): a fetch that failed was retried every tick."""
    ws = Workspace.grid(flags)
    white = ws.slot("white#1").pose
    cell, arm, _ = _one_hover(flags, cellbrain.StateMachine, "white", unreachable={white})
    failed = []
    for _ in range(200):
        failed += [e for e in cell.tick().events if type(e).__name__ == "Failed"]
        arm.advance(0.1)
        cell.clock.advance(0.1)
    assert len(failed) == 1 and failed[0].block == "white#1"
    (request,) = cell.memory.history
    assert request.outcome == "declined"
    assert request.reason.startswith("no block of this colour left (last fetch failed: pose Pose(")
    assert cell.machine.state == "idle" and cell.memory.stock({"white": 1}) == {"white": 0}


def test_a_failure_with_blocks_left_tries_the_next_slot(flags):
    ws = Workspace.grid(flags)
    red1 = ws.slot("red#1").pose
    cell, arm, _ = _one_hover(flags, cellbrain.StateMachine, "red", unreachable={red1})
    for _ in range(300):
        cell.run(1, 0.1, step=[arm])
    assert arm.blocks["red#2"] == ws.handover["right"]
    assert cell.memory.history[0].outcome == "served"


def test_the_workspace_comes_from_a_layout_file(flags, tmp_path):

    text = cellbrain.default_path("layout").read_text().replace("left: [0.62, 0.52]", "left: [0.60, 0.50]")
    (tmp_path / "cell.yaml").write_text(text)
    ws = load_workspace(flags, tmp_path / "cell.yaml")
    assert (ws.handover["left"].x, ws.handover["left"].y) == (0.60, 0.50)
    assert [s.block for s in ws.slots][:3] == ["red#1", "red#2", "dark_blue#1"]
    assert ws.slots[0].pose.y == load_workspace(flags).slots[0].pose.y


LATE = """\
rules:
  - name: too-late
    when: {waited: {min: 30}}
    then: {decline: nobody could bring it within 30 s}
  - name: after-red-white
    when: {delivered: [red]}
    then: {fetch: white}
"""


def test_a_rule_declines_requests_that_waited_too_long(flags):
    """issue 15, item 5: "decline requests after 30 s" could not be written."""
    from cellbrain.rules import parse_rules

    rules = parse_rules(LATE, "late.yaml", flags=flags)
    assert rules.rules[0].decline == "nobody could bring it within 30 s"
    assert parse_rules(rules.to_yaml(), "again.yaml", flags=flags) == rules
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    sent = []

    class Operator:
        def observe(self, t):
            from cellbrain.observations import HoverEvent, Observation

            hovers = () if sent else (HoverEvent(color="orange", seq=1),)
            sent.append(t)
            return Observation(
                t=t, stock=dict(flags.inventory), hovers=hovers, user_side="right", hand=(1.5, -0.45, 0.3)
            )

    cell = Cell.build(
        flags=flags,
        policy=cellbrain.make_policy("rules", flags=flags, rules=rules),
        arm=arm,
        perception=Operator(),
        clock=ManualClock(),
        workspace=ws,
        machine=NoOrange,  # the request cannot be served
    )
    cell.setup()
    cell.run(290, 0.1, step=[arm])
    assert cell.memory.requests == ["orange"]
    cell.run(20, 0.1, step=[arm])
    (request,) = cell.memory.history
    assert (request.outcome, request.reason) == ("declined", "nobody could bring it within 30 s")
    assert request.t_end == pytest.approx(30.0)


def test_a_manual_clock_never_goes_back_nor_to_nan():
    clock = ManualClock(1.0)
    for bad in (-0.1, float("nan"), float("inf"), True, "0.1"):
        with pytest.raises(ValueError) as err:
            clock.advance(bad)  # type: ignore[arg-type]
        assert str(err.value) == f"a clock advances by a finite number of seconds, at least 0, found {bad!r}"
    clock.advance(0)
    clock.advance(0.25)
    assert clock.now() == 1.25


def test_run_refuses_a_step_that_is_not_a_time_forward(flags):
    cell, _, arm = wired(flags, "reactive", "Peru")
    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError) as err:
            cell.run(1, bad, step=[arm])
        assert str(err.value) == f"dt must be a finite number of seconds, more than 0, found {bad!r}"
    assert cell.clock.now() == 0.0 and cell.fault is None  # nothing ticked


def test_a_wiring_mistake_is_said_at_build_for_every_part_at_once(flags):
    """Regression: a wrong part faulted at the first tick (or, for a clock, raised AttributeError
    from it), one part at a time."""
    import time

    ws = Workspace.grid(flags)
    with pytest.raises(TypeError) as err:
        Cell.build(
            flags=flags,
            policy=object(),
            arm=object(),
            perception=object(),
            clock=time.monotonic,
            workspace=ws,
        )
    assert str(err.value) == (
        "the policy must be a cellbrain.Policy; object lacks a str 'name', a bool 'anticipates_first' "
        "(may it propose a flag's first stripe?), a candidates(*, delivered, rejected, stock, **context) "
        "method; the arm must be a cellbrain.Arm; object lacks move(), grasp(), release(), stop(), "
        "limit_speed(), status(); the perception must be a cellbrain.PerceptionSource; object lacks "
        "observe(); the clock must be a Clock (an object with now(); time.monotonic is a function: wrap "
        "it); builtin_function_or_method lacks now()"
    )
    cell, _, _ = wired(flags, "reactive", "Peru")  # the same parts, as they should be: built
    assert cell.fault is None
