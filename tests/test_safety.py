"""The separation monitor (ISO/TS 15066) and the cell's interlock around the rule engine."""

from __future__ import annotations

import pytest

import cellbrain
from cellbrain._experta import Rule
from cellbrain.cell import Cell, ManualClock
from cellbrain.engine import Engine
from cellbrain.facts import Fetch, Robot, Tick
from cellbrain.observations import Observation
from cellbrain.safety import SafetyParams, SeparationMonitor, allowed_speed, protective_separation
from cellbrain.statemachine import StateMachine
from cellbrain.testing import FakeArm
from cellbrain.workspace import Workspace

P = SafetyParams()


def test_protective_separation_matches_the_worked_example():
    # facts.md: v_h 1.6, T_r 0.1, T_s 0.3, v_r 1.0, stop 0.15 -> 0.89 m before C and Z
    params = SafetyParams(intrusion=0.0, uncertainty=0.0)
    assert protective_separation(params, 1.6, 1.0) == pytest.approx(0.89)
    assert protective_separation(P, 0.0, 0.0) == pytest.approx(0.15)


def test_a_still_hand_far_away_is_clear_and_sets_a_speed_limit():
    monitor = SeparationMonitor()
    status = monitor.update(0.0, (1.5, 0.0, 0.4), (0.3, 0.0, 0.4), (0.5, 0.0, 0.0))
    assert status.clear and not status.tripped
    assert status.separation == pytest.approx(1.2)
    assert status.speed_limit == pytest.approx(allowed_speed(P, status.separation, P.assumed_hand_speed))


def test_an_approaching_hand_trips_once_then_resumes_after_the_hold_time():
    monitor = SeparationMonitor()
    tool, v = (0.5, 0.0, 0.3), (0.5, 0.0, 0.0)
    assert monitor.update(0.0, (1.3, 0.0, 0.3), tool, v).clear
    tripped = monitor.update(0.1, (0.9, 0.0, 0.3), tool, v)  # the hand moved in at 4 m/s
    assert (tripped.clear, tripped.tripped, tripped.hand_speed) == (False, True, pytest.approx(4.0))
    assert tripped.reason == "hand 0.40 m from the tool, needs 3.53 m"
    held = [monitor.update(0.1 + 0.1 * k, (1.5, 0.0, 0.3), tool, None) for k in range(1, 10)]
    # the hand is back far away at once, but the monitor holds for resume_after = 0.5 s
    first_clear = next(k for k, s in enumerate(held, start=1) if s.clear)
    assert not any(s.tripped for s in held)
    assert first_clear * 0.1 == pytest.approx(0.6)  # one tick to see it still, then 0.5 s
    assert monitor.trips == 1


def test_an_unseen_hand_is_assumed_to_approach_after_the_timeout():
    monitor = SeparationMonitor()
    tool = (0.5, 0.0, 0.3)
    assert monitor.update(0.0, (1.5, 0.0, 0.3), tool, (0.0, 0.0, 0.0)).clear
    assert monitor.update(0.9, None, tool, (0.0, 0.0, 0.0)).clear  # within hand_timeout
    late = monitor.update(1.5, None, tool, (0.0, 0.0, 0.0))  # 0.5 s past it at 2 m/s: 1 m closer
    assert not late.clear and late.separation == pytest.approx(0.0)


def _cell(flags, extra_rules=()):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)

    class Hand:
        at: tuple[float, float, float] | None = (1.5, -0.45, 0.3)

        def observe(self, t: float) -> Observation:
            return Observation(t=t, stock=dict(flags.inventory), user_side="right", hand=self.at)

    hand = Hand()
    cell = Cell(
        engine=Engine(cellbrain.make_policy("oracle", flags=flags, target="Peru"), extra_rules=extra_rules),
        machine=StateMachine(arm, ws),
        perception=hand,
        clock=ManualClock(),
    )
    cell.setup()
    return cell, arm, hand


@Rule(Robot(state="protective_stop"), Tick())
def protective_stop(engine):
    engine.declare(Fetch(color="red", why="a rule that tries to end the stop"))


@pytest.mark.parametrize("extra", [(), {"protective_stop": protective_stop}])
def test_no_rule_can_remove_the_interlock(flags, extra):
    """Regression (item 6): a rule named protective_stop replaced the safety rule."""
    cell, arm, hand = _cell(flags, extra)
    for _ in range(5):
        cell.run(1, 0.1, step=[arm])
    assert cell.machine.state == "picking_up"
    hand.at = (arm.pose.x, arm.pose.y, arm.pose.z)  # the hand reaches into the arm
    record = cell.tick()
    assert record.safety.tripped and arm.stop_kinds[-1] == "controlled"
    assert cell.machine.state == "protective_stop"
    sent = len(arm.log)
    for _ in range(20):
        arm.advance(0.1)
        cell.clock.advance(0.1)  # type: ignore[attr-defined]
        cell.tick()
    assert cell.machine.state == "protective_stop"
    assert [c for c, _ in arm.log[sent:] if c != "stop"] == []
    hand.at = (1.5, -0.45, 0.3)
    for _ in range(10):
        arm.advance(0.1)
        cell.clock.advance(0.1)  # type: ignore[attr-defined]
        cell.tick()
    assert cell.machine.state == "picking_up"  # resumed where it was
    assert cell.monitor.trips == 1
