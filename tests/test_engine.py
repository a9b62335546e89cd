from __future__ import annotations

import pytest

import cellbrain
from cellbrain._experta import MATCH, Rule
from cellbrain.engine import Engine, RobotSnapshot
from cellbrain.facts import (
    Abort,
    Accept,
    Ask,
    Decline,
    Fetch,
    Grasped,
    Halt,
    Hover,
    Resume,
    Retarget,
    Robot,
    Tick,
)
from cellbrain.memory import TaskMemory
from cellbrain.observations import GraspedObject, HoverEvent, Observation
from cellbrain.rules import parse_rules


def kinds(decisions) -> list[tuple]:
    return [(type(d).__name__, *sorted((k, v) for k, v in d.as_dict().items())) for d in decisions]


def obs(flags, *hovers: str, seq: int = 1, **kw) -> Observation:
    stock = kw.pop("stock", dict(flags.inventory))
    events = tuple(HoverEvent(color=c, seq=seq + i) for i, c in enumerate(hovers))
    return Observation(stock=stock, hovers=events, user_side=kw.pop("user_side", "right"), **kw)


@pytest.fixture
def engine(flags):
    return Engine(cellbrain.make_policy("probability", flags=flags))


def test_request_when_idle_fetches_it(engine, flags):
    d = engine.tick(obs(flags, "white"), TaskMemory())
    assert [type(x) for x in d] == [Ask, Fetch]
    assert d[1]["color"] == "white" and d[1]["why"] == "requested"


def test_first_stripe_is_not_anticipated_by_probability(engine, flags):
    assert engine.tick(obs(flags), TaskMemory()) == []


def test_anticipates_after_first_stripe(engine, flags):
    memory = TaskMemory(delivered=["red", "white"])
    (fetch,) = engine.tick(obs(flags), memory)
    assert isinstance(fetch, Fetch)
    assert (fetch["color"], fetch["why"]) == ("red", "anticipated by probability")


def test_oracle_anticipates_first_stripe(flags):
    engine = Engine(cellbrain.make_policy("oracle", flags=flags, target="Mali"))
    (fetch,) = engine.tick(obs(flags), TaskMemory())
    assert fetch["color"] == "green"


def test_rejected_and_out_of_stock_are_never_fetched(engine, flags):
    memory = TaskMemory(delivered=["green"], rejected=["red"])
    (fetch,) = engine.tick(obs(flags), memory)
    assert fetch["color"] == "white"
    (fetch,) = engine.tick(obs(flags, stock=dict(flags.inventory) | {"white": 0}), memory)
    assert fetch["color"] == "yellow"
    assert engine.tick(obs(flags, stock=dict.fromkeys(flags.inventory, 0)), memory) == []


def test_request_for_empty_colour_is_declined(engine, flags):
    memory = TaskMemory(requests=["white"])
    (decline,) = engine.tick(obs(flags, stock=dict(flags.inventory) | {"white": 0}), memory)
    assert isinstance(decline, Decline) and decline["color"] == "white"


@pytest.mark.parametrize("state", ["picking_up", "moving_closer", "putting_down"])
def test_violet_aborts_every_moving_state(engine, flags, state):
    robot = RobotSnapshot(state=state, fetching="white", side="right")
    (abort,) = engine.tick(obs(flags, "violet"), TaskMemory(delivered=["green"]), robot)
    assert isinstance(abort, Abort)
    assert (abort["reason"], abort["color"]) == ("wrong_guess", "white")


def test_violet_while_idle_does_nothing(engine, flags):
    assert engine.tick(obs(flags, "violet"), TaskMemory()) == []


def test_request_for_another_colour_while_busy(engine, flags):
    robot = RobotSnapshot(state="moving_closer", fetching="red", side="right")
    d = engine.tick(obs(flags, "white"), TaskMemory(delivered=["green"]), robot)
    assert kinds(d) == [
        ("Abort", ("color", "red"), ("reason", "operator_requested")),
        ("Ask", ("color", "white")),
    ]
    robot = RobotSnapshot(state="moving_closer", fetching="white", side="right")
    assert engine.tick(obs(flags, "white", seq=9), TaskMemory(delivered=["green"]), robot) == []


