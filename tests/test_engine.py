from __future__ import annotations

import pytest

import cellbrain
from cellbrain._experta import MATCH, Field, P, Rule
from cellbrain.engine import Engine, RobotSnapshot
from cellbrain.facts import (
    Abort,
    Accept,
    Ask,
    Decision,
    Decline,
    Fetch,
    Grasped,
    Hover,
    Retarget,
    Robot,
    Safety,
    Tick,
)
from cellbrain.memory import TaskMemory
from cellbrain.observations import GraspedObject, HoverEvent, Observation
from cellbrain.orchestration import BUILTIN_RULES
from cellbrain.rules import parse_rules
from cellbrain.safety import SafetyStatus
from cellbrain.statemachine import StateMachine


def snap(state: str, fetching: str = "", side: str = "") -> RobotSnapshot:
    """The snapshot the default machine gives in ``state`` (its declared attributes)."""
    spec = StateMachine.states[state]
    return RobotSnapshot(
        state=state,
        fetching=fetching,
        side=side if spec.approaching else "",
        moving=spec.moving,
        abortable=spec.abortable and bool(fetching),
        takes_requests=spec.takes_requests,
        approaching=spec.approaching,
    )


def asked(*colors: str, **kw) -> TaskMemory:
    memory = TaskMemory(**kw)
    for c in colors:
        memory.apply(Ask(color=c))
    return memory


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
    memory = asked("white")
    (decline,) = engine.tick(obs(flags, stock=dict(flags.inventory) | {"white": 0}), memory)
    assert isinstance(decline, Decline) and decline["color"] == "white"


def test_an_unsure_stock_is_asked_for_not_guessed(engine, flags):
    """Perception unsure of the best guess's stock: the robot does not anticipate (it waits to be
    asked), nor declines a request on a count it does not trust; it fetches once sure again."""
    memory = TaskMemory(delivered=["green"])
    (fetch,) = engine.tick(obs(flags), memory)
    assert fetch["color"] == "red"
    assert engine.tick(obs(flags, uncertain=("red",)), TaskMemory(delivered=["green"])) == []
    memory = asked("white")
    unsure_empty = obs(flags, stock=dict(flags.inventory) | {"white": 0}, uncertain=("white",))
    assert engine.tick(unsure_empty, memory) == []  # no Decline on an unsure zero
    (fetch,) = engine.tick(obs(flags), memory)
    assert isinstance(fetch, Fetch) and fetch["color"] == "white"


@pytest.mark.parametrize("state", ["picking_up", "moving_closer", "putting_down"])
def test_violet_aborts_every_moving_state(engine, flags, state):
    robot = snap(state, fetching="white", side="right")
    (abort,) = engine.tick(obs(flags, "violet"), TaskMemory(delivered=["green"]), robot)
    assert isinstance(abort, Abort)
    assert (abort["reason"], abort["color"]) == ("wrong_guess", "white")


def test_violet_while_idle_does_nothing(engine, flags):
    assert engine.tick(obs(flags, "violet"), TaskMemory()) == []


def test_request_for_another_colour_while_busy(engine, flags):
    robot = snap("moving_closer", fetching="red", side="right")
    d = engine.tick(obs(flags, "white"), TaskMemory(delivered=["green"]), robot)
    assert kinds(d) == [
        ("Abort", ("color", "red"), ("reason", "operator_requested")),
        ("Ask", ("color", "white")),
    ]
    robot = snap("moving_closer", fetching="white", side="right")
    d = engine.tick(obs(flags, "white", seq=9), TaskMemory(delivered=["green"]), robot)
    assert kinds(d) == [("Ask", ("color", "white"))]  # the same colour: noted, nothing aborted


@pytest.mark.parametrize("state", sorted(StateMachine.states))
def test_a_hover_is_a_request_in_every_state(engine, flags, state):
    """Regression (item 2): a hover while returning a refused block matched no rule."""
    robot = snap(state, fetching="red" if StateMachine.states[state].moving else "")
    d = engine.tick(obs(flags, "white"), TaskMemory(delivered=["green"]), robot)
    assert ("Ask", ("color", "white")) in kinds(d)


def test_side_switch_only_while_moving_closer(engine, flags):
    memory = TaskMemory(delivered=["green"])
    closer = snap("moving_closer", fetching="white", side="right")
    assert engine.tick(obs(flags, user_side="right"), memory, closer) == []
    (retarget,) = engine.tick(obs(flags, user_side="left"), memory, closer)
    assert isinstance(retarget, Retarget) and retarget["side"] == "left"
    picking = snap("picking_up", fetching="white")
    assert engine.tick(obs(flags, user_side="left"), memory, picking) == []


