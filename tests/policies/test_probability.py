from __future__ import annotations

import pytest

import cellbrain
from cellbrain.flags import parse_flags
from cellbrain.policies import Candidate, ProbabilityTable


def scores(cands: list[Candidate]) -> dict[str, float]:
    return {c.color: round(c.score, 6) for c in cands}


@pytest.fixture(scope="module")
def policy(flags):
    return cellbrain.make_policy("probability", flags=flags)


def test_first_stripe_distribution(policy):
    got = policy.candidates(delivered=(), rejected=())
    assert scores(got) == {
        "green": round(5 / 14, 6),
        "dark_blue": round(4 / 14, 6),
        "red": round(3 / 14, 6),
        "light_blue": round(1 / 14, 6),
        "orange": round(1 / 14, 6),
    }
    assert [c.color for c in got] == ["green", "dark_blue", "red", "light_blue", "orange"]


@pytest.mark.parametrize(
    ("prefix", "expected"),
    [
        (("green",), {"white": 0.4, "red": 0.4, "yellow": 0.2}),
        (("dark_blue",), {"yellow": 0.5, "orange": 0.25, "white": 0.25}),
        (("green", "white"), {"orange": 0.5, "red": 0.5}),
        (("red",), {"yellow": round(1 / 3, 6), "dark_blue": round(1 / 3, 6), "white": round(1 / 3, 6)}),
        (("red", "white"), {"red": 1.0}),
        (("red", "dark_blue"), {"red": 1.0}),
        (("dark_blue", "orange"), {"dark_blue": 1.0}),
        (("light_blue", "white"), {"light_blue": 1.0}),
        (("green", "red"), {"yellow": 0.5, "red": 0.5}),
    ],
)
def test_worked_numbers_and_repeats(policy, prefix, expected):
    assert scores(policy.candidates(delivered=prefix, rejected=())) == expected


def test_ties_break_by_colour_name(policy):
    got = policy.candidates(delivered=("red",), rejected=())
    assert [c.color for c in got] == ["dark_blue", "white", "yellow"]
    got = policy.candidates(delivered=("green",), rejected=())
    assert [c.color for c in got] == ["red", "white", "yellow"]


def test_rejected_colours_excluded_and_renormalised(policy):
    got = policy.candidates(delivered=("green",), rejected=("red",))
    assert scores(got) == {"white": round(2 / 3, 6), "yellow": round(1 / 3, 6)}


def test_out_of_stock_colours_excluded(policy, flags):
    stock = dict(flags.inventory) | {"white": 0}
    got = policy.candidates(delivered=("green",), rejected=(), stock=stock)
    assert scores(got) == {"red": round(2 / 3, 6), "yellow": round(1 / 3, 6)}
    assert policy.candidates(delivered=("red", "white"), rejected=(), stock=stock | {"red": 0}) == []


def test_complete_or_unknown_prefix_has_no_candidates(policy):
    assert policy.candidates(delivered=("red", "white", "red"), rejected=()) == []
    assert policy.candidates(delivered=("white",), rejected=()) == []


def test_weights_change_the_ranking():
    fs = parse_flags(
        "inventory: {red: 2, white: 1, blue: 1}\n"
        "flags:\n  A: [red, white]\n  B: {stripes: [red, blue], weight: 3}\n"
    )
    policy = cellbrain.make_policy("probability", flags=fs)
    assert scores(policy.candidates(delivered=("red",))) == {"blue": 0.75, "white": 0.25}
    table = ProbabilityTable(fs)
    assert table.prefixes() == [(), ("red",)]


def test_registry_suggests_closest(flags):
    with pytest.raises(cellbrain.UnknownNameError) as info:
        cellbrain.make_policy("probabilty", flags=flags)
    assert str(info.value) == (
        "unknown policy 'probabilty'; did you mean 'probability'? (valid: bayes, expected, learned, oracle, probability, reactive, rules)"
    )


def test_reactive_and_oracle(flags):
    assert cellbrain.make_policy("reactive", flags=flags).candidates(delivered=("red",)) == []
    oracle = cellbrain.make_policy("oracle", flags=flags, target="Peru")
    assert oracle.candidates(delivered=()) == [Candidate("red", 1.0, "oracle")]
    assert oracle.candidates(delivered=("red", "white")) == [Candidate("red", 1.0, "oracle")]
    assert oracle.candidates(delivered=("red",), rejected=("white",)) == []
    assert oracle.candidates(delivered=("green",)) == []
    assert oracle.candidates(delivered=("red", "white", "red")) == []
    assert oracle.anticipates_first


def test_an_option_no_built_in_policy_reads_is_refused_with_a_suggestion(flags):
    """Regression: make_policy("probability", anticipate_frist=True) built a policy that never
    anticipated the first stripe, without a word."""
    with pytest.raises(TypeError) as info:
        cellbrain.make_policy("probability", flags=flags, anticipate_frist=True)
    assert str(info.value) == (
        "policy 'probability': unknown option 'anticipate_frist'; did you mean 'anticipate_first'? "
        "(valid: anticipate_first, costs, flags, operator_id, prepare, prior_strength, rules, store, "
        "target, timing)"
    )
    assert cellbrain.make_policy("probability", flags=flags, anticipate_first=True).anticipates_first
    with pytest.raises(
        TypeError, match=r"^a policy name is a string \(registered: bayes, .*\), found None \(a NoneType\)$"
    ):
        cellbrain.make_policy(None)  # type: ignore[arg-type]  # was AttributeError: no 'startswith'
