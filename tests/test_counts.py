"""The flag-count store (SQLite and a real PostgreSQL server) and the learned policy."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cellbrain
from cellbrain.counts import FlagCounts, default_store_url, flag_set_id
from cellbrain.errors import CellbrainError
from cellbrain.flags import parse_flags
from cellbrain.policies.learned import LearnedPolicy, posterior

WRITER = """
import sys
from cellbrain.counts import FlagCounts
store = FlagCounts(sys.argv[1]); store.setup()
for _ in range(int(sys.argv[2])):
    store.record("ana", "set", sys.argv[3])
"""


def concurrent_writers(url: str, n: int) -> None:
    procs = [
        subprocess.Popen([sys.executable, "-c", WRITER, url, str(n), flag])
        for flag in ("Peru", "Peru", "Chad")
    ]
    assert [p.wait(timeout=240) for p in procs] == [0, 0, 0]


def test_counts_round_trip_per_operator_and_flag_set(tmp_path):
    store = FlagCounts(f"sqlite:///{tmp_path / 'sub' / 'c.db'}")  # the folder is made on setup
    store.setup()
    for flag in ("Peru", "Peru", "Chad"):
        store.record("ana", "set1", flag)
    store.record("bo", "set1", "Chad")
    assert store.counts("ana", "set1") == {"Peru": 2, "Chad": 1}
    assert store.counts("bo", "set1") == {"Chad": 1} and store.counts("ana", "other") == {}
    store.close()


def test_the_flag_set_key_ignores_weights_and_file_names(flags):
    text = "inventory: {red: 2, white: 1}\nflags:\n  Peru: [red, white, red]\n  Poland: [white, red]\n"
    a = parse_flags(text, "a.yaml")
    b = parse_flags(
        text.replace("Peru: [red, white, red]", "Peru: {stripes: [red, white, red], weight: 5}"), "b.yaml"
    )
    c = parse_flags(text.replace("Poland: [white, red]", "Poland: [red, white]"), "a.yaml")
    assert flag_set_id(a) == flag_set_id(b) != flag_set_id(c)


def test_the_default_store_is_a_documented_sqlite_file(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_store_url() == f"sqlite:///{tmp_path}/cellbrain/flag_counts.db"


def test_two_writers_at_once_lose_no_count(tmp_path):
    url = f"sqlite:///{tmp_path / 'c.db'}"
    concurrent_writers(url, 150)
    store = FlagCounts(url)
    store.setup()
    assert store.counts("ana", "set") == {"Peru": 300, "Chad": 150}


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("::nope", "malformed store URL '::nope'; expected a URL such as sqlite:///cell.db"),
        ("nosuchdb://x/y", "no database driver for nosuchdb://x/y; expected a URL such as"),
        ("postgresql://me:secret@127.0.0.1:1/x", "store postgresql://me:***@127.0.0.1:1/x is unreachable: "),
        # the hint was the postgres extra's, which installs neither driver
        pytest.param(
            "mysql://me:secret@x/y",
            "the driver for mysql://me:***@x/y is not installed (MySQLdb): install the Python package "
            "that provides 'MySQLdb' (the driver SQLAlchemy uses)",
            marks=pytest.mark.skipif(importlib.util.find_spec("MySQLdb") is not None, reason="MySQLdb here"),
        ),
        pytest.param(
            "postgresql+psycopg2://x/y",
            "the driver for postgresql+psycopg2://x/y is not installed (psycopg2): install the Python "
            "package that provides 'psycopg2' (the driver SQLAlchemy uses)",
            marks=pytest.mark.skipif(
                importlib.util.find_spec("psycopg2") is not None, reason="psycopg2 here"
            ),
        ),
    ],
)
def test_bad_store_urls_are_one_line(url, message):
    with pytest.raises(CellbrainError) as info:
        FlagCounts(url).setup()
    assert str(info.value).startswith(message) and "\n" not in str(info.value)
    assert "secret" not in str(info.value)


def test_posterior_is_the_prior_plus_what_was_built(flags):
    prior = posterior(flags, {}, strength=10.0)
    assert sum(prior.values()) == pytest.approx(10.0)
    after = posterior(flags, {"Peru": 30}, strength=10.0)
    assert after["Peru"] == pytest.approx(prior["Peru"] + 30)


def test_the_learned_policy_follows_what_the_operator_builds(flags):
    fresh = LearnedPolicy(flags)
    static = cellbrain.make_policy("probability", flags=flags)
    got = [(c.color, round(c.score, 9)) for c in fresh.candidates(delivered=("red",))]
    assert got == [(c.color, round(c.score, 9)) for c in static.candidates(delivered=("red",))]  # the prior
    for _ in range(40):  # this operator builds Peru (red, white, red) again and again
        assert fresh.completed(("red", "white", "red")) == "Peru"
    assert fresh.candidates(delivered=("red",))[0].color == "white"
    assert fresh.candidates(delivered=("red", "white"))[0].color == "red"
    assert fresh.completed(("violet",)) is None  # not a flag: nothing counted


def test_learned_from_carries_over_between_runs_and_a_cut_episode_records_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 'c.db'}"
    base = [sys.executable, "-m", "cellbrain", "simulate", "--policy", "learned", "--store", url, "--json"]
    cut = subprocess.run([*base, "--max-time", "3", "--seed", "1"], capture_output=True, text=True)
    assert cut.returncode == 1 and json.loads(cut.stdout)["summary"]["learned_from"] == 0
    first = subprocess.run([*base, "--episodes", "2", "--seed", "2"], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert json.loads(first.stdout)["summary"]["learned_from"] == 0  # the cut episode left nothing
    second = subprocess.run(
        [*base, "--seed", "3", "--operator-id", "default"], capture_output=True, text=True
    )
    assert json.loads(second.stdout)["summary"]["learned_from"] == 2
    other = subprocess.run([*base, "--seed", "3", "--operator-id", "bo"], capture_output=True, text=True)
    assert json.loads(other.stdout)["summary"]["learned_from"] == 0


def test_a_bad_store_is_exit_2_before_any_episode(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--policy", "learned", "--store", "::x", "--json"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("cellbrain: error: malformed store URL '::x'")
    wrong = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--store", "sqlite:///x.db"],
        capture_output=True,
        text=True,
    )
    assert (
        wrong.returncode == 2
        and "--store and --operator-id apply to --policy learned, expected or bayes" in wrong.stderr
    )


def test_postgresql_counts_with_concurrent_writers(postgres):
    concurrent_writers(postgres, 100)
    store = FlagCounts(postgres)
    store.setup()
    assert store.counts("ana", "set") == {"Peru": 200, "Chad": 100}
    store.close()


def test_simulate_learns_into_postgresql(postgres):
    base = [
        sys.executable,
        "-m",
        "cellbrain",
        "simulate",
        "--policy",
        "learned",
        "--store",
        postgres,
        "--json",
    ]
    args = ["--operator-id", f"sim-{time.time_ns()}", "--seed", "4"]
    first = subprocess.run([*base, *args], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([*base, *args], capture_output=True, text=True)
    assert json.loads(second.stdout)["summary"]["learned_from"] == 1


def test_operator_flags_must_be_the_robots_flags(tmp_path, flags):
    from cellbrain.errors import ConfigError
    from cellbrain.flags import load_flags
    from cellbrain.sim import SimConfig, Simulation

    own = tmp_path / "own.yaml"
    own.write_text(
        "inventory: {red: 2, white: 1}\nflags:\n  Peru: {stripes: [red, white, red], weight: 9}\n  Nowhere: [red]\n"
    )
    with pytest.raises(ConfigError) as info:
        Simulation(SimConfig(flags=flags, policy="probability", operator_flags=load_flags(own)))
    assert str(info.value) == (
        f"{own}:4:3: flag 'Nowhere' is not in {flags.source}; the operator's flags must be the robot's "
        "flags with other weights"
    )
    skewed = load_flags(
        Path(own).write_text("inventory: {red: 2, white: 1}\nflags:\n  Peru: [red, white, red]\n") and own
    )
    sim = Simulation(SimConfig(flags=flags, policy="probability", operator_flags=skewed))
    import numpy as np

    rng = np.random.default_rng(0)
    assert {sim.choose_flag(rng, None).name for _ in range(20)} == {"Peru"}


def test_the_expected_policy_anticipates_only_when_it_pays(flags):
    from cellbrain.policies.expected import ExpectedPolicy, Timing

    policy = ExpectedPolicy(
        flags, timing=Timing(patience=2.0, hover_time=0.8, reaction_time=0.8, return_time=3.0)
    )
    assert policy.anticipates_first and policy.timing.gain == pytest.approx(3.6)
    assert policy.timing.cost == pytest.approx(4.6)  # threshold 4.6 / 8.2 = 0.56
    static = cellbrain.make_policy("probability", flags=flags)
    for prefix in [(), ("red",), ("red", "white"), ("green",)]:
        best = static.candidates(delivered=prefix)
        got = policy.candidates(delivered=prefix)
        if best and best[0].score > 4.6 / 8.2:
            assert got[0].color == best[0].color
            p = best[0].score
            assert (
                got[0].source == f"expected: p={p:.2f}, saves {p * 3.6:.1f} s > risks {(1 - p) * 4.6:.1f} s"
            )
        else:
            assert got == [], prefix  # not worth a guess: wait to be asked
    for _ in range(60):  # an operator who always builds Peru makes even its first stripe worth it
        policy.completed(("red", "white", "red"))
    assert policy.candidates(delivered=())[0].color == "red"


@pytest.mark.parametrize("policy", ["learned", "expected", "bayes"])
@pytest.mark.parametrize("strength", [float("nan"), float("inf"), -5.0, 0.0, True, "ten"])
def test_a_prior_strength_that_is_no_count_of_flags_is_refused(flags, policy, strength):
    """Regression: NaN or infinity made every score NaN (the cell then faulted at its first
    anticipation), a negative strength a prior that subtracts, 0 a policy that proposes nothing."""
    from cellbrain.policies.costs import Costs

    costs = Costs((3.0, 4.0), (4.0, 8.0), (3.0, 2.0))
    with pytest.raises(ValueError) as info:
        cellbrain.make_policy(policy, flags=flags, prior_strength=strength, costs=costs)
    assert str(info.value).startswith(
        "prior_strength must be a finite number above 0 (the flag file's weights count as that many "
        f"built flags), found {strength!r} ("
    )