def test_side_switch_only_while_moving_closer(engine, flags):
    memory = TaskMemory(delivered=["green"])
    closer = RobotSnapshot(state="moving_closer", fetching="white", side="right")
    assert engine.tick(obs(flags, user_side="right"), memory, closer) == []
    (retarget,) = engine.tick(obs(flags, user_side="left"), memory, closer)
    assert isinstance(retarget, Retarget) and retarget["side"] == "left"
    picking = RobotSnapshot(state="picking_up", fetching="white")
    assert engine.tick(obs(flags, user_side="left"), memory, picking) == []


def test_protective_stop_and_resume(engine, flags):
    memory = TaskMemory(delivered=["green"])
    moving = RobotSnapshot(state="moving_closer", fetching="white", side="right")
    (halt,) = engine.tick(
        obs(flags, safety_clear=False, safety_reason="operator within 0.5 m"), memory, moving
    )
    assert isinstance(halt, Halt) and halt["reason"] == "operator within 0.5 m"
    stopped = RobotSnapshot(state="protective_stop")
    assert engine.tick(obs(flags, safety_clear=False), memory, stopped) == []
    (resume,) = engine.tick(obs(flags), memory, stopped)
    assert isinstance(resume, Resume)


def test_block_in_operators_hand_starts_the_flag(engine, flags):
    d = engine.tick(obs(flags, in_hand="green"), TaskMemory())
    assert kinds(d) == [("Accept", ("color", "green"), ("why", "operator picked it up"))]
    assert engine.tick(obs(flags, in_hand="green"), TaskMemory(delivered=["green"]))[0]["color"] in (
        "red",
        "white",
    )


def test_stale_facts_are_retracted(flags):
    rs = parse_rules(
        "rules:\n  - {name: s, when: {grasped: screwdriver, min_confidence: 0.5}, then: {fetch: red}}\n"
    )
    engine = Engine(cellbrain.make_policy("rules", rules=rs, anticipate_first=True))
    grasping = obs(flags, grasped=GraspedObject(object="screwdriver", confidence=0.9))
    assert [d["color"] for d in engine.tick(grasping, TaskMemory())] == ["red"]
    assert any(isinstance(f, Grasped) for f in engine.working_memory())
    assert engine.tick(obs(flags), TaskMemory()) == []
    assert not any(isinstance(f, Grasped) for f in engine.working_memory())


def test_identical_events_do_not_merge(engine, flags):
    engine.tick(obs(flags, "red", "red"), TaskMemory())
    hovers = [f for f in engine.working_memory() if isinstance(f, Hover)]
    assert sorted(h["seq"] for h in hovers) == [1, 2]


def test_same_snapshot_same_decisions(engine, flags):
    memory = TaskMemory(delivered=["green"])
    first = engine.tick(obs(flags), memory)
    second = engine.tick(obs(flags), memory)
    assert kinds(first) == kinds(second) and first
    assert engine.skipped == 1


def test_hot_reload_keeps_working_memory(flags):
    a = parse_rules("rules:\n  - {name: a, when: {delivered: [red]}, then: {fetch: white}}\n")
    b = parse_rules("rules:\n  - {name: b, when: {delivered: [red]}, then: {fetch: yellow}}\n")
    engine = Engine(cellbrain.make_policy("rules", rules=a))
    memory = TaskMemory(delivered=["red"])
    assert engine.tick(obs(flags), memory)[0]["color"] == "white"
    before = sorted(repr(f) for f in engine.working_memory() if not isinstance(f, Tick))
    engine.reload(cellbrain.make_policy("rules", rules=b))
    after = sorted(repr(f) for f in engine.working_memory())
    assert before == after
    assert engine.tick(obs(flags), memory)[0]["color"] == "yellow"


def test_extra_rule_can_replace_a_builtin(flags):
    @Rule(Robot(state="idle"), Hover(color=MATCH.color), Tick())
    def note_request(engine, color):
        engine.declare(Accept(color=color, why="custom"))

    engine = Engine(cellbrain.make_policy("reactive"), extra_rules={"note_request": note_request})
    assert kinds(engine.tick(obs(flags, "red"), TaskMemory())) == [
        ("Accept", ("color", "red"), ("why", "custom"))
    ]
