from __future__ import annotations

import itertools
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cellbrain
from cellbrain.errors import ConfigError
from cellbrain.flags import parse_flags
from cellbrain.policies.bayes import BayesPolicy, choose, prior_bound
from cellbrain.policies.costs import Costs
from cellbrain.testing import check_policy


def costs(request=(4.0, 5.0), wrong=(8.0, 8.0), after=(2.0, 2.0)) -> Costs:
    return Costs(request, wrong, after)


def brute_force(dist: dict[str, float], c: Costs, stripe: int) -> float:
    """The least expected extra time over every sequence of guesses followed by waiting."""
    best = c.of("request", stripe)
    colors = [k for k, p in dist.items() if p > 0]
    for n in range(1, len(colors) + 1):
        for order in itertools.permutations(colors, n):
            total, left = 0.0, 1.0
            for color in order:
                left -= dist[color]
                total += max(left, 0.0) * c.of("wrong", stripe)
            if left > 1e-12:
                total += left * c.of("request_after_wrong", stripe)
            best = min(best, total)
    return best


def test_a_sure_colour_is_fetched_at_no_extra_cost():
    assert choose({"red": 1.0}, 0, costs()) == cellbrain.policies.bayes.Choice("red", 0.0, 4.0)


def test_a_coin_flip_waits_when_a_wrong_guess_costs_more_than_asking():
    # fetching red: 0.5 * (8 + 0) = 4.0 s, the same as asking: ties wait
    assert choose({"red": 0.5, "blue": 0.5}, 0, costs()).color is None
    # later stripes: asking costs 5 s, so the 4 s gamble is taken (colour name breaks the tie)
    assert choose({"red": 0.5, "blue": 0.5}, 1, costs()) == cellbrain.policies.bayes.Choice("blue", 4.0, 5.0)


def test_it_looks_past_one_refusal_where_the_one_step_rule_would_wait():
    # one step (expected's rule): fetch if (1 - p) * (wrong + request) < request: 0.65 * 5 > 3 -> wait
    # further: after a refused green, blue is 0.46 likely: 0.65 * (2 + min(1, 0.46 * 2)) = 1.9 < 3
    c = Costs((3.0, 3.0), (2.0, 2.0), (1.0, 1.0))
    dist = {"red": 0.35, "green": 0.35, "blue": 0.3}
    got = choose(dist, 0, c)
    assert got.color == "green"  # green and red tie: the name breaks it
    assert got.expected == pytest.approx(0.65 * (2 + 2 * 0.3 / 0.65))
    assert got.expected == pytest.approx(brute_force(dist, c, 0))


def test_refused_and_empty_colours_are_not_fetched():
    dist = {"red": 0.7, "blue": 0.3}
    assert choose(dist, 1, costs(), rejected=("red",)).color == "blue"
    assert choose(dist, 1, costs(), fetchable={"blue"}).color is None  # 0.7 * (8 + ...) > 5


@settings(max_examples=150, deadline=None)
@given(
    weights=st.lists(st.floats(0.01, 1.0), min_size=1, max_size=5),
    stripe=st.integers(0, 2),
    request=st.tuples(st.floats(0, 10), st.floats(0, 10)),
    wrong=st.tuples(st.floats(0, 10), st.floats(0, 10)),
    after=st.tuples(st.floats(0, 10), st.floats(0, 10)),
)
def test_the_choice_is_the_best_of_every_guessing_sequence(weights, stripe, request, wrong, after):
    total = sum(weights)
    dist = {f"c{i}": w / total for i, w in enumerate(weights)}
    c = Costs(request, wrong, after)
    got = choose(dist, stripe, c)
    assert got.expected == pytest.approx(brute_force(dist, c, stripe), abs=1e-9)
    assert got.expected <= got.wait + 1e-12


FLAGS = """
inventory: {red: 3, blue: 3, white: 3}
flags:
  A: {stripes: [red, blue, white], weight: 3}
  B: {stripes: [red, white, blue], weight: 1}
"""


def test_the_prior_bound_of_one_flag_closes_the_whole_gap():
    one = parse_flags("inventory: {red: 2, blue: 2}\nflags:\n  X: [red, blue]\n")
    assert prior_bound(one, costs()) == {"extra_s": 0.0, "reactive_extra_s": 9.0, "gap_closed": 1.0}


