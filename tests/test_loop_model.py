"""Model-based tests of the decision loop: Engine + StateMachine + SeparationMonitor over the
fake arm, driven by random operator actions, with invariants checked after every step."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    rule,
    run_state_machine_as_test,
)

import cellbrain
from cellbrain.arm import Pose
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.cell import Cell, ManualClock
from cellbrain.engine import Engine
from cellbrain.facts import Ask
from cellbrain.observations import HoverEvent, Observation
from cellbrain.statemachine import Aborted, Delivered, Started, StateMachine
from cellbrain.testing import FakeArm
from cellbrain.workspace import Workspace

FLAGS = cellbrain.load_flags(default_flags_path())
RULES = cellbrain.load_rules(default_rules_path(), flags=FLAGS)
COLORS = (*FLAGS.inventory, "violet")
DT = 0.1
REST = {"left": (1.5, 0.3, 0.3), "right": (1.5, -0.3, 0.3)}
FLAG_AREA = Pose(1.0, 0.0, 0.0)
ANSWER_WITHIN = 60.0  # s of unheld time: a request is served, declined or superseded by then
STATE_WITHIN = 60.0  # s of unheld time in one non-idle state


class ModelPerception:
    """Perception over the fake arm's tiny world; the test decides what the operator does."""

    def __init__(self, arm: FakeArm, ws: Workspace) -> None:
        self.arm, self.ws = arm, ws
        self.side = "right"
        self.hand: tuple[float, float, float] | None = REST["right"]
        self.hovers: list[str] = []
        self.dropout: str | None = None
        self.seq = 0

    def observe(self, t: float) -> Observation:
        stock: dict[str, int] = {}
        for s in self.ws.slots:
            home = self.arm.blocks[s.block].distance(s.pose) < 1e-6 and self.arm.holding != s.block
            stock[s.color] = stock.get(s.color, 0) + int(home)
        if self.dropout is not None:  # one frame where a colour is not detected
            stock[self.dropout] = 0
            self.dropout = None
        events = []
        for color in self.hovers:
            self.seq += 1
            events.append(HoverEvent(color=color, seq=self.seq))
        self.hovers = []
        return Observation(t=t, stock=stock, hovers=tuple(events), user_side=self.side, hand=self.hand)


