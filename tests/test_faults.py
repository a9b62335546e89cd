"""Faults stop the arm, and the decision loop keeps its books through stops (issue 14, items 5, 8-12)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import cellbrain
from cellbrain._experta import Rule
from cellbrain.arm import Pose
from cellbrain.cell import Cell, ManualClock
from cellbrain.errors import MachineDefinitionError
from cellbrain.facts import Abort, Fetch, Robot, Tick
from cellbrain.observations import HoverEvent, Observation
from cellbrain.safety import CLEAR, SafetyStatus
from cellbrain.statemachine import Aborted, Delivered, Failed, Move, Release, StateMachine, TickInput, Wait
from cellbrain.states import state
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace

FAR = (1.5, -0.45, 0.3)


class Operator:
    """Hovers what it is told to, once; its hand is where it is told."""

    def __init__(self, flags):
        self.flags = flags
        self.hovers: list[str] = []
        self.seq = 0
        self.hand: tuple[float, float, float] | None = FAR
        self.broken: Exception | None = None

    def observe(self, t):
        if self.broken is not None:
            raise self.broken
        hv = []
        for color in self.hovers:
            self.seq += 1
            hv.append(HoverEvent(color=color, seq=self.seq))
        self.hovers = []
        return Observation(
            t=t, stock=dict(self.flags.inventory), user_side="right", hovers=tuple(hv), hand=self.hand
        )


def _cell(flags, extra_rules=(), machine=StateMachine, policy="reactive", arm_class=FakeArm):
    """A set-up cell on the thesis grid: ``policy`` a registered name (for Peru) or a policy."""
    ws = Workspace.grid(flags)
    arm = arm_class(ws)
    op = Operator(flags)
    cell = Cell.build(
        flags=flags,
        policy=cellbrain.make_policy(policy, flags=flags, target="Peru")
        if isinstance(policy, str)
        else policy,
        arm=arm,
        perception=op,
        clock=ManualClock(),
        workspace=ws,
        extra_rules=extra_rules,
        machine=machine,
    )
    cell.setup()
    return cell, arm, op


def _run(cell, arm, n=1, until=None):
    events = []
    for _ in range(n):
        events += cell.tick().events
        arm.advance(0.1)
        cell.clock.advance(0.1)
        if until is not None and until():
            break
    return events


@Rule(Robot(state="moving_closer"), Tick())
def buggy(engine):
    raise ZeroDivisionError("bug in a plugin rule")


def test_an_exception_in_a_rule_stops_the_arm_and_faults_the_cell(flags):
    """Regression (item 5): an exception inside a tick left the arm moving."""
    cell, arm, op = _cell(flags, extra_rules=[buggy])
    op.hovers = ["red"]
    _run(cell, arm, 300, until=lambda: cell.fault is not None)
    assert cell.fault is not None and cell.fault.stage == "engine"
    assert re.fullmatch(
        r"fault at t=\d+\.\d s: engine: ZeroDivisionError: bug in a plugin rule \(test_faults\.py:\d+\)",
        cell.fault.message,
    )
    assert arm.stop_kinds[-1] == "controlled" and cell.machine.state == "fault"
    _run(cell, arm, 10)
    assert not arm.status().busy and arm.target is None
    sent = len(arm.log)
    _run(cell, arm, 20)  # a faulted cell commands nothing but stops
    assert [c for c, _ in arm.log[sent:] if c != "stop"] == []


@pytest.mark.parametrize(
    ("update", "wrong"),
    [
        ({"stock": ("red",)}, "stock: Input should be a valid dictionary (found ('red',))"),
        (
            {"hand": ("a", 0.0, 0.3)},
            "hand.0: Input should be a valid number, unable to parse string as a number (found 'a')",
        ),
        (
            {"hand_t": "now"},
            "hand_t: Input should be a valid number, unable to parse string as a number (found 'now')",
        ),
        # a count below zero left the cell idle, silently, until max_time
        ({"stock": {"red": -1}}, "stock.red: Input should be greater than or equal to 0 (found -1)"),
        # truth values were coerced: a hand at (True, False, True) was taken as a place, (1, 0, 1)
        (
            {"hand": (True, False, 0.3)},
            "hand.0: Input should be a number, not a truth value (found True); "
            "hand.1: Input should be a number, not a truth value (found False)",
        ),
        ({"hand_t": True}, "hand_t: Input should be a number, not a truth value (found True)"),
        (
            {"stock": {"red": True}},
            "stock.red: Input should be a whole number, not a truth value (found True)",
        ),
        # a reach's evidence of NaN went on to the policy (a NaN score) instead of faulting perception
        (
            {"intent_evidence": {"red": math.nan}},
            "intent_evidence.red: Input should be a finite number (found nan)",
        ),
        ({"intent_progress": 1.5}, "intent_progress: Input should be less than or equal to 1 (found 1.5)"),
    ],
)
def test_an_observation_built_without_checks_is_checked_and_a_wrong_one_stops_the_arm(flags, update, wrong):
    """``model_copy(update=...)`` skips pydantic's checks: a plugin's wrongly typed field used
    to fault deep inside the monitor or the engine (``unhashable type: 'dict' (engine.py:376)``)."""
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 300, until=lambda: arm.velocity != (0.0, 0.0, 0.0) and cell.machine.state == "picking_up")
    observe = op.observe
    op.observe = lambda t: observe(t).model_copy(update=update)  # type: ignore[method-assign]
    record = cell.tick()
    assert record.state == "fault" and arm.stop_kinds == ["controlled"]
    assert cell.fault is not None and cell.fault.message == (
        f"fault at t={record.t:.1f} s: perception: TypeError: observe() returned an Observation with "
        f"{wrong} (observations.py:{_line_of_checked()})"
    )


def test_a_numpy_truth_value_is_no_number_either(flags):
    import numpy as np

    cell, _arm, op = _cell(flags)
    observe = op.observe
    op.observe = lambda t: observe(t).model_copy(update={"hand": (np.bool_(True), 0.0, 0.3)})  # type: ignore[method-assign]
    record = cell.tick()
    assert record.state == "fault" and cell.fault is not None
    assert "hand.0: Input should be a number, not a truth value (found np.True_)" in cell.fault.message


def test_an_observation_with_values_that_convert_is_taken_as_converted(flags):
    import numpy as np

    cell, _arm, op = _cell(flags)
    observe = op.observe
    op.observe = lambda t: observe(t).model_copy(update={"hand": np.array(FAR)})  # type: ignore[method-assign]
    record = cell.tick()
    assert cell.fault is None and record.observation.hand == FAR and type(record.observation.hand) is tuple


def _line_of_checked() -> int:
    import inspect

    from cellbrain import observations

    lines, start = inspect.getsourcelines(observations.checked)
    return start + next(
        i for i, line in enumerate(lines) if 'raise TypeError(f"observe() returned an' in line
    )


class _Answers:
    """A policy whose candidates() answer is given."""

    name = "junk"
    anticipates_first = True

    def __init__(self, answer):
        self.answer = answer

    def candidates(self, **context):
        return self.answer


class _Standby(_Answers):
    """A policy that proposes nothing and answers ``standby()`` with what it is given."""

    name = "waiter"

    def candidates(self, **context):
        return []

    def standby(self, **context):
        return self.answer


def _policy_cell(flags, policy):
    """A set-up cell over the fake arm with this policy; (cell, arm)."""
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=Operator(flags), clock=ManualClock(), workspace=ws
    )
    cell.setup()
    return cell, arm


@pytest.mark.parametrize(
    ("answer", "found"),
    [
        (None, "None (a NoneType)"),
        ("red", "'red' (a str)"),
        ({"red": 1.0}, "{'red': 1.0} (a dict)"),
        ([("red", 1.0)], "('red', 1.0) (a tuple) among them"),
        ([cellbrain.Candidate(5, 1.0)], "a Candidate whose color is 5 (an int)"),  # type: ignore[arg-type]
        ([cellbrain.Candidate("red", math.nan)], "a Candidate for 'red' whose score is nan (a float)"),
    ],
)
def test_a_policy_answer_that_is_not_candidates_faults_with_what_it_returned(flags, answer, found):
    cell, _ = _policy_cell(flags, _Answers(answer))
    expected = "policy 'junk': candidates() must return a list of Candidate(color, score), best first"
    _assert_policy_fault(cell, f"{expected}; found {found}")


class _Raises(_Answers):
    """A policy whose candidates() raises."""

    name = "fragile"

    def candidates(self, **context):
        return 1 / 0


def test_a_policy_that_raises_faults_the_cell_at_the_policy_not_the_engine(flags):
    """Regression: a policy's exception was reported as the engine's ("engine: ZeroDivisionError"),
    which sent the reader to the rules; the fault names the policy stage and the policy's line."""
    cell, arm = _policy_cell(flags, _Raises(None))
    record = cell.tick()
    assert record.state == "fault" and cell.fault is not None and cell.fault.stage == "policy"
    assert re.fullmatch(
        r"fault at t=0\.0 s: policy: ZeroDivisionError: division by zero \(test_faults\.py:\d+\)",
        cell.fault.message,
    ), cell.fault.message
    assert arm.stop_kinds[-1] == "controlled"


