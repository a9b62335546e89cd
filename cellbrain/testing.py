"""Test doubles and conformance checkers.

``FakeArm`` and ``ScriptedOperator`` let a cell's logic be tested without physics (neither is
used by ``cellbrain simulate``). ``check_arm``, ``check_perception``, ``check_policy`` and
``check_machine`` check a plugin part against its contract and raise ``ConformanceError``
with one message per broken promise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .arm import ArmStatus, Pose, StopKind
from .flags import WRONG_BLOCK, Flag
from .observations import HoverEvent, Observation, Side
from .workspace import Workspace


class FakeArm:
    """Moves the tool in a straight line at ``speed``; ``stop()`` takes ``stop_time`` to rest.

    It keeps a tiny world (block id -> pose) so that grasps, releases and returned blocks
    can be checked.
    """

    def __init__(
        self, workspace: Workspace, *, speed: float = 0.5, stop_time: float = 0.2, grip_time: float = 0.3
    ) -> None:
        self.speed = speed
        self.stop_time = stop_time
        self.grip_time = grip_time
        self.pose = workspace.home
        self.blocks: dict[str, Pose] = {s.block: s.pose for s in workspace.slots}
        self.holding: str | None = None
        self.target: Pose | None = None
        self.timer = 0.0
        self.stopping = False
        self.error: str | None = None
        self.unreachable: set[Pose] = set()
        self.log: list[tuple[str, Pose | None]] = []
        self.velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.stop_kinds: list[str] = []
        self.speed_limit: float | None = None

    def move(self, pose: Pose) -> None:
        """Start a straight-line move to ``pose`` (an error if it is in ``unreachable``)."""
        self.log.append(("move", pose))
        self.error = None
        if pose in self.unreachable:
            self.error = f"pose {pose} is unreachable"
            self.target = None
            return
        self.target, self.stopping, self.timer = pose, False, 0.0

    def grasp(self) -> None:
        """Close the gripper; holds a block lying at the tool."""
        self.log.append(("grasp", None))
        self.target, self.timer = None, self.grip_time
        if self.holding is None:
            for block, pose in self.blocks.items():
                if pose.distance(self.pose) < 0.01:
                    self.holding = block
                    break

    def release(self) -> None:
        """Open the gripper; the held block stays where the tool is."""
        self.log.append(("release", None))
        self.target, self.timer = None, self.grip_time
        if self.holding is not None:
            self.blocks[self.holding] = self.pose
            self.holding = None

    def stop(self, kind: StopKind = "smooth") -> None:
        """Come to rest in ``stop_time`` seconds."""
        self.log.append(("stop", None))
        self.stop_kinds.append(kind)
        if self.stopping:  # already coming to rest
            return
        if self.target is not None or self.timer > 0:
            self.target, self.stopping, self.timer = None, True, self.stop_time

    def limit_speed(self, speed: float | None) -> None:
        """Cap the tool speed (``None``: no cap)."""
        self.speed_limit = speed

    def status(self) -> ArmStatus:
        """Busy while moving, gripping or stopping; the tool's pose and velocity."""
        return ArmStatus(
            busy=self.target is not None or self.timer > 0,
            holding=self.holding is not None,
            error=self.error,
            tool=(self.pose.x, self.pose.y, self.pose.z),
            tool_velocity=self.velocity,
        )

    def advance(self, dt: float) -> None:
        """Move the simulated time on by ``dt`` seconds."""
        start = self.pose
        self._advance(dt)
        p, q = start, self.pose
        self.velocity = ((q.x - p.x) / dt, (q.y - p.y) / dt, (q.z - p.z) / dt) if dt > 0 else (0.0, 0.0, 0.0)
        if self.stopping and self.timer <= 0:
            self.stopping = False

    def _advance(self, dt: float) -> None:
        if self.timer > 0:
            self.timer = max(0.0, self.timer - dt)
            return
        if self.target is None:
            return
        d = self.pose.distance(self.target)
        speed = self.speed if self.speed_limit is None else min(self.speed, self.speed_limit)
        step = speed * dt
        if d <= step:
            self.pose = self.target
            self.target = None
        else:
            f = step / d
            p, q = self.pose, self.target
            self.pose = Pose(p.x + (q.x - p.x) * f, p.y + (q.y - p.y) * f, p.z + (q.z - p.z) * f, q.yaw)
        if self.holding is not None:
            self.blocks[self.holding] = self.pose