def test_the_prior_bound_sums_the_best_choice_over_the_prefixes():
    flags = parse_flags(FLAGS)
    # red is sure (0 s); after red: blue 0.75 -> 0.25 * (8 + 0) = 2 s < 5 s; the third is sure
    assert prior_bound(flags, costs()) == {"extra_s": 2.0, "reactive_extra_s": 14.0, "gap_closed": 0.8571}
    # weights the operator really uses: B three times as often as A -> white 0.75 after red
    assert prior_bound(flags, costs(), {"A": 1, "B": 3})["extra_s"] == 2.0
    # knowing requests as the hand sets off: after red, waiting costs 1 s < the 2 s gamble
    knowing = Costs((4.0, 5.0), (8.0, 8.0), (2.0, 2.0), request_with_intent=(1.0, 1.0))
    assert prior_bound(flags, knowing, intent=True) == {
        "extra_s": 1.0,
        "reactive_extra_s": 14.0,
        "gap_closed": 0.9286,
    }


def test_the_policy_proposes_the_bayes_action_with_its_reason():
    flags = parse_flags(FLAGS)
    policy = BayesPolicy(flags, costs())
    check_policy(policy, flags)
    (got,) = policy.candidates(delivered=("red",))
    assert (got.color, got.score, got.source) == (
        "blue",
        3.0,
        "bayes: expected extra 2.00 s < waiting 5.00 s",
    )
    assert policy.candidates(delivered=("red",), stock={"blue": 0, "white": 3}) == []  # white: 0.25 likely


def test_the_registry_needs_measured_costs(flags):
    with pytest.raises(TypeError, match="measure them with `cellbrain costs --out FILE`"):
        cellbrain.make_policy("bayes", flags=flags)
    assert cellbrain.make_policy("bayes", flags=flags, costs=costs()).name == "bayes"


def test_a_costs_file_round_trips(tmp_path):
    c = Costs(
        (3.7, 4.9), (4.2, 8.0), (3.3, 2.5), (2.4, 2.4), measured={"operator": "default", "episodes": 10}
    )
    c.save(tmp_path / "c.json")
    back = Costs.load(tmp_path / "c.json")
    assert back == c and back.measured == {"operator": "default", "episodes": 10}


def test_a_bad_costs_file_reports_every_problem_with_its_position(tmp_path):
    path = tmp_path / "c.json"
    doc = {"format": "agent", "request": {"first": 1}, "wrong": {"first": -1, "next": 2}}
    path.write_text(json.dumps(doc, indent=1))
    with pytest.raises(ConfigError) as err:
        Costs.load(path)
    assert str(err.value).splitlines() == [
        f"{path}:1:1: the costs file has no 'request_after_wrong'; add it",
        f"{path}:2:12: expected format 'cellbrain-costs', found 'agent'",
        f"{path}:3:13: expected 'request' as {{first: seconds, next: seconds}}, both 0 or more; "
        "found the keys first",
        f"{path}:7:12: expected 'wrong' as {{first: seconds, next: seconds}}, both 0 or more; "
        "found first: the number -1",  # at the value, saying what it is (it named neither)
    ]


def test_a_reaching_hand_is_read_fused_with_the_prior():
    flags = parse_flags(FLAGS)
    c = Costs((4.0, 5.0), (8.0, 8.0), (2.0, 2.0), request_with_intent=(1.0, 1.0))
    policy = BayesPolicy(flags, c)
    # after red the prior says blue 0.75; the hand heads for white: 0.25 x 0.9 against 0.75 x 0.1
    (got,) = policy.candidates(
        delivered=("red",), intent_evidence={"white": 0.9, "blue": 0.1}, intent_progress=0.2
    )
    assert (got.color, got.source) == (
        "white",
        "bayes: the reach asks for white (p=0.75): risks 2.00 s < saves 3.20 s",
    )
    # late in the reach there is little left to save: the prior's choice again
    (late,) = policy.candidates(
        delivered=("red",), intent_evidence={"white": 0.9, "blue": 0.1}, intent_progress=0.8
    )
    assert late.color == "blue" and late.source.startswith("bayes: expected extra")
    # a hand reaching for a mat (no signal colour in the evidence) says nothing of the next stripe
    (mat,) = policy.candidates(delivered=("red",), intent_evidence={"mat:left": 1.0}, intent_progress=0.2)
    assert mat.color == "blue"
