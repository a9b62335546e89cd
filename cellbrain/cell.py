"""A cell: the tick loop from perception through the engine and state machine to the arm."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from ._experta import Fact, Rule
from .arm import Arm
from .engine import Engine
from .flags import FlagSet
from .logs import get_logger
from .memory import TaskMemory
from .observations import Observation, PerceptionSource
from .policies.base import Policy
from .safety import SafetyParams, SafetyStatus, SeparationMonitor
from .statemachine import Event, StateMachine, TickInput, Transition
from .workspace import Workspace

log = get_logger("cellbrain.cell")


class Clock(Protocol):
    """Anything with ``now()`` in seconds (simulated or wall time)."""

    def now(self) -> float:
        """The current time in seconds."""


class ManualClock:
    """A clock that moves only when told to (simulations and tests)."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        """The current time in seconds."""
        return self.t

    def advance(self, dt: float) -> None:
        """Move the clock on by ``dt`` seconds."""
        self.t += dt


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


class Cell:
    """Runs one tick at a time on an injected clock; build offline, then ``setup()``.

    A tick: perceive; the separation monitor judges the hand and tool and, if it must, stops
    the arm itself; the engine decides; the machine acts and reports events; memory records
    the memory decisions and the events (so it never runs ahead of the machine).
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
    ) -> None:
        self.engine = engine
        self.machine = machine
        self.perception = perception
        self.clock = clock
        self.memory = memory or TaskMemory()
        self.monitor = monitor or SeparationMonitor()
        self.records: list[TickRecord] = []
        self.keep_records = True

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
        ``Workspace.from_layout(flags, "my_cell.yaml")``.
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

    def new_flag(self) -> None:
        """Start a new flag: forget accepted stripes, refusals and requests."""
        self.memory.new_flag()

    def tick(self) -> TickRecord:
        """Observe, judge safety, decide, act, record, once."""
        t = self.clock.now()
        obs = self.perception.observe(t)
        arm = self.machine.arm
        status = arm.status()
        safety = self.monitor.update(t, obs.hand, status.tool, status.tool_velocity)
        if safety.tripped:
            arm.stop("controlled")
            log.info("protective stop", t=round(t, 3), reason=safety.reason)
        elif safety.clear:
            arm.limit_speed(safety.speed_limit)
        decisions = self.engine.tick(obs, self.memory, self.machine.snapshot(), safety)
        before = len(self.machine.transitions)
        events = self.machine.step(TickInput(t, decisions, obs, status, safety))
        self.memory.t = t
        for decision in decisions:
            self.memory.apply(decision)
        for event in events:
            self.memory.record(event)
            log.info(type(event).__name__.lower(), t=round(t, 3), **vars(event))
        record = TickRecord(
            t,
            obs,
            tuple(decisions),
            tuple(events),
            tuple(self.machine.transitions[before:]),
            self.machine.state,
            safety,
        )
        if self.keep_records:
            self.records.append(record)
        return record

    def run(self, ticks: int, dt: float, step: Sequence[object] = ()) -> None:
        """Tick ``ticks`` times, advancing a ``ManualClock`` and anything with ``advance(dt)``."""
        for _ in range(ticks):
            self.tick()
            for thing in step:
                thing.advance(dt)  # type: ignore[attr-defined]
            if isinstance(self.clock, ManualClock):
                self.clock.advance(dt)