@dataclass
class ScriptedOperator:
    """A deterministic operator for decision-level tests: requests, refuses, takes blocks.

    Each tick it reports the stock (from the fake arm's world), its hand (``hand``: far from
    the arm, so the separation monitor lets it move), hovers over the next stripe's signal
    block when nothing useful is coming, hovers violet when the robot fetches a wrong colour,
    and takes delivered blocks off the handover table.
    """

    arm: FakeArm
    workspace: Workspace
    flag: Flag
    side: Side = "right"
    reaction_ticks: int = 3
    patience_ticks: int = 5  # idle ticks before the operator asks explicitly
    hand: tuple[float, float, float] | None = (1.5, -0.45, 0.3)  # seen across the table (None: unseen)
    placed: list[str] = field(default_factory=list)
    machine: object | None = None  # the StateMachine, to see what the robot is fetching
    hovers_sent: int = 0
    _seq: int = 0
    _wait: int = 0
    _idle: int = 0
    _taken: set[str] = field(default_factory=set)

    @property
    def done(self) -> bool:
        """True once every stripe is placed."""
        return len(self.placed) == len(self.flag.stripes)

    def next_color(self) -> str | None:
        """The stripe needed next (``None`` when done)."""
        return None if self.done else self.flag.stripes[len(self.placed)]

    def observe(self, t: float) -> Observation:
        """Stock from the fake arm's world, and this tick's gesture if any."""
        stock: dict[str, int] = {}
        for s in self.workspace.slots:
            at_home = self.arm.blocks[s.block].distance(s.pose) < 0.01 and self.arm.holding != s.block
            stock[s.color] = stock.get(s.color, 0) + int(at_home)
        self._take_delivered()
        hovers: tuple[HoverEvent, ...] = ()
        gesture = self._gesture()
        if gesture is not None:
            self._seq += 1
            self.hovers_sent += 1
            hovers = (HoverEvent(color=gesture, seq=self._seq),)
        return Observation(t=t, stock=stock, hovers=hovers, user_side=self.side, hand=self.hand)

    def _take_delivered(self) -> None:
        for _side, pose in self.workspace.handover.items():
            for block, where in self.arm.blocks.items():
                if block not in self._taken and where.distance(pose) < 0.01 and self.arm.holding != block:
                    self._taken.add(block)
                    self.placed.append(block.split("#")[0])
                    self.arm.blocks[block] = Pose(1.0, 0.0, 0.0)  # on the flag

    def _gesture(self) -> str | None:
        want = self.next_color()
        machine = self.machine
        if want is None or machine is None:
            return None
        fetching = getattr(machine, "fetching", None)
        state = getattr(machine, "state", "idle")
        if self._wait > 0:
            self._wait -= 1
            return None
        if (
            fetching is not None
            and fetching.color != want
            and fetching.block not in self._taken
            and state in ("picking_up", "moving_closer", "putting_down")
        ):
            self._wait = self.reaction_ticks
            return WRONG_BLOCK
        if state == "idle" and fetching is None:
            self._idle += 1
            if self._idle > self.patience_ticks:
                self._idle = 0
                self._wait = self.reaction_ticks
                return want
        else:
            self._idle = 0
        return None


# -- conformance checkers (in the spirit of Gymnasium's env checker) ---------------------


class ConformanceError(AssertionError):
    """A plugin part breaks a promise of its contract; the message says which and how to fix it."""


def _fail(what: str, message: str) -> ConformanceError:
    return ConformanceError(f"{what}: {message}")


def _settles(arm: Any, step: Callable[[float], None], limit: float) -> bool:
    """Step the arm's world until it is not busy; False if that takes more than ``limit`` s."""
    waited = 0.0
    while arm.status().busy:
        if waited > limit:
            return False
        step(0.1)
        waited += 0.1
    return True


