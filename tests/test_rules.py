from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cellbrain
from cellbrain.errors import ConfigError
from cellbrain.generate import render, rules_from_flags
from cellbrain.rules import RuleSpec, When, parse_rules


def problems(text: str, flags=None) -> list[str]:
    with pytest.raises(cellbrain.ConfigError) as info:
        parse_rules(text, "rules.yaml", flags=flags)
    return [str(p) for p in info.value.problems]


def test_design_example_loads(flags):
    text = """
rules:
  - name: red-then-white
    when:
      delivered: [red]
      rejected: []
    then:
      fetch: white
    salience: 0
  - name: left-handed
    when: {user_side: left, holding: green, grasped: cube, min_confidence: 0.8}
    then: {fetch: red}
    salience: -3
"""
    rs = parse_rules(text, flags=flags)
    assert rs.rules[0] == RuleSpec("red-then-white", When(delivered=("red",), rejected=()), "white", 0)
    assert rs.rules[1].when == When(grasped="cube", min_confidence=0.8, user_side="left", holding="green")
    assert rs.rules[1].salience == -3


def test_rejected_is_a_set():
    rs = parse_rules("rules:\n  - {name: a, when: {rejected: [white, red, white]}, then: {fetch: green}}\n")
    assert rs.rules[0].when.rejected == ("red", "white")


def test_default_rules_are_the_generated_ones(flags, rules):
    assert rules == rules_from_flags(flags)
    from cellbrain.assets import default_rules_path

    assert default_rules_path().read_text() == render(flags)


def test_colours_checked_only_against_given_flags(flags):
    text = "rules:\n  - {name: a, when: {delivered: [teal]}, then: {fetch: mauve}}\n"
    assert parse_rules(text).rules[0].fetch == "mauve"
    assert problems(text, flags) == [
        "rules.yaml:2:34: unknown colour 'teal'; known: dark_blue, green, light_blue, orange, red, white, yellow",
        "rules.yaml:2:56: unknown colour 'mauve'; known: dark_blue, green, light_blue, orange, red, white, yellow",
    ]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", ["rules.yaml:1:1: file is empty; expected a mapping with a 'rules' list"]),
        ("rules: {}\n", ["rules.yaml:1:8: expected 'rules' as a list of rules, found an empty mapping"]),
        (
            "rule: []\n",
            [
                "rules.yaml:1:1: unknown key 'rule' in the rule file; did you mean 'rules'?",
                "rules.yaml:1:1: the rule file has no 'rules'; add it",
            ],
        ),
        (
            "rules:\n  - name: a\n    when: {delivered: [red]}\n",
            ["rules.yaml:2:5: rule 'a' has no 'then'; add it"],
        ),
        (
            "rules:\n  - name: a\n    when: {delivered: [red]}\n    then: {}\n",
            [
                "rules.yaml:4:11: 'then' of rule 'a' needs one of fetch: COLOUR, anticipate: false or decline: REASON, found nothing"
            ],
        ),
        (
            "rules:\n  - {name: a, when: {delivered: [whit]}, then: {fetch: red}}\n",
            ["rules.yaml:2:34: unknown colour 'whit'; did you mean 'white'?"],
        ),
        (
            "rules:\n  - {name: a, when: {deliverd: [red]}, then: {fetch: red}}\n",
            ["rules.yaml:2:22: unknown key 'deliverd' in 'when' of rule 'a'; did you mean 'delivered'?"],
        ),
        (
            "rules:\n  - {name: a, when: {}, then: {fetch: red}, salience: high}\n",
            [
                "rules.yaml:2:55: expected salience of rule 'a' as a whole number from -1000 to 1000, "
                "found the string 'high'"
            ],
        ),
        (
            "rules:\n  - {name: a, when: {}, then: {fetch: red}, salience: 1.5}\n",
            [
                "rules.yaml:2:55: expected salience of rule 'a' as a whole number from -1000 to 1000, "
                "found the number 1.5"
            ],
        ),
        (
            "rules:\n  - {name: a, when: {}, then: {fetch: red}}\n  - {name: a, when: {}, then: {fetch: white}}\n",
            ["rules.yaml:3:12: duplicate rule name 'a' (first used at line 2); rule names must be unique"],
        ),
        (
            "rules:\n  - {name: a, when: {min_confidence: 0.5}, then: {fetch: red}}\n",
            ["rules.yaml:2:38: 'min_confidence' needs 'grasped' beside it (the object it applies to)"],
        ),
        (
            "rules:\n  - {name: a, when: {grasped: cube, min_confidence: 2}, then: {fetch: red}}\n",
            ["rules.yaml:2:53: expected 'min_confidence' between 0 and 1, found the number 2"],
        ),
        (
            "rules:\n  - {name: a, when: {user_side: up}, then: {fetch: red}}\n",
            ["rules.yaml:2:33: expected 'user_side' to be 'left' or 'right', found the string 'up'"],
        ),
        (
            "rules:\n  - {name: a, when: {rejected: [red]}, then: {fetch: red}}\n",
            ["rules.yaml:2:46: rule 'a' fetches 'red', which its 'rejected' list refuses"],
        ),
        (
            "rules:\n  - {name: a, when: {delivered: red}, then: {fetch: red}}\n",
            ["rules.yaml:2:33: expected 'delivered' as a list of colours, found the string 'red'"],
        ),
        (
            "rules:\n  - just text\n",
            [
                "rules.yaml:2:5: expected a rule (a mapping with 'name', 'when', 'then'), found the string 'just text'"
            ],
        ),
        (
            "rules:\n  - {name: 7, when: {}, then: {fetch: red}}\n",
            ["rules.yaml:2:12: expected the rule name as text, found the number 7"],
        ),
        (
            'rules:\n  - {name: "a\\0b", when: {}, then: {fetch: red}}\n',
            [
                "rules.yaml:2:12: expected the rule name as printable text, found the control character U+0000 in it"
            ],
        ),
        (
            'rules:\n  - {name: a, when: {}, then: {decline: "out\\bof red"}}\n',
            [
                "rules.yaml:2:41: 'decline' of rule 'a' needs the reason as printable text, "
                "found the control character U+0008"
            ],
        ),
        (
            "rules:\n  - {name: a, when: {}, then: {fetch: red, speed: 2}}\n",
            [
                "rules.yaml:2:44: unknown key 'speed' in 'then' of rule 'a'; expected one of: fetch, anticipate, decline"
            ],
        ),
    ],
)
def test_errors(text, expected, flags):
    assert problems(text, flags) == expected


