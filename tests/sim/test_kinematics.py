from __future__ import annotations

import math

import numpy as np
import pytest

from cellbrain.arm import Pose
from cellbrain.sim import kinematics as K

from .conftest import run_until_idle


def test_urdf_matches_dh_forward_kinematics(world, arm):
    p = world.p
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 6)
        for j, v in zip(arm.joints, q, strict=True):
            p.resetJointState(world.robot, j, float(v), physicsClientId=world.client)
        pos, rot = arm.tcp_pose()
        dp, da = K.pose_error(K.forward(q), pos, rot)
        worst = max(worst, dp, da)
    assert worst < 1e-5


def test_dh_zero_configuration():
    """All joints at zero: the arm stretched out, tool0 at a2 + a3 along x, d4 + d6 along y, d1 - d5 up."""
    t = K.forward(np.zeros(6), tcp=0.0)
    assert abs(t[0, 3]) == pytest.approx(0.6127 + 0.57155, abs=1e-9)
    assert abs(t[1, 3]) == pytest.approx(0.17415 + 0.11655, abs=1e-9)
    assert t[2, 3] == pytest.approx(0.1807 - 0.11985, abs=1e-9)


def test_ik_over_random_reachable_poses(arm):
    rng = np.random.default_rng(1)
    solved = 0
    n = 120
    for _ in range(n):
        r, a = rng.uniform(0.4, 1.05), rng.uniform(-math.pi, math.pi)
        pose = Pose(r * math.cos(a), r * math.sin(a), rng.uniform(0.03, 0.5), rng.uniform(-math.pi, math.pi))
        q = arm.solve(pose, arm.q)
        if q is None:
            continue
        solved += 1
        assert K.within_limits(q)
        dp, da = K.pose_error(K.forward(q), np.array([pose.x, pose.y, pose.z]), K.down_rotation(pose.yaw))
        # the gripper is symmetric: a solution may be turned by pi about the tool axis
        if da > math.radians(0.5):
            dp, da = K.pose_error(
                K.forward(q), np.array([pose.x, pose.y, pose.z]), K.down_rotation(pose.yaw + math.pi)
            )
        assert dp <= 1e-3 and da <= math.radians(0.5)
    assert solved / n >= 0.95


def test_unreachable_target_is_an_error_not_a_move(arm):
    before = arm.q.copy()
    arm.move(Pose(2.5, 0.0, 0.2))
    status = arm.status()
    assert status.error is not None and "no joint solution" in status.error
    assert not status.busy and np.array_equal(arm.q, before)


def test_every_slot_and_handover_is_reachable(world, arm):
    ws = world.workspace
    for slot in ws.slots:
        for pose in (slot.pose, slot.pose.above(ws.approach)):
            assert arm.solve(pose, arm.q) is not None, slot.block
    for pose in ws.handover.values():
        assert arm.solve(pose, arm.q) is not None


def test_trajectory_respects_joint_speed_limits(world, arm):
    ws = world.workspace
    arm.move(ws.slots[-1].pose.above(ws.approach))
    traj = arm.plan.traj
    peak = np.zeros(6)
    for t in np.linspace(0, traj.duration, 400):
        _, vel, acc = traj.at_time(t)
        peak = np.maximum(peak, np.abs(vel))
        assert np.all(np.abs(acc) <= arm.max_acceleration + 1e-6)
    assert np.all(peak <= arm.max_velocity + 1e-6)
    assert np.all(arm.max_velocity <= K.MAX_VELOCITY)
    assert peak.max() > 0.5 * arm.max_velocity.max()  # it does go fast
    measured = []
    while arm.status().busy:
        arm.control()
        world.step()
        measured.append(np.abs(arm.measured()[1]))
    assert np.max(measured, axis=0).max() <= K.MAX_VELOCITY.max()


def test_stop_from_full_speed_comes_to_rest_within_limits(world, arm):
    ws = world.workspace
    arm.move(ws.slots[-1].pose.above(ws.approach))
    traj = arm.plan.traj
    t_peak = traj.duration / 2
    while world.t < t_peak:
        arm.control()
        world.step()
    speed_before = np.abs(arm.dq).max()
    assert speed_before > 0.5 * arm.max_velocity.max()
    arm.stop()
    stop_traj = arm.plan.traj
    for t in np.linspace(0, stop_traj.duration, 200):
        _, vel, acc = stop_traj.at_time(t)
        assert np.all(np.abs(acc) <= arm.max_acceleration + 1e-6)
        assert np.all(np.abs(vel) <= arm.max_velocity + 1e-6)
    took = run_until_idle(arm)
    assert took < 2.0
    assert np.allclose(arm.dq, 0)
    assert np.abs(arm.measured()[1]).max() < 0.05
    assert arm.status().stopped
    # a new move can be issued at once
    arm.move(ws.home)
    assert arm.status().busy and arm.status().error is None


def test_grasp_holds_block_while_moving_and_releases_it(world, arm):
    ws = world.workspace
    slot = ws.slots[0]
    for pose in (slot.pose.above(ws.approach), slot.pose):
        arm.move(pose)
        run_until_idle(arm)
    arm.grasp()
    run_until_idle(arm)
    assert arm.status().holding and arm.holding == slot.block
    target = ws.handover["left"]
    arm.move(target.above(ws.approach))
    body = world.blocks[slot.block].body
    worst = 0.0
    while arm.status().busy:
        arm.control()
        world.step()
        tcp, _ = arm.tcp_pose()
        worst = max(worst, math.dist(tcp, world.position(body)))
    assert worst < 0.002
    arm.move(target)
    run_until_idle(arm)
    arm.release()
    run_until_idle(arm)
    assert not arm.status().holding
    assert world.at(slot.block, target)
