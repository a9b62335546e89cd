"""A Universal Robots arm through ur_rtde (``pip install 'cellbrain[ur]'``).

``URArm`` is a ``cellbrain.Arm`` on ``RTDEControlInterface`` (asynchronous ``moveJ_IK``,
``stopJ`` for both stops, the controller's own communication watchdog),
``RTDEReceiveInterface`` (tool pose and speed, protective and emergency stops, the data's
timestamp) and ``RTDEIOInterface`` (the speed slider, which is how ``limit_speed`` slows the
tool). The gripper is behind its own small protocol (``Gripper``); ``ToolOutputGripper``
drives one from a tool digital output.

Frames: cellbrain's poses are in the base frame of the cell's URDF (``base_link``); the
controller reports and takes poses in its ``base`` frame, turned ``base_yaw`` about z from it
(π for a UR as the ROS description mounts it). Tools point down; a pose's yaw is about z.

A connection that drops, or data that stop arriving for ``stale_after`` s, makes
``status()`` raise ``RobotConnectionError``: the cell faults and stops what it can still
stop, and the controller's watchdog (``setWatchdog``, kicked by every ``status()``) stops
the robot on its side if the cell itself stops answering.
"""

from __future__ import annotations

import contextlib
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .arm import ArmStatus, Pose, StopKind, Vec3
from .errors import CellbrainError, CellRuntimeError
from .logs import get_logger

log = get_logger("cellbrain.ur")
RTDE_PORT = 30004
RECEIVE_VARIABLES = (  # what URArm reads from the controller (the receive interface asks for these only)
    "timestamp",
    "actual_TCP_pose",
    "actual_TCP_speed",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
)
CONNECT_TIMEOUT = 3.0  # s: an unreachable controller is reported well within 10 s
# m/s: a tool faster than this is moving, whatever the async progress says (a stopJ's braking)
MOVING_SPEED = 0.005


class RobotConnectionError(CellRuntimeError):
    """The connection to the robot controller dropped or stopped answering."""


class UnreachableRobotError(CellbrainError):
    """No robot controller answers at the host and port given (bad input: exit 2)."""


# -- poses ----------------------------------------------------------------------------


def rotvec_down(yaw: float) -> tuple[float, float, float]:
    """The rotation vector of a tool pointing down, turned ``yaw`` about z: Rz(yaw)·Rx(π) is a
    half turn about the horizontal axis at yaw/2."""
    return (math.pi * math.cos(yaw / 2), math.pi * math.sin(yaw / 2), 0.0)


def yaw_of(rotvec: tuple[float, float, float] | list[float]) -> float:
    """The yaw of the tool x axis of a rotation vector (Rodrigues), about z."""
    r = np.asarray(rotvec, dtype=float)
    theta = float(np.linalg.norm(r))
    if theta < 1e-12:
        return 0.0
    k = r / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + math.sin(theta) * kx + (1 - math.cos(theta)) * (kx @ kx)
    return math.atan2(float(rot[1, 0]), float(rot[0, 0]))


def turn_about_z(v: Vec3, angle: float) -> Vec3:
    """``v`` turned ``angle`` rad about z (between cellbrain's and the controller's base frames)."""
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def to_controller(pose: Pose, base_yaw: float) -> list[float]:
    """A cellbrain pose as the controller's ``[x, y, z, rx, ry, rz]``."""
    x, y, z = turn_about_z((pose.x, pose.y, pose.z), base_yaw)
    return [x, y, z, *rotvec_down(pose.yaw + base_yaw)]


def from_controller(vector: list[float], base_yaw: float) -> Pose:
    """The controller's ``[x, y, z, rx, ry, rz]`` as a cellbrain pose."""
    x, y, z = turn_about_z((vector[0], vector[1], vector[2]), -base_yaw)
    yaw = math.remainder(yaw_of(vector[3:6]) - base_yaw, math.tau)
    return Pose(x, y, z, yaw)


# -- the gripper ----------------------------------------------------------------------


@dataclass(frozen=True)
class GripperStatus:
    """``busy`` while opening or closing; ``holding`` when closed on something."""

    busy: bool
    holding: bool


class Gripper(Protocol):
    """A gripper: commands return at once; ``status()`` tells when they are done."""

    def close(self) -> None:
        """Start closing."""

    def open(self) -> None:
        """Start opening."""

    def status(self) -> GripperStatus:
        """What the gripper is doing."""
        ...