def _assert_policy_fault(cell, message):
    """The first tick faults the cell at the policy with its ``TypeError`` ``message``."""
    record = cell.tick()
    assert record.state == "fault" and cell.fault is not None
    assert re.fullmatch(
        rf"fault at t=0\.0 s: policy: TypeError: {re.escape(message)} \(base\.py:\d+\)", cell.fault.message
    ), cell.fault.message


@pytest.mark.parametrize(
    ("answer", "found"),
    [
        (None, "None (a NoneType)"),
        ("red", "'red' (a str)"),
        ([("red", 1.0)], "[('red', 1.0)] (a list)"),
        ({5: 1.0}, "the colour 5 (an int)"),
        ({"red": math.nan}, "nan (a float) for 'red'"),
        ({"red": math.inf, "white": 1.0}, "inf (a float) for 'red'"),
        ({"red": -0.5}, "-0.5 (a float) for 'red'"),
        ({"red": True}, "True (a bool) for 'red'"),
    ],
)
def test_a_standby_that_is_not_finite_weights_faults_with_what_it_returned(flags, answer, found):
    """Regression: an infinite weight sent the arm to a pose of NaN, and None or a string
    faulted with Python's own words (``'NoneType' object is not iterable``)."""
    cell, arm = _policy_cell(flags, _Standby(answer))
    expected = "policy 'waiter': standby() must return a mapping colour -> weight (a finite number >= 0)"
    _assert_policy_fault(cell, f"{expected}; found {found}")
    assert not any(cmd[0] == "move" for cmd in arm.log)


