from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from cellbrain.arm import Pose
from cellbrain.errors import CellRuntimeError, MachineDefinitionError
from cellbrain.facts import Abort, Fetch, Halt, Prepare, Resume, Retarget
from cellbrain.observations import Observation
from cellbrain.safety import CLEAR, SafetyStatus
from cellbrain.statemachine import (
    Aborted,
    Delivered,
    Failed,
    Returned,
    Started,
    StateMachine,
    TickInput,
)
from cellbrain.states import state
from cellbrain.testing import FakeArm
from cellbrain.workspace import Workspace

DT = 0.1


@dataclass
class Rig:
    """A state machine over a fake arm, driven tick by tick with hand-made decisions."""

    ws: Workspace
    arm: FakeArm
    machine: StateMachine
    t: float = 0.0
    events: list = field(default_factory=list)

    def tick(self, *decisions, side="right", safety: SafetyStatus = CLEAR) -> None:
        obs = Observation(t=self.t, user_side=side)
        inp = TickInput(self.t, list(decisions), obs, self.arm.status(), safety)
        self.events += self.machine.step(inp)
        self.arm.advance(DT)
        self.t += DT

    def until(self, state: str, limit: int = 400, side="right") -> None:
        for _ in range(limit):
            if self.machine.state == state:
                return
            self.tick(side=side)
        raise AssertionError(f"never reached {state}; in {self.machine.state}")

    def states(self) -> list[str]:
        return [tr.target for tr in self.machine.transitions]

    def outcomes(self) -> list:
        """Events other than the machine's acknowledgements (Started, Aborted)."""
        return [e for e in self.events if not isinstance(e, (Started, Aborted))]


@pytest.fixture
def rig(flags) -> Rig:
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    return Rig(ws, arm, StateMachine(arm, ws))


def fetch(color: str) -> Fetch:
    return Fetch(color=color, why="test")


def test_full_fetch_cycle(rig):
    rig.tick(fetch("white"))
    assert rig.machine.state == "picking_up"
    rig.until("idle")
    assert rig.states() == ["picking_up", "moving_closer", "putting_down", "idle"]
    assert rig.events == [Started("white#1", "white", "test"), Delivered("white#1", "white", "right")]
    assert rig.arm.blocks["white#1"] == rig.ws.handover["right"]
    assert rig.machine.ledger.counts()["white"] == 0
    names = [c.name for c in rig.machine.commands]
    # the transfer goes by the home pose, so the tool does not sweep past the operator
    assert names == ["move", "move", "grasp", "move", "move", "move", "move", "release", "move", "move"]
    assert rig.arm.pose == rig.ws.home  # retreated out of the operator's workspace
    assert rig.machine.commands[0].cause == "fetch white (test)"


def test_first_free_block_of_a_colour(rig):
    rig.tick(fetch("red"))
    rig.until("idle")
    rig.tick(fetch("red"))
    rig.until("idle")
    assert [e.block for e in rig.outcomes()] == ["red#1", "red#2"]
    rig.tick(fetch("red"))
    assert rig.events[-1] == Failed("no block of this colour in stock", "red")
    assert rig.machine.state == "idle"


def _abort_when(rig: Rig, state: str, after_grasp: bool) -> None:
    rig.tick(fetch("white"))
    for _ in range(400):
        holding = rig.machine.holding is not None
        if rig.machine.state == state and holding == after_grasp:
            break
        rig.tick()
    else:
        raise AssertionError("state not reached")
    rig.tick(Abort(reason="wrong_guess", color="white"))
    assert rig.machine.state == "stop_wrong_guess"
    assert rig.arm.log[-1] == ("stop", None)
    rig.until("idle")


@pytest.mark.parametrize(
    ("state", "after_grasp"),
    [("picking_up", False), ("picking_up", True), ("moving_closer", True), ("putting_down", True)],
)
def test_wrong_guess_returns_block_to_its_own_slot(rig, state, after_grasp):
    _abort_when(rig, state, after_grasp)
    slot = rig.ws.slot("white#1")
    assert rig.arm.blocks["white#1"] == slot.pose
    assert rig.arm.holding is None
    assert rig.machine.ledger.counts()["white"] == 1
    assert rig.machine.fetching is None
    returned = [e for e in rig.events if isinstance(e, Returned)]
    assert returned == ([Returned("white#1", "white")] if after_grasp else [])
    assert not any(isinstance(e, Delivered) for e in rig.events)
    # then it waits at home, where it hides no slot from a camera over the stock
    for _ in range(400):
        if not rig.arm.status().busy:
            break
        rig.tick()
    assert rig.machine.state == "idle"
    assert rig.arm.pose == rig.ws.home


