"""The cell's state machine: declared states, decisions and arm status in, events out.

A state is a method decorated with ``@state(...)`` (see ``cellbrain.states``); subclass
``StateMachine`` and override one state method to change how it behaves (the override keeps
the declaration), or add a state with its own ``@state``. Each tick the machine is told the
decisions, the observation, the arm's status and the separation monitor's verdict; it
reports what it did as events (``Started``, ``Aborted``, ``Delivered``, ``Returned``,
``Failed``), and only those change the cell's task memory.

Safety is handled here, before any state method runs: while the monitor (or a rule's
``Halt``) holds the arm, the machine is in ``protective_stop`` and sends no command.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ._experta import Fact
from .arm import Arm, ArmStatus, Pose, StopKind
from .errors import CellRuntimeError
from .events import Aborted, Delivered, Event, Failed, Returned, RobotSnapshot, Started
from .facts import Abort, Fetch, Halt, Prepare, Resume, Retarget
from .logs import get_logger
from .observations import Observation
from .safety import CLEAR, SafetyStatus
from .states import StateSpec, allowed, collect, state
from .workspace import Slot, StockLedger, Workspace

STANDBY_TOLERANCE = 0.05  # m: a Prepare this close to where the arm waits moves it no further
log = get_logger("cellbrain.statemachine")


@dataclass(frozen=True)
class Move:
    """Arm step: move the tool to ``pose``."""

    pose: Pose


@dataclass(frozen=True)
class Grasp:
    """Arm step: close the gripper."""


@dataclass(frozen=True)
class Release:
    """Arm step: open the gripper."""


@dataclass(frozen=True)
class Wait:
    """A step of ``seconds`` with no arm command (a pause in a plan; it restarts after a stop)."""

    seconds: float


Step = Move | Grasp | Release | Wait


def abort_cause(color: str, reason: str) -> str:
    """Why a fetch was aborted, in words: ``yellow refused by the operator``."""
    if reason == "wrong_guess":
        return f"{color} refused by the operator"
    if reason == "operator_requested":
        return f"{color} aborted: the operator asked for another colour"
    return f"{color} aborted: {reason.replace('_', ' ')}"


@dataclass(frozen=True)
class Transition:
    """The machine went from ``source`` to ``target`` at ``t`` because of ``why``."""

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
    """What a state method sees in one tick."""

    t: float
    decisions: Sequence[Fact]
    observation: Observation
    arm: ArmStatus
    safety: SafetyStatus = CLEAR

    def first(self, kind: type[Fact]) -> Any:
        """The first decision that is an instance of ``kind``, or ``None``."""
        return next((d for d in self.decisions if isinstance(d, kind)), None)


@dataclass
class _Suspended:
    state: str
    steps: list[Step] = field(default_factory=list)


class StateMachine:
    """The flag cell's states (thesis §3.3.1) plus ``protective_stop``; see the module doc."""

    states: ClassVar[dict[str, StateSpec]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.states = collect(cls, cls.states)

    def __init__(self, arm: Arm, workspace: Workspace, ledger: StockLedger | None = None) -> None:
        self.arm = arm
        self.workspace = workspace
        self.ledger = ledger or StockLedger(workspace)
        self.state = self.initial_state()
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
        self._interrupted: str | None = None  # the state a protective stop interrupted
        self._rule_hold: str | None = None
        self._returning: Slot | None = None
        self._deferred: tuple[str, str, list[Step]] | None = None  # what a ``between`` state defers
        self._wait_until = 0.0
        self._standby: Pose | None = None  # where the last Prepare sent the arm
        self._braking = False  # a stop was sent and no move since
        self._from_handover = False
        self._retreated = False
        self._t = 0.0

    @classmethod
    def initial_state(cls) -> str:
        """The name of the state the machine starts in."""
        return next(s.name for s in cls.states.values() if s.initial)

    @property
    def spec(self) -> StateSpec:
        """The declaration of the current state."""
        return self.states[self.state]

    # -- the engine's view --------------------------------------------------------------

    def snapshot(self) -> RobotSnapshot:
        """The state and its declared attributes, as the engine's ``Robot`` fact shows them."""
        spec = self.spec
        takes_requests = spec.takes_requests
        if spec.interrupts and self._suspended is not None:
            # held: a refusal or another request still aborts the interrupted fetch (it is
            # carried out on resuming), but no new fetch starts while the arm is held
            spec, takes_requests = self.states[self._suspended.state], False
        return RobotSnapshot(
            state=self.state,
            fetching=self.fetching.color if self.fetching else "",
            holding=self.holding.color if self.holding else "",
            side=self.side if spec.approaching else "",
            moving=spec.moving,
            abortable=spec.abortable and self.fetching is not None,
            takes_requests=takes_requests and self.state != "fault",
            approaching=spec.approaching,
        )

    # -- running ------------------------------------------------------------------------

    def step(self, inp: TickInput) -> list[Event]:
        """Run the current state for one tick; return what happened."""
        self._t = inp.t
        self._events = []
        self._sync_holding(inp.arm)
        self._complete_step(inp.arm)
        halt, resume = inp.first(Halt), inp.first(Resume)
        if halt is not None:
            self._rule_hold = str(halt["reason"])
        elif resume is not None:
            self._rule_hold = None
        if self.held(inp) and not self.spec.interrupts:
            self._suspend(inp)
        getattr(self, self.state)(inp)
        if not self.held(inp):
            self._issue_next(inp.arm)
        return self._events

    def held(self, inp: TickInput) -> bool:
        """True while the separation monitor or a rule's ``Halt`` holds the arm."""
        return not inp.safety.clear or self._rule_hold is not None

    @property
    def plan_done(self) -> bool:
        """No arm step is running or planned."""
        return self.current is None and not self.plan

    def enter(
        self,
        target: str,
        why: str,
        plan: Sequence[Step] = (),
        *,
        exit_hook: bool = True,
        enter_hook: bool = True,
    ) -> None:
        """Go to ``target`` with a fresh plan of arm steps (the transition must be declared).

        ``on_exit_<source>`` and ``on_enter_<target>`` run unless told not to: a protective
        stop that interrupts a state and resumes it runs neither for the interrupted state
        (its ``on_resume_<state>`` runs instead, once the state has its remaining plan back).
        """
        if target not in self.states:
            raise CellRuntimeError(f"unknown state {target!r}; states: {', '.join(sorted(self.states))}")
        inserted = self.inserted().get((self.state, target))
        if inserted is not None:  # a state declared between the two: it goes first
            self._deferred = (target, why, list(plan))
            target, why, plan = inserted, f"{why}; first {inserted}", ()
        if not allowed(self.states, self.state, target):
            raise CellRuntimeError(
                f"{type(self).__name__}: transition {self.state} -> {target} is not declared; "
                f"add {target!r} to the to=... of {self.state!r}"
            )
        source = self.state
        if self.spec.between is not None and self._deferred is not None and target != self._deferred[0]:
            self._deferred = None  # left otherwise (a refusal, a failure): nothing to proceed to
        self.transitions.append(Transition(self._t, source, target, why))
        log.debug("transition", t=round(self._t, 3), source=source, target=target, why=why)
        on_exit = getattr(self, f"on_exit_{source}", None) if exit_hook else None
        if on_exit is not None:
            on_exit()
        self.state = target
        self.cause = why
        self.plan = deque(plan)
        on_enter = getattr(self, f"on_enter_{target}", None) if enter_hook else None
        if on_enter is not None:
            on_enter()

    @classmethod
    def inserted(cls) -> dict[tuple[str, str], str]:
        """(source, target) -> the state declared ``between`` them."""
        return {s.between: s.name for s in cls.states.values() if s.between is not None}

    def proceed(self, why: str = "") -> None:
        """From a ``between`` state: go on to the state it was inserted before, with its plan."""
        if self._deferred is None:
            raise CellRuntimeError(f"proceed() in {self.state!r}: no transition is waiting for it")
        target, original, plan = self._deferred
        self._deferred = None
        self.enter(target, f"{original} ({why})" if why else original, plan)

    def emit(self, event: Event) -> None:
        """Report an event of this tick."""
        self._events.append(event)

    def halt_arm(self, kind: StopKind = "smooth") -> None:
        """Stop the current motion and forget the plan."""
        self._stop_arm(kind)
        self.current = None
        self.plan.clear()

    def _stop_arm(self, kind: StopKind | None) -> None:
        """Send the arm a stop of ``kind`` (``None``: the cell has stopped it already) and
        remember that it brakes: no move is issued until it is at rest, and no second stop."""
        self._send("stop", None)
        if kind is not None:
            self.arm.stop(kind)
        self._braking = True

    # -- plans --------------------------------------------------------------------------

    def pick_plan(self, slot: Slot) -> list[Step]:
        """Above the slot, down, grasp, up."""
        a = self.workspace.approach
        return [Move(slot.pose.above(a)), Move(slot.pose), Grasp(), Move(slot.pose.above(a))]

    def place_plan(self, pose: Pose) -> list[Step]:
        """Down to ``pose``, release, up."""
        a = self.workspace.approach
        return [Move(pose), Release(), Move(pose.above(a))]

    def handover_plan(self, pose: Pose) -> list[Step]:
        """Put down, then retreat home, out of the operator's workspace."""
        return [*self.place_plan(pose), Move(self.workspace.home)]

    def handover_pose(self, side: str) -> Pose:
        """The put-down pose on the handover table of ``side``."""
        return self.workspace.handover[side]

    # -- states -------------------------------------------------------------------------

    @state(initial=True, takes_requests=True, to=("picking_up", "preparing"))
    def idle(self, inp: TickInput) -> None:
        """Waiting: a ``Fetch`` starts a pick; a ``Prepare`` moves to wait nearer the stock."""
        if self.start_fetch(inp):
            return
        pose = self.standby_pose(inp) if allowed(self.states, self.state, "preparing") else None
        if pose is not None:
            self.enter("preparing", f"waiting nearer {inp.first(Prepare)['color']}", [Move(pose)])

    @state(takes_requests=True, to=("picking_up", "idle"))
    def preparing(self, inp: TickInput) -> None:
        """Waiting above the likely next blocks (moving there, or there); a ``Fetch`` starts
        the pick, a new ``Prepare`` moves on (an arm still moving stops first: ``_issue_next``)."""
        if self.start_fetch(inp):
            return
        pose = self.standby_pose(inp)
        if pose is not None:
            self.current = None  # the arm stops first if it is still moving there
            self.plan = deque([Move(pose)])

    def start_fetch(self, inp: TickInput) -> bool:
        """Start the pick a ``Fetch`` asks for (True), or report why it cannot."""
        fetch = inp.first(Fetch)
        if fetch is None:
            return False
        slot = self.ledger.choose(fetch["color"])
        if slot is None:
            self.emit(Failed("no block of this colour in stock", fetch["color"]))
            return True
        self.fetching = slot
        self.current = None  # from preparing: the arm stops first if it still moves
        self.emit(Started(slot.block, slot.color, str(fetch["why"])))
        self.enter("picking_up", f"fetch {fetch['color']} ({fetch['why']})", self.pick_plan(slot))
        return True

    def standby_pose(self, inp: TickInput) -> Pose | None:
        """Where a ``Prepare`` says to wait: above the weighted mean of the likely colours'
        next slots (the pose with the least expected squared travel to them), or ``None``
        when there is no ``Prepare`` or the arm already waits (or heads) within
        ``STANDBY_TOLERANCE`` of it."""
        prepare = inp.first(Prepare)
        if prepare is None:
            return None
        pairs = zip(prepare["colors"], prepare["weights"], strict=True)
        slots = [(self.ledger.choose(c), float(w)) for c, w in pairs]
        kept = [(slot, w) for slot, w in slots if slot is not None and w > 0 and math.isfinite(w)]
        total = sum(w for _, w in kept)
        if not kept or total <= 0:
            return None
        x = sum(slot.pose.x * w for slot, w in kept) / total
        y = sum(slot.pose.y * w for slot, w in kept) / total
        z = max(slot.pose.z for slot, _ in kept)
        best = max(kept, key=lambda sw: sw[1])[0]
        pose = Pose(x, y, z, best.pose.yaw).above(self.workspace.approach)
        standby = self._standby if self.state == "preparing" else None
        if standby is not None and standby.distance(pose) < STANDBY_TOLERANCE:
            return None  # there already, or on the way
        self._standby = pose
        return pose

    @state(moving=True, abortable=True, to=("moving_closer", "stop_wrong_guess", "idle"))
    def picking_up(self, inp: TickInput) -> None:
        """Going for the block and grasping it."""
        if self._preempt(inp):
            return
        if self.plan_done:
            if self.holding is None:
                self._fail(f"grasp of {self.fetching.block if self.fetching else '?'} missed")
                return
            if inp.observation.user_side:
                self.side = inp.observation.user_side
            pose = self.handover_pose(self.side)
            self.enter(
                "moving_closer",
                f"picked, to the {self.side} handover",
                [Move(self.workspace.home), Move(pose.above(self.workspace.approach))],
            )

    @state(
        moving=True,
        abortable=True,
        approaching=True,
        to=("putting_down", "stop_side_switch", "stop_wrong_guess", "idle"),
    )
    def moving_closer(self, inp: TickInput) -> None:
        """Carrying the block to the operator's handover table."""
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

    @state(moving=True, abortable=True, to=("idle", "stop_wrong_guess"))
    def putting_down(self, inp: TickInput) -> None:
        """Putting the block down (refusable until released), then retreating."""
        if self._preempt(inp):
            return
        if self.plan_done:
            self.enter("idle", "put down and retreated")

    @state(moving=True, abortable=True, approaching=True, to=("moving_closer", "stop_wrong_guess"))
    def stop_side_switch(self, inp: TickInput) -> None:
        """Stopping before heading to the other handover table."""
        if self._preempt(inp):
            return
        if not inp.arm.busy:
            pose = self.handover_pose(self.side)
            self.enter(
                "moving_closer",
                f"re-targeted to the {self.side} handover",
                [Move(pose.above(self.workspace.approach))],
            )

    @state(moving=True, to=("idle",))
    def stop_wrong_guess(self, inp: TickInput) -> None:
        """Stopping, and putting a refused block back in its own slot."""
        if inp.arm.busy or not self.plan_done:
            return
        above = self.workspace.approach
        if self.holding is not None:  # stopped holding the block: back to its own slot
            slot = self._returning = self.holding
            # from near the operator, go by the home pose (the direct path sweeps past them)
            via = [Move(self.workspace.home)] if self._from_handover else []
            self.plan = deque([*via, Move(slot.pose.above(above)), *self.place_plan(slot.pose)])
            self.cause = f"returning {slot.block} to its slot"
            return
        if self._returning is not None:  # back in the ledger since its release
            self.emit(Returned(self._returning.block, self._returning.color))
            self._returning = None
        elif self.fetching is not None and not self._retreated:  # stopped before the grasp
            self._retreated = True
            self.plan = deque([Move(self.fetching.pose.above(above))])
            return
        self.fetching = None
        self._retreated = False
        # wait at home, as after a handover: an arm left above the stock hides its slots from a
        # camera (a fetch from idle stops it on its way, then plans the pick from rest)
        self.enter("idle", "stopped, not holding a block", [Move(self.workspace.home)])

    @state(interrupts=True)
    def protective_stop(self, inp: TickInput) -> None:
        """Held by the separation monitor (or a rule); resumes the interrupted state."""
        suspended = self._suspended
        abort = inp.first(Abort)
        if (
            abort is not None
            and suspended is not None
            and self.fetching is not None
            and self.states[suspended.state].abortable
            and abort["color"] in ("", self.fetching.color)
        ):
            # refused while stopped: on resuming, put the block back instead of delivering it
            self._from_handover = self._near_operator(suspended.state)
            self._suspended = _Suspended("stop_wrong_guess")
            self.emit(Aborted(self.fetching.color, str(abort["reason"])))
        retarget = inp.first(Retarget)
        if retarget is not None and suspended is not None and self.states[suspended.state].approaching:
            self.side = retarget["side"]
            self._suspended = _Suspended("stop_side_switch")
        if self.held(inp) or inp.arm.busy:
            return
        resume = self._suspended or _Suspended(self.initial_state())
        interrupted, self._suspended, self._interrupted = self._interrupted, None, None
        if resume.state != interrupted and interrupted is not None:
            hook = getattr(self, f"on_exit_{interrupted}", None)  # it is left for another state
            if hook is not None:
                hook()
        self.enter(
            resume.state,
            "separation restored, resuming",
            resume.steps,
            enter_hook=resume.state != interrupted,
        )
        on_resume = getattr(self, f"on_resume_{resume.state}", None) if resume.state == interrupted else None
        if on_resume is not None:  # the state goes on with its remaining plan after a stop
            on_resume()

    @state(interrupts=True)
    def fault(self, inp: TickInput) -> None:
        """Stopped after a fault; only ``reset()`` leaves it (the cell does not step a faulted machine)."""

    def enter_fault(self, why: str) -> None:
        """Stop the arm (controlled) and go to ``fault``; the plan and any stop are forgotten."""
        try:
            self.halt_arm("controlled")
        finally:
            self._suspended = self._interrupted = None
            if self.state != "fault":
                self.enter("fault", why)

    @classmethod
    def adopt(cls, other: StateMachine) -> StateMachine:
        """A machine of this class carrying on where ``other`` is (hot reload): the same arm,
        workspace, stock ledger, state, plan and history. ``CellRuntimeError`` if ``other`` is
        in (or a protective stop interrupted) a state this class does not declare."""
        missing = [
            s
            for s in (other.state, other._interrupted, other._suspended and other._suspended.state)
            if s and s not in cls.states
        ]
        if missing:
            raise CellRuntimeError(
                f"the cell is in state {missing[0]!r}, which {cls.__name__} does not declare "
                f"(states: {', '.join(sorted(cls.states))}); reload when the cell has left it"
            )
        new = cls(other.arm, other.workspace, other.ledger)
        vars(new).update(vars(other))
        return new

    def reset(self) -> None:
        """Leave ``fault``: a held block goes back to its slot, else the machine is idle again."""
        if self.state != "fault":
            return
        self.current = None
        self.plan.clear()
        self._rule_hold = None
        if self.holding is not None and "stop_wrong_guess" in self.states:
            self._from_handover = True  # where it stopped is unknown: go by the home pose
            self.enter("stop_wrong_guess", "reset after a fault: returning the held block")
        else:
            self.fetching = None
            self.enter(self.initial_state(), "reset after a fault")

    def new_flag(self, *, restocked: bool = True) -> None:
        """A new flag starts: with ``restocked``, every block not in the gripper is back in its slot."""
        if restocked:
            self.ledger.refill()
            if self.holding is not None and self.arm.status().holding:  # not if being let go
                self.ledger.take(self.holding.block)

    # -- helpers ------------------------------------------------------------------------

    def preempt(self, inp: TickInput) -> bool:
        """An ``Abort`` of the block being fetched: stop and return it. True if preempted.

        Every built-in ``abortable`` state calls it first; a state of your own declared
        ``abortable=True`` should too (a refusal then returns the block).
        """
        return self._preempt(inp)

    def _preempt(self, inp: TickInput) -> bool:
        """See ``preempt``."""
        abort = inp.first(Abort)
        if abort is not None and self.fetching is not None and abort["color"] in ("", self.fetching.color):
            color = self.fetching.color
            # every abort stops the arm first, another colour asked on the way too: a path
            # re-planned from the arm's motion is no straight line, and dipped from 0.27 m to
            # 0.04 m over the stock (pushing a neighbouring block off its slot, physics mode)
            self._from_handover = self._near_operator(self.state)
            # brake hard: a long smooth stop drifts off the planned path, down into the stock
            self.halt_arm("controlled")
            self.emit(Aborted(color, str(abort["reason"])))
            self.enter("stop_wrong_guess", abort_cause(color, str(abort["reason"])))
            return True
        return False

    def _near_operator(self, name: str) -> bool:
        """Was the arm at or heading to the handover in state ``name``?"""
        return self.states[name].approaching or name == "putting_down"

    def _suspend(self, inp: TickInput) -> None:
        steps = ([self.current] if self.current is not None else []) + list(self.plan)
        interrupted = self.state
        reason = inp.safety.reason if not inp.safety.clear else f"held: {self._rule_hold}"
        # the cell stopped the arm already when the monitor tripped
        self._stop_arm(None if inp.safety.tripped else "controlled")
        self.current = None
        self.plan.clear()
        self._suspended = _Suspended(interrupted, steps)
        self._interrupted = interrupted
        self.enter("protective_stop", f"protective stop: {reason}", exit_hook=False)

    def _fail(self, reason: str) -> None:
        if self.state == "stop_wrong_guess" and (self.holding is not None or self._returning is not None):
            returning = self.holding or self._returning
            assert returning is not None
            self.ledger.disable(returning.block)
            why = f"cannot return {returning.block} to its slot: {reason}"
            self.emit(Failed(why, returning.color, returning.block))
            log.error("fault", reason=why)
            self.fetching = None
            self._returning = None
            self.enter_fault(why)  # a block the arm can neither deliver nor put back: a person must look
            return
        slot = self.fetching
        color, block = (slot.color, slot.block) if slot else ("", "")
        if block:
            self.ledger.disable(block)
        self.emit(Failed(reason, color, block))
        log.warning("fetch failed", reason=reason, color=color, block=block)
        self.halt_arm()
        if self.holding is not None:
            self._from_handover = self._near_operator(self.state)
            self.enter("stop_wrong_guess", f"failed: {reason}")
        else:
            self.fetching = None
            self.enter("idle", f"failed: {reason}")

    def _sync_holding(self, status: ArmStatus) -> None:
        """The gripper may close on the block before the grasp step completes (then be stopped).

        The machine only ever closes the gripper on the block it is fetching.
        """
        f = self.fetching
        if self.holding is None and f is not None and status.holding:
            self.holding = f
            self.ledger.take(f.block)

    def _complete_step(self, status: ArmStatus) -> None:
        if isinstance(self.current, Wait):
            if self._t >= self._wait_until - 1e-9:
                self.current = None
            return
        if self.current is None or status.busy:
            return
        step, self.current = self.current, None
        if status.error:
            self._fail(status.error)
            return
        if isinstance(step, Grasp) and self.fetching is not None and self.holding is None:
            if status.holding:
                self.holding = self.fetching
                self.ledger.take(self.fetching.block)
        elif isinstance(step, Release) and self.holding is not None:
            slot, self.holding = self.holding, None
            if self.state == "putting_down":
                self.emit(Delivered(slot.block, slot.color, self.side))

    def _issue_next(self, status: ArmStatus) -> None:
        if self.current is not None or not self.plan:
            return
        if status.busy and isinstance(self.plan[0], Move):
            # the arm still runs a motion the machine has left (a fetch or a new Prepare while it
            # heads for a standby pose, a fetch on its way home): a move planned from the arm's
            # motion is no straight line (it swept down to 0.002 m over the stock), so the arm
            # stops first and the move is planned from rest
            if not self._braking:
                self._stop_arm("controlled")
            return
        self._braking = False
        step = self.plan.popleft()
        self.current = step
        if isinstance(step, Move):
            pose = step.pose
            if not pose.is_finite():
                # a machine's own arithmetic (a plugin's state) went wrong: no arm gets such a pose
                raise CellRuntimeError(f"{self.state}: a move to a pose that is not finite, {pose}")
            self._send("move", pose)
            self.arm.move(pose)
        elif isinstance(step, Grasp):
            self._send("grasp", None)
            self.arm.grasp()
        elif isinstance(step, Wait):
            if not (isinstance(step.seconds, (int, float)) and 0 <= step.seconds < math.inf):
                raise CellRuntimeError(
                    f"{self.state}: a wait of {step.seconds!r} s; expected a finite time >= 0"
                )
            self._wait_until = self._t + step.seconds
        else:
            self._send("release", None)
            if self.state == "putting_down":
                self.fetching = None  # the block is on the table: too late to refuse it
            elif self._returning is not None:
                self.ledger.put_back(self._returning.block)  # back in its slot as it is let go
            self.arm.release()

    def _send(self, name: str, pose: Pose | None) -> None:
        self.commands.append(Command(self._t, self.state, name, pose, self.cause))


StateMachine.states = collect(StateMachine, {})

__all__ = [
    "Aborted",
    "Command",
    "Delivered",
    "Event",
    "Failed",
    "Grasp",
    "Move",
    "Release",
    "Returned",
    "Started",
    "StateMachine",
    "Step",
    "TickInput",
    "Transition",
    "Wait",
]