def test_numpy_numbers_are_scores_and_weights(flags):
    """Regression: a score of ``np.float32`` (what a numpy or torch model gives) faulted the
    cell as "not a number"; it is one, and so is a numpy weight."""
    answer = [cellbrain.Candidate("white", np.float32(2.0)), cellbrain.Candidate("red", np.int64(1))]
    cell, _ = _policy_cell(flags, _Answers(answer))
    cell.tick()
    assert cell.fault is None and cell.machine.state == "picking_up"
    assert cell.machine.fetching is not None and cell.machine.fetching.color == "white"
    waiter, _ = _policy_cell(flags, _Standby({"red": np.float32(0.5)}))
    waiter.tick()
    assert waiter.fault is None and waiter.machine.state == "preparing"


def test_a_policy_may_answer_with_a_tuple_of_candidates(flags):
    cell, _ = _policy_cell(flags, _Answers((cellbrain.Candidate("red", 1.0),)))
    cell.tick()
    assert cell.fault is None


def test_a_perception_crash_stops_the_arm_with_a_one_line_message(flags):
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 300, until=lambda: arm.velocity != (0.0, 0.0, 0.0) and cell.machine.state == "picking_up")
    op.broken = RuntimeError("camera unplugged")
    record = cell.tick()
    assert record.state == "fault" and not record.safety.clear
    assert re.fullmatch(
        rf"fault at t={record.t:.1f} s: perception: RuntimeError: camera unplugged \(test_faults\.py:\d+\)",
        cell.fault.message,
    )
    assert arm.stopping and arm.stop_kinds == ["controlled"]


@pytest.mark.parametrize(
    ("jump", "detail"),
    [
        (
            -1.0,
            "the clock went back from 1.500 s to 0.500 s; a Clock must never go back (time.monotonic, not time.time)",
        ),
        (math.nan, "the clock read nan; a Clock's now() must be a finite number of seconds"),
        (math.inf, "the clock read inf; a Clock's now() must be a finite number of seconds"),
    ],
)
def test_a_clock_that_goes_back_or_is_not_finite_stops_the_arm(flags, jump, detail):
    """Regression: a clock set back (a wall clock under NTP) made the unseen hand's time
    negative; the cell ticked on with the arm moving and the monitor's verdict clear."""
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 15, until=lambda: arm.velocity != (0.0, 0.0, 0.0) and cell.clock.now() >= 1.5)
    assert cell.clock.now() == pytest.approx(1.5) and arm.velocity != (0.0, 0.0, 0.0)
    cell.clock.t = 1.5  # exactly, for the message
    cell.tick()
    cell.clock.t += jump  # as a Clock of the user's would (ManualClock.advance refuses it)
    record = cell.tick()
    assert record.state == "fault" and not record.safety.clear
    assert re.fullmatch(
        rf"fault at t=\S+ s: clock: CellRuntimeError: {re.escape(detail)} \(cell\.py:\d+\)",
        cell.fault.message,
    ), cell.fault.message
    assert arm.stopping and arm.stop_kinds == ["controlled"]


def test_a_clock_that_stands_still_is_no_fault(flags):
    cell, _, _ = _cell(flags)
    for _ in range(3):
        cell.tick()
    assert cell.fault is None and cell.machine.state != "fault"


