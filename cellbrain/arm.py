"""The arm interface the state machine commands: non-blocking, preemptible."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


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
        return math.dist((self.x, self.y, self.z), (other.x, other.y, other.z))


@dataclass(frozen=True)
class ArmStatus:
    """What the arm is doing: ``busy`` while moving or stopping; ``holding`` a block id or ``None``."""

    busy: bool
    holding: str | None = None
    error: str | None = None
    stopped: bool = False  # the last motion ended by stop(), not by arriving


@runtime_checkable
class Arm(Protocol):
    """An arm backend. Every call returns at once; ``status()`` tells when a motion is done.

    A new ``move`` while moving replaces the current motion; ``stop`` brings the arm to
    rest smoothly; a failed command (unreachable pose, nothing to grasp) sets ``error``.
    """

    def move(self, pose: Pose) -> None: ...

    def grasp(self) -> None: ...

    def release(self) -> None: ...

    def stop(self) -> None: ...

    def status(self) -> ArmStatus: ...