def test_safety_is_not_a_rule(engine, flags):
    """Regression (item 6): protective_stop was a built-in rule that could be replaced by name."""
    assert not {"protective_stop", "resume_after_stop"} & set(BUILTIN_RULES)
    memory = TaskMemory(delivered=["green"])
    unsafe = SafetyStatus(clear=False, reason="hand 0.30 m from the tool, needs 0.60 m")
    assert engine.tick(obs(flags), memory, RobotSnapshot(), unsafe) == []  # no anticipation
    (safety,) = [f for f in engine.working_memory() if isinstance(f, Safety)]
    assert (safety["clear"], safety["reason"]) == (False, "hand 0.30 m from the tool, needs 0.60 m")
    (fetch,) = engine.tick(obs(flags), memory, RobotSnapshot())
    assert fetch["why"] == "anticipated by probability"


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


def test_an_unsure_grasp_matches_no_rule_that_names_the_object(flags):
    rs = parse_rules("rules:\n  - {name: s, when: {grasped: screwdriver}, then: {fetch: red}}\n")
    engine = Engine(cellbrain.make_policy("rules", rules=rs, anticipate_first=True))
    unsure = obs(flags, grasped=GraspedObject(object="screwdriver", confidence=0.9, unsure=True))
    assert engine.tick(unsure, TaskMemory()) == []
    [fact] = [f for f in engine.working_memory() if isinstance(f, Grasped)]
    assert (fact["object"], fact["unsure"]) == ("screwdriver", True)  # the fact says so; no rule fires
    sure = obs(flags, grasped=GraspedObject(object="screwdriver", confidence=0.9))
    assert [d["color"] for d in engine.tick(sure, TaskMemory())] == ["red"]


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
    d = kinds(engine.tick(obs(flags, "red"), TaskMemory()))
    assert ("Accept", ("color", "red"), ("why", "custom")) in d
    assert not any(k[0] == "Ask" for k in d)