def test_a_reset_after_a_fault_while_holding_returns_the_block_then_serves_the_request(flags):
    """The path a real cell takes after a fault mid-delivery (untested until now): the block the
    gripper still holds goes back to its own slot first, then the request still pending is served."""
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: cell.machine.state == "moving_closer")
    held = cell.machine.holding
    assert held is not None and arm.status().holding
    op.broken = RuntimeError("camera unplugged")
    _run(cell, arm, 3)
    assert cell.machine.state == "fault"
    op.broken = None
    cell.reset()
    assert cell.machine.state == "stop_wrong_guess"
    events = _run(cell, arm, 400, until=lambda: cell.machine.state == "idle")
    assert [type(e).__name__ for e in events] == ["Returned"]
    assert arm.blocks[held.block] == held.pose and cell.machine.holding is None
    assert cell.machine.ledger.counts() == dict(flags.inventory)
    assert cell.memory.requests == ["red"]
    events = _run(cell, arm, 600, until=lambda: not cell.memory.requests)
    assert [type(e).__name__ for e in events][-1] == "Delivered"
    assert [(h.color, h.outcome) for h in cell.memory.history] == [("red", "served")]


class _Astray(StateMachine):
    """Waits above a place its own arithmetic got wrong (NaN)."""

    def idle(self, inp):
        super().idle(inp)
        if self.state == "idle" and self.plan_done and not inp.arm.busy:
            self.enter("hovering", "waiting nowhere", [Move(Pose(math.nan, 0.5, 0.3))])

    @state(takes_requests=True, to=("picking_up",), reached_from=("idle",))
    def hovering(self, inp):
        self.start_fetch(inp)


class _Pausing(StateMachine):
    """Pauses for a time its own arithmetic got wrong."""

    pause = math.nan

    def idle(self, inp):
        super().idle(inp)
        if self.state == "idle" and self.plan_done and not inp.arm.busy:
            self.enter("hovering", "pausing", [Wait(self.pause)])

    @state(takes_requests=True, to=("picking_up",), reached_from=("idle",))
    def hovering(self, inp):
        self.start_fetch(inp)


@pytest.mark.parametrize("pause", [math.nan, -1.0, math.inf])
def test_a_machine_wait_that_is_not_a_finite_time_faults(flags, pause):
    """Regression: a wait of NaN s never ended (the machine hung in the state), one of -1 s
    ended at once; neither said anything."""
    machine = type("Pausing", (_Pausing,), {"pause": pause})
    cell, _, _ = _cell(flags, machine=machine)
    assert cell.tick().state == "fault"
    assert cell.fault.message.startswith(
        f"fault at t=0.0 s: machine: CellRuntimeError: hovering: a wait of {pause!r} s; expected a finite "
        "time >= 0 (statemachine.py:"
    ), cell.fault.message


def test_a_machine_move_to_a_pose_that_is_not_finite_faults_and_no_arm_gets_it(flags):
    """Regression: the machine sent any pose its states planned to the arm (a real controller
    given NaN coordinates is not to be trusted to refuse them)."""
    cell, arm, _ = _cell(flags, machine=_Astray)
    assert cell.tick().state == "fault"
    assert re.fullmatch(
        r"fault at t=0\.0 s: machine: CellRuntimeError: hovering: a move to a pose that is not finite, "
        r"Pose\(x=nan, y=0\.5, z=0\.3, yaw=0\.0\) \(statemachine\.py:\d+\)",
        cell.fault.message,
    ), cell.fault.message
    assert not any(cmd[0] == "move" for cmd in arm.log)


class _Frozen:
    """A source whose camera thread died: it hands out its first observation for ever."""

    def __init__(self, flags):
        self.flags, self.obs = flags, None

    def observe(self, t):
        if self.obs is None:
            hover = HoverEvent(color="white", seq=1)
            stock = dict(self.flags.inventory)
            self.obs = Observation(
                t=t, stock=stock, hovers=(hover,), user_side="right", hand=(1.5, -0.3, 0.3)
            )
        return self.obs


def test_an_observation_handed_out_again_is_as_old_as_it_was_made(flags, caplog):
    """Regression: without a ``hand_t`` the hand was taken as captured at the tick's time, so a
    source that kept handing out one old observation showed a fresh hand for ever, and the arm
    ran on at the speed it allowed."""
    cell, arm = _policy_cell(flags, cellbrain.make_policy("reactive", flags=flags))
    cell.perception = _Frozen(flags)
    records = []
    for _ in range(20):
        records.append(cell.tick())
        arm.advance(0.1)
        cell.clock.advance(0.1)
    assert records[0].safety.hand_seen and records[0].state == "picking_up"
    last = records[-1].safety
    assert not last.hand_seen and not last.clear
    assert last.reason.startswith("unseen hand (hand reading 1.90 s old)"), last.reason
    said = [r.getMessage() for r in caplog.records if "another time than asked" in r.getMessage()]
    assert len(said) == 1  # once, not every tick


class _BrokenFaultHook(StateMachine):
    """A plugin machine whose own ``on_enter_fault`` raises."""

    def on_enter_fault(self):
        raise RuntimeError("hook broken too")


