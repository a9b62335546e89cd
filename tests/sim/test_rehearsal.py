"""The rehearsal driver, ticked here with fixed wall periods (no wall clock in these tests)."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import pytest

from cellbrain.errors import CellRuntimeError
from cellbrain.faults import parse_faults
from cellbrain.flags import load_flags
from cellbrain.reload import Definition
from cellbrain.rules import parse_rules
from cellbrain.sim import SimConfig
from cellbrain.sim.rehearsal import Rehearsal


@pytest.fixture
def rehearsal(flags, rules):
    made: list[Rehearsal] = []

    def make(**config) -> Rehearsal:
        cfg = SimConfig(flags=flags, rules=rules, physics="kinematic", **config)
        r = Rehearsal(cfg, seed=3, target="Peru", budget=1.0, timeout=0.5)
        r.setup()
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def fetches(r: Rehearsal, ticks: int) -> list[str]:
    """Colours of the fetches started in ``ticks`` ticks of 0.1 s."""
    out: list[str] = []
    for _ in range(ticks):
        before = len(r.cell.machine.transitions)
        r.tick(0.1)
        for tr in r.cell.machine.transitions[before:]:
            if tr.target == "picking_up" and r.cell.machine.fetching is not None:
                out.append(r.cell.machine.fetching.color)
    return out


def test_flags_follow_one_another_and_are_counted(rehearsal):
    r = rehearsal()
    for _ in range(1500):
        r.tick(0.1)
        if r.flags_completed == 2:
            break
    assert r.flags_completed == 2
    assert r.fault() is None
    assert r.report()["perception_stale_ticks"] == 0


def test_the_world_advances_by_the_wall_time_of_each_tick(rehearsal):
    r = rehearsal()
    t0 = r.sim.world.t
    r.tick(0.25)  # a late tick: the world moved on meanwhile
    r.tick(0.1)
    assert r.sim.world.t - t0 == pytest.approx(0.35)
    r.tick(30.0)  # a stalled loop does not leap more than MAX_STEP
    assert r.sim.world.t - t0 == pytest.approx(1.35)


def test_a_reload_changes_the_next_guess_and_keeps_the_cell(rehearsal, flags):
    r = rehearsal()
    baseline = fetches(r, 200)
    assert baseline[:2] == ["red", "dark_blue"]  # Peru: the packaged rules guess dark_blue after red
    r2 = rehearsal()
    machine = r2.cell.machine
    new = parse_rules(
        "rules:\n- name: after red, green\n  when: {delivered: [red]}\n  then: {fetch: green}\n",
        "new.yaml",
        flags=flags,
    )
    r2.tick(0.1)
    r2.swap(Definition(flags, new))
    assert r2.cell.machine is machine  # same machine class: the machine is kept as it is
    assert fetches(r2, 200)[:2] == ["red", "green"]


def test_an_inventory_change_is_refused(rehearsal, flags, write):
    r = rehearsal()
    original = Path(flags.source).read_text(encoding="utf-8")
    text = original.replace("red: 2", "red: 3", 1)
    assert text != original
    changed = load_flags(write("flags.yaml", text))
    with pytest.raises(CellRuntimeError, match=r"flags.yaml: the inventory changed \(.*red 2.*-> .*red 3"):
        r.swap(Definition(changed, None))
    assert r.sim.config.flags is flags


def test_a_hung_perception_makes_the_hand_unknown_and_the_arm_is_held(rehearsal):
    r = rehearsal(faults=parse_faults("hang:perception@5"), operator=None)
    r.watchdog.budget = 0.01
    held = []
    for _ in range(150):
        r.tick(0.1)
        if r.sim.world.t > 5.5:
            held.append(r.sim.arm.status().tool_speed)
    assert r.report()["perception_stale_ticks"] >= 90
    assert r.fault() is None  # not a fault: the monitor holds the arm while the hand is unknown
    assert max(held[-60:]) < 0.05  # unseen for seconds: the arm is at rest
    hung = _perception_calls()
    assert hung  # the call that never returned
    r.close()  # gives it up: the injected hang is released and its thread ends
    assert len(_perception_calls()) == len(hung) - 1


def _perception_calls() -> list[threading.Thread]:
    """The watchdogs' perception threads still running."""
    return [t for t in threading.enumerate() if t.name == "cellbrain-perception" and t.is_alive()]


