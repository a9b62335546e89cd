from __future__ import annotations

import pytest

import cellbrain
from cellbrain.generate import rules_from_flags
from cellbrain.policies import ProbabilityTable
from cellbrain.rules import parse_rules


@pytest.fixture(scope="module")
def policy(flags, rules):
    return cellbrain.make_policy("rules", flags=flags, rules=rules)


def test_generated_rules_follow_the_rejection_chain_of_the_table(policy, flags):
    table = ProbabilityTable(flags)
    for prefix in table.prefixes():
        ranked = sorted(table.distribution(prefix).items(), key=lambda kv: (-kv[1], kv[0]))
        refused: list[str] = []
        for color, _ in ranked:
            got = policy.candidates(delivered=prefix, rejected=tuple(refused))
            assert [c.color for c in got] == [color], (prefix, refused)
            refused.append(color)
        assert policy.candidates(delivered=prefix, rejected=tuple(refused)) == []


def test_repeated_colour_is_predicted(policy):
    assert [c.color for c in policy.candidates(delivered=("red", "white"))] == ["red"]


def test_salience_then_file_order():
    rs = parse_rules(
        "rules:\n"
        "  - {name: low, when: {delivered: [a]}, then: {fetch: b}}\n"
        "  - {name: high, when: {delivered: [a]}, then: {fetch: c}, salience: 5}\n"
        "  - {name: also-low, when: {delivered: [a]}, then: {fetch: d}}\n"
        "  - {name: other, when: {delivered: [b]}, then: {fetch: e}}\n"
    )
    policy = cellbrain.make_policy("rules", rules=rs)
    got = policy.candidates(delivered=("a",))
    assert [(c.color, c.source) for c in got] == [
        ("c", "rule:high"),
        ("b", "rule:low"),
        ("d", "rule:also-low"),
    ]


def test_context_conditions():
    rs = parse_rules(
        "rules:\n"
        "  - {name: screws, when: {grasped: screwdriver, min_confidence: 0.8}, then: {fetch: screws}}\n"
        "  - {name: left, when: {user_side: left}, then: {fetch: glue}}\n"
        "  - {name: held, when: {holding: red, delivered: []}, then: {fetch: white}}\n"
    )
    policy = cellbrain.make_policy("rules", rules=rs)
    assert [c.color for c in policy.candidates(grasped="screwdriver", confidence=0.9)] == ["screws"]
    assert policy.candidates(grasped="screwdriver", confidence=0.7) == []
    assert policy.candidates(grasped="cube", confidence=0.99) == []
    assert [c.color for c in policy.candidates(user_side="left")] == ["glue"]
    assert [c.color for c in policy.candidates(holding="red")] == ["white"]
    assert policy.candidates(holding="red", delivered=("red",)) == []


def test_stock_filter(policy, flags):
    stock = dict(flags.inventory) | {"red": 0}
    assert policy.candidates(delivered=("red", "white"), stock=stock) == []


def test_generated_rules_without_first(flags):
    rs = rules_from_flags(flags, include_first=False)
    assert all(r.when.delivered for r in rs.rules)
    assert len(rs) == len(rules_from_flags(flags)) - 5