def test_a_machine_that_fails_to_enter_fault_still_has_its_arm_stopped(flags):
    """The cell's last line of defence (untested until now): the machine raising while it
    enters ``fault`` must not leave the arm moving, nor the cell out of its fault."""
    cell, arm, op = _cell(flags, extra_rules=[buggy], machine=_BrokenFaultHook)
    op.hovers = ["red"]
    _run(cell, arm, 300, until=lambda: cell.fault is not None)
    assert cell.fault is not None and cell.fault.stage == "engine"
    assert arm.stop_kinds[-2:] == ["controlled", "controlled"]  # the machine's, then the cell's own
    _run(cell, arm, 20)
    assert not arm.status().busy and cell.tick().safety.clear is False


class _MuteArm(FakeArm):
    """An arm that stops answering once told to stop (a controller connection lost)."""

    def status(self):
        if self.stop_kinds:
            raise ConnectionError("no answer from the controller")
        return super().status()


def test_a_faulted_cell_whose_arm_does_not_answer_keeps_ticking_and_says_so(flags, caplog):
    cell, arm, _ = _cell(flags, policy=_Raises(None), arm_class=_MuteArm)
    assert cell.tick().state == "fault"
    record = cell.tick()  # a faulted tick: the arm's status raises, the tick does not
    assert record.state == "fault" and not record.safety.clear
    for _ in range(5):
        cell.tick()
    said = [r.getMessage() for r in caplog.records if "does not answer in fault" in r.getMessage()]
    assert len(said) == 1 and "ConnectionError: no answer from the controller" in said[0]  # once
    # its status cannot be read, so it may be moving: a stop is commanded on every faulted tick
    assert arm.stop_kinds == ["controlled"] * 7


class _StatuslessArm(FakeArm):
    def status(self):  # a plugin arm that forgot its return
        super().status()


def test_an_arm_whose_status_is_not_an_arm_status_faults_at_the_arm(flags):
    """Regression: the fault blamed the safety stage ("'NoneType' object has no attribute 'tool'")."""
    cell, arm, _ = _cell(flags, arm_class=_StatuslessArm)
    assert cell.tick().state == "fault"
    assert re.fullmatch(
        r"fault at t=0\.0 s: arm: TypeError: Arm\.status\(\) must return a cellbrain\.ArmStatus, found "
        r"NoneType \(cell\.py:\d+\)",
        cell.fault.message,
    ), cell.fault.message
    cell.tick()
    assert arm.stop_kinds == ["controlled", "controlled"]  # and every faulted tick stops it again


def test_only_an_explicit_reset_leaves_fault(flags):
    cell, arm, op = _cell(flags)
    op.broken = RuntimeError("camera unplugged")
    _run(cell, arm, 5)
    op.broken = None
    _run(cell, arm, 20)
    assert cell.machine.state == "fault"  # perception is back, the cell stays in fault
    cell.reset()
    op.hovers = ["red"]
    events = _run(cell, arm, 400, until=lambda: cell.memory.delivered == ["red"])
    assert cell.fault is None and any(isinstance(e, Delivered) for e in events)


def test_an_interrupt_stops_the_arm_then_propagates(flags):
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 5)
    op.broken = KeyboardInterrupt()  # type: ignore[assignment]
    with pytest.raises(KeyboardInterrupt):
        cell.tick()
    assert arm.stop_kinds[-1] == "controlled" and cell.machine.state == "fault"


def _stop_during_delivery(cell, arm, op):
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: cell.machine.state == "moving_closer")
    op.hand = (arm.pose.x, arm.pose.y, arm.pose.z)  # the hand reaches into the arm
    _run(cell, arm, 1)
    assert cell.machine.state == "protective_stop"


def test_a_refusal_during_a_protective_stop_aborts_the_fetch(flags):
    """Regression (item 8): the held machine reported abortable=False and delivered the block."""
    cell, arm, op = _cell(flags)
    _stop_during_delivery(cell, arm, op)
    assert cell.machine.snapshot().abortable and not cell.machine.snapshot().takes_requests
    op.hovers = ["violet"]
    events = _run(cell, arm, 1)
    op.hand = FAR
    events += _run(cell, arm, 400, until=lambda: cell.machine.state == "idle")
    assert [type(e).__name__ for e in events if isinstance(e, (Aborted, Delivered))] == ["Aborted"]
    assert cell.memory.delivered == [] and cell.memory.rejected == ["red"]
    assert arm.blocks["red#1"] == cell.machine.workspace.slot("red#1").pose


def test_a_request_for_another_colour_during_a_stop_is_served(flags):
    cell, arm, op = _cell(flags)
    _stop_during_delivery(cell, arm, op)
    op.hovers = ["white"]
    events = _run(cell, arm, 1)
    op.hand = FAR
    events += _run(cell, arm, 600, until=lambda: bool(cell.memory.delivered))
    assert [(type(e).__name__, e.color) for e in events if isinstance(e, (Aborted, Delivered))] == [
        ("Aborted", "red"),
        ("Delivered", "white"),
    ]
    assert [(r.color, r.outcome) for r in cell.memory.history] == [("red", "superseded"), ("white", "served")]