def test_wrong_guess_during_the_grasp_returns_the_block(rig):
    rig.tick(fetch("white"))
    rig.until("picking_up")
    for _ in range(400):
        if rig.arm.holding is not None:
            break
        rig.tick()
    assert rig.machine.current is not None  # the grasp is still closing
    rig.tick(Abort(reason="wrong_guess", color="white"))
    rig.until("idle")
    assert rig.arm.holding is None
    assert rig.arm.blocks["white#1"] == rig.ws.slot("white#1").pose
    assert Returned("white#1", "white") in rig.events


def test_abort_after_release_is_too_late(rig):
    rig.tick(fetch("white"))
    for _ in range(400):
        if rig.machine.state == "putting_down" and rig.arm.holding is None:
            break
        rig.tick()
    rig.tick(Abort(reason="wrong_guess", color="white"))
    rig.until("idle")
    assert "stop_wrong_guess" not in rig.states()
    assert rig.outcomes() == [Delivered("white#1", "white", "right")]
    assert not any(isinstance(e, Aborted) for e in rig.events)  # not carried out: memory keeps it


def test_side_switch_retargets_the_handover(rig):
    rig.tick(fetch("green"))
    rig.until("moving_closer")
    rig.tick()
    rig.tick(Retarget(side="left"), side="left")
    assert rig.machine.state == "stop_side_switch"
    rig.until("idle", side="left")
    assert rig.states() == [
        "picking_up",
        "moving_closer",
        "stop_side_switch",
        "moving_closer",
        "putting_down",
        "idle",
    ]
    assert rig.outcomes() == [Delivered("green#1", "green", "left")]
    assert rig.arm.blocks["green#1"] == rig.ws.handover["left"]


def test_side_is_taken_when_the_block_is_picked(rig):
    rig.tick(fetch("green"), side="left")
    rig.until("idle", side="left")
    assert rig.outcomes() == [Delivered("green#1", "green", "left")]


UNSAFE = SafetyStatus(clear=False, reason="hand 0.30 m from the tool, needs 0.60 m", tripped=True)
HOLDING = SafetyStatus(clear=False, reason="hand 0.30 m from the tool, needs 0.60 m")


def test_protective_stop_suspends_and_resumes(rig):
    rig.tick(fetch("orange"))
    rig.until("moving_closer")
    rig.tick()
    pose_before = rig.arm.pose
    rig.arm.stop("controlled")  # what the cell does when the monitor trips
    rig.tick(safety=UNSAFE)
    assert rig.machine.state == "protective_stop"
    sent = len(rig.arm.log)
    for _ in range(20):
        rig.tick(fetch("red"), safety=HOLDING)
    assert rig.machine.state == "protective_stop"
    assert len(rig.arm.log) == sent  # nothing is commanded while the monitor holds the arm
    assert not rig.arm.status().busy
    assert rig.arm.pose.distance(pose_before) < 0.2
    rig.tick()
    assert rig.machine.state == "moving_closer"
    rig.until("idle")
    assert rig.outcomes() == [Delivered("orange#1", "orange", "right")]


def test_protective_stop_in_idle_returns_to_idle(rig):
    """Regression (item 6): entering protective_stop with nothing suspended never left it."""
    rig.machine._suspended = None
    rig.machine.enter("protective_stop", "test")
    rig.tick()
    assert rig.machine.state == "idle"


def test_abort_while_stopped_respects_its_colour(rig):
    """Regression (item 6): an Abort in protective_stop ignored its colour."""
    rig.tick(fetch("orange"))
    rig.until("moving_closer")
    rig.arm.stop("controlled")  # what the cell does when the monitor trips
    rig.tick(safety=UNSAFE)
    rig.tick(Abort(reason="wrong_guess", color="red"), safety=HOLDING)
    rig.until("idle")
    assert rig.outcomes() == [Delivered("orange#1", "orange", "right")]
    rig.tick(fetch("yellow"))
    rig.until("moving_closer")
    rig.arm.stop("controlled")  # what the cell does when the monitor trips
    rig.tick(safety=UNSAFE)
    rig.tick(Abort(reason="wrong_guess", color="yellow"), safety=HOLDING)
    rig.until("idle")
    assert Returned("yellow#1", "yellow") in rig.events
    assert Aborted("yellow", "wrong_guess") in rig.events


def test_halt_in_idle_blocks_fetching(rig):
    rig.tick(Halt(reason="too close"))
    rig.tick(fetch("red"))
    assert rig.machine.state == "protective_stop"
    rig.tick(Resume())
    assert rig.machine.state == "idle"


