"""A stand-in for a UR controller: ur_rtde's interfaces, method for method, on the pybullet UR10e.

``cellbrain.ur.URArm`` talks to three objects: ``RTDEControlInterface``,
``RTDEReceiveInterface`` and ``RTDEIOInterface``. ``StandInController`` provides the methods
of those that ``URArm`` calls, with **the same names, parameters and defaults as the
installed ur_rtde** (``tests/test_ur.py`` compares them with the package's own signatures,
so an API change of ur_rtde fails a test), backed by the simulator's arm. It is what the
UR backend's tests and ``check_arm`` run against; it does not speak RTDE on the wire, so
ur_rtde's own networking, the controller's script and real joint dynamics stay unverified
without a robot (or URSim).

Faults a real connection has: ``drop()`` (the connection goes), ``freeze()`` (data stop
arriving), and the controller's watchdog: after ``setWatchdog(f)``, a client that does not
call ``kickWatchdog()`` within 1/f s of simulated time has its robot stopped.
"""

from __future__ import annotations

import math
from typing import Any

from ..arm import Pose
from ..ur import from_controller, to_controller
from .arm import PybulletArm
from .world import PHYSICS_HZ, SimWorld


class StandInController:
    """The controller behind one UR10e of a ``SimWorld``; ``connect(host)`` gives ``URArm``
    its (control, receive, io) interfaces."""

    def __init__(
        self, world: SimWorld, arm: PybulletArm, *, nominal_tool_speed: float = 1.0, base_yaw: float = math.pi
    ) -> None:
        self.world = world
        self.arm = arm
        self.nominal_tool_speed = nominal_tool_speed
        self.base_yaw = base_yaw
        self.connected = False
        self.frozen = False
        self.watchdog_period: float | None = None
        self.last_kick = 0.0
        self.watchdog_tripped = False
        self.tool_outputs: dict[int, bool] = {}
        self.slider = 1.0
        self.calls: list[str] = []  # every ur_rtde method called, in order
        self._stamp = 0.0

    def connect(self, host: str) -> tuple[Any, Any, Any]:
        """The three interfaces, as ``cellbrain.ur.connect_rtde`` would return them."""
        self.connected = True
        self.last_kick = self.world.t
        return StandInControl(self), StandInReceive(self), StandInIO(self)

    def drop(self) -> None:
        """The connection drops (a cable pulled, the controller rebooting)."""
        self.connected = False

    def freeze(self) -> None:
        """The data stop arriving (the controller hangs; the socket stays open)."""
        self.frozen = True

    def advance(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` seconds (and run the controller's watchdog)."""
        steps = max(1, round(dt * PHYSICS_HZ))
        if self.slider < 1.0:  # the slider holds for every control tick, as on the controller
            self.arm.limit_speed(self.slider * self.nominal_tool_speed)
        if self.world.kinematic:
            self.world.advance(steps)
            self.arm.control()
        else:
            for _ in range(steps):
                self.arm.control()
                self.world.step()
        if not self.frozen:
            self._stamp = self.world.t
        period = self.watchdog_period
        if period is not None and not self.watchdog_tripped and self.world.t - self.last_kick > period:
            self.watchdog_tripped = True  # the controller's script halts the robot
            self.arm.stop("controlled")

    def _check(self, call: str) -> None:
        self.calls.append(call)
        if not self.connected:
            raise RuntimeError(f"{call}: the RTDE connection is not established")


class StandInControl:
    """``rtde_control.RTDEControlInterface``'s methods that ``URArm`` uses."""

    def __init__(self, c: StandInController) -> None:
        self._c = c

    def isConnected(self) -> bool:
        return self._c.connected

    def disconnect(self) -> None:
        self._c.connected = False

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:
        self._c._check("setWatchdog")
        self._c.watchdog_period = 1.0 / min_frequency
        self._c.last_kick = self._c.world.t
        return True

    def kickWatchdog(self) -> bool:
        self._c._check("kickWatchdog")
        self._c.last_kick = self._c.world.t
        return True

    def getInverseKinematicsHasSolution(
        self,
        x: list[float],
        qnear: list[float] = [],  # noqa: B006 - ur_rtde's own signature
        max_position_error: float = 1e-10,
        max_orientation_error: float = 1e-10,
    ) -> bool:
        self._c._check("getInverseKinematicsHasSolution")
        arm = self._c.arm
        return arm.solve(from_controller(list(x), self._c.base_yaw), arm.q) is not None

    def moveJ_IK(
        self, pose: list[float], speed: float = 1.05, acceleration: float = 1.4, asynchronous: bool = False
    ) -> bool:
        c = self._c
        c._check("moveJ_IK")
        if c.watchdog_tripped:
            return False
        target: Pose = from_controller(list(pose), c.base_yaw)
        c.arm.move(target)
        return c.arm.error is None

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> None:
        self._c._check("stopJ")
        self._c.arm.stop("controlled" if a >= 4.0 else "smooth")

    def getAsyncOperationProgress(self) -> int:
        self._c._check("getAsyncOperationProgress")
        return 0 if self._c.arm.plan is not None else -1


class StandInReceive:
    """``rtde_receive.RTDEReceiveInterface``'s methods that ``URArm`` uses."""

    def __init__(self, c: StandInController) -> None:
        self._c = c

    def isConnected(self) -> bool:
        return self._c.connected

    def disconnect(self) -> None:
        self._c.connected = False

    def getTimestamp(self) -> float:
        self._c._check("getTimestamp")
        return self._c._stamp

    def isProtectiveStopped(self) -> bool:
        self._c._check("isProtectiveStopped")
        return False

    def isEmergencyStopped(self) -> bool:
        self._c._check("isEmergencyStopped")
        return False

    def getActualTCPPose(self) -> list[float]:
        c = self._c
        c._check("getActualTCPPose")
        (x, y, z), rot = c.arm.tcp_pose()
        yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
        return to_controller(Pose(float(x), float(y), float(z), yaw), c.base_yaw)

    def getActualTCPSpeed(self) -> list[float]:
        c = self._c
        c._check("getActualTCPSpeed")
        _, (vx, vy, vz) = c.arm.tcp_motion()
        co, si = math.cos(c.base_yaw), math.sin(c.base_yaw)
        return [co * vx - si * vy, si * vx + co * vy, vz, 0.0, 0.0, 0.0]


class StandInIO:
    """``rtde_io.RTDEIOInterface``'s methods that ``URArm`` uses."""

    def __init__(self, c: StandInController) -> None:
        self._c = c

    def disconnect(self) -> None:
        self._c.connected = False

    def setSpeedSlider(self, arg0: float) -> bool:
        c = self._c
        c._check("setSpeedSlider")
        c.slider = arg0
        c.arm.limit_speed(None if arg0 >= 1.0 else arg0 * c.nominal_tool_speed)
        return True

    def setToolDigitalOut(self, arg0: int, arg1: bool) -> bool:
        c = self._c
        c._check("setToolDigitalOut")
        c.tool_outputs[arg0] = arg1
        if arg0 == 0:
            (c.arm.grasp if arg1 else c.arm.release)()
        return True


__all__ = ["StandInControl", "StandInController", "StandInIO", "StandInReceive"]