def test_a_request_made_while_the_gripper_opens_is_kept_for_the_next_stripe(flags):
    """Regression (item 9): it was closed as superseded and the robot idled."""
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: isinstance(cell.machine.current, Release))
    op.hovers = ["white"]
    events = _run(cell, arm, 400, until=lambda: len(cell.memory.delivered) == 2)
    assert [e.color for e in events if isinstance(e, Delivered)] == ["red", "white"]
    assert [(r.color, r.outcome) for r in cell.memory.history] == [("red", "served"), ("white", "served")]


@pytest.mark.parametrize("backend", ["clips", "experta"])
def test_a_hover_over_a_colour_the_cell_has_no_stock_of_is_not_a_request(flags, backend, caplog):
    """A plugin perception's hover over "purple" (no slot, not the refusal colour) aborted the
    fetch under way, recorded its colour as refused and superseded the operator's request."""
    cell, arm, op = _cell(flags)
    cell.engine = cellbrain.Engine(cell.engine.policy, backend=backend)
    cell.setup()
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: cell.machine.state == "picking_up")
    _run(cell, arm, 5)
    op.hovers = ["purple"]
    events = _run(cell, arm, 600, until=lambda: bool(cell.memory.delivered))
    assert [(type(e).__name__, e.color) for e in events if isinstance(e, (Aborted, Delivered))] == [
        ("Delivered", "red")
    ]
    assert cell.memory.rejected == [] and [(r.color, r.outcome) for r in cell.memory.history] == [
        ("red", "served")
    ]
    warned = [r.getMessage() for r in caplog.records if "not in stock" in r.getMessage()]
    assert len(warned) == 1 and "color='purple'" in warned[0]


@pytest.mark.parametrize("backend", ["experta", "clips"])
def test_stock_of_a_colour_the_cell_has_no_slot_for_is_not_stock(flags, backend, caplog):
    """A plugin perception that also reported stock of "purple" (no slot) made a hover over it a
    request: the fetch under way was aborted for it, and the purple fetch then failed."""
    cell, arm, op = _cell(flags)
    cell.engine = cellbrain.Engine(cell.engine.policy, backend=backend)
    cell.setup()
    observe = op.observe
    op.observe = lambda t: (  # type: ignore[method-assign]
        lambda obs: obs.model_copy(update={"stock": {"purple": 2} | obs.stock})
    )(observe(t))
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: cell.machine.state == "picking_up")
    op.hovers = ["purple"]
    record = cell.tick()
    assert "purple" not in record.observation.stock
    assert record.observation.stock.keys() == cell.machine.workspace.colours
    events = list(record.events) + _run(cell, arm, 600, until=lambda: bool(cell.memory.delivered))
    happened = [(type(e).__name__, e.color) for e in events if isinstance(e, (Aborted, Delivered, Failed))]
    assert happened == [("Delivered", "red")]
    assert [(r.color, r.outcome) for r in cell.memory.history] == [("red", "served")]
    warned = sorted(r.getMessage() for r in caplog.records if "ignored" in r.getMessage())
    assert len(warned) == 2 and all("color='purple'" in w for w in warned)
    assert "stock of a colour the cell has no slot for ignored" in warned[1]


def test_a_stock_colour_perception_does_not_report_is_none_left(flags):
    """A colour missing from ``Observation.stock`` is given to the rules as 0 (a request for it
    is declined, as for a colour reported at 0), so that only stock colours are requests."""
    cell, _arm, op = _cell(flags)
    observe = op.observe
    op.observe = lambda t: observe(t).model_copy(  # type: ignore[method-assign]
        update={"stock": {c: n for c, n in flags.inventory.items() if c != "white"}}
    )
    op.hovers = ["white"]
    records = [cell.tick() for _ in range(2)]  # asked in the first tick, declined in the next
    assert records[0].observation.stock["white"] == 0
    decided = [(type(d).__name__, d["color"]) for r in records for d in r.decisions]
    assert ("Ask", "white") in decided and ("Decline", "white") in decided


@pytest.mark.parametrize("order", [("red", "white"), ("white", "red")])
def test_two_hovers_in_one_observation_are_both_served(flags, order):
    """Regression (item 9): both requests ended superseded, neither served."""
    cell, arm, op = _cell(flags)
    op.hovers = list(order)
    events = _run(cell, arm, 800, until=lambda: len(cell.memory.delivered) == 2)
    assert sorted(e.color for e in events if isinstance(e, Delivered)) == ["red", "white"]
    assert sorted((r.color, r.outcome) for r in cell.memory.history) == [
        ("red", "served"),
        ("white", "served"),
    ]


