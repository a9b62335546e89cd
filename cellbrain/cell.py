"""A cell: the tick loop from perception through the engine and state machine to the arm."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ._experta import Fact, Rule
from .arm import Arm, ArmStatus
from .engine import Engine
from .errors import CellRuntimeError, PolicyError, raised_at
from .flags import WRONG_BLOCK, FlagSet
from .logs import get_logger
from .memory import TaskMemory
from .observations import Observation, PerceptionSource, checked
from .policies.base import Policy, missing_parts
from .safety import SafetyParams, SafetyStatus, SeparationMonitor, is_finite_number
from .statemachine import Event, StateMachine, TickInput, Transition
from .workspace import Workspace

log = get_logger("cellbrain.cell")
FAULT_SAFETY = SafetyStatus(clear=False, reason="fault")  # a tick that failed before the monitor judged


class Clock(Protocol):
    """Anything with ``now()`` in seconds (simulated time, or a monotonic clock such as
    ``time.monotonic``). A reading that is not finite or goes back faults the cell."""

    def now(self) -> float:
        """The current time in seconds, never less than the last reading."""


# what the cell calls on each part (their Protocols' methods), for a wiring mistake said at once
PARTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "arm": ("a cellbrain.Arm", ("move", "grasp", "release", "stop", "limit_speed", "status")),
    "perception": ("a cellbrain.PerceptionSource", ("observe",)),
    "clock": ("a Clock (an object with now(); time.monotonic is a function: wrap it)", ("now",)),
}


def check_parts(policy: object, arm: object, perception: object, clock: object) -> None:
    """``TypeError`` naming every part that lacks what the cell uses of it (``PARTS``; a policy:
    ``cellbrain.policies.base.missing_parts``), all at once; a policy of ``None`` (an engine
    without one) is not checked."""
    found = []
    lacks = missing_parts(policy) if policy is not None else []
    if lacks:
        found.append(
            f"the policy must be a cellbrain.Policy; {type(policy).__name__} lacks {', '.join(lacks)}"
        )
    for role, part in (("arm", arm), ("perception", perception), ("clock", clock)):
        what, methods = PARTS[role]
        missing = [f"{m}()" for m in methods if not callable(getattr(part, m, None))]
        if missing:
            found.append(f"the {role} must be {what}; {type(part).__name__} lacks {', '.join(missing)}")
    if found:
        raise TypeError("; ".join(found))


class ManualClock:
    """A clock that moves only when told to (simulations and tests)."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        """The current time in seconds."""
        return self.t

    def advance(self, dt: float) -> None:
        """Move the clock on by ``dt`` seconds (a finite number, at least 0: a clock never goes back)."""
        if not is_finite_number(dt) or dt < 0:
            raise ValueError(f"a clock advances by a finite number of seconds, at least 0, found {dt!r}")
        self.t += dt


@dataclass(frozen=True)
class Fault:
    """What stopped the cell: when, in which stage, and the error."""

    t: float
    stage: str  # clock | perception | arm | safety | engine | policy | machine | memory
    error: str  # the exception's type ("" when the machine reported the fault itself)
    detail: str

    @property
    def message(self) -> str:
        """``fault at t=6.0 s: perception: RuntimeError: camera unplugged``."""
        what = f"{self.error}: {self.detail}" if self.error else self.detail
        return f"fault at t={self.t:.1f} s: {self.stage}: {what}"


@dataclass(frozen=True)
class TickRecord:
    """What happened in one tick: the snapshot, the safety verdict, decisions, events."""

    t: float
    observation: Observation
    decisions: tuple[Fact, ...]
    events: tuple[Event, ...]
    transitions: tuple[Transition, ...]
    state: str
    safety: SafetyStatus


def new_decisions(record: TickRecord, seen: frozenset[Any]) -> tuple[list[dict[str, Any]], frozenset[Any]]:
    """The decisions of ``record`` that were not among ``seen`` (the previous tick's), each as
    ``{"t", "kind", "color", "why"}``, and this tick's set to pass next time."""
    now = set()
    entries = []
    for d in record.decisions:
        fields = {k: v for k, v in dict(d).items() if isinstance(k, str)}
        key = (type(d).__name__, tuple(sorted((k, str(v)) for k, v in fields.items())))
        now.add(key)
        if key in seen:
            continue
        color = fields.get("color", fields.get("side", ""))
        why = fields.get("why", fields.get("reason", "requested" if type(d).__name__ == "Ask" else ""))
        entries.append(
            {"t": round(record.t, 3), "kind": type(d).__name__.lower(), "color": color, "why": why}
        )
    return entries, frozenset(now)


class Cell:
    """Runs one tick at a time on an injected clock; build offline, then ``setup()``.

    A tick: perceive; the separation monitor judges the hand and tool and, if it must, stops
    the arm itself; the engine decides; the machine acts and reports events; memory records
    the memory decisions and the events (so it never runs ahead of the machine). ``records``
    keeps the last ``history`` ticks (``None``: all), so a cell can run for a whole shift.
    """

    def __init__(
        self,
        *,
        engine: Engine,
        machine: StateMachine,
        perception: PerceptionSource,
        clock: Clock,
        memory: TaskMemory | None = None,
        monitor: SeparationMonitor | None = None,
        history: int | None = 600,
    ) -> None:
        check_parts(engine.policy, machine.arm, perception, clock)
        self.engine = engine
        self.machine = machine
        self.perception = perception
        self.clock = clock
        self.memory = memory or TaskMemory()
        self.monitor = monitor or SeparationMonitor()
        self.records: deque[TickRecord] = deque(maxlen=history)
        self.keep_records = True
        self.fault: Fault | None = None
        self._mute_said = False  # "the arm does not answer" said in this fault
        self._warned: set[tuple[str, str]] = set()
        self._last_t: float | None = None  # the clock's reading at the last tick

    @classmethod
    def build(
        cls,
        *,
        flags: FlagSet,
        policy: Policy,
        arm: Arm,
        perception: PerceptionSource,
        clock: Clock,
        workspace: Workspace | None = None,
        machine: type[StateMachine] = StateMachine,
        extra_rules: Mapping[str, Rule] | Iterable[Rule] = (),
        safety: SafetyParams | None = None,
    ) -> Cell:
        """The usual wiring: an engine over ``policy`` and a state machine over ``arm``.

        ``workspace`` defaults to the thesis's grid (``Workspace.grid``); a real cell passes
        ``cellbrain.layout.load_workspace(flags, "my_cell.yaml")``.
        """
        ws = workspace or Workspace.grid(flags)
        return cls(
            engine=Engine(policy, extra_rules=extra_rules),
            machine=machine(arm, ws),
            perception=perception,
            clock=clock,
            monitor=SeparationMonitor(safety),
        )

    def setup(self) -> None:
        """Build the engine's Rete network (no other I/O happens in the cell itself)."""
        self.engine.setup()

    def new_flag(self, *, restocked: bool = True) -> None:
        """Start a new flag: forget accepted stripes, refusals, requests and failed blocks.

        ``restocked``: the operator has put every block back in its slot (the machine's stock
        ledger is refilled). A delivery still under way belongs to the previous flag.
        """
        self.memory.new_flag()
        self.machine.new_flag(restocked=restocked)

    def reset(self) -> None:
        """The explicit reset that leaves ``fault`` (after a person has checked the cell)."""
        if self.fault is not None:
            log.info("fault reset", t=round(self.clock.now(), 3), fault=self.fault.message)
        self.fault = None
        self._mute_said = False
        self.machine.reset()
        self.monitor.reset()

    def _stop_for_fault(self, t: float, stage: str, exc: BaseException | str) -> None:
        """Command a controlled stop and enter ``fault`` (the first fault is the one kept)."""
        if isinstance(exc, BaseException):
            fault = Fault(t, stage, type(exc).__name__, f"{exc}{raised_at(exc)}")
        else:
            fault = Fault(t, stage, "", exc)
        if self.fault is None:
            self.fault = fault
            log.error("fault", t=round(t, 3), stage=stage, error=fault.message)
        try:
            self.machine.enter_fault(fault.message)
        except Exception as again:  # the machine itself is broken: stop the arm directly
            log.error("fault while stopping", error=f"{type(again).__name__}: {again}")
            try:
                self.machine.arm.stop("controlled")
            except Exception as arm_exc:
                log.error("the arm did not take the stop", error=f"{type(arm_exc).__name__}: {arm_exc}")

    def tick(self) -> TickRecord:
        """Observe, judge safety, decide, act, record, once.

        An exception in any stage (perception, the monitor, the engine and its rules, the
        policy, the machine, the arm) commands a controlled stop and puts the cell in
        ``fault`` (``self.fault`` says where and why); a faulted cell only keeps the arm
        stopped until ``reset()``. ``KeyboardInterrupt`` and ``SystemExit`` stop the arm too,
        then propagate.
        """
        t = self.clock.now()
        if self.fault is not None:
            return self._faulted_tick(t)
        stage = "clock"
        obs: Observation | None = None
        decisions: list[Fact] = []
        events: list[Event] = []
        safety = FAULT_SAFETY
        before = len(self.machine.transitions)
        try:
            self._check_time(t)
            stage = "perception"
            obs = self._with_stock_colours(checked(self.perception.observe(t)))
            if obs.t != t and obs.hand_t is None and ("observation time", "") not in self._warned:
                self._warned.add(("observation time", ""))
                log.warning(
                    "perception reported an observation of another time than asked: its hand counts "
                    "as that old (report the time asked, and hand_t for the frame's capture)",
                    asked=round(t, 3),
                    reported=round(obs.t, 3),
                )
            stage = "arm"
            arm = self.machine.arm
            status = arm.status()
            if not isinstance(status, ArmStatus):
                raise TypeError(
                    f"Arm.status() must return a cellbrain.ArmStatus, found {type(status).__name__}"
                )
            stage = "safety"
            safety = self.monitor.update(
                t,
                obs.hand,
                status.tool,
                status.tool_velocity,
                # a hand is as old as its frame, or else as the observation (never the tick's time:
                # a source handing out an old observation would make its hand look fresh)
                hand_t=obs.hand_t if obs.hand_t is not None else obs.t,
                time_to_rest=status.time_to_rest,
            )
            stage = "arm"
            if safety.tripped:
                arm.stop("controlled")
                log.info("protective stop", t=round(t, 3), reason=safety.reason)
            elif safety.clear:
                arm.limit_speed(safety.speed_limit)
            stage = "engine"
            self.memory.t = t  # conditions and memory see this tick's time
            decisions = self.engine.tick(obs, self.memory, self.machine.snapshot(), safety)
            stage = "machine"
            events = self.machine.step(TickInput(t, decisions, obs, status, safety))
            stage = "memory"
            for decision in decisions:
                self.memory.apply(decision)
            for event in events:
                self.memory.record(event)
                log.info(type(event).__name__.lower(), t=round(t, 3), **vars(event))
            if self.machine.state == "fault" and self.fault is None:
                self.fault = Fault(t, "machine", "", self.machine.cause)
        except PolicyError as exc:  # raised inside the engine's tick, by the policy it asked
            self._stop_for_fault(t, "policy", exc.__cause__ or exc)
        except Exception as exc:
            self._stop_for_fault(t, stage, exc)
        except BaseException:
            self._stop_for_fault(t, stage, "interrupted")
            raise
        record = TickRecord(
            t,
            obs if isinstance(obs, Observation) else Observation(t=t),
            tuple(decisions),
            tuple(events),
            tuple(self.machine.transitions[before:]),
            self.machine.state,
            safety,
        )
        if self.keep_records:
            self.records.append(record)
        return record

    def count_completed_flag(self) -> None:
        """Tell a learning policy (one with ``completed(stripes)``, e.g. ``learned``) that the
        stripes delivered so far are a finished flag; call it before ``memory.finish_flag()``."""
        learn = getattr(self.engine.policy, "completed", None)
        if callable(learn):
            learn(tuple(self.memory.delivered))

    def _with_stock_colours(self, obs: Observation) -> Observation:
        """``obs`` with exactly the stock slots' colours in its ``stock`` (0 where perception
        reported none: the rules read a colour not reported as none left). Stock of a colour the
        cell has no slot for, and a hover over one, are perception's mistakes: the cell cannot
        fetch it, so the rules see neither as stock and the built-in rules take no request from
        it (a ``Stock`` fact names the colours they serve); each is logged once a colour."""
        colours = self.machine.workspace.colours
        for hover in obs.hovers:
            if hover.color not in colours and hover.color != WRONG_BLOCK:
                self._warn_once("hover over a colour not in stock ignored", obs.t, hover.color)
        if obs.stock.keys() == colours:  # most ticks: nothing more to do
            return obs
        for c in sorted(obs.stock.keys() - colours):
            self._warn_once("stock of a colour the cell has no slot for ignored", obs.t, c)
        known = {c: n for c, n in obs.stock.items() if c in colours}
        stock = dict.fromkeys(sorted(colours - known.keys()), 0) | known
        return obs.model_copy(update={"stock": stock})

    def _warn_once(self, message: str, t: float, color: str) -> None:
        if (message, color) not in self._warned:
            self._warned.add((message, color))
            log.warning(message, t=round(t, 3), color=color)

    def _check_time(self, t: object) -> None:
        """The clock's reading must be a finite number of seconds, never before the last tick's:
        every age, wait and unseen time is a difference of these (a clock set back, as NTP sets
        a wall clock, makes a hand unseen for a while look just seen)."""
        if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t):
            raise CellRuntimeError(
                f"the clock read {t!r}; a Clock's now() must be a finite number of seconds"
            )
        if self._last_t is not None and t < self._last_t:
            raise CellRuntimeError(
                f"the clock went back from {self._last_t:.3f} s to {t:.3f} s; a Clock must never go "
                "back (time.monotonic, not time.time)"
            )
        self._last_t = t

    def _warn_mute(self, error: str) -> None:
        """Say once per fault that the arm does not answer (every tick still tries to stop it)."""
        if not self._mute_said:
            self._mute_said = True
            log.error("the arm does not answer in fault; a stop is commanded every tick", error=error)

    def _faulted_tick(self, t: float) -> TickRecord:
        """In ``fault``: keep the arm at rest, decide nothing."""
        arm = self.machine.arm
        try:
            status = arm.status()
            # a status that cannot be read is taken as an arm that may be moving
            moving = not isinstance(status, ArmStatus) or status.busy or status.tool_speed > 0.05
        except Exception as exc:
            moving = True
            self._warn_mute(f"{type(exc).__name__}: {exc}")
        if moving:
            try:
                arm.stop("controlled")
            except Exception as exc:
                self._warn_mute(f"{type(exc).__name__}: {exc}")
        safety = SafetyStatus(clear=False, reason=f"fault: {self.fault.message if self.fault else ''}")
        record = TickRecord(t, Observation(t=t), (), (), (), self.machine.state, safety)
        if self.keep_records:
            self.records.append(record)
        return record

    def run(self, ticks: int, dt: float, step: Sequence[object] = ()) -> None:
        """Tick ``ticks`` times, advancing a ``ManualClock`` and anything with ``advance(dt)``
        by ``dt`` (s, finite and more than 0) after each tick."""
        if not is_finite_number(dt) or dt <= 0:
            raise ValueError(f"dt must be a finite number of seconds, more than 0, found {dt!r}")
        for _ in range(ticks):
            self.tick()
            for thing in step:
                thing.advance(dt)  # type: ignore[attr-defined]
            if isinstance(self.clock, ManualClock):
                self.clock.advance(dt)