def test_swap_builds_the_policy_before_changing_anything(rehearsal, flags):
    r = rehearsal()
    policy = r.cell.engine.policy
    r.sim.config = dataclasses.replace(r.sim.config, policy="rules")
    with pytest.raises(
        CellRuntimeError, match="policy 'rules' cannot be built: the rules policy needs rules="
    ):
        r.swap(Definition(flags, None))
    assert r.cell.engine.policy is policy


def test_a_simulation_takes_new_rules_into_the_episode_under_way_and_the_next(flags, rules):
    from cellbrain.sim import Simulation

    new = parse_rules(
        "rules:\n- name: after red, green\n  when: {delivered: [red]}\n  then: {fetch: green}\n",
        "new.yaml",
        flags=flags,
    )
    with Simulation(SimConfig(flags=flags, rules=rules, physics="kinematic")) as sim:
        ep = sim.start(0, 3, "Peru")
        sim.swap(Definition(flags, new))
        assert sim.config.rules is new
        guesses = []
        while ep.finished_at is None and sim.world.t < 120:
            before = len(ep.cell.machine.transitions)
            sim.step(ep)
            for tr in ep.cell.machine.transitions[before:]:
                if tr.target == "picking_up" and ep.cell.machine.fetching is not None:
                    guesses.append(ep.cell.machine.fetching.color)
        assert guesses[:2] == ["red", "green"]
        nxt = sim.start(1, 3, "Peru")
        assert nxt.cell.engine.policy.rules is new  # the next episode builds its policy from them


def test_a_perception_that_hangs_holding_the_simulator_faults_the_cell(rehearsal):
    import threading

    from cellbrain.watchdog import LockedPerception

    r = rehearsal()
    r.watchdog.budget, r.watchdog.timeout = 0.01, 0.05
    released = threading.Event()

    class Stuck:
        def observe(self, t):
            released.wait()  # a camera driver that never answers, inside the simulator's lock

    r.tick(0.1)
    r.watchdog.source = LockedPerception(Stuck(), r.lock)
    r.tick(0.1)
    assert r.fault() is not None
    assert r.fault().startswith(
        "fault at t=0.1 s: perception: PerceptionStuckError: perception has kept the simulator for "
        "over 0.06 s without returning; the cell cannot go on safely"
    )
    released.set()


def test_the_world_keeps_the_walls_pace_at_a_rate_that_does_not_divide_the_physics_rate(rehearsal):
    r = rehearsal()
    t0 = r.sim.world.t
    for _ in range(50):
        r.tick(0.01)  # 100 Hz: 2.4 physics steps a tick
    assert r.sim.world.t - t0 == pytest.approx(0.5, abs=1 / 240)


class FarHand:
    """A perception that reports the hand 2 m away whatever it does: the monitor is misled."""

    def __init__(self, world, operator, oracle, rng):
        self.oracle = oracle

    def observe(self, t):
        return self.oracle.observe(t).model_copy(update={"hand": (2.0, 0.0, 0.3), "hand_t": t})


def test_the_rehearsal_reports_the_separation_judged_against_the_true_hand(rehearsal):
    """`run --arm sim` said nothing of the separation that simulate judges: a rehearsal with a
    perception that misplaces the hand looked as clean as one that sees it."""
    from cellbrain.plugins import Plugin
    from cellbrain.sim import profile

    honest = rehearsal(operator=profile("intruder"))
    misled = rehearsal(
        operator=profile("intruder"),
        perception="far",
        plugins=[Plugin("far", "<test>", perception={"far": FarHand})],
    )
    for _ in range(300):
        honest.tick(0.1)
        misled.tick(0.1)
    clean, judged = honest.report(), misled.report()
    assert clean["separation_violations"] == 0 and clean["min_separation_margin_m"] > 0
    assert judged["separation_violations"] > 0 and judged["min_separation_margin_m"] < 0