def test_a_refused_block_that_cannot_be_returned_faults_once(flags):
    """Regression (item 10): Failed every tick, never leaving stop_wrong_guess."""
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    m = StateMachine(arm, ws)
    events: list = []
    t = 0.0

    def tick(*decisions):
        nonlocal t
        obs = Observation(t=t, user_side="right")
        events.extend(m.step(TickInput(t, list(decisions), obs, arm.status(), CLEAR)))
        arm.advance(0.1)
        t += 0.1

    tick(Fetch(color="yellow", why="x"))
    while m.state != "moving_closer":
        tick()
    arm.unreachable.add(ws.slot("yellow#1").pose.above(ws.approach))
    tick(Abort(reason="wrong_guess", color="yellow"))
    for _ in range(300):
        tick()
    failed = [e for e in events if isinstance(e, Failed)]
    assert len(failed) == 1 and failed[0].reason.startswith("cannot return yellow#1 to its slot: pose")
    assert m.state == "fault" and not arm.status().busy


def test_a_new_flag_starts_with_a_full_ledger_and_without_the_last_flags_delivery(flags):
    """Regression (item 11): the ledger and an in-flight delivery carried into the next flag."""
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    op = ScriptedOperator(arm, ws, flags.flag("Peru"))
    cell = Cell.build(
        flags=flags,
        policy=cellbrain.make_policy("reactive"),
        arm=arm,
        perception=op,
        clock=ManualClock(),
        workspace=ws,
    )
    op.machine = cell.machine
    cell.setup()
    while not op.done:
        cell.run(1, 0.1, step=[arm])
    assert isinstance(cell.machine.current, Release)  # the last block is still being let go
    cell.run(10, 0.1, step=[arm])
    for s in ws.slots:  # the operator restocks the table
        arm.blocks[s.block] = s.pose
    cell.new_flag()
    assert cell.machine.ledger.counts() == dict(flags.inventory)
    assert cell.memory.delivered == [] and cell.memory.unavailable == {}
    op2 = ScriptedOperator(arm, ws, flags.flag("Peru"))
    op2.machine = cell.machine
    cell.perception = op2
    for _ in range(2000):
        cell.run(1, 0.1, step=[arm])
        if op2.done:
            break
    cell.run(10, 0.1, step=[arm])  # the gripper opens on the last block
    assert op2.placed == ["red", "white", "red"] and cell.memory.delivered == ["red", "white", "red"]


def test_a_delivery_under_way_at_new_flag_is_the_previous_flags(flags):
    cell, arm, op = _cell(flags)
    op.hovers = ["red"]
    _run(cell, arm, 400, until=lambda: isinstance(cell.machine.current, Release))
    cell.new_flag(restocked=False)
    _run(cell, arm, 50)
    assert cell.memory.delivered == []


def test_reload_answers_with_the_new_policy(flags):
    """Regression (item 11): Engine.reload(policy) kept the old policy's candidate."""
    from cellbrain.engine import Engine, RobotSnapshot
    from cellbrain.memory import TaskMemory

    engine = Engine(cellbrain.make_policy("probability", flags=flags))
    memory = TaskMemory(delivered=["red"])
    obs = Observation(t=0.0, stock=dict(flags.inventory), user_side="right")
    assert [type(d).__name__ for d in engine.tick(obs, memory, RobotSnapshot())] == ["Fetch"]
    engine.reload(cellbrain.make_policy("reactive"))
    assert engine.tick(obs.model_copy(update={"t": 0.1}), memory, RobotSnapshot()) == []


@pytest.mark.parametrize("name", ["stock", "confidence"])
def test_a_condition_may_not_take_a_policy_keyword(name):
    """Regression (item 11): such a condition broke every tick or replaced a value."""
    with pytest.raises(ValueError, match=f"condition name '{name}' is reserved"):
        cellbrain.register_condition(cellbrain.Condition(name, lambda o, m: 1, int))


def test_conditions_see_this_ticks_time(flags):
    seen = []
    cond = cellbrain.Condition("now_seen_test", lambda o, m: (seen.append((o.t, m.t)), 0.0)[1], float)
    cellbrain.register_condition(cond)
    try:
        cell, arm, _ = _cell(flags)
        _run(cell, arm, 3)
    finally:
        from cellbrain.conditions import CONDITIONS

        CONDITIONS.unregister("now_seen_test")
    assert all(math.isclose(a, b) for a, b in seen) and len(seen) == 3


def test_tick_history_is_bounded(flags):
    """Regression (item 11): tick history grew without bound (~390 MB per shift)."""
    cell, arm, _ = _cell(flags)
    _run(cell, arm, 1000)
    assert len(cell.records) == 600 and cell.records[-1].t == pytest.approx(99.9)