def test_unreachable_pose_fails_cleanly(rig):
    slot = rig.ws.slot("yellow#1")
    rig.arm.unreachable.add(slot.pose)
    rig.tick(fetch("yellow"))
    rig.until("idle")
    (failed,) = [e for e in rig.events if isinstance(e, Failed)]
    assert "unreachable" in failed.reason and failed.block == "yellow#1"
    assert rig.machine.ledger.counts()["yellow"] == 0  # out of use: never retried every tick
    rig.tick(fetch("yellow"))
    assert rig.events[-1] == Failed("no block of this colour in stock", "yellow")


def test_arm_error_while_holding_returns_block(rig):
    rig.tick(fetch("yellow"))
    rig.until("moving_closer")
    rig.arm.unreachable.add(rig.ws.handover["right"])
    rig.until("idle")
    assert rig.arm.blocks["yellow#1"] == rig.ws.slot("yellow#1").pose
    assert "stop_wrong_guess" in rig.states()


class CarefulMachine(StateMachine):
    """Overrides one state: never fetches orange."""

    def idle(self, inp: TickInput) -> None:
        if any(isinstance(d, Fetch) and d["color"] == "orange" for d in inp.decisions):
            return
        super().idle(inp)


def test_subclass_overrides_one_state(flags):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    rig = Rig(ws, arm, CarefulMachine(arm, ws))
    rig.tick(fetch("orange"))
    assert rig.machine.state == "idle"
    rig.tick(fetch("red"))
    assert rig.machine.state == "picking_up"


def test_a_transition_to_an_unknown_state_fails_at_class_creation():
    with pytest.raises(MachineDefinitionError, match=r"Broken.idle may go to unknown state\(s\) 'dancing'"):

        class Broken(StateMachine):
            @state(initial=True, takes_requests=True, to=("picking_up", "dancing"))
            def idle(self, inp: TickInput) -> None:
                super().idle(inp)


def test_an_unreachable_state_fails_at_class_creation():
    with pytest.raises(MachineDefinitionError) as err:

        class Lonely(StateMachine):
            @state(moving=True, to=("idle",))
            def dancing(self, inp: TickInput) -> None:
                pass

    assert str(err.value) == (
        "Lonely has states no transition reaches from 'idle': dancing (add them to some state's to=...)"
    )


def test_a_hook_for_no_state_fails_at_class_creation():
    with pytest.raises(
        MachineDefinitionError, match=r"Hooky\.on_enter_dancing is a hook for no state .dancing."
    ):

        class Hooky(StateMachine):
            def on_enter_dancing(self) -> None:
                pass


def test_undeclared_transition_is_a_runtime_error(rig):
    with pytest.raises(CellRuntimeError, match="transition idle -> putting_down is not declared"):
        rig.machine.enter("putting_down", "test")


