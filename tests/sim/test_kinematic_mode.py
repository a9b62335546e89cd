"""--physics kinematic: the arm follows its trajectories exactly; the same decisions and metrics."""

from __future__ import annotations

import math

import pytest

from cellbrain.errors import UnknownNameError
from cellbrain.sim import SimConfig, Simulation
from cellbrain.sim.episode import STEPS

KINEMATIC = pytest.mark.parametrize("world", ["kinematic"], indirect=True)


def tick_until_idle(arm, limit=15.0):
    w = arm.world
    t0 = w.t
    while arm.status().busy and w.t - t0 < limit:
        w.advance(STEPS)
        arm.control()
    return w.t - t0


def _pick(world, arm, slot):
    ws = world.workspace
    for pose in (slot.pose.above(ws.approach), slot.pose):
        arm.move(pose)
        tick_until_idle(arm)
    arm.grasp()
    tick_until_idle(arm)
    arm.move(slot.pose.above(ws.approach))
    tick_until_idle(arm)


@KINEMATIC
def test_the_arm_is_exactly_where_its_trajectory_says(world, arm):
    target = world.workspace.handover["right"].above(0.1)
    arm.move(target)
    world.advance(STEPS * 5)
    arm.control()
    planned = arm.plan.traj.at_time(world.t - arm.plan.t0)[0]
    measured, velocity = arm.measured()
    assert max(abs(a - b) for a, b in zip(measured, planned, strict=True)) < 1e-9
    assert max(abs(v) for v in velocity) > 0.05  # the joint velocities are set too
    tick_until_idle(arm)
    tcp, _ = arm.tcp_pose()
    assert math.dist(tcp, (target.x, target.y, target.z)) < 1e-3


@KINEMATIC
def test_a_grasped_block_moves_with_the_tool_and_lands_on_the_mat(world, arm):
    ws = world.workspace
    slot = ws.slots[0]
    _pick(world, arm, slot)
    body = world.blocks[slot.block].body
    assert arm.holding == slot.block and world.position(body)[2] > slot.pose.z + 0.05
    target = ws.handover["left"]
    arm.move(target.above(0.05))
    worst = 0.0
    while arm.status().busy:
        world.advance(STEPS)
        arm.control()
        tcp, _ = arm.tcp_pose()
        worst = max(worst, math.dist(tcp, world.position(body)))
    assert worst < 0.002
    arm.release()  # 5 cm above the mat: it comes straight down onto it
    tick_until_idle(arm)
    x, y, z = world.position(body)
    assert z == pytest.approx(world.layout.block_size / 2)
    assert world.handover_side((x, y, z)) == "left" and not arm.status().holding


@KINEMATIC
def test_a_released_block_rests_on_a_block_below_or_falls_off_the_table(world, arm):
    ws = world.workspace
    below, moved = ws.slots[0], ws.slots[1]
    size = world.layout.block_size
    _pick(world, arm, moved)
    arm.move(below.pose.above(size + 0.03))
    tick_until_idle(arm)
    arm.release()
    body = world.blocks[moved.block].body
    assert world.position(body)[2] == pytest.approx(below.pose.z + size)
    (cx, cy), (sx, _) = world.layout.table_center, world.layout.table_size
    world.move_body(body, (cx + sx, cy, 0.3))
    assert world.support_height(body, cx + sx, cy, 0.3) == -1.0


@KINEMATIC
def test_nothing_falls_by_itself(world):
    body = next(iter(world.blocks.values())).body
    world.move_body(body, (0.5, 0.0, 0.4))
    world.advance(STEPS * 10)
    assert world.position(body) == (0.5, 0.0, 0.4)


def test_an_unknown_physics_mode_is_refused(flags):
    with pytest.raises(UnknownNameError) as err:
        Simulation(SimConfig(flags=flags, physics="kinetic"))
    assert (
        str(err.value)
        == "unknown physics mode 'kinetic'; did you mean 'kinematic'? (valid: kinematic, physics)"
    )


@pytest.mark.parametrize("seed", [3, 11])
def test_kinematic_episodes_decide_as_physics_ones(flags, rules, seed):
    out = {}
    for mode in ("physics", "kinematic"):
        with Simulation(SimConfig(flags=flags, rules=rules, policy="probability", physics=mode)) as sim:
            out[mode] = sim.run_episode(0, seed)
    phys, kin = out["physics"], out["kinematic"]
    for key in ("completed", "flag", "built", "explicit_requests", "wrong_fetches", "aborts", "lost_blocks"):
        assert kin[key] == phys[key], key
    assert kin["makespan_s"] == pytest.approx(phys["makespan_s"], rel=0.05)


@pytest.mark.parametrize("policy", ["rules", "probability"])
def test_an_episode_does_not_depend_on_what_ran_before_it(flags, rules, policy):
    """Sweep workers reuse simulations (Rete network, IK answers): results must not carry over."""
    config = SimConfig(flags=flags, rules=rules, policy=policy, physics="kinematic")
    with Simulation(config) as sim:
        for seed in (8, 9, 10):
            sim.run_episode(0, seed)
        after_others = sim.run_episode(0, 5)
    with Simulation(config) as sim:
        alone = sim.run_episode(0, 5)
    assert after_others == alone