def test_never_executes_yaml(tmp_path):
    marker = tmp_path / "pwned"
    text = f"rules:\n  - !!python/object/apply:os.system ['touch {marker}']\n"
    assert problems(text) == [
        "rules.yaml:2:5: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed; write plain values"
    ]
    assert not marker.exists()


def test_round_trip(rules, flags):
    assert parse_rules(rules.to_yaml(), flags=flags) == rules


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=400))
def test_arbitrary_text_raises_only_config_error(text):
    with contextlib.suppress(cellbrain.ConfigError):
        parse_rules(text, "x.yaml")


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["name", "when", "then", "salience", "other"]),
        st.recursive(
            st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
            lambda inner: (
                st.lists(inner, max_size=3)
                | st.dictionaries(
                    st.sampled_from(
                        [
                            "delivered",
                            "rejected",
                            "fetch",
                            "grasped",
                            "min_confidence",
                            "user_side",
                            "holding",
                            "x",
                        ]
                    ),
                    inner,
                    max_size=3,
                )
            ),
            max_leaves=10,
        ),
    )
)
def test_arbitrary_rules_raise_only_config_error(rule):
    import yaml

    with contextlib.suppress(cellbrain.ConfigError):
        parse_rules(yaml.safe_dump({"rules": [rule]}), "x.yaml")


HOLD_BACK = """\
rules:
  - name: never-on-the-left
    when: {user_side: left}
    then: {anticipate: false}
    salience: 10
  - name: after-red-white
    when: {delivered: [red]}
    then: {fetch: white}
"""


def test_a_rule_can_hold_anticipation_back(flags):
    """issue 15, item 5: "never anticipate on the left" had to be written the other way round."""
    from cellbrain.engine import Engine, RobotSnapshot
    from cellbrain.memory import TaskMemory
    from cellbrain.observations import Observation

    rules = parse_rules(HOLD_BACK, "hold.yaml", flags=flags)
    assert rules.rules[0].holds_back and rules.rules[0].fetch == ""
    assert parse_rules(rules.to_yaml(), "again.yaml", flags=flags) == rules
    policy = cellbrain.make_policy("rules", flags=flags, rules=rules)
    stock = dict(flags.inventory)
    assert policy.candidates(delivered=("red",), stock=stock, user_side="left") == []
    assert [c.color for c in policy.candidates(delivered=("red",), stock=stock, user_side="right")] == [
        "white"
    ]
    engine = Engine(policy)
    for side, expected in (("left", []), ("right", ["white"])):
        engine.restart(policy)
        obs = Observation(t=0.0, stock=stock, user_side=side)
        decisions = engine.tick(obs, TaskMemory(delivered=["red"]), RobotSnapshot())
        assert [d["color"] for d in decisions if type(d).__name__ == "Fetch"] == expected


@pytest.mark.parametrize(
    ("then", "message"),
    [
        (
            "{anticipate: true}",
            "3:24: 'anticipate' of rule 'a' can only be false (anticipating is what happens when no "
            "rule holds back); found a boolean",
        ),
        (
            "{fetch: red, anticipate: false}",
            "3:11: 'then' of rule 'a' needs one of fetch: COLOUR, anticipate: false or decline: REASON, "
            "found 'fetch' and 'anticipate'",
        ),
    ],
)
def test_hold_back_is_validated(flags, then, message):
    text = f"rules:\n  - name: a\n    then: {then}\n    when: {{}}\n"
    with pytest.raises(ConfigError) as info:
        parse_rules(text, "rules.yaml", flags=flags)
    assert [str(p) for p in info.value.problems] == [f"rules.yaml:{message}"]