class Counting(StateMachine):
    """Counts enter and exit hooks."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        self.hooks: list[str] = []

    def on_enter_picking_up(self) -> None:
        self.hooks.append("enter picking_up")

    def on_exit_picking_up(self) -> None:
        self.hooks.append("exit picking_up")


def test_enter_and_exit_hooks_run_also_on_preemption(flags):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    rig = Rig(ws, arm, Counting(arm, ws))
    rig.tick(fetch("white"))
    rig.tick(Abort(reason="wrong_guess", color="white"))
    assert rig.machine.hooks == ["enter picking_up", "exit picking_up"]
    assert rig.machine.state == "stop_wrong_guess"


def test_fake_arm_stop_is_not_instant(flags):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    arm.move(Pose(0, 0, 1))
    arm.advance(DT)
    arm.stop()
    assert arm.status().busy
    arm.advance(arm.stop_time)
    assert not arm.status().busy


def test_the_documented_states_are_the_machines():
    """docs/loop.md lists every built-in state with what it declares and where it may go."""
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "loop.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].startswith("`") and cells[0].endswith("`"):
            rows[cells[0].strip("`")] = cells
    assert set(rows) == set(StateMachine.states)
    for name, spec in StateMachine.states.items():
        declared = [
            k
            for k in ("initial", "moving", "abortable", "takes_requests", "approaching", "interrupts")
            if getattr(spec, k)
        ]
        assert rows[name][1] == ", ".join(declared), name
        if spec.to:
            assert rows[name][2] == ", ".join(spec.to), name


def test_a_state_between_two_needs_no_copy_of_either(flags):
    from cellbrain.statemachine import Move, Wait

    class Inspecting(StateMachine):
        @state(between=("picking_up", "moving_closer"), moving=True, abortable=True)
        def inspecting(self, inp):
            if self.preempt(inp):
                return
            if self.plan_done:
                self.proceed("inspected")

        def on_enter_inspecting(self):
            self.plan.extend([Move(self.workspace.home.above(0.1)), Wait(1.0)])

    assert "inspecting" in Inspecting.states["picking_up"].to
    assert set(Inspecting.states["inspecting"].to) == {"moving_closer", "stop_wrong_guess", "idle"}
    assert "inspecting" not in StateMachine.states  # the base class is untouched
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    m = Inspecting(arm, ws)
    t, seen = 0.0, []

    def tick(*d):
        nonlocal t
        m.step(TickInput(t, list(d), Observation(t=t, user_side="right"), arm.status(), CLEAR))
        arm.advance(0.1)
        t += 0.1
        seen.append((round(t, 1), m.state))

    tick(Fetch(color="red", why="x"))
    while m.state != "moving_closer":
        tick()
    inspecting = [t for t, s in seen if s == "inspecting"]
    assert inspecting and inspecting[-1] - inspecting[0] >= 1.0  # the Wait held it a second
    assert m.plan or m.current is not None  # moving_closer got the plan picking_up had made
    with pytest.raises(MachineDefinitionError, match="'idle' never goes to 'putting_down'"):

        class Wrong(StateMachine):
            @state(between=("idle", "putting_down"))
            def lost(self, inp):
                pass


def test_a_new_state_is_reached_from_a_built_in_one_without_re_declaring_it(flags):
    from cellbrain.statemachine import Move

    class Patient(StateMachine):
        def idle(self, inp):  # no @state: the built-in declaration is kept, its behaviour wrapped
            super().idle(inp)
            if self.state == "idle" and self.plan_done and not inp.arm.busy:
                self.enter("hovering_stock", "waiting", [Move(self.workspace.slots[0].pose.above(0.3))])

        @state(takes_requests=True, to=("picking_up",), reached_from=("idle",))
        def hovering_stock(self, inp):
            self.start_fetch(inp)

    idle = Patient.states["idle"]
    assert idle.to == ("picking_up", "preparing", "hovering_stock")
    assert idle.initial and idle.takes_requests  # inherited, not re-declared
    assert "hovering_stock" not in StateMachine.states["idle"].to  # the base class is untouched
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    m = Patient(arm, ws)
    t = 0.0

    def tick(*d):
        nonlocal t
        m.step(TickInput(t, list(d), Observation(t=t, user_side="right"), arm.status(), CLEAR))
        arm.advance(0.1)
        t += 0.1

    tick()
    assert m.state == "hovering_stock"
    tick(Fetch(color="red", why="x"))
    assert m.state == "picking_up" and m.fetching.color == "red"
    with pytest.raises(MachineDefinitionError) as err:

        class Wrong(StateMachine):
            @state(reached_from=("idel",))
            def lost(self, inp):
                pass

    assert str(err.value) == (
        "Wrong.lost is declared reached_from unknown state(s) 'idel'; states: fault, idle, lost, "
        "moving_closer, picking_up, preparing, protective_stop, putting_down, stop_side_switch, "
        "stop_wrong_guess"
    )


def test_an_abort_reads_the_right_way_round():
    from cellbrain.statemachine import abort_cause

    assert abort_cause("yellow", "operator_requested") == (
        "yellow aborted: the operator asked for another colour"
    )
    assert abort_cause("red", "wrong_guess") == "red refused by the operator"


def test_another_request_on_the_first_leg_stops_first_then_serves_it(rig):
    """Regression: on the first leg of a pick another request re-planned from the arm's motion,
    without a stop; such a path dipped from 0.27 m to 0.04 m over the stock and, in physics
    mode, pushed a neighbouring block off its slot (4 lost blocks in the 1,000-episode soak)."""
    rig.tick(fetch("white"))
    assert rig.machine.state == "picking_up"
    rig.tick()  # the arm is on its way to above the white slot
    rig.tick(Abort(reason="operator_requested", color="white"))
    assert rig.machine.state == "stop_wrong_guess"
    assert rig.arm.log[-1] == ("stop", None)
    assert Aborted("white", "operator_requested") in rig.events
    rig.until("idle")
    rig.tick(fetch("red"))
    assert rig.machine.state == "picking_up" and rig.machine.fetching.color == "red"
    rig.until("idle")
    assert [e for e in rig.events if isinstance(e, Delivered)] == [Delivered("red#1", "red", "right")]


def test_another_request_once_descending_still_stops_first(rig):
    rig.tick(fetch("white"))
    above = rig.ws.slot("white#1").pose.above(rig.ws.approach)
    while rig.machine.current is None or rig.machine.current.pose == above:
        rig.tick()
    rig.tick(Abort(reason="operator_requested", color="white"))
    assert rig.machine.state == "stop_wrong_guess"
    assert rig.arm.log[-1] == ("stop", None)


def prepare(**weights: float) -> Prepare:
    colors = tuple(sorted(weights))
    best = max(colors, key=lambda c: weights[c])
    return Prepare(color=best, colors=colors, weights=tuple(weights[c] for c in colors), why="test")


def test_a_prepare_waits_above_the_likely_blocks_and_a_fetch_starts_from_there(rig):
    red, white = rig.ws.slot("red#1").pose, rig.ws.slot("white#1").pose
    rig.tick(prepare(red=0.75, white=0.25))
    assert rig.machine.state == "preparing"
    for _ in range(100):
        rig.tick(prepare(red=0.75, white=0.25))  # the same standby each tick moves it no further
    moves = [cmd for cmd in rig.arm.log if cmd[0] == "move"]
    assert len(moves) == 1
    _, pose = moves[0]
    assert pose.x == pytest.approx(0.75 * red.x + 0.25 * white.x)
    assert pose.y == pytest.approx(0.75 * red.y + 0.25 * white.y)
    assert pose.z == pytest.approx(max(red.z, white.z) + rig.ws.approach)
    assert rig.arm.pose == pose and not rig.arm.status().busy
    rig.tick(fetch("white"))
    assert rig.machine.state == "picking_up"
    rig.until("idle")
    assert [e for e in rig.events if isinstance(e, Delivered)] == [Delivered("white#1", "white", "right")]


def test_a_prepare_weight_that_is_not_finite_counts_for_nothing(rig):
    """Regression: a weight of infinity (a plugin rule may declare any Prepare) made the mean
    inf / inf: the arm was sent to x = y = NaN."""
    red, white = rig.ws.slot("red#1").pose, rig.ws.slot("white#1").pose
    rig.tick(prepare(red=math.inf, white=1.0))
    moves = [cmd for cmd in rig.arm.log if cmd[0] == "move"]
    assert moves == [("move", white.above(rig.ws.approach))]
    assert red != white
    rig.tick(prepare(red=math.nan))
    assert [cmd for cmd in rig.arm.log if cmd[0] == "move"] == moves  # nothing to wait nearer


def test_a_new_standby_stops_the_arm_first_then_moves_on_from_rest(rig):
    """Regression: a new standby (or a fetch) while the arm was still moving re-planned from its
    motion; such paths are no straight lines (on the UR10e one swept into a block's top)."""
    rig.tick(prepare(red=1.0))
    rig.tick(prepare(red=1.0))
    rig.tick(prepare(white=1.0))
    assert rig.machine.state == "preparing"
    assert [cmd[0] for cmd in rig.arm.log] == ["move", "stop"]
    while rig.arm.status().busy:
        rig.tick(prepare(white=1.0))
    rig.tick(prepare(white=1.0))
    assert [cmd[0] for cmd in rig.arm.log] == ["move", "stop", "move"]
    assert rig.arm.log[-1][1] == rig.ws.slot("white#1").pose.above(rig.ws.approach)


def test_a_fetch_while_moving_to_a_standby_stops_first_and_still_delivers(rig):
    rig.tick(prepare(red=1.0))
    rig.tick(prepare(red=1.0))
    rig.tick(fetch("white"))
    assert rig.machine.state == "picking_up"
    assert [cmd[0] for cmd in rig.arm.log] == ["move", "stop"]
    rig.until("idle")
    assert [cmd[0] for cmd in rig.arm.log][2] == "move"
    assert rig.arm.log[2][1] == rig.ws.slot("white#1").pose.above(rig.ws.approach)
    assert [e for e in rig.events if isinstance(e, Delivered)] == [Delivered("white#1", "white", "right")]


def test_a_machine_whose_idle_predates_preparing_still_works_and_never_prepares(flags):
    class Older(StateMachine):
        @state(initial=True, takes_requests=True, to=("picking_up",))
        def idle(self, inp: TickInput) -> None:
            StateMachine.idle(self, inp)  # reusing the built-in behaviour

    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    rig = Rig(ws, arm, Older(arm, ws))
    rig.tick(prepare(red=1.0))
    assert rig.machine.state == "idle" and rig.arm.log == []
    rig.tick(fetch("red"))
    assert rig.machine.state == "picking_up"
