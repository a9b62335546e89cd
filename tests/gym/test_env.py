"""cellbrain/FlagAssembly-v0: a valid Gymnasium environment on the real kinematic cell."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cellbrain
import cellbrain.gym
from cellbrain.assets import default_flags_path
from cellbrain.counts import flag_set_id
from cellbrain.errors import ConfigError
from cellbrain.flags import parse_flags
from cellbrain.gym import (
    ENV_ID,
    AgentPolicy,
    Encoding,
    FlagAssemblyEnv,
    TabularAgent,
    state_key,
    train_tabular,
)
from cellbrain.gym.agent import legal_actions, load_agent_policy, prior_action

FLAGS = cellbrain.load_flags(default_flags_path())


@pytest.fixture(scope="module")
def env():
    e = FlagAssemblyEnv()
    yield e
    e.close()


def play(env, seed: int, choose) -> tuple[list, float, dict]:
    obs, info = env.reset(seed=seed)
    trail, total, done = [], 0.0, False
    while not done:
        action = choose(obs)
        trail.append((state_key(obs), action))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        done = terminated or truncated
    return trail, total, info


def test_the_environment_passes_gymnasiums_checker(env) -> None:
    check_env(env, skip_render_check=True)


def test_it_is_registered_by_its_entry_point() -> None:
    assert gymnasium.spec(ENV_ID).entry_point == "cellbrain.gym.env:FlagAssemblyEnv"
    made = gymnasium.make(ENV_ID, operators=("hasty",))
    try:
        assert isinstance(made.unwrapped, FlagAssemblyEnv)
        assert made.unwrapped.profiles[0].name == "hasty"
    finally:
        made.close()


def test_the_return_is_minus_the_makespan_of_the_cells_own_episode(env) -> None:
    _, total, info = play(env, 3, prior_action)
    metrics = info["metrics"]
    assert metrics["completed"]
    assert total == pytest.approx(-metrics["makespan_s"], abs=1e-9)


def test_the_same_seed_and_actions_give_the_same_episode(env) -> None:
    def first_legal(obs):
        return legal_actions(obs)[-1]

    a = play(env, 11, first_legal)
    b = play(env, 11, first_legal)
    c = play(env, 12, first_legal)
    assert a[0] == b[0] and a[1] == b[1]
    assert (a[0], a[1]) != (c[0], c[1])


def test_wrong_fetches_cost_time_in_the_cell(env) -> None:
    """Fetching a colour the flag never uses, first, is slower than waiting to be asked."""
    env.reset(seed=5)
    flag = env._sim.last_episode.flag
    wrong = next(i + 1 for i, c in enumerate(env.encoding.colors) if c not in flag.stripes)
    env.reset(seed=5)
    _, waited, _ = play(env, 5, lambda obs: 0)
    _, guessed_wrong, info = play(env, 5, lambda obs, w=wrong: w if not obs["delivered"].any() else 0)
    assert info["metrics"]["wrong_fetches"] >= 1
    assert guessed_wrong < waited  # rewards are minus time: more negative is slower


def test_a_reset_in_the_middle_of_an_episode_starts_clean(env) -> None:
    env.reset(seed=1)
    env.step(0)
    trail, total, _ = play(env, 2, prior_action)
    assert (trail, total) == play(env, 2, prior_action)[:2]


def test_a_script_that_exits_in_the_middle_of_an_episode_exits_quietly() -> None:
    script = (
        "from cellbrain.gym import FlagAssemblyEnv\n"
        "env = FlagAssemblyEnv()\n"
        "env.reset(seed=1)\n"
        "env.step(0)\n"  # never closed, the worker waiting for the next action
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (0, "")


def test_a_vector_environment_gives_each_copy_the_episode_of_its_seed(env) -> None:
    envs = gymnasium.make_vec("cellbrain/FlagAssembly-v0", num_envs=2, vectorization_mode="sync")
    try:
        envs.reset(seed=5)  # copy i is seeded 5 + i
        returns, done = np.zeros(2), np.zeros(2, dtype=bool)
        while not done.all():
            _, reward, terminated, truncated, _ = envs.step(np.zeros(2, dtype=np.int64))
            returns += np.where(done, 0.0, reward)
            done |= terminated | truncated
    finally:
        envs.close()
    alone = [play(env, seed, lambda obs: 0)[1] for seed in (5, 6)]
    assert returns.tolist() == pytest.approx(alone, abs=1e-9)
    assert returns[0] != returns[1]


@pytest.mark.parametrize(
    ("action", "found"),
    [
        (15, "15 (int)"),
        (-1, "-1 (int)"),
        (1.5, "1.5 (float)"),  # was taken as action 1
        ("red", "'red' (str)"),  # was int()'s "invalid literal for int() with base 10"
        (None, "None (NoneType)"),
        (True, "True (bool)"),
    ],
)
def test_a_bad_action_is_refused_with_the_valid_range(env, action, found) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError) as err:
        env.step(action)
    assert str(err.value) == f"expected an action in 0..14 (a whole number), found {found}"


def test_numpy_whole_numbers_are_actions(env) -> None:
    env.reset(seed=0)
    for action in (np.int64(0), np.array(0), np.uint8(0)):
        env.step(action)


def test_waiting_prepared_for_the_colour_asked_next_is_faster_than_waiting_at_home(env) -> None:
    """Actions C+1..2C wait with the arm above a colour's slots (the cell's ``Prepare``): the
    fetch that follows the request starts nearer its block."""
    c = len(env.encoding.colors)
    env.reset(seed=5)
    stripes = env._sim.last_episode.flag.stripes

    def prepared(obs):
        done = int((obs["delivered"] > 0).sum())
        return c + 1 + env.encoding.colors.index(stripes[done]) if done < len(stripes) else 0

    _, at_home, _ = play(env, 5, lambda obs: 0)
    assert "preparing" not in [tr.target for tr in env._sim.last_episode.cell.machine.transitions]
    _, ready, info = play(env, 5, prepared)
    assert "preparing" in [tr.target for tr in env._sim.last_episode.cell.machine.transitions]
    assert info["metrics"]["completed"] and info["metrics"]["wrong_fetches"] == 0
    assert ready > at_home  # rewards are minus time: less negative is faster
    assert env.encoding.decode(c + 1) == ("prepare", env.encoding.colors[0])
    assert env.encoding.color_of(c + 1) is None and env.encoding.prepared_for(1) is None


def test_a_random_agent_runs_whole_flags(env) -> None:
    rng = np.random.default_rng(0)
    for seed in range(2):
        _, total, info = play(env, seed, lambda obs: int(rng.choice(legal_actions(obs))))
        assert info["metrics"]["completed"]
        assert total < 0


# -- trained agents ------------------------------------------------------------------


def test_training_is_seeded_and_the_agent_round_trips_through_its_file(env, tmp_path) -> None:
    a = train_tabular(env, 3, seed=4)
    b = train_tabular(env, 3, seed=4)
    assert a.cost == b.cost and a.visits == b.visits and a.cost
    path = tmp_path / "agent.json"
    a.save(path)
    loaded = TabularAgent.load(path)
    assert loaded.visits == a.visits
    assert loaded.cost == {k: [round(x, 4) for x in v] for k, v in a.cost.items()}


def test_an_agent_that_learns_prepare_actions_keeps_them_in_its_file_and_in_the_cell(env, tmp_path) -> None:
    agent = train_tabular(env, 3, seed=4, prepare=True)
    assert agent.prepare and all(len(v) == 1 + 2 * len(agent.colors) for v in agent.visits.values())
    assert any(sum(v[1 + len(agent.colors) :]) for v in agent.visits.values())  # prepare tried
    path = tmp_path / "agent.json"
    agent.save(path)
    loaded = TabularAgent.load(path)
    assert loaded.prepare and loaded.visits == agent.visits
    # the agent trusts a prepare action it found faster; in the cell it is a standby, not a fetch
    key, n = state_key(Encoding.of(FLAGS).encode((), (), dict(FLAGS.inventory))), len(agent.colors)
    loaded.visits[key] = [5] * (1 + 2 * n)
    loaded.cost[key] = [30.0] * (1 + 2 * n)
    loaded.cost[key][n + 3] = 10.0
    loaded.spread[key] = [0.0] * (1 + 2 * n)
    policy = AgentPolicy(loaded, FLAGS)
    stock = dict(FLAGS.inventory)
    assert policy.candidates(delivered=(), rejected=(), stock=stock) == []
    assert policy.standby(delivered=(), rejected=(), stock=stock) == {agent.colors[2]: 1.0}


def test_a_version_1_agent_file_without_prepare_actions_still_loads(tmp_path) -> None:
    path = tmp_path / "agent.json"
    path.write_text(
        '{"format": "cellbrain-gym-agent", "version": 1, "colors": ["red", "white"],\n'
        ' "states": {"|00": {"seconds": [1, 2, 3], "visits": [1, 2, 3]}}}'
    )
    agent = TabularAgent.load(path)
    assert not agent.prepare and agent.visits == {"|00": [1, 2, 3]}
    path.write_text(
        '{"format": "cellbrain-gym-agent", "version": 1, "colors": ["red"], "prepare": true,\n "states": {}}'
    )
    with pytest.raises(ConfigError) as err:
        TabularAgent.load(path)
    assert str(err.value) == f"{path}:1:79: a version 1 agent file has no prepare actions"


def test_an_agent_acts_in_the_cell_as_it_did_in_the_environment(env) -> None:
    agent = train_tabular(env, 4, seed=9)
    policy = AgentPolicy(agent, FLAGS)
    enc = Encoding.of(FLAGS)
    stock = dict(FLAGS.inventory)
    for delivered in ((), ("red",), ("red", "white")):
        obs = enc.encode(delivered, (), stock)
        color = enc.color_of(agent.act(obs))
        got = policy.candidates(delivered=delivered, rejected=(), stock=stock)
        assert [c.color for c in got] == ([color] if color else [])


def test_learn_writes_an_agent_that_simulate_runs_as_a_policy(tmp_path) -> None:
    path = tmp_path / "agent.json"
    learned = subprocess.run(
        [sys.executable, "-m", "cellbrain", "learn", "--out", str(path), "--episodes", "2", "--seed", "3",
         "--operator", "hasty", "--prepare", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert learned.returncode == 0, learned.stderr
    summary = json.loads(learned.stdout)
    assert summary["episodes"] == 2 and summary["states"] == len(TabularAgent.load(path).cost) > 0
    assert summary["prepare"] and TabularAgent.load(path).prepare
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--physics", "kinematic", "--episodes", "1",
         "--policy", f"gym:{path}", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    episode = json.loads(done.stdout)["episodes"][0]
    assert episode["completed"] and episode["policy"] == f"gym:{path}"
    assert TabularAgent.load(path).flag_sets == (flag_set_id(cellbrain.load_flags(default_flags_path())),)
    assert "learned on other flags" not in done.stderr


def test_an_agent_on_flags_it_did_not_learn_on_is_warned_of(tmp_path, caplog) -> None:
    """Regression: an agent learned on the packaged flags ran on any flag set of its colours
    without a word, though its choices were learned for other flags' odds."""
    agent = TabularAgent(("red", "white"), flag_sets=("0123456789abcdef",))
    path = tmp_path / "agent.json"
    agent.save(path)
    assert TabularAgent.load(path).flag_sets == agent.flag_sets
    flags = parse_flags("inventory: {red: 2, white: 1}\nflags: {Peru: [red, white, red]}\n")
    with caplog.at_level("WARNING", logger="cellbrain.gym"):
        load_agent_policy(path, flags)
    warned = [r.getMessage() for r in caplog.records if "learned on other flags" in r.getMessage()]
    assert len(warned) == 1
    caplog.clear()
    with caplog.at_level("WARNING", logger="cellbrain.gym"):
        TabularAgent(("red", "white"), flag_sets=(flag_set_id(flags),)).save(path)
        load_agent_policy(path, flags)
        TabularAgent(("red", "white")).save(path)  # an agent file from before: not known, not warned
        load_agent_policy(path, flags)
    assert not [r for r in caplog.records if "learned on other flags" in r.getMessage()]