class ToolOutputGripper:
    """A gripper switched by a tool digital output (on = closed), taking ``travel`` s to move.

    It cannot tell whether it closed on something: closed counts as holding.
    """

    def __init__(
        self, io: Any, *, output: int = 0, travel: float = 0.5, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.io = io
        self.output = output
        self.travel = travel
        self.clock = clock
        self.closed = False
        self._until = -math.inf

    def _set(self, closed: bool) -> None:
        if not self.io.setToolDigitalOut(self.output, closed):
            raise RobotConnectionError(f"the controller refused tool digital output {self.output}")
        self.closed = closed
        self._until = self.clock() + self.travel

    def close(self) -> None:
        """Switch the output on."""
        self._set(True)

    def open(self) -> None:
        """Switch the output off."""
        self._set(False)

    def status(self) -> GripperStatus:
        """Busy for ``travel`` s after a command."""
        return GripperStatus(busy=self.clock() < self._until, holding=self.closed)


# -- the arm --------------------------------------------------------------------------


def check_reachable(host: str, port: int = RTDE_PORT, timeout: float = CONNECT_TIMEOUT) -> None:
    """``UnreachableRobotError`` (one line, naming host and port) unless something listens."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise UnreachableRobotError(
            f"cannot reach the UR controller at {host}:{port} ({reason}); check that the robot is "
            "on, in remote control, and that --host is its address"
        ) from None


def connect_rtde(host: str, frequency: float = -1.0) -> tuple[Any, Any, Any]:
    """ur_rtde's control, receive and I/O interfaces for ``host`` (needs ``cellbrain[ur]``)."""
    try:
        import rtde_control
        import rtde_io
        import rtde_receive
    except ImportError:
        raise CellbrainError("--arm ur needs the ur_rtde client: pip install 'cellbrain[ur]'") from None
    try:
        receive = rtde_receive.RTDEReceiveInterface(host, frequency, list(RECEIVE_VARIABLES))
        control = rtde_control.RTDEControlInterface(host, frequency)
        io = rtde_io.RTDEIOInterface(host)
    except RuntimeError as exc:
        raise UnreachableRobotError(
            f"no UR controller answered ur_rtde at {host}:{RTDE_PORT} ({exc}); check that the robot "
            "is on, in remote control, and that --host is its address"
        ) from None
    return control, receive, io


class URArm:
    """A ``cellbrain.Arm`` on a UR controller; build offline, then ``setup()`` connects.

    ``speed``/``acceleration``: the joint moves' leading-axis limits (rad/s, rad/s²).
    ``nominal_tool_speed``: the tool speed (m/s) a move reaches at full speed slider; the
    slider is set to ``limit / nominal_tool_speed``. ``controlled_deceleration`` and
    ``smooth_deceleration`` (rad/s²): ``stopJ`` for the two stops. ``connect(host)`` returns
    the (control, receive, io) interfaces: ``connect_rtde`` by default, a stand-in in tests.
    """

    def __init__(
        self,
        host: str,
        *,
        speed: float = 1.05,
        acceleration: float = 1.4,
        nominal_tool_speed: float = 1.0,
        controlled_deceleration: float = 8.0,
        smooth_deceleration: float = 1.4,
        base_yaw: float = math.pi,
        watchdog_hz: float = 2.0,
        stale_after: float = 0.5,
        gripper: Gripper | None = None,
        connect: Callable[[str], tuple[Any, Any, Any]] = connect_rtde,
        clock: Callable[[], float] = time.monotonic,
        check_host: bool = True,
    ) -> None:
        self.host = host
        self.speed = speed
        self.acceleration = acceleration
        self.nominal_tool_speed = nominal_tool_speed
        self.controlled_deceleration = controlled_deceleration
        self.smooth_deceleration = smooth_deceleration
        self.base_yaw = base_yaw
        self.watchdog_hz = watchdog_hz
        self.stale_after = stale_after
        self.gripper = gripper
        self.connect = connect
        self.clock = clock
        self.check_host = check_host
        self.control: Any = None
        self.receive: Any = None
        self.io: Any = None
        self.error: str | None = None
        self.stopped = False
        self._stamp: tuple[float, float] | None = None  # (controller timestamp, our clock then)
        self._slider = 1.0

    def setup(self) -> None:
        """Connect (``UnreachableRobotError`` within a few seconds if nothing answers)."""
        if self.check_host:
            check_reachable(self.host)
        self.control, self.receive, self.io = self.connect(self.host)
        if self.gripper is None:
            self.gripper = ToolOutputGripper(self.io, clock=self.clock)
        self.control.setWatchdog(self.watchdog_hz)
        self.io.setSpeedSlider(1.0)
        log.info("connected to the UR controller", host=self.host)

    def close(self) -> None:
        """Stop the arm and disconnect."""
        if self.control is None:
            return
        calls = (
            ("stopJ", lambda: self.control.stopJ(self.controlled_deceleration, False)),
            ("disconnect", self.control.disconnect),
        )
        for name, call in calls:
            try:
                call()
            except RuntimeError as exc:
                log.warning("ur_rtde call failed while closing", call=name, error=str(exc))
        for part in (self.receive, self.io):
            with contextlib.suppress(RuntimeError):
                part.disconnect()
        # let the clients go now, while the controller may still answer their destructors
        self.control = self.receive = self.io = None

    def _need(self) -> Any:
        if self.control is None:
            raise RobotConnectionError(f"URArm({self.host!r}) is not connected: call setup() first")
        return self.control

    def move(self, pose: Pose) -> None:
        """Start a joint move to ``pose`` (the controller solves the IK)."""
        control = self._need()
        self.error, self.stopped = None, False
        if not pose.is_finite():
            self.error = f"refused a pose that is not finite: {pose}"  # never sent to the controller
            return
        target = to_controller(pose, self.base_yaw)
        if not control.getInverseKinematicsHasSolution(target):
            self.error = f"no inverse kinematics solution for {pose}"
            return
        if not control.moveJ_IK(target, self.speed, self.acceleration, True):
            self.error = f"the controller refused moveJ_IK to {pose}"

    def grasp(self) -> None:
        """Close the gripper."""
        assert self.gripper is not None, "setup() first"
        self.gripper.close()

    def release(self) -> None:
        """Open the gripper."""
        assert self.gripper is not None, "setup() first"
        self.gripper.open()

    def stop(self, kind: StopKind = "smooth") -> None:
        """``stopJ`` at the controlled or smooth deceleration, without waiting."""
        control = self._need()
        a = self.controlled_deceleration if kind == "controlled" else self.smooth_deceleration
        control.stopJ(a, True)
        self.stopped = True

    def limit_speed(self, speed: float | None) -> None:
        """Set the speed slider to ``speed / nominal_tool_speed`` (1 without a limit; 0 for a
        limit that is not a number: fail closed)."""
        if speed is not None and math.isnan(speed):
            speed = 0.0
        fraction = 1.0 if speed is None else max(0.0, min(1.0, speed / self.nominal_tool_speed))
        if abs(fraction - self._slider) > 1e-3:
            if not self.io.setSpeedSlider(fraction):
                raise RobotConnectionError("the controller refused the speed slider")
            self._slider = fraction

    def status(self) -> ArmStatus:
        """Motion, gripper, tool pose and speed; ``RobotConnectionError`` if the link is gone."""
        control, receive = self._need(), self.receive
        if not (receive.isConnected() and control.isConnected()):
            raise RobotConnectionError(f"the connection to the UR controller at {self.host} dropped")
        stamp, now = float(receive.getTimestamp()), self.clock()
        if self._stamp is None or stamp != self._stamp[0]:
            self._stamp = (stamp, now)
        elif now - self._stamp[1] > self.stale_after:
            raise RobotConnectionError(
                f"the UR controller at {self.host} stopped answering: no new data for "
                f"{now - self._stamp[1]:.1f} s"
            )
        control.kickWatchdog()
        error = self.error
        if receive.isEmergencyStopped():
            error = "the robot is emergency-stopped"
        elif receive.isProtectiveStopped():
            error = "the robot is in a protective stop"
        gripper = self.gripper.status() if self.gripper is not None else GripperStatus(False, False)
        tool = from_controller(list(receive.getActualTCPPose()), self.base_yaw)
        speed = list(receive.getActualTCPSpeed())
        velocity = turn_about_z((speed[0], speed[1], speed[2]), -self.base_yaw)
        # busy while braking too: the machine plans its next move only from rest
        moving = control.getAsyncOperationProgress() >= 0 or math.hypot(*velocity) > MOVING_SPEED
        return ArmStatus(
            busy=moving or gripper.busy,
            holding=gripper.holding,
            error=error,
            stopped=self.stopped,
            tool=(tool.x, tool.y, tool.z),
            tool_velocity=velocity,
        )


__all__ = [
    "RECEIVE_VARIABLES",
    "RTDE_PORT",
    "Gripper",
    "GripperStatus",
    "RobotConnectionError",
    "ToolOutputGripper",
    "URArm",
    "UnreachableRobotError",
    "check_reachable",
    "connect_rtde",
    "from_controller",
    "to_controller",
    "turn_about_z",
]
