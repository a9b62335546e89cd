"""Registered conditions: one registration adds a YAML ``when:`` key everywhere."""

from __future__ import annotations

import jsonschema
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
