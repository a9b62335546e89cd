"""The UR10e arm backend in pybullet: checked IK, ruckig trajectories, smooth stops, grasping.

Limits chosen (documented, within the data sheet): joint speeds are ``speed_scale`` (0.6)
of the UR10e maxima (base/shoulder 2.094 rad/s, others 3.142 rad/s); acceleration
2.0 rad/s^2 and jerk 15 rad/s^3 on every joint (the data sheet publishes none; URScript's
default movej acceleration is 1.4 rad/s^2). Stops use the same limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..arm import ArmStatus, Pose, StopKind
from ..logs import get_logger
from . import kinematics as K
from .world import SimWorld

log = get_logger("cellbrain.sim.arm")
MAX_ACCELERATION = 2.0
MAX_JERK = 15.0
# A controlled (protective) stop brakes harder, to rest within the safety stopping time.
STOP_ACCELERATION = 8.0
STOP_JERK = 80.0
GRIP_TIME = 0.3  # s to close or open the gripper
IK_POSITION_TOL = 1e-3  # m
IK_ANGLE_TOL = math.radians(0.5)
HOME_SEED = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
FINGER_OPEN = 0.07
IK_MEMORY = 4096  # remembered IK answers (see PybulletArm.solve)
WRIST_SEED_STEP = math.pi / 4  # IK seeds the last joint at the current angle, to this step
LOOKAHEAD = 0.4  # s of the plan the speed limiter keeps under the cap (a tick, and time to brake)
LOOKAHEAD_SAMPLES = 11
WHOLE_PLAN_SAMPLES = 16  # the whole plan's peak, coarsely: lets most ticks skip the look-ahead
WHOLE_PLAN_MARGIN = 0.8  # the coarse peak answers only when this far under: it may miss the peak
MIN_SPEED_FRACTION = 0.01  # of the nominal joint speeds: the limiter's lowest scale


@dataclass
class _Plan:
    traj: Any
    t0: float
    stopping: bool = False


class PybulletArm:
    """Implements the ``Arm`` protocol on the pybullet UR10e of a ``SimWorld``."""

    def __init__(self, world: SimWorld, *, speed_scale: float = 0.6) -> None:
        self.world = world
        self.base_velocity = K.MAX_VELOCITY * speed_scale
        self.max_velocity = self.base_velocity.copy()
        self.cap = math.inf  # m/s: the tool speed limit_speed was last given
        self._whole_peak: float | None = None  # m/s: the current plan's peak, coarsely sampled
        self.target_q: NDArray[np.float64] | None = None
        self.max_acceleration = np.full(6, MAX_ACCELERATION)
        self.max_jerk = np.full(6, MAX_JERK)
        self.q = np.zeros(6)
        self.dq = np.zeros(6)
        self.ddq = np.zeros(6)
        self.plan: _Plan | None = None
        self.grip_until = 0.0
        self.holding: str | None = None
        self.constraint = -1
        self.error: str | None = None
        self.stopped = False
        self._solutions: dict[tuple[bytes, float, bytes], NDArray[np.float64] | None] = {}

    # -- set-up -------------------------------------------------------------------------

    def setup(self) -> None:
        """Find the joints, put the arm at its home pose (called after ``world.setup()``)."""
        from ruckig import Ruckig

        w = self.world
        p, c = w.p, w.client
        info = [
            p.getJointInfo(w.robot, j, physicsClientId=c)
            for j in range(p.getNumJoints(w.robot, physicsClientId=c))
        ]
        by_name = {i[1].decode(): i[0] for i in info}
        self.joints = [by_name[n] for n in K.JOINTS]
        self.fingers = [by_name["finger_left_joint"], by_name["finger_right_joint"]]
        self.tcp = next(i[0] for i in info if i[12].decode() == "tcp")
        self.movable = [i[0] for i in info if i[2] != p.JOINT_FIXED]
        self.otg = Ruckig(6)
        home = w.layout.home
        q = self.solve(Pose(*home), HOME_SEED)
        if q is None:
            raise RuntimeError(f"home pose {home} is unreachable")
        for j, v in zip(self.joints, q, strict=True):
            p.resetJointState(w.robot, j, float(v), physicsClientId=c)
        for j in self.fingers:
            p.resetJointState(w.robot, j, FINGER_OPEN, physicsClientId=c)
        self.q, self.dq, self.ddq = q.copy(), np.zeros(6), np.zeros(6)
        self.plan, self.holding, self.constraint, self.error = None, None, -1, None
        self.grip_until, self.stopped = 0.0, False
        self.max_velocity, self.target_q, self.cap = self.base_velocity.copy(), None, math.inf
        self._command(self.q, self.dq)
        self._fingers(FINGER_OPEN)

    # -- kinematics ---------------------------------------------------------------------

    def solve(self, pose: Pose, current: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Joint angles reaching ``pose`` (tool down), checked by DH forward kinematics.

        IK starts from an elbow-up configuration facing the target (base angle nearest the
        current one), so the arm turns its base rather than folding over the table. The last
        joint is seeded at its current angle to the nearest ``WRIST_SEED_STEP``, so the same
        target is asked from few seeds and each IK answer is remembered (``_solve_from``).
        """
        position = np.array([pose.x, pose.y, pose.z])
        base = math.atan2(pose.y, pose.x)
        pans = sorted(
            (base + 2 * math.pi * k for k in (-1, 0, 1) if abs(base + 2 * math.pi * k) < 1.9 * math.pi),
            key=lambda a: abs(a - current[0]),
        )
        wrist = current[5] - 2 * math.pi * round(current[5] / (2 * math.pi))
        wrist = WRIST_SEED_STEP * round(wrist / WRIST_SEED_STEP)
        for pan in pans:
            seed = HOME_SEED.copy()
            seed[0] = pan
            seed[5] = wrist
            best: NDArray[np.float64] | None = None
            for yaw in (pose.yaw, pose.yaw + math.pi):
                q = self._solve_from(position, yaw, seed)
                if q is not None and (
                    best is None or np.abs(q - current).sum() < np.abs(best - current).sum()
                ):
                    best = q
            if best is not None:
                return best.copy()
        return None

    def _solve_from(
        self, position: NDArray[np.float64], yaw: float, seed: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """IK from ``seed`` (remembered: the same question always gets the same answer)."""
        key = (position.tobytes(), yaw, seed.tobytes())
        if key not in self._solutions:
            if len(self._solutions) >= IK_MEMORY:
                self._solutions.clear()
            self._solutions[key] = self._ik(position, yaw, seed)
        return self._solutions[key]

    def _ik(
        self, position: NDArray[np.float64], yaw: float, seed: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        w = self.world
        p, c = w.p, w.client
        rot = K.down_rotation(yaw)
        quat = _quaternion(rot)
        q = np.array(seed, dtype=float)
        for _ in range(3):
            full = [*q.tolist(), FINGER_OPEN, FINGER_OPEN]
            sol = p.calculateInverseKinematics(
                w.robot,
                self.tcp,
                position.tolist(),
                quat,
                lowerLimits=[*K.LOWER, 0, 0],
                upperLimits=[*K.UPPER, 0.07, 0.07],
                jointRanges=[*(K.UPPER - K.LOWER), 0.07, 0.07],
                restPoses=full,
                jointDamping=[0.001] * len(self.movable),
                currentPositions=full,
                maxNumIterations=200,
                residualThreshold=1e-7,
                physicsClientId=c,
            )
            q = np.clip(np.array(sol[:6]), K.LOWER, K.UPPER)
            dp, da = K.pose_error(K.forward(q), position, rot)
            if dp <= IK_POSITION_TOL and da <= IK_ANGLE_TOL and -math.pi <= q[1] <= 0:
                return np.asarray(q, dtype=float)
        return None

    def tcp_state(self) -> Any:
        """pybullet's link state of the TCP, with velocities."""
        w = self.world
        return w.p.getLinkState(
            w.robot, self.tcp, computeLinkVelocity=1, computeForwardKinematics=True, physicsClientId=w.client
        )

    def tcp_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Measured TCP position and rotation matrix (from the physics state)."""
        state = self.tcp_state()
        rot = np.array(self.world.p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rot

    def measured(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        w = self.world
        states = w.p.getJointStates(w.robot, self.joints, physicsClientId=w.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    # -- the Arm protocol ---------------------------------------------------------------

    def move(self, pose: Pose) -> None:
        self.error, self.stopped = None, False
        q = self.solve(pose, self.q)
        if q is None:
            self.error = (
                f"no joint solution within 1 mm / 0.5 deg for {pose} from {np.round(self.q, 3).tolist()}"
            )
            self.plan = None
            return
        self._plan_to(q)

    def grasp(self) -> None:
        self.error, self.stopped = None, False
        self.grip_until = self.world.t + GRIP_TIME
        block = self._block_between_fingers()
        half = self.world.layout.block_size / 2
        self._fingers(half + 0.001 if block else 0.0)
        if block is not None and self.holding is None:
            self._attach(block)

    def release(self) -> None:
        self.error, self.stopped = None, False
        self.grip_until = self.world.t + GRIP_TIME
        if self.constraint >= 0:
            self.world.p.removeConstraint(self.constraint, physicsClientId=self.world.client)
        self.constraint, self.holding = -1, None
        self._fingers(FINGER_OPEN)

    def stop(self, kind: StopKind = "smooth") -> None:
        """Come to rest (ruckig's velocity interface), from any point of any motion.

        ``smooth`` brakes at the planning limits; ``controlled`` at the stop limits.
        """
        from ruckig import ControlInterface, InputParameter, Result, RuckigError, Synchronization, Trajectory

        if self.plan is None:
            return
        inp = InputParameter(6)
        inp.control_interface = ControlInterface.Velocity
        inp.synchronization = Synchronization.No
        inp.current_position, inp.current_velocity, inp.current_acceleration = self.q, self.dq, self.ddq
        inp.target_velocity, inp.target_acceleration = np.zeros(6), np.zeros(6)
        hard = kind == "controlled"
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
            self.max_velocity,
            np.full(6, STOP_ACCELERATION) if hard else self.max_acceleration,
            np.full(6, STOP_JERK) if hard else self.max_jerk,
        )
        traj = Trajectory(6)
        try:
            braked = self.otg.calculate(inp, traj) in (Result.Working, Result.Finished)
        except RuckigError:
            braked = False
        if braked:
            self.plan = _Plan(traj, self.world.t, stopping=True)
        else:  # no braking profile: hold where it is now rather than go on with the motion
            self.plan, self.dq, self.ddq = None, np.zeros(6), np.zeros(6)
            log.warning("no braking trajectory: the arm is held where it is", kind=kind)
        self.stopped = True

    def limit_speed(self, speed: float | None) -> None:
        """Cap the tool speed by scaling the joint speed limits and re-planning the motion.

        Predictive: the plan's tool speed over the next ``LOOKAHEAD`` s (forward kinematics of
        its sampled joint states) is kept under the cap, so that a motion accelerating toward
        a speed over it is slowed before it gets there (a limiter that only corrected the
        measured speed let a move that started under the cap reach 2.5 times it by the next
        tick). The measured speed is also held to the cap (a tracking lag in physics mode).
        Well below a cap that the scaling caused, the scale rises again (at most to the
        nominal limits), and only as far as the plan stays under the cap.
        """
        fraction = self._fraction()
        # a limit that is not a number is no speed at all (fail closed), not no limit
        cap = self.cap = math.inf if speed is None else (0.0 if math.isnan(speed) else speed)
        _, velocity = self.tcp_motion()
        current = math.hypot(*velocity)
        if current > 0.9 * cap:
            new = max(MIN_SPEED_FRACTION, fraction * 0.85 * cap / max(current, 1e-6))
        elif fraction < 1.0 and current < 0.5 * cap and self._plan_peak_under(0.5 * cap):
            new = min(1.0, fraction * 1.5)
        else:
            new = fraction
        if abs(new - fraction) >= 0.1 * fraction:
            self.max_velocity = self.base_velocity * new
            if self._moving():
                assert self.target_q is not None
                self._plan_to(self.target_q)
                return
        self._keep_under_cap()

    def _fraction(self) -> float:
        return float(self.max_velocity[0] / self.base_velocity[0])

    def _moving(self) -> bool:
        return self.plan is not None and not self.plan.stopping and self.target_q is not None

    def _planned_speed(self, horizon: float = LOOKAHEAD, samples: int = LOOKAHEAD_SAMPLES) -> float:
        """The plan's peak tool speed (m/s) over the next ``horizon`` s (0 without a plan)."""
        plan = self.plan
        if plan is None or plan.stopping:
            return 0.0
        start = max(0.0, self.world.t - plan.t0)
        end = min(float(plan.traj.duration), start + horizon)
        if end - start < 1e-3:
            return 0.0
        ts = np.linspace(start, end, samples)
        tool = K.positions([plan.traj.at_time(float(t))[0] for t in ts])
        return float(np.max(np.linalg.norm(np.diff(tool, axis=0), axis=1)) / (ts[1] - ts[0]))

    def _plan_peak_under(self, speed: float) -> bool:
        """True if the plan's look-ahead peak is under ``speed`` (the whole plan's, sampled
        coarsely when it was made, answers most calls without forward kinematics)."""
        if self._whole_peak is not None and self._whole_peak <= WHOLE_PLAN_MARGIN * speed:
            return True
        return self._planned_speed() < speed

    def _keep_under_cap(self) -> None:
        """Slow the plan (scale down and re-plan) until its look-ahead peak is under the cap."""
        for _ in range(4):
            if not self._moving() or not math.isfinite(self.cap):
                return
            if self._whole_peak is not None and self._whole_peak <= WHOLE_PLAN_MARGIN * 0.9 * self.cap:
                return  # the whole plan is well under the cap
            peak = self._planned_speed()
            if peak <= 0.9 * self.cap:
                return
            fraction = self._fraction()
            new = max(MIN_SPEED_FRACTION, fraction * 0.85 * self.cap / peak)
            if new >= 0.98 * fraction:
                return
            self.max_velocity = self.base_velocity * new
            assert self.target_q is not None
            self._plan_once(self.target_q)

    def status(self) -> ArmStatus:
        busy = self.plan is not None or self.world.t < self.grip_until
        tool, velocity = self.tcp_motion()
        return ArmStatus(
            busy=busy,
            holding=self.holding is not None,
            error=self.error,
            stopped=self.stopped,
            tool=tool,
            tool_velocity=velocity,
            time_to_rest=self._time_to_rest(),
        )

    def _time_to_rest(self) -> float:
        """Seconds until the planned motion ends at rest (0 without one)."""
        if self.plan is None:
            return 0.0
        return max(0.0, float(self.plan.traj.duration) - (self.world.t - self.plan.t0))

    def tcp_motion(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Measured TCP position (m) and linear velocity (m/s) from the physics state."""
        state = self.tcp_state()
        (x, y, z), (vx, vy, vz) = state[4], state[6]
        return (x, y, z), (vx, vy, vz)

    # -- physics ------------------------------------------------------------------------

    def control(self) -> None:
        """Advance the commanded state to the world's time and send it to the motors."""
        if self.plan is not None:
            t = self.world.t - self.plan.t0
            if t >= self.plan.traj.duration:
                pos, vel, acc = self.plan.traj.at_time(self.plan.traj.duration)
                self.q, self.dq, self.ddq = np.array(pos), np.zeros(6), np.zeros(6)
                self.plan = None
            else:
                pos, vel, acc = self.plan.traj.at_time(t)
                self.q, self.dq, self.ddq = np.array(pos), np.array(vel), np.array(acc)
        self._command(self.q, self.dq)

    def _plan_to(self, q: NDArray[np.float64]) -> None:
        self._plan_once(q)
        self._keep_under_cap()

    def _plan_once(self, q: NDArray[np.float64]) -> None:
        from ruckig import InputParameter, Result, RuckigError, Synchronization, Trajectory

        self.target_q = q
        inp = InputParameter(6)
        inp.current_position, inp.current_velocity, inp.current_acceleration = self.q, self.dq, self.ddq
        inp.target_position, inp.target_velocity, inp.target_acceleration = q, np.zeros(6), np.zeros(6)
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
            self.max_velocity,
            self.max_acceleration,
            self.max_jerk,
        )
        traj = Trajectory(6)
        try:
            result = self.otg.calculate(inp, traj)
        except RuckigError:
            # ruckig 0.19 can fail to bring all joints to one duration ("error in step 2 ...
            # for t sync") on tiny moves from a moving state: plan each joint's own profile
            # (rest-to-rest, every limit kept; the joints may arrive a little apart)
            inp.synchronization = Synchronization.TimeIfNecessary
            result = self.otg.calculate(inp, traj)
        if result not in (Result.Working, Result.Finished):
            self.error = f"trajectory planning failed ({result})"
            self.plan = None
            return
        self.plan = _Plan(traj, self.world.t)
        self._whole_peak = self._planned_speed(horizon=float(traj.duration), samples=WHOLE_PLAN_SAMPLES)

    def _command(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> None:
        w = self.world
        w.p.setJointMotorControlArray(
            w.robot,
            self.joints,
            w.p.POSITION_CONTROL,
            targetPositions=q.tolist(),
            targetVelocities=dq.tolist(),
            forces=K.MAX_TORQUE.tolist(),
            positionGains=[0.4] * 6,
            velocityGains=[1.0] * 6,
            physicsClientId=w.client,
        )

    def _fingers(self, opening: float) -> None:
        w = self.world
        w.p.setJointMotorControlArray(
            w.robot,
            self.fingers,
            w.p.POSITION_CONTROL,
            targetPositions=[opening] * 2,
            forces=[60.0, 60.0],
            physicsClientId=w.client,
        )

    def _block_between_fingers(self) -> str | None:
        pos, _ = self.tcp_pose()
        for name, block in self.world.blocks.items():
            if math.dist(self.world.position(block.body), pos) < 0.02:
                return name
        return None

    def grasp_offset(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Where ``body`` is in the TCP's frame: position and quaternion."""
        p, c = self.world.p, self.world.client
        state = self.tcp_state()
        block_pos, block_orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = p.invertTransform(state[4], state[5])
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, block_pos, block_orn)
        return tuple(rel_pos), tuple(rel_orn)

    def _attach(self, name: str) -> None:
        w = self.world
        p, c = w.p, w.client
        body = w.blocks[name].body
        rel_pos, rel_orn = self.grasp_offset(body)
        self.constraint = p.createConstraint(
            w.robot,
            self.tcp,
            body,
            -1,
            p.JOINT_FIXED,
            (0, 0, 0),
            rel_pos,
            (0, 0, 0),
            rel_orn,
            physicsClientId=c,
        )
        p.changeConstraint(self.constraint, maxForce=500, physicsClientId=c)
        self.holding = name


def _quaternion(r: NDArray[np.float64]) -> list[float]:
    """(x, y, z, w) of a rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return q


def step_world(arm: PybulletArm, steps: int) -> None:
    """``steps`` physics steps with the arm's controller before each (kinematic mode: the clock
    moves ``steps`` steps and the arm is set on its trajectory once)."""
    world = arm.world
    if world.kinematic:
        world.advance(steps)
        arm.control()
    else:
        for _ in range(steps):
            arm.control()
            world.step()