def test_learn_refuses_a_folder_that_is_not_there_before_training(tmp_path) -> None:
    out = tmp_path / "missing" / "agent.json"
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "learn", "--out", str(out), "--episodes", "500"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"cellbrain: error: cannot write {out}: the folder {out.parent} does not exist; create it first"
    )


@pytest.mark.parametrize("case", ["folder", "under a file"])
def test_learn_refuses_an_output_it_cannot_write_before_training(tmp_path, case) -> None:
    # a folder given as --out was found only after training; a file in the way was called missing
    (tmp_path / "notes").write_text("kept\n")
    out = tmp_path if case == "folder" else tmp_path / "notes" / "agent.json"
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "learn", "--out", str(out), "--episodes", "500"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    why = (
        "is a folder; give a file path"
        if case == "folder"
        else f"{tmp_path / 'notes'} is a file, not a folder"
    )
    assert done.returncode == 2
    assert done.stderr.strip() == f"cellbrain: error: --out {out}: {why}"
    assert (tmp_path / "notes").read_text() == "kept\n"


def test_a_broken_agent_file_is_one_line_with_its_position(tmp_path) -> None:
    path = tmp_path / "agent.json"
    path.write_text(
        '{"format": "cellbrain-gym-agent", "colors": ["red"],\n "states": {"|0": {"seconds": [1], "visits": [1, 2]}}}'
    )
    with pytest.raises(ConfigError) as err:
        TabularAgent.load(path)
    assert str(err.value) == (
        f"{path}:2:19: state '|0': expected {{seconds: 2 finite numbers, visits: 2 counts of at least 0}}"
    )
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--physics", "kinematic", "--policy", f"gym:{path}"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == str(err.value)