def test_a_rule_reading_tick_time_fires_on_unchanged_observations(flags):
    """Regression (item 1): the skip cache hid every tick whose facts had not changed."""
    fired: list[float] = []

    @Rule(Tick(t=MATCH.t & P(lambda t: t >= 5.0)))
    def late(engine, t):
        fired.append(t)

    engine = Engine(cellbrain.make_policy("reactive"), extra_rules=[late])
    memory = TaskMemory()
    for i in range(11):
        engine.tick(obs(flags).model_copy(update={"t": float(i)}), memory)
    assert fired == [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    assert engine.time_rules == ["late"] and not engine.skips and engine.skipped == 0


def test_skipping_unchanged_ticks_gives_the_same_decisions(flags):
    """With no rule reading Tick values, a skipped tick returns what running would have."""
    memory = TaskMemory(delivered=["green"])
    runs = []
    for skip in (True, False):
        engine = Engine(cellbrain.make_policy("probability", flags=flags), skip_unchanged=skip)
        runs.append([kinds(engine.tick(obs(flags), memory)) for _ in range(5)])
        assert engine.skipped == (4 if skip else 0)
    assert runs[0] == runs[1]


class Beep(Decision):
    """A user's own decision."""

    times = Field(int, mandatory=True)


class LoudFetch(Fetch):
    """A subclass of a built-in decision."""


def test_user_decisions_reach_the_machine(flags):
    """Regression (item 5): new decision kinds were dropped; a Fetch subclass raised KeyError."""

    @Rule(Hover(color="red"), Tick())
    def beep(engine):
        engine.declare(Beep(times=2), LoudFetch(color="red", why="loud"))

    engine = Engine(cellbrain.make_policy("reactive"), extra_rules=[beep])
    d = engine.tick(obs(flags, "red"), TaskMemory(), snap("picking_up", fetching="white"))
    assert [type(x).__name__ for x in d] == ["Abort", "Ask", "LoudFetch", "Beep"]


def test_a_derived_fact_that_is_no_decision_is_reported(flags, caplog):
    from cellbrain._experta import Fact

    class Note(Fact):
        pass

    @Rule(Hover(color="red"), Tick())
    def note(engine):
        engine.declare(Note())

    engine = Engine(cellbrain.make_policy("reactive"), extra_rules=[note])
    engine.tick(obs(flags, "red"), TaskMemory())
    assert "derived fact retracted after the tick" in caplog.text and "fact='Note'" in caplog.text


def test_the_waited_key_costs_nothing_unless_a_rule_reads_it(flags):
    from cellbrain.memory import RequestRecord, TaskMemory
    from cellbrain.rules import parse_rules

    memory = TaskMemory(history=[RequestRecord("red", 0.0)], t=12.0)
    obs = Observation(t=12.0, stock=dict(flags.inventory))
    plain = Engine(cellbrain.make_policy("reactive"))
    plain.setup()
    assert not [f for f in plain.snapshot_facts(obs, memory, RobotSnapshot()) if type(f).__name__ == "Value"]
    text = "rules:\n  - {name: late, when: {waited: {min: 30}}, then: {decline: too late}}\n"
    reading = Engine(
        cellbrain.make_policy("rules", flags=flags, rules=parse_rules(text, "r.yaml", flags=flags))
    )
    reading.setup()
    values = [
        dict(f) for f in reading.snapshot_facts(obs, memory, RobotSnapshot()) if type(f).__name__ == "Value"
    ]
    assert values == [{"name": "waited", "value": 12.0}]


@pytest.mark.parametrize("backend", ["clips", "experta"])
def test_a_waiting_bayes_policy_prepares_where_the_next_block_is_likely(flags, backend):
    from cellbrain.facts import Prepare
    from cellbrain.policies.costs import Costs

    costs = Costs((3.0, 3.7), (4.2, 8.0), (2.8, 1.7))
    engine = Engine(cellbrain.make_policy("bayes", flags=flags, costs=costs), backend=backend)
    # first stripe: green 5/14, dark_blue 4/14, red 3/14, ... -> waiting beats any guess
    (prep,) = engine.tick(obs(flags), TaskMemory())
    assert isinstance(prep, Prepare)
    assert prep["color"] == "green" and prep["why"] == "standby by bayes"
    assert dict(zip(prep["colors"], prep["weights"], strict=True)) == {
        "dark_blue": 0.2857,
        "green": 0.3571,
        "light_blue": 0.0714,
        "orange": 0.0714,
        "red": 0.2143,
    }
    # asked for something, or fetching, or the hand unsure: nowhere to prepare for
    assert [type(d) for d in engine.tick(obs(flags, "white"), TaskMemory())] == [Ask, Fetch]
    assert engine.tick(obs(flags), TaskMemory(), snap("picking_up", fetching="red")) == []
    unsure = SafetyStatus(clear=False, reason="hand unseen")
    assert engine.tick(obs(flags), TaskMemory(), safety=unsure) == []
    assert cellbrain.make_policy("bayes", flags=flags, costs=costs, prepare=False).standby() == {}


@pytest.mark.parametrize("backend", ["experta", "clips"])
def test_a_network_just_reset_is_not_reset_again_and_still_starts_empty(flags, backend, monkeypatch):
    from cellbrain.clips_network import ClipsNetwork
    from cellbrain.networks import ExpertaNetwork

    network = {"experta": ExpertaNetwork, "clips": ClipsNetwork}[backend]
    resets: list[object] = []
    reset = network.reset
    monkeypatch.setattr(network, "reset", lambda self: (resets.append(self), reset(self))[1])
    engine = Engine(cellbrain.make_policy("probability", flags=flags), backend=backend)
    first = kinds(engine.tick(obs(flags, "red"), TaskMemory()))
    assert len(resets) == 1
    engine.restart()  # a new episode: the simulation then sets its cell up, as a user's does
    engine.setup()
    assert len(resets) == 2  # the cell's setup found the network as restart left it
    assert not [f for f in engine.working_memory() if isinstance(f, Hover)]
    assert kinds(engine.tick(obs(flags, "red"), TaskMemory())) == first
    engine.setup()  # after a tick, a setup resets the network and declares the engine's facts again
    assert len(resets) == 3
    assert [f["color"] for f in engine.working_memory() if isinstance(f, Hover)] == ["red"]


class Typo:
    """Proposes a colour no stock has ("dark-blue" for "dark_blue"), then a real one."""

    name = "typo"
    anticipates_first = True

    def __init__(self) -> None:
        self.calls = 0

    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
        self.calls += 1
        return [cellbrain.Candidate("dark-blue", 0.9), cellbrain.Candidate("red", 0.1 * self.calls)]


@pytest.mark.parametrize("backend", ["experta", "clips"])
def test_a_policy_colour_the_stock_does_not_have_is_ignored_and_said_once(flags, caplog, backend):
    """The policy looked like reactive (nothing anticipated), and nothing said why."""
    engine = Engine(Typo(), backend=backend)
    first = engine.tick(obs(flags), TaskMemory())
    engine.tick(obs(flags), TaskMemory(delivered=["red"]))  # the situation changed: asked again
    assert [(type(d).__name__, d["color"]) for d in first] == [("Fetch", "red")]
    warned = [r.getMessage() for r in caplog.records if "stock does not have" in r.getMessage()]
    assert warned == [
        "policy proposed a colour the stock does not have (ignored) color='dark-blue' policy='typo' "
        "stock='dark_blue, green, light_blue, orange, red, white, yellow'"
    ]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("abc", ", found 'abc' (a str)"),
        ([1], ": 'extra_0' is 1 (an int)"),
        ({"mine": "not a rule"}, ": 'mine' is 'not a rule' (a str)"),
    ],
)
def test_extra_rules_that_are_not_rules_are_refused_when_the_engine_is_made(extra, message):
    """Regression: they were taken, and never ran (a user's rules silently did nothing)."""
    with pytest.raises(TypeError) as err:
        Engine(None, extra_rules=extra)
    assert str(err.value) == (
        "extra_rules must be Experta rules (cellbrain.experta.Rule), in a list or by name" + message
    )