class DecisionLoop(RuleBasedStateMachine):
    """Random operator actions against the real engine, machine and monitor."""

    @initialize(policy=st.sampled_from(["reactive", "probability", "rules", "oracle"]))
    def build(self, policy: str) -> None:
        self.ws = Workspace.grid(FLAGS)
        self.arm = FakeArm(self.ws)
        self.perception = ModelPerception(self.arm, self.ws)
        self.clock = ManualClock()
        self.cell = Cell(
            engine=Engine(cellbrain.make_policy(policy, flags=FLAGS, rules=RULES, target="Peru")),
            machine=StateMachine(self.arm, self.ws),
            perception=self.perception,
            clock=self.clock,
        )
        self.cell.setup()
        self.held_time = 0.0
        self.state_since = 0.0
        self.state_held = 0.0
        self.refused: set[str] = set()
        self.taken: set[str] = set()
        self.blocks = set(self.arm.blocks)

    # -- the operator -------------------------------------------------------------------

    @rule(color=st.sampled_from(COLORS))
    def hover(self, color: str) -> None:
        self.perception.hovers.append(color)
        self.step()

    @rule(side=st.sampled_from(["left", "right"]))
    def walk(self, side: str) -> None:
        self.perception.side = side
        self.perception.hand = REST[side]
        self.step()

    @rule()
    def take(self) -> None:
        """Take a delivered block off a handover table and put it on the flag."""
        for block, pose in self.arm.blocks.items():
            on_table = any(pose.distance(h) < 1e-6 for h in self.ws.handover.values())
            if on_table and self.arm.holding != block:
                self.arm.blocks[block] = FLAG_AREA
                self.taken.add(block)
                break
        self.step()

    @rule(color=st.sampled_from(list(FLAGS.inventory)))
    def dropout(self, color: str) -> None:
        self.perception.dropout = color
        self.step()

    @rule(ticks=st.integers(1, 12), lost=st.booleans())
    def reach_into_the_arm(self, ticks: int, lost: bool) -> None:
        """The hand goes to the tool (a safety trip), or perception loses it for a while."""
        for _ in range(ticks):
            p = self.arm.pose
            self.perception.hand = None if lost else (p.x + 0.1, p.y, p.z)
            self.step()
        self.perception.hand = REST[self.perception.side]
        self.step()

    @rule(ticks=st.integers(1, 60))
    def wait(self, ticks: int) -> None:
        for _ in range(ticks):
            self.step()

    # -- one tick and the invariants ------------------------------------------------------

    def step(self) -> None:
        memory = self.cell.memory
        rejected_before = set(memory.rejected)
        sent = len(self.arm.log)
        state = self.cell.machine.state
        hovered = {c for c in self.perception.hovers if c != "violet"}
        refused = "violet" in self.perception.hovers
        before = self.cell.machine.snapshot()
        record = self.cell.tick()
        asked_now = {d["color"] for d in record.decisions if isinstance(d, Ask)}
        assert hovered <= asked_now, f"hovers {hovered - asked_now} in {state} were not taken as requests"
        for event in record.events:
            if isinstance(event, Started):
                assert event.color not in rejected_before - asked_now, (
                    f"fetched {event.color} again although it was refused since the last stripe"
                )
            if isinstance(event, Aborted) and event.reason == "wrong_guess":
                self.refused.add(event.color)
            if isinstance(event, Delivered):
                self.refused.clear()
                waiting = [r for r in memory.history if r.color == event.color and not r.outcome]
                assert not waiting, f"{event.color} was delivered but its request {waiting} is not served"
        if refused and before.abortable and before.fetching:
            aborted = [e for e in record.events if isinstance(e, Aborted)]
            assert [e.color for e in aborted] == [before.fetching], (
                f"a refusal of {before.fetching} in {before.state} did not abort it: {record.events}"
            )
        if not record.safety.clear:
            moved = [c for c, _ in self.arm.log[sent:] if c in ("move", "grasp", "release")]
            assert not moved, f"the arm was commanded {moved} while the monitor said stop"
        held = not record.safety.clear or self.cell.machine.state == "protective_stop"
        if held:
            self.held_time += DT
            self.state_held += DT
        if self.cell.machine.state != state:
            self.state_since, self.state_held = self.clock.now(), 0.0
        self.arm.advance(DT)
        self.clock.advance(DT)

    @invariant()
    def requests_are_answered_in_time(self) -> None:
        if not hasattr(self, "cell"):
            return
        now = self.clock.now()
        for r in self.cell.memory.pending():
            assert now - r.t <= ANSWER_WITHIN + self.held_time, f"request {r} unanswered at t={now:.1f}"

    @invariant()
    def no_block_appears_or_disappears(self) -> None:
        if not hasattr(self, "cell"):
            return
        assert set(self.arm.blocks) == self.blocks
        ledger = self.cell.machine.ledger
        handovers = list(self.ws.handover.values())
        for s in self.ws.slots:
            pose = self.arm.blocks[s.block]
            held = self.arm.holding == s.block
            home = pose.distance(s.pose) < 1e-6 and not held
            # the machine learns of a grasp from the next arm status, so a held block may lag
            assert home == (s.block in ledger.present) or held, f"{s.block}: ledger and world disagree"
            known = (
                home
                or self.arm.holding == s.block
                or s.block in self.taken
                or any(pose.distance(h) < 1e-6 for h in handovers)
            )
            assert known, f"{s.block} was left at {pose}"

    @invariant()
    def the_arm_holds_a_block_only_for_a_fetch(self) -> None:
        if not hasattr(self, "cell"):
            return
        m = self.cell.machine
        if self.arm.holding is not None and not self.arm.status().busy:
            assert m.fetching is not None or m.holding is not None, f"{self.arm.holding} held by an idle arm"

    @invariant()
    def no_state_is_held_forever(self) -> None:
        if not hasattr(self, "cell"):
            return
        machine = self.cell.machine
        if machine.state in ("idle", "protective_stop"):
            return
        unheld = self.clock.now() - self.state_since - self.state_held
        assert unheld <= STATE_WITHIN, f"stuck in {machine.state} for {unheld:.1f} s"


def _settings(examples: int, steps: int) -> settings:
    return settings(
        max_examples=examples,
        stateful_step_count=steps,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow],
        derandomize=True,
    )


def test_decision_loop() -> None:
    run_state_machine_as_test(DecisionLoop, settings=_settings(25, 40))


@pytest.mark.slow
def test_decision_loop_long() -> None:
    run_state_machine_as_test(DecisionLoop, settings=_settings(300, 120))