def test_an_agent_of_another_flag_set_is_refused(tmp_path) -> None:
    path = tmp_path / "agent.json"
    TabularAgent(("red", "blue")).save(path)
    with pytest.raises(ConfigError) as err:
        cellbrain.gym.load_agent_policy(path, FLAGS)
    assert str(err.value) == (
        f"{path}:1:1: the agent learned on other colours: colours dark_blue, green, light_blue, orange, "
        "white, yellow are not among red, blue; train it on this flag set"
    )


def test_several_flag_sets_share_one_space_and_each_is_drawn(tmp_path) -> None:
    other = tmp_path / "two.yaml"
    other.write_text(
        "inventory: {red: 2, white: 1, black: 1}\nflags:\n  A: [red, white, red]\n  B: [black, red]\n"
    )
    env = FlagAssemblyEnv([default_flags_path(), other])
    try:
        assert env.encoding.colors == tuple(sorted({*FLAGS.colors, "black"}))
        check_env(env, skip_render_check=True)
        drawn = set()
        for seed in range(6):
            obs, info = env.reset(seed=seed)
            assert env.observation_space.contains(obs)
            drawn.add(info["flags"])
            *_, end = play(env, seed, prior_action)
            assert end["metrics"]["completed"]
        assert drawn == {str(default_flags_path()), str(other)}
    finally:
        env.close()


