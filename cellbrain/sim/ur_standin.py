"""The simulated UR10e behind ur_rtde's interfaces.

``cellbrain.ur.URArm`` talks to three objects: ``RTDEControlInterface``,
``RTDEReceiveInterface`` and ``RTDEIOInterface``. With a ``URServer``
(``cellbrain.sim.ur_server``: a UR controller stand-in on loopback), ``StandInController.connect``
returns **ur_rtde's own three clients**, connected to it; ``advance()`` then carries out the
moves and stops they asked for on the pybullet arm and serves its state back. Without a
server, ``StandInControl``, ``StandInReceive`` and ``StandInIO`` stand in for the clients in
process (fast unit tests), with **the same names, parameters and defaults as the installed
ur_rtde** (``tests/sim/test_ur.py`` compares them with the package's own signatures).

What stays unverified without a robot (or URSim): the URScript interpreter running ur_rtde's
control script (the server answers that script's registers, it does not run it), real joint
dynamics and stopping distances, the controller's own protective stop, and the frames of a
real mounting.

Faults a real connection has: ``drop()`` (the receive stream ends), ``freeze()`` (data stop
arriving), and the controller's watchdog: after ``setWatchdog(f)``, a client that does not
kick it within 1/f s of simulated time has its robot stopped.
"""

from __future__ import annotations

import math
from typing import Any

from ..arm import Pose
from ..ur import from_controller, to_controller, turn_about_z
from .arm import PybulletArm, step_world
from .ur_server import RobotState, URServer
from .world import PHYSICS_HZ, SimWorld


class StandInController:
    """The controller behind one UR10e of a ``SimWorld``; ``connect(host)`` gives ``URArm``
    its (control, receive, io) interfaces."""

    def __init__(
        self,
        world: SimWorld,
        arm: PybulletArm,
        *,
        nominal_tool_speed: float = 1.0,
        base_yaw: float = math.pi,
        server: URServer | None = None,
    ) -> None:
        self.world = world
        self.server = server  # ur_rtde's own clients, over loopback (see the module doc)
        self._op = -1  # the asynchronous operation under way (server mode)
        self._finished = -1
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
        """The three interfaces, as ``cellbrain.ur.connect_rtde`` would return them: with a
        ``server``, ur_rtde's own clients, connected to it."""
        self.connected = True
        self.last_kick = self.world.t
        if self.server is None:
            return StandInControl(self), StandInReceive(self), StandInIO(self)
        from ..ur import connect_rtde

        self.publish()
        return connect_rtde(host)

    def publish(self) -> None:
        """Serve the robot's state, and do what the clients asked for (server mode)."""
        server = self.server
        if server is None:
            return
        for command in server.commands():
            if command[0] == "move":
                _, pose, _, _, op = command
                self.arm.move(from_controller(list(pose), self.base_yaw))
                self._op = op
                if self.arm.error is not None:
                    self._finished = op
            else:
                _, deceleration, op = command
                self.arm.stop("controlled" if deceleration >= 4.0 else "smooth")
                self._op = op if op >= 0 else self._op
        if self.arm.plan is None:
            self._finished = self._op
        self.watchdog_tripped = self.watchdog_tripped or server.tripped()
        inputs = server.inputs()
        if inputs["speed_slider_fraction"] != self.slider:
            self.set_slider(inputs["speed_slider_fraction"])
        closed = bool(int(inputs["tool_digital_output"]) & 1)
        if closed != self.tool_outputs.get(0, False):
            self.set_tool_output(0, closed)
        state = RobotState(
            timestamp=self.world.t,
            actual_TCP_pose=tuple(self.tool_pose()),
            actual_TCP_speed=tuple(self.tool_speed()),
            actual_q=tuple(float(v) for v in self.arm.q),
            finished_op=self._finished,
        )
        server.publish(state)

    def set_slider(self, fraction: float) -> None:
        """The controller's speed slider: the tool is kept below ``fraction`` of nominal speed."""
        self.slider = fraction
        self.arm.limit_speed(None if fraction >= 1.0 else fraction * self.nominal_tool_speed)

    def set_tool_output(self, output: int, level: bool) -> None:
        """A tool digital output; output 0 is the gripper (on: closed)."""
        self.tool_outputs[output] = level
        if output == 0:
            (self.arm.grasp if level else self.arm.release)()

    def drop(self) -> None:
        """The connection drops (a cable pulled, the controller rebooting)."""
        self.connected = False
        if self.server is not None:
            self.server.drop()

    def freeze(self) -> None:
        """The data stop arriving (the controller hangs; the socket stays open)."""
        self.frozen = True
        if self.server is not None:
            self.server.freeze()

    def advance(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` seconds (and run the controller's watchdog)."""
        steps = max(1, round(dt * PHYSICS_HZ))
        if self.slider < 1.0:  # the slider holds for every control tick, as on the controller
            self.arm.limit_speed(self.slider * self.nominal_tool_speed)
        step_world(self.arm, steps)
        if not self.frozen:
            self._stamp = self.world.t
            self.publish()
        period = self.watchdog_period
        if period is not None and not self.watchdog_tripped and self.world.t - self.last_kick > period:
            self.watchdog_tripped = True  # the controller's script halts the robot
            self.arm.stop("controlled")

    def tool_pose(self) -> list[float]:
        """The tool pose in the controller's frame, ``[x, y, z, rx, ry, rz]``."""
        (x, y, z), rot = self.arm.tcp_pose()
        yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
        return to_controller(Pose(float(x), float(y), float(z), yaw), self.base_yaw)

    def tool_speed(self) -> list[float]:
        """The tool speed in the controller's frame (linear only; no tool rotation here)."""
        _, velocity = self.arm.tcp_motion()
        return [*turn_about_z(velocity, self.base_yaw), 0.0, 0.0, 0.0]

    def _check(self, call: str) -> None:
        self.calls.append(call)
        if not self.connected:
            raise RuntimeError(f"{call}: the RTDE connection is not established")


class _Interface:
    """What the three stand-in interfaces share: the controller and the connection."""

    def __init__(self, c: StandInController) -> None:
        self._c = c

    def isConnected(self) -> bool:
        return self._c.connected

    def disconnect(self) -> None:
        self._c.connected = False


class StandInControl(_Interface):
    """``rtde_control.RTDEControlInterface``'s methods that ``URArm`` uses."""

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


class StandInReceive(_Interface):
    """``rtde_receive.RTDEReceiveInterface``'s methods that ``URArm`` uses."""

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
        self._c._check("getActualTCPPose")
        return self._c.tool_pose()

    def getActualTCPSpeed(self) -> list[float]:
        self._c._check("getActualTCPSpeed")
        return self._c.tool_speed()


class StandInIO(_Interface):
    """``rtde_io.RTDEIOInterface``'s methods that ``URArm`` uses."""

    def setSpeedSlider(self, arg0: float) -> bool:
        self._c._check("setSpeedSlider")
        self._c.set_slider(arg0)
        return True

    def setToolDigitalOut(self, arg0: int, arg1: bool) -> bool:
        self._c._check("setToolDigitalOut")
        self._c.set_tool_output(arg0, arg1)
        return True


__all__ = ["StandInControl", "StandInController", "StandInIO", "StandInReceive"]
