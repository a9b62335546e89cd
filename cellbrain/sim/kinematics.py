"""UR10e kinematics from its published DH parameters, and its joint limits."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

# DH parameters (m, rad); base frame = ROS base_link_inertia, i.e. base_link turned by pi about z.
D = (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
A = (0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)
ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
LOWER = np.array([-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi])
UPPER = -LOWER
MAX_VELOCITY = np.array([2.0944, 2.0944, 3.1416, 3.1416, 3.1416, 3.1416])  # rad/s, data sheet
MAX_TORQUE = np.array([330.0, 330.0, 150.0, 54.0, 54.0, 54.0])  # N m
TCP_OFFSET = 0.19  # m from tool0 along its z axis to the point between the fingertips

Matrix = NDArray[np.float64]


def _dh(theta: float, d: float, a: float, alpha: float) -> Matrix:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


_BASE = np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link -> base_link_inertia (pi about z)


def forward(q: NDArray[np.float64] | list[float], tcp: float = TCP_OFFSET) -> Matrix:
    """4x4 pose of the TCP (``tcp`` metres out of tool0) in base_link, for joint angles ``q``."""
    t = _BASE.copy()
    for i in range(6):
        t = t @ _dh(float(q[i]), D[i], A[i], ALPHA[i])
    tool = np.eye(4)
    tool[2, 3] = tcp
    out: Matrix = t @ tool
    return out


def positions(qs: NDArray[np.float64] | list[NDArray[np.float64]], tcp: float = TCP_OFFSET) -> Matrix:
    """TCP positions (N x 3, base_link) for N joint configurations at once (``forward``'s, batched)."""
    q = np.asarray(qs, dtype=float).reshape(-1, 6)
    t = np.broadcast_to(_BASE, (len(q), 4, 4)).copy()
    for i in range(6):
        ct, st = np.cos(q[:, i]), np.sin(q[:, i])
        ca, sa = math.cos(ALPHA[i]), math.sin(ALPHA[i])
        m = np.zeros((len(q), 4, 4))
        m[:, 0, 0], m[:, 0, 1], m[:, 0, 2], m[:, 0, 3] = ct, -st * ca, st * sa, A[i] * ct
        m[:, 1, 0], m[:, 1, 1], m[:, 1, 2], m[:, 1, 3] = st, ct * ca, -ct * sa, A[i] * st
        m[:, 2, 1], m[:, 2, 2], m[:, 2, 3], m[:, 3, 3] = sa, ca, D[i], 1.0
        t = t @ m
    out: Matrix = t[:, :3, 3] + tcp * t[:, :3, 2]
    return out


def pose_error(t: Matrix, position: NDArray[np.float64], rotation: Matrix) -> tuple[float, float]:
    """(position error in m, orientation error in rad) between a pose and a target."""
    dp = float(np.linalg.norm(t[:3, 3] - position))
    r = t[:3, :3].T @ rotation
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    return dp, angle


def down_rotation(yaw: float) -> Matrix:
    """Tool z pointing down (-z of the base), turned by ``yaw`` about the base's z."""
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    rx = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    out: Matrix = rz @ rx
    return out


def within_limits(q: NDArray[np.float64]) -> bool:
    return bool(np.all(q >= LOWER - 1e-9) and np.all(q <= UPPER + 1e-9))


def solve(
    position: NDArray[np.float64],
    rotation: Matrix,
    seed: NDArray[np.float64],
    *,
    iterations: int = 60,
    tolerance: tuple[float, float] = (1e-3, math.radians(0.5)),
) -> NDArray[np.float64] | None:
    """Joint angles reaching a TCP pose (base_link), by damped least squares from ``seed``.

    Pure numpy on the DH model (no pybullet): what a controller stand-in in another process
    can answer "has this pose a solution?" with. ``None`` when it does not converge within
    ``tolerance`` (m, rad) or leaves the joint limits.
    """
    q = np.array(seed, dtype=float)
    for _ in range(iterations):
        t = forward(q)
        dp = position - t[:3, 3]
        r = rotation @ t[:3, :3].T
        angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
        if angle < 1e-9:
            dw = np.zeros(3)
        else:
            axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * math.sin(angle))
            dw = axis * angle
        if np.linalg.norm(dp) < tolerance[0] * 0.1 and angle < tolerance[1] * 0.1:
            break
        jac = np.zeros((6, 6))
        for i in range(6):
            dq = q.copy()
            dq[i] += 1e-6
            ti = forward(dq)
            jac[:3, i] = (ti[:3, 3] - t[:3, 3]) / 1e-6
            ri = ti[:3, :3] @ t[:3, :3].T
            jac[3:, i] = np.array([ri[2, 1] - ri[1, 2], ri[0, 2] - ri[2, 0], ri[1, 0] - ri[0, 1]]) / 2e-6
        err = np.concatenate([dp, dw])
        q = q + jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), err)
    dp_final, angle_final = pose_error(forward(q), position, rotation)
    if dp_final > tolerance[0] or angle_final > tolerance[1] or not within_limits(q):
        return None
    return q