def check_arm(
    arm: Any, step: Callable[[float], None], *, pose: Pose | None = None, limit: float = 30.0
) -> None:
    """Check an ``Arm``: non-blocking calls, ``status()``, stops of both kinds, ``limit_speed``.

    ``step(dt)`` advances the arm's world by ``dt`` seconds (its simulation, or sleeps for
    a real robot); ``pose`` is a reachable target (default: 10 cm above where the tool is).
    """
    import math
    import time

    name = type(arm).__name__
    for method in ("move", "grasp", "release", "stop", "status", "limit_speed"):
        if not callable(getattr(arm, method, None)):
            raise _fail(name, f"has no method {method}(); see cellbrain.Arm")
    status = arm.status()
    if not isinstance(status, ArmStatus):
        raise _fail(name, f"status() must return cellbrain.ArmStatus, found {type(status).__name__}")
    if not isinstance(status.holding, bool):
        raise _fail(name, f"ArmStatus.holding must be a bool, found {type(status.holding).__name__}")
    if status.tool is None or not all(math.isfinite(v) for v in status.tool):
        raise _fail(
            name,
            f"status().tool is {status.tool}: report the tool position (base frame, m); "
            "the separation monitor holds an arm that does not",
        )
    if status.tool_velocity is None or not all(math.isfinite(v) for v in status.tool_velocity):
        raise _fail(
            name,
            f"status().tool_velocity is {status.tool_velocity}: report the tool velocity (m/s); "
            "the separation monitor needs it to judge the arm's speed",
        )
    rest = status.time_to_rest
    if rest is not None and not (isinstance(rest, (int, float)) and math.isfinite(rest) and rest >= 0):
        raise _fail(
            name,
            f"status().time_to_rest is {rest!r}: give the seconds (>= 0) until the motion ends at "
            "rest, or None when the arm cannot tell",
        )
    if pose is None:
        pose = Pose(status.tool[0], status.tool[1], status.tool[2] + 0.1)
    t0 = time.perf_counter()
    arm.move(pose)
    if time.perf_counter() - t0 > 0.5:
        raise _fail(name, "move() blocked for more than 0.5 s; commands must return at once")
    status = arm.status()
    if status.error:
        raise _fail(name, f"move({pose}) failed: {status.error}; give check_arm a reachable pose=")
    if not status.busy:
        raise _fail(
            name, "status().busy is False right after move(); it must stay True until the motion ends"
        )
    arm.limit_speed(0.2)
    arm.limit_speed(None)
    step(0.1)
    arm.stop("controlled")
    if not _settles(arm, step, limit):
        raise _fail(name, f"still busy {limit:g} s after stop('controlled')")
    status = arm.status()
    if status.tool_velocity is not None and math.hypot(*status.tool_velocity) > 0.05:
        raise _fail(name, "not busy after a stop, but the tool still moves faster than 0.05 m/s")
    arm.move(pose)
    if not _settles(arm, step, limit):
        raise _fail(name, f"a move did not finish within {limit:g} s")
    arm.stop("smooth")  # at rest: must be harmless
    step(0.1)
    if arm.status().error:
        raise _fail(name, f"stop() at rest set an error: {arm.status().error}")


def check_perception(source: Any, times: tuple[float, ...] = (0.0, 0.1, 0.2)) -> None:
    """Check a perception source: ``observe(t)`` gives valid ``Observation``s at ``t``."""
    from .observations import Observation, checked

    name = type(source).__name__
    if not callable(getattr(source, "observe", None)):
        raise _fail(name, "has no observe(t) method; see cellbrain.PerceptionSource")
    seqs: list[int] = []
    for t in times:
        obs = source.observe(t)
        if not isinstance(obs, Observation):
            raise _fail(name, f"observe() must return cellbrain.Observation, found {type(obs).__name__}")
        if obs.t != t:
            raise _fail(name, f"observe({t}) returned an observation at t={obs.t}; report the time asked")
        try:  # every field, also of one built with model_copy(update=...), which skips the checks
            checked(obs)
        except TypeError as exc:
            raise _fail(name, str(exc)) from None
        seqs += [h.seq for h in obs.hovers]
    if len(seqs) != len(set(seqs)) or seqs != sorted(seqs):
        raise _fail(name, f"hover seq numbers must increase and never repeat, found {seqs}")


