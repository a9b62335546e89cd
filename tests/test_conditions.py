"""Registered conditions: one registration adds a YAML ``when:`` key everywhere."""

from __future__ import annotations

import jsonschema
import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

import cellbrain
from cellbrain.conditions import CONDITIONS, Range
from cellbrain.engine import Engine
from cellbrain.errors import ConfigError
from cellbrain.facts import Value
from cellbrain.memory import TaskMemory
from cellbrain.observations import Observation
from cellbrain.rules import parse_rules
from cellbrain.schema import rules_schema


@pytest.fixture
def fatigue():
    cond = cellbrain.Condition(
        "fatigue", lambda obs, memory: obs.extras.get("fatigue"), float, "tiredness 0..1"
    )
    cellbrain.register_condition(cond, source="test")
    yield cond
    CONDITIONS.unregister("fatigue")


RULES = """\
rules:
  - name: tired-gets-white
    when: {delivered: [red], fatigue: {min: 0.7}}
    then: {fetch: white}
  - name: fresh-gets-yellow
    when: {delivered: [red], fatigue: {max: 0.3}}
    then: {fetch: yellow}
"""


def obs(flags, fatigue=None) -> Observation:
    extras = {} if fatigue is None else {"fatigue": fatigue}
    return Observation(stock=dict(flags.inventory), user_side="right", extras=extras)


def test_a_registered_float_condition_is_parsed_and_matched(flags, fatigue):
    rules = parse_rules(RULES, "r.yaml", flags=flags)
    assert rules.rules[0].when.extra == (("fatigue", Range(0.7, None)),)
    engine = Engine(cellbrain.make_policy("rules", flags=flags, rules=rules))
    memory = TaskMemory(delivered=["red"])
    assert [d["color"] for d in engine.tick(obs(flags, 0.9), memory)] == ["white"]
    assert [d["color"] for d in engine.tick(obs(flags, 0.1), memory)] == ["yellow"]
    assert engine.tick(obs(flags, 0.5), memory) == []
    assert engine.tick(obs(flags), memory) == []  # unknown value: no rule matches
    assert any(isinstance(f, Value) for f in engine.working_memory()) is False


@pytest.mark.parametrize("backend", ["clips", "experta"])
def test_a_nan_value_is_unknown_on_both_backends(flags, fatigue, backend):
    """Regression: NaN matched {min: 0.7} on the clips backend (CLIPS compares it as larger than
    anything) but no rule on experta's; a float condition's NaN is now unknown on both."""
    rules = parse_rules(RULES, "r.yaml", flags=flags)
    engine = Engine(cellbrain.make_policy("rules", flags=flags, rules=rules), backend=backend)
    memory = TaskMemory(delivered=["red"])
    assert engine.tick(obs(flags, float("nan")), memory) == []
    assert [d["color"] for d in engine.tick(obs(flags, float("inf")), memory)] == ["white"]


@pytest.mark.parametrize(
    ("kind", "value", "expected"),
    [
        (float, 1, 1.0),
        (float, np.float32(0.5), 0.5),
        (int, np.int64(3), 3),
        (bool, np.bool_(True), True),
        (str, "left", "left"),
        (float, float("nan"), None),
        (int, None, None),
    ],
)
def test_a_value_of_the_conditions_type_is_taken_converted(kind, value, expected):
    cond = cellbrain.Condition("thing", lambda obs, memory: value, kind)
    got = cond.accept(value)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize(
    ("kind", "value", "found"),
    [(float, "0.5", "'0.5' (a str)"), (float, True, "True (a bool)"), (int, 2.5, "2.5 (a float)"),
     (bool, 1, "1 (an int)"), (str, ["left"], "['left'] (a list)")],
)  # fmt: skip
def test_a_value_of_another_type_names_the_condition_and_its_function(kind, value, found):
    """Regression: a float condition returning a str, a list or a bool matched nothing, silently."""

    def thing(obs, memory):
        return value

    cond = cellbrain.Condition("thing", thing, kind)
    with pytest.raises(TypeError) as info:
        cond.accept(value)
    where = f"{__file__}:{thing.__code__.co_firstlineno}"
    assert str(info.value) == (
        f"condition 'thing' ({where}): value() must return a {kind.__name__} or None, found {found}"
    )


def test_a_table_policy_gets_the_value_as_context(flags, fatigue):
    seen = []

    class Spy:
        name = "spy"
        anticipates_first = True

        def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
            seen.append(context.get("fatigue"))
            return [cellbrain.Candidate("red", 1.0)]

    engine = Engine(Spy())
    for value in (0.2, 0.2, 0.4):
        engine.tick(obs(flags, value), TaskMemory())
    assert seen == [0.2, 0.4]  # re-derived only when the situation changed


@pytest.mark.parametrize(
    ("when", "message"),
    [
        (
            "{fatigue: high}",
            "r.yaml:3:21: expected 'fatigue' as a number or {min: a, max: b}, found the string 'high'",
        ),
        ("{fatigue: {min: 0.9, max: 0.1}}", "r.yaml:3:21: 'fatigue' has min 0.9 above max 0.1"),
        ("{fatigue: {}}", "r.yaml:3:21: expected 'fatigue' as {min: a, max: b} with at least one bound"),
        ("{fatige: 0.5}", "r.yaml:3:12: unknown key 'fatige' in 'when' of rule 'x'; did you mean 'fatigue'?"),
    ],
)
def test_bad_values_are_reported_with_their_position(flags, fatigue, when, message):
    text = f"rules:\n  - name: x\n    when: {when}\n    then: {{fetch: red}}\n"
    with pytest.raises(ConfigError) as err:
        parse_rules(text, "r.yaml", flags=flags)
    assert str(err.value) == message


def test_the_schema_describes_registered_conditions(flags, fatigue):
    schema = rules_schema()
    jsonschema.validate(yaml.safe_load(RULES), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(yaml.safe_load(RULES.replace("{min: 0.7}", "high")), schema)


def test_rules_with_conditions_round_trip_to_yaml(flags, fatigue):
    rules = parse_rules(RULES, "r.yaml", flags=flags)
    assert parse_rules(rules.to_yaml(), "again.yaml", flags=flags) == rules


@given(st.floats(allow_nan=False, allow_infinity=False), st.floats(allow_nan=False, allow_infinity=False))
def test_a_range_holds_exactly_the_values_between_its_bounds(a, b):
    lo, hi = min(a, b), max(a, b)
    r = Range(lo, hi)
    assert lo in r and hi in r
    assert (lo - 1 in r) == (lo - 1 >= lo) and True not in r


def test_condition_definitions_are_checked():
    with pytest.raises(TypeError, match="type must be one of str, bool, int, float"):
        cellbrain.Condition("bad", lambda o, m: 1, list)
    with pytest.raises(ValueError, match="snake_case identifier"):
        cellbrain.Condition("Bad Name", lambda o, m: 1, int)
    with pytest.raises(ValueError, match=r"^a condition name must be a snake_case identifier, found 3$"):
        cellbrain.Condition(3, lambda o, m: 1, int)  # type: ignore[arg-type]  # was AttributeError
