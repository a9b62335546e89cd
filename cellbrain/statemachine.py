"""The cell's state machine: states are methods; decisions and arm status drive it.

Subclass ``StateMachine`` and override one state method to change how a state behaves;
add a state by extending ``STATES`` and defining a method of that name.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import structlog

from ._experta import Fact
from .arm import Arm, ArmStatus, Pose
from .engine import RobotSnapshot
from .errors import CellRuntimeError
from .facts import Abort, Fetch, Halt, Resume, Retarget
from .observations import Observation
from .workspace import Slot, StockLedger, Workspace

log = structlog.get_logger("cellbrain.statemachine")


@dataclass(frozen=True)
class Move:
    pose: Pose


@dataclass(frozen=True)
class Grasp:
    pass


@dataclass(frozen=True)
class Release:
    pass


Step = Move | Grasp | Release


@dataclass(frozen=True)
class Delivered:
    """A block was put down on the handover table of ``side``."""

    block: str
    color: str
    side: str


@dataclass(frozen=True)
class Returned:
    """A refused block is back in its own stock slot."""

    block: str
    color: str


@dataclass(frozen=True)
class Failed:
    """A fetch could not be completed (the arm reported an error)."""

    reason: str
    color: str = ""


Event = Delivered | Returned | Failed


@dataclass(frozen=True)
class Transition:
    t: float
    source: str
    target: str
    why: str


@dataclass(frozen=True)
class Command:
    """One command sent to the arm, with the state and decision that caused it."""

    t: float
    state: str
    name: str
    pose: Pose | None
    cause: str


@dataclass
class TickInput:
    t: float
    decisions: Sequence[Fact]
    observation: Observation
    arm: ArmStatus

    def first(self, kind: type[Fact]) -> Fact | None:
        return next((d for d in self.decisions if isinstance(d, kind)), None)


@dataclass
class _Suspended:
    state: str
    steps: list[Step] = field(default_factory=list)


class StateMachine:
    """The flag cell's states (thesis §3.3.1) plus ``protective_stop``; see the module doc."""

    STATES: tuple[str, ...] = (
        "idle",
        "picking_up",
        "moving_closer",
        "putting_down",
        "stop_side_switch",
        "stop_wrong_guess",
        "protective_stop",
    )
    MOVING: tuple[str, ...] = ("picking_up", "moving_closer", "putting_down")

    def __init__(self, arm: Arm, workspace: Workspace, ledger: StockLedger | None = None) -> None:
        self.arm = arm
        self.workspace = workspace
        self.ledger = ledger or StockLedger(workspace)
        self.state = "idle"
        self.side = "right"
        self.fetching: Slot | None = None  # block being fetched, until it is put down
        self.holding: Slot | None = None
        self.plan: deque[Step] = deque()
        self.current: Step | None = None
        self.cause = ""
        self.transitions: list[Transition] = []
        self.commands: list[Command] = []
        self._events: list[Event] = []
        self._suspended: _Suspended | None = None
        self._returning: Slot | None = None
        self._retreated = False
        self._t = 0.0
        for name in self.STATES:
            if not callable(getattr(self, name, None)):
                raise TypeError(f"{type(self).__name__} lists state {name!r} but has no method of that name")

    # -- the engine's view --------------------------------------------------------------

    def snapshot(self) -> RobotSnapshot:
        return RobotSnapshot(
            state=self.state,
            fetching=self.fetching.color if self.fetching else "",
            holding=self.holding.color if self.holding else "",
            side=self.side if self.state in ("moving_closer", "stop_side_switch") else "",
        )

    # -- running ------------------------------------------------------------------------

    def step(self, inp: TickInput) -> list[Event]:
        """Run the current state for one tick; return what happened (deliveries, returns)."""
        self._t = inp.t
        self._events = []
        self._sync_holding(inp.arm)
        self._complete_step(inp.arm)
        handler = getattr(self, self.state)
        handler(inp)
        self._issue_next(inp)
        return self._events

    @property
    def plan_done(self) -> bool:
        return self.current is None and not self.plan

    def enter(self, state: str, why: str, plan: Sequence[Step] = ()) -> None:
        """Go to ``state`` with a fresh plan of arm steps."""
        if state not in self.STATES:
            raise CellRuntimeError(f"unknown state {state!r}; states: {', '.join(self.STATES)}")
        self.transitions.append(Transition(self._t, self.state, state, why))
        log.debug("transition", t=round(self._t, 3), source=self.state, target=state, why=why)
        self.state = state
        self.cause = why
        self.plan = deque(plan)

    def emit(self, event: Event) -> None:
        self._events.append(event)

    def halt_arm(self) -> None:
        """Stop the current motion smoothly and forget the plan."""
        self._send("stop", None)
        self.arm.stop()
        self.current = None
        self.plan.clear()

    # -- plans --------------------------------------------------------------------------

    def pick_plan(self, slot: Slot) -> list[Step]:
        a = self.workspace.approach
        return [Move(slot.pose.above(a)), Move(slot.pose), Grasp(), Move(slot.pose.above(a))]

    def place_plan(self, pose: Pose) -> list[Step]:
        a = self.workspace.approach
        return [Move(pose), Release(), Move(pose.above(a))]

    def handover_plan(self, pose: Pose) -> list[Step]:
        """Put down, then retreat home, out of the operator's workspace."""
        return [*self.place_plan(pose), Move(self.workspace.home)]

    def handover_pose(self, side: str) -> Pose:
        return self.workspace.handover[side]

    # -- states -------------------------------------------------------------------------

    def idle(self, inp: TickInput) -> None:
        if inp.first(Halt) is not None:
            self._suspend(inp)
            return
        fetch = inp.first(Fetch)
        if fetch is None:
            return
        slot = self.ledger.choose(fetch["color"])
        if slot is None:
            self.emit(Failed("no block of this colour in stock", fetch["color"]))
            return
        self.fetching = slot
        self.enter("picking_up", f"fetch {fetch['color']} ({fetch['why']})", self.pick_plan(slot))

    def picking_up(self, inp: TickInput) -> None:
        if self._preempt(inp):
            return
        if self.plan_done:
            if self.holding is None:
                self._fail(f"grasp of {self.fetching.block if self.fetching else '?'} failed")
                return
            if inp.observation.user_side:
                self.side = inp.observation.user_side
            pose = self.handover_pose(self.side)
            self.enter(
                "moving_closer",
                f"picked, to the {self.side} handover",
                [Move(pose.above(self.workspace.approach))],
            )

    def moving_closer(self, inp: TickInput) -> None:
        if self._preempt(inp):
            return
        retarget = inp.first(Retarget)
        if retarget is not None and retarget["side"] != self.side:
            self.halt_arm()
            self.side = retarget["side"]
            self.enter("stop_side_switch", f"operator moved to the {self.side} side")
            return
        if self.plan_done:
            self.enter(
                "putting_down",
                f"at the {self.side} handover",
                self.handover_plan(self.handover_pose(self.side)),
            )

    def putting_down(self, inp: TickInput) -> None:
        if self._preempt(inp):
            return
        if self.plan_done:
            self.enter("idle", "put down and retreated")

    def stop_side_switch(self, inp: TickInput) -> None:
        if self._preempt(inp):
            return
        if not inp.arm.busy:
            pose = self.handover_pose(self.side)
            self.enter(
                "moving_closer",
                f"re-targeted to the {self.side} handover",
                [Move(pose.above(self.workspace.approach))],
            )

    def stop_wrong_guess(self, inp: TickInput) -> None:
        if inp.first(Halt) is not None:
            self._suspend(inp)
            return
        if inp.arm.busy or not self.plan_done:
            return
        above = self.workspace.approach
        if self.holding is not None:  # stopped holding the block: back to its own slot
            slot = self._returning = self.holding
            self.plan = deque([Move(slot.pose.above(above)), *self.place_plan(slot.pose)])
            self.cause = f"returning {slot.block} to its slot"
            return
        if self._returning is not None:
            self.ledger.put_back(self._returning.block)
            self.emit(Returned(self._returning.block, self._returning.color))
            self._returning = None
        elif self.fetching is not None and not self._retreated:  # stopped before the grasp
            self._retreated = True
            self.plan = deque([Move(self.fetching.pose.above(above))])
            return
        self.fetching = None
        self._retreated = False
        self.enter("idle", "stopped, not holding a block")

    def protective_stop(self, inp: TickInput) -> None:
        abort = inp.first(Abort)
        if abort is not None and self.fetching is not None and self._suspended is not None:
            # refused while stopped: on resuming, put the block back instead of delivering it
            self._suspended = _Suspended("stop_wrong_guess")
        if inp.first(Resume) is not None and not inp.arm.busy and self._suspended is not None:
            resume = self._suspended
            self._suspended = None
            self.enter(resume.state, "separation restored, resuming", resume.steps)

    # -- helpers ------------------------------------------------------------------------

    def _preempt(self, inp: TickInput) -> bool:
        """Halt -> protective stop; Abort -> stop and return the block. True if preempted."""
        if inp.first(Halt) is not None:
            self._suspend(inp)
            return True
        abort = inp.first(Abort)
        if abort is not None and self.fetching is not None and abort["color"] in ("", self.fetching.color):
            self.halt_arm()
            self.enter("stop_wrong_guess", f"{abort['reason']}: {self.fetching.color}")
            return True
        return False

    def _suspend(self, inp: TickInput) -> None:
        steps = ([self.current] if self.current is not None else []) + list(self.plan)
        state = self.state
        halt = inp.first(Halt)
        self.halt_arm()
        self._suspended = _Suspended(state, steps)
        reason = halt["reason"] if halt is not None else "requested"
        self.enter("protective_stop", f"protective stop: {reason}")

    def _fail(self, reason: str) -> None:
        color = self.fetching.color if self.fetching else ""
        self.emit(Failed(reason, color))
        log.warning("fetch failed", reason=reason, color=color)
        self.halt_arm()
        if self.holding is not None:
            self.enter("stop_wrong_guess", f"failed: {reason}")
        else:
            self.fetching = None
            self.enter("idle", f"failed: {reason}")

    def _sync_holding(self, status: ArmStatus) -> None:
        """The arm may close on the block before the grasp step completes (then be stopped)."""
        f = self.fetching
        if self.holding is None and f is not None and status.holding == f.block:
            self.holding = f
            self.ledger.take(f.block)

    def _complete_step(self, status: ArmStatus) -> None:
        if self.current is None or status.busy:
            return
        step, self.current = self.current, None
        if status.error:
            self._fail(status.error)
            return
        if isinstance(step, Grasp) and self.fetching is not None:
            if status.holding == self.fetching.block:
                self.holding = self.fetching
                self.ledger.take(self.fetching.block)
        elif isinstance(step, Release) and self.holding is not None:
            slot, self.holding = self.holding, None
            if self.state == "putting_down":
                self.emit(Delivered(slot.block, slot.color, self.side))

    def _issue_next(self, inp: TickInput) -> None:
        if self.current is not None or not self.plan:
            return
        step = self.plan.popleft()
        self.current = step
        if isinstance(step, Move):
            self._send("move", step.pose)
            self.arm.move(step.pose)
        elif isinstance(step, Grasp):
            self._send("grasp", None)
            self.arm.grasp()
        else:
            self._send("release", None)
            if self.state == "putting_down":
                self.fetching = None  # the block is on the table: too late to refuse it
            self.arm.release()

    def _send(self, name: str, pose: Pose | None) -> None:
        self.commands.append(Command(self._t, self.state, name, pose, self.cause))