def test_a_layout_whose_palette_draws_new_colours_lets_their_flags_be_learned(tmp_path) -> None:
    """The environment and `learn` took no layout: a flag set of colours only a layout's palette
    can draw was refused with a hint (`pass --layout COPY`) that neither could follow."""
    from cellbrain.assets import asset

    flags = tmp_path / "tools.yaml"
    flags.write_text("inventory: {screws: 2, lid: 1}\nflags:\n  kit: [screws, lid]\n  box: [lid, screws]\n")
    layout = tmp_path / "cell.yaml"
    packaged = asset("sim", "cell.yaml").read_text(encoding="utf-8")
    layout.write_text(
        packaged.replace("palette:", "palette:\n  screws: [0.6, 0.6, 0.65]\n  lid: [0.2, 0.4, 0.9]", 1)
    )
    plain = FlagAssemblyEnv(flags)
    try:
        with pytest.raises(ConfigError, match="unknown colour 'lid'"):
            plain.reset(seed=0)
    finally:
        plain.close()
    env = FlagAssemblyEnv(flags, layout=layout)
    try:
        assert env.encoding.colors == ("lid", "screws")
        *_, end = play(env, 1, prior_action)
        assert end["metrics"]["completed"]
    finally:
        env.close()
    agent = tmp_path / "agent.json"
    learned = subprocess.run(
        [sys.executable, "-m", "cellbrain", "learn", "--out", str(agent), "--episodes", "2", "--flags", str(flags),
         "--layout", str(layout), "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert learned.returncode == 0, learned.stderr
    assert TabularAgent.load(agent).cost


@pytest.mark.parametrize("max_time", [0, -1.0, float("nan"), float("inf")])
def test_a_max_time_that_is_no_duration_is_refused_when_built(max_time) -> None:
    """It was taken, and the first reset said "the episode ended before its first decision point"."""
    with pytest.raises(ValueError) as err:
        FlagAssemblyEnv(max_time=max_time)
    assert str(err.value) == f"max_time must be a number of seconds above 0, found {max_time!r}"


def test_reset_refuses_options_it_would_ignore(env) -> None:
    """Regression: reset(options={"target": "Peru"}) was silently ignored (another flag built)."""
    with pytest.raises(ValueError) as err:
        env.reset(seed=1, options={"target": "Peru"})
    assert str(err.value) == (
        "FlagAssemblyEnv.reset() takes no options, found 'target'; choose flags, operators and "
        "max_time when making the environment"
    )
    obs, _ = env.reset(seed=1, options={})
    assert env.observation_space.contains(obs)
