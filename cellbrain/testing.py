"""Test doubles for unit tests and offline examples: a kinematic fake arm and a scripted operator.

Neither is used by ``cellbrain simulate``; they let a cell's logic be tested without physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
        self.log.append(("move", pose))
        self.error = None
        if pose in self.unreachable:
            self.error = f"pose {pose} is unreachable"
            self.target = None
            return
        self.target, self.stopping, self.timer = pose, False, 0.0

    def grasp(self) -> None:
        self.log.append(("grasp", None))
        self.target, self.timer = None, self.grip_time
        if self.holding is None:
            for block, pose in self.blocks.items():
                if pose.distance(self.pose) < 0.01:
                    self.holding = block
                    break

    def release(self) -> None:
        self.log.append(("release", None))
        self.target, self.timer = None, self.grip_time
        if self.holding is not None:
            self.blocks[self.holding] = self.pose
            self.holding = None

    def stop(self, kind: StopKind = "smooth") -> None:
        self.log.append(("stop", None))
        self.stop_kinds.append(kind)
        if self.stopping:  # already coming to rest
            return
        if self.target is not None or self.timer > 0:
            self.target, self.stopping, self.timer = None, True, self.stop_time

    def limit_speed(self, speed: float | None) -> None:
        self.speed_limit = speed

    def status(self) -> ArmStatus:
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

    Each tick it reports the stock (from the fake arm's world), hovers over the next stripe's
    signal block when nothing useful is coming, hovers violet when the robot fetches a wrong
    colour, and takes delivered blocks off the handover table.
    """

    arm: FakeArm
    workspace: Workspace
    flag: Flag
    side: Side = "right"
    reaction_ticks: int = 3
    patience_ticks: int = 5  # idle ticks before the operator asks explicitly
    placed: list[str] = field(default_factory=list)
    machine: object | None = None  # the StateMachine, to see what the robot is fetching
    hovers_sent: int = 0
    _seq: int = 0
    _wait: int = 0
    _idle: int = 0
    _taken: set[str] = field(default_factory=set)

    @property
    def done(self) -> bool:
        return len(self.placed) == len(self.flag.stripes)

    def next_color(self) -> str | None:
        return None if self.done else self.flag.stripes[len(self.placed)]

    def observe(self, t: float) -> Observation:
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
        return Observation(t=t, stock=stock, hovers=hovers, user_side=self.side)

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