def test_enter_hooks_do_not_run_again_when_a_stop_resumes(flags):
    """Regression (item 11): on_enter_<state> ran again on every resume after a stop."""

    class Counting(StateMachine):
        entered = 0
        left = 0
        resumed = 0

        def on_enter_moving_closer(self):
            self.entered += 1

        def on_exit_moving_closer(self):
            self.left += 1

        def on_resume_moving_closer(self):  # each time a stop gives the state back its plan
            self.resumed += 1

    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    m = Counting(arm, ws)
    t = 0.0

    def tick(*d, safety=CLEAR):
        nonlocal t
        m.step(TickInput(t, list(d), Observation(t=t, user_side="right"), arm.status(), safety))
        arm.advance(0.1)
        t += 0.1

    tick(Fetch(color="red", why="x"))
    while m.state != "moving_closer":
        tick()
    for _ in range(3):
        arm.stop("controlled")
        tick(safety=SafetyStatus(False, "hand", tripped=True))
        for _ in range(3):
            tick(safety=SafetyStatus(False, "hand"))
        while m.state == "protective_stop":
            tick()
    assert (m.entered, m.left, m.resumed) == (1, 0, 3)
    while m.state == "moving_closer":
        tick()
    assert (m.entered, m.left, m.resumed) == (1, 1, 3)
    with pytest.raises(MachineDefinitionError, match="on_resume_inspect is a hook for no state 'inspect'"):

        class Wrong(StateMachine):
            def on_resume_inspect(self):
                pass


@pytest.mark.parametrize("policy", ["rules", "probability"])
def test_crash_policy_faults_a_rule_compiled_policy_too(flags, rules, policy):
    """Regression: the rules policy runs inside the engine, never through candidates(), so
    ``crash:policy@T`` did nothing to it (and the default policy is rules)."""
    from cellbrain.faults import faulty_policy, parse_faults

    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    op = Operator(flags)
    clock = ManualClock()
    inner = cellbrain.make_policy(policy, flags=flags, rules=rules)
    cell = Cell.build(
        flags=flags,
        policy=faulty_policy(inner, parse_faults("crash:policy@1.0"), clock),
        arm=arm,
        perception=op,
        clock=clock,
        workspace=ws,
    )
    cell.setup()
    op.hovers = ["red"]  # a request, then a delivery: the probability policy is asked on the way
    _run(cell, arm, n=200, until=lambda: cell.fault is not None)
    assert cell.fault is not None
    assert cell.fault.stage == "policy" and cell.fault.error == "InjectedFault"
    if policy == "rules":
        assert cell.fault.t == pytest.approx(1.0)  # its crash rule fires on the first tick from T


class MovingHand:
    """A hand moving along x at 1 m/s, seen in every frame except at the times in ``unseen``."""

    def __init__(self, unseen=()):
        self.unseen = unseen

    def observe(self, t):
        hand = None if any(abs(t - u) < 1e-9 for u in self.unseen) else (t, 0.0, 0.3)
        return Observation(t=t, hand=hand, hand_t=t if hand is not None else None)


def _delayed_frames(latency, source, ticks=5, dt=0.1):
    import numpy as np

    from cellbrain.faults import FaultyPerception, parse_faults

    perception = FaultyPerception(source, parse_faults(f"latency:{latency}"), np.random.default_rng(0))
    return [perception.observe(k * dt) for k in range(ticks)]


def test_a_latency_shorter_than_the_time_between_frames_is_that_latency():
    """Regression (stop 45): frames came at the tick (0.1 s) and a latency of 0.033 or 0.05 s
    gave the previous frame, 0.1 s old, so a 30 ms camera was simulated as a 100 ms one (the
    default operator's mean makespan 230 s for both, 123 s and 174 s now)."""
    frames = _delayed_frames(0.05, MovingHand())
    assert frames[3].hand_t == pytest.approx(0.25) and frames[3].hand == pytest.approx((0.25, 0.0, 0.3))
    assert (frames[0].hand_t, frames[0].hand) == (0.0, (0.0, 0.0, 0.3))  # nothing older yet


def test_a_latency_of_whole_frames_gives_those_frames_as_they_were():
    frames = _delayed_frames(0.1, MovingHand())
    assert [f.hand_t for f in frames] == [0.0, 0.0, 0.1, 0.2, 0.30000000000000004]
    assert all(f.hand == (f.hand_t, 0.0, 0.3) for f in frames)  # the readings themselves


def test_a_delayed_frame_next_to_one_without_the_hand_is_not_interpolated():
    frames = _delayed_frames(0.05, MovingHand(unseen=(0.3,)), ticks=5)
    assert (frames[3].hand_t, frames[3].hand) == (0.2, (0.2, 0.0, 0.3))  # 0.3 saw no hand
    assert frames[4].hand is None  # the hand as it was at 0.35: after the frame that missed it