def check_policy(policy: Any, flags: Any) -> None:
    """Check a policy: ``name``, ``anticipates_first``, ``candidates(...)`` ranked and
    repeatable, and a ``standby(...)`` (if it has one) of finite weights."""
    import math

    from .flags import FlagSet
    from .policies.base import Candidate, checked, checked_standby, missing_parts

    name = type(policy).__name__
    missing = missing_parts(policy)
    if missing:
        raise _fail(name, f"needs {' and '.join(missing)}")
    colors = set(flags.inventory) if isinstance(flags, FlagSet) else None
    stock = dict(flags.inventory) if isinstance(flags, FlagSet) else {}
    situations = [(), *((c,) for c in sorted(colors or ()))][:6]
    for delivered in situations:
        args = {"delivered": delivered, "rejected": (), "stock": stock, "grasped": None, "unknown_key": 1}
        try:
            out = policy.candidates(**args)
        except TypeError as exc:
            raise _fail(name, f"candidates() must take keyword context (**context): {exc}") from None
        if not isinstance(out, list) or not all(isinstance(c, Candidate) for c in out):
            raise _fail(name, "candidates() must return a list of cellbrain.Candidate")
        try:
            out = checked(policy.name, out)
        except TypeError as exc:
            raise _fail(name, str(exc)) from None
        scores = [c.score for c in out]
        if any(not math.isfinite(s) for s in scores) or scores != sorted(scores, reverse=True):
            raise _fail(name, f"candidates() must be best first with finite scores, found {scores}")
        if colors is not None and any(c.color not in colors for c in out):
            unknown = sorted({c.color for c in out} - colors)
            raise _fail(name, f"candidates() proposed colours not in the inventory: {unknown}")
        if checked(policy.name, policy.candidates(**args)) != out:
            raise _fail(name, "candidates() gave different answers for the same situation")
        standby = getattr(policy, "standby", None)
        if callable(standby):
            try:
                checked_standby(policy.name, standby(**args))
            except TypeError as exc:
                raise _fail(name, str(exc)) from None


def check_machine(machine: type, flags: Any, *, ticks: int = 2000) -> None:
    """Check a ``StateMachine`` subclass over the fake arm: a fetch is delivered and the
    machine takes requests again; a held separation stops it and no command is sent."""
    from .facts import Fetch
    from .flags import FlagSet
    from .safety import SafetyStatus
    from .statemachine import Delivered, StateMachine, TickInput

    name = getattr(machine, "__name__", str(machine))
    if not (isinstance(machine, type) and issubclass(machine, StateMachine)):
        raise _fail(name, "must be a cellbrain.StateMachine subclass")
    if not isinstance(flags, FlagSet):
        raise _fail(name, "check_machine needs the FlagSet whose blocks it fetches")
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    m = machine(arm, ws)
    color = next(iter(flags.inventory))
    t = 0.0
    delivered = False

    def tick(*decisions: Any, safety: SafetyStatus | None = None) -> list[Any]:
        nonlocal t
        obs = Observation(t=t, stock=m.ledger.counts(), user_side="right")
        inp = TickInput(t, list(decisions), obs, arm.status(), safety or SafetyStatus(clear=True))
        events: list[Any] = m.step(inp)
        arm.advance(0.1)
        t += 0.1
        return events

    if not m.snapshot().takes_requests:
        raise _fail(name, f"its initial state {m.state!r} must declare takes_requests=True")
    tick(Fetch(color=color, why="check_machine"))
    if m.snapshot().takes_requests:
        raise _fail(name, f"a Fetch in {m.state!r} started nothing (still takes requests)")
    for _ in range(ticks):
        delivered |= any(isinstance(e, Delivered) for e in tick())
        if delivered and m.snapshot().takes_requests and not arm.status().busy:
            break
    else:
        raise _fail(name, f"a fetch of {color} was not delivered within {ticks} ticks (in {m.state!r})")
    tick(
        Fetch(
            color=color if flags.inventory[color] > 1 else next(iter(list(flags.inventory)[1:]), color),
            why="x",
        )
    )
    arm.stop("controlled")
    sent = len(arm.log)
    held = SafetyStatus(clear=False, reason="check_machine", tripped=True)
    tick(safety=held)
    for _ in range(5):
        tick(safety=SafetyStatus(clear=False, reason="check_machine"))
    if [c for c, _ in arm.log[sent:] if c != "stop"]:
        raise _fail(name, "sent arm commands while the separation monitor held the arm")
    if m.state != "protective_stop":
        raise _fail(name, f"is in {m.state!r} while the monitor holds the arm, not 'protective_stop'")
