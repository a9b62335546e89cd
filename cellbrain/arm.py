"""The arm interface the state machine commands: non-blocking, preemptible."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

Vec3 = tuple[float, float, float]
StopKind = Literal["smooth", "controlled"]
"""``smooth``: end a motion at the planning limits (an abort); ``controlled``: a protective
stop at the arm's highest deceleration, within the stopping time the safety monitor assumes."""


@dataclass(frozen=True)
class Pose:
    """A tool pose in the robot base frame: position (m) and yaw about z (rad), tool pointing down."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    def above(self, dz: float) -> Pose:
        """The same pose ``dz`` metres higher."""
        return Pose(self.x, self.y, self.z + dz, self.yaw)

    def distance(self, other: Pose) -> float:
        """Straight-line distance (m) to ``other``."""
        return math.dist((self.x, self.y, self.z), (other.x, other.y, other.z))

    def is_finite(self) -> bool:
        """True if every coordinate is a finite number (a NaN or infinite pose goes to no arm)."""
        return all(math.isfinite(v) for v in (self.x, self.y, self.z, self.yaw))


@dataclass(frozen=True)
class ArmStatus:
    """What the arm reports: ``busy`` while moving, stopping or gripping; ``holding`` when the
    gripper closed on something; the measured tool position and velocity (base frame, m and
    m/s) when the arm can tell, for the separation monitor."""

    busy: bool
    holding: bool = False
    error: str | None = None
    stopped: bool = False  # the last motion ended by stop(), not by arriving
    tool: Vec3 | None = None
    tool_velocity: Vec3 | None = None
    time_to_rest: float | None = None  # s until the current motion ends at rest (None: unknown)

    @property
    def tool_speed(self) -> float:
        """|tool velocity| in m/s (0 when not reported)."""
        return math.hypot(*self.tool_velocity) if self.tool_velocity is not None else 0.0


@runtime_checkable
class Arm(Protocol):
    """An arm backend. Every call returns at once; ``status()`` tells when a motion is done.

    A new ``move`` while moving replaces the current motion; ``stop`` brings the arm to
    rest (``kind``: see ``StopKind``); a failed command (unreachable pose) sets ``error``.
    The state machine sends a move only to an arm at rest (one it has left moving it stops
    first), so ``busy`` must hold until the arm is at rest, while it brakes too.
    The machine knows which block it went for, so ``holding`` is only "closed on something".
    ``limit_speed`` is how the separation monitor slows the arm near a person.
    ``cellbrain.testing.check_arm`` checks an implementation against these promises.
    """

    def move(self, pose: Pose) -> None:
        """Start moving the tool to ``pose`` (replaces a motion under way)."""

    def grasp(self) -> None:
        """Close the gripper."""

    def release(self) -> None:
        """Open the gripper."""

    def stop(self, kind: StopKind = "smooth") -> None:
        """Bring the arm to rest (``smooth`` or ``controlled``)."""

    def limit_speed(self, speed: float | None) -> None:
        """Keep the tool at most ``speed`` m/s from now on (``None``: no limit; NaN: as 0)."""
        ...

    def status(self) -> ArmStatus:
        """What the arm is doing now."""
