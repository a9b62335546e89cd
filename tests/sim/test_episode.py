from __future__ import annotations

import json
import shutil
import subprocess
import sys
from typing import Any

import pytest

import cellbrain
from cellbrain.flags import parse_flags
from cellbrain.generate import rules_from_flags
from cellbrain.sim import SimConfig, Simulation, summarize

CONTRACT = (
    "flag",
    "completed",
    "makespan_s",
    "explicit_requests",
    "wrong_fetches",
    "human_idle",
    "robot_idle",
    "concurrent_activity",
    "functional_delay",
)


@pytest.fixture(scope="module")
def sims(flags, rules):
    made = {}

    def get(policy: str, **kw) -> Simulation:
        key = (policy, tuple(sorted(kw.items())))
        if key not in made:
            made[key] = Simulation(
                SimConfig(flags=kw.pop("flagset", flags), rules=kw.pop("ruleset", rules), policy=policy, **kw)
            )
            made[key].setup()
        return made[key]

    yield get
    for sim in made.values():
        sim.close()


@pytest.mark.parametrize("policy", ["reactive", "probability", "rules", "oracle"])
def test_each_policy_completes_a_flag(sims, policy):
    m = sims(policy).run_episode(0, 3, target="France")
    assert m["completed"], m["failure"]
    assert m["built"] == ["dark_blue", "white", "red"]
    assert all(k in m for k in CONTRACT)
    assert 0 <= m["human_idle"] <= 1 and 0 <= m["robot_idle"] <= 1
    if policy == "reactive":
        assert m["explicit_requests"] == 3 and m["wrong_fetches"] == 0
    if policy == "oracle":
        assert m["explicit_requests"] == 0 and m["wrong_fetches"] == 0


def test_anticipation_beats_reactive_and_oracle_is_fastest(sims):
    res = {
        p: [sims(p).run_episode(i, 11, target=t) for i, t in enumerate(("Portugal", "Guatemala"))]
        for p in ("reactive", "probability", "oracle")
    }
    mean = {p: summarize(r) for p, r in res.items()}
    assert all(e["completed"] for r in res.values() for e in r)
    assert mean["probability"]["mean_explicit_requests"] < mean["reactive"]["mean_explicit_requests"]
    assert mean["probability"]["mean_makespan_s"] < mean["reactive"]["mean_makespan_s"]
    assert mean["oracle"]["mean_makespan_s"] < mean["probability"]["mean_makespan_s"]


def test_new_colours_and_longer_flags(tmp_path):
    fs = parse_flags(
        "inventory: {teal: 3, mauve: 2, ochre: 1}\n"
        "flags:\n  Four: [teal, mauve, teal, ochre]\n  Five: [mauve, teal, teal, mauve, teal]\n",
        "new.yaml",
    )
    with Simulation(SimConfig(flags=fs, rules=rules_from_flags(fs), policy="rules")) as sim:
        for i, name in enumerate(("Four", "Five")):
            m = sim.run_episode(i, 5, target=name)
            assert m["completed"], m["failure"]
            assert m["built"] == list(fs.flag(name).stripes)
        colours = {sim.layout.color(c) for c in fs.inventory} | {sim.layout.color("violet")}
        assert len(colours) == 4  # distinct generated colours


def test_block_conservation_holds_with_noise(flags, rules):
    with Simulation(SimConfig(flags=flags, rules=rules, policy="probability", noise=True)) as sim:
        for i in range(3):
            m = sim.run_episode(i, 21)
            assert m["failure"] is None and m["completed"]


def test_a_lost_block_fails_the_episode(sims):
    sim = sims("oracle")
    ep = sim.start(0, 1, target="Peru")
    for _ in range(5):
        sim.step(ep)
    sim.world.move_body(sim.world.blocks["orange#1"].body, (0.2, 0.6, 0.025))
    sim.step(ep)
    assert ep.failure == "orange#1 was left at (0.20, 0.60, 0.02)"
    assert sim.metrics(ep)["completed"] is False


def test_weights_and_seed_choose_the_flag(flags, rules):
    fs = parse_flags(
        "inventory: {red: 2, white: 1}\nflags:\n  A: [red, white]\n  B: {stripes: [white, red], weight: 50}\n"
    )
    sim = Simulation(SimConfig(flags=fs, policy="reactive"))
    import numpy as np

    chosen = [sim.choose_flag(np.random.default_rng([4, i]), None).name for i in range(40)]
    assert chosen.count("B") > 30
    assert chosen == [sim.choose_flag(np.random.default_rng([4, i]), None).name for i in range(40)]


def test_cli_json_is_identical_for_the_same_seed(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "cellbrain",
        "simulate",
        "--policy",
        "probability",
        "--episodes",
        "2",
        "--seed",
        "7",
        "--json",
    ]
    a = subprocess.run(cmd, capture_output=True, text=True, check=True)
    b = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert a.stdout == b.stdout
    doc = json.loads(a.stdout)
    assert len(doc["episodes"]) == 2 and all(e["completed"] for e in doc["episodes"])
    assert all(k in e for e in doc["episodes"] for k in CONTRACT)
    assert doc["summary"]["episodes"] == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--target", "Peur"], "cellbrain: error: unknown flag 'Peur'; did you mean 'Peru'?"),
        (
            ["--policy", "probabilty"],
            "cellbrain: error: unknown policy 'probabilty'; did you mean 'probability'?",
        ),
        (["--episodes", "0"], "cellbrain simulate: error: argument --episodes: expected at least 1, found 0"),
        (["--operator", "sleepy"], "cellbrain: error: unknown operator profile 'sleepy'"),
    ],
)
def test_cli_bad_arguments(args, message):
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", *args], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(message), proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_record_writes_trace_and_video(tmp_path):
    out = tmp_path / "rec"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "simulate",
            "--policy",
            "oracle",
            "--target",
            "Italy",
            "--seed",
            "2",
            "--record",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(x) for x in (out / "episode_000.jsonl").read_text().splitlines()]
    assert lines[0]["event"] == "start" and lines[0]["flag"] == "Italy"
    commands = [x for x in lines if "command" in x]
    assert {c["command"] for c in commands} == {"move", "grasp", "release"}
    first = commands[0]
    assert first["state"] == "picking_up" and first["cause"].startswith("fetch green")
    assert any(d["kind"] == "Fetch" for d in first["decisions"]) and "stock" in first["facts"]
    import cv2

    video = cv2.VideoCapture(str(out / "episode_000.mp4"))
    ok, frame = video.read()
    assert ok and frame.shape == (360, 480, 3)
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) > 20


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["reactive", "probability", "rules", "oracle"])
def test_every_default_flag_completes(flags, rules, policy):
    with Simulation(SimConfig(flags=flags, rules=rules, policy=policy)) as sim:
        for i, name in enumerate(flags.flags):
            m = sim.run_episode(i, 0, target=name)
            assert m["completed"], (name, m["failure"])


@pytest.mark.slow
def test_conservation_over_many_seeded_episodes(flags, rules):
    with Simulation(
        SimConfig(
            flags=flags,
            rules=rules,
            policy="probability",
            noise=True,
            operator=cellbrain.sim.profile("hasty"),
        )
    ) as sim:
        for seed in range(12):
            m = sim.run_episode(0, seed)
            assert m["failure"] is None, (seed, m["failure"])


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run for a virtual display")
def test_gui_opens_a_window_on_a_virtual_display():
    cmd = [
        "xvfb-run",
        "-a",
        sys.executable,
        "-m",
        "cellbrain",
        "simulate",
        "--gui",
        "--policy",
        "oracle",
        "--target",
        "Peru",
        "--json",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-500:]
    (episode,) = json.loads(proc.stdout)["episodes"]
    assert episode["completed"]


@pytest.mark.parametrize(("policy", "requests"), [("reactive", 2), ("rules", 0)])
def test_operator_picking_the_first_block_starts_the_flag(flags, rules, policy, requests):
    config = SimConfig(
        flags=flags, rules=rules, policy=policy, operator=cellbrain.sim.profile("starts_flags")
    )
    with Simulation(config) as sim:
        m = sim.run_episode(0, 2, target="Portugal")
    assert m["completed"], m["failure"]
    assert m["built"] == ["green", "red", "red"]
    assert m["explicit_requests"] == requests


def test_each_episode_lists_its_decisions_with_their_why(flags, rules):
    """issue 15, item 7: `simulate --json` had no decisions at all."""
    config = SimConfig(flags=flags, rules=rules, policy="oracle", physics="kinematic")
    with Simulation(config) as sim:
        m = sim.run_episode(0, 3, target="Peru")
    fetches = [d for d in m["decisions"] if d["kind"] == "fetch"]
    assert [d["color"] for d in fetches] == ["red", "white", "red"]
    assert all(d["why"] == "anticipated by oracle" for d in fetches)
    assert [d["t"] for d in m["decisions"]] == sorted(d["t"] for d in m["decisions"])
    assert set(m["decisions"][0]) == {"t", "kind", "color", "why"}


@pytest.mark.parametrize("name", [None, "oracel"])
def test_an_unknown_perception_is_named_before_anything_starts(flags, name) -> None:
    from cellbrain.errors import UnknownNameError

    with pytest.raises(UnknownNameError) as info:
        Simulation(SimConfig(flags=flags, perception=name))
    hint = "; did you mean 'oracle'?" if name else ""
    assert str(info.value).startswith(f"unknown perception {name!r}{hint} (valid: camera, ")


def test_the_rules_policy_without_rules_says_what_to_pass_before_the_scene_is_built(flags) -> None:
    """It was said at the first episode, after the scene was built."""
    from cellbrain.errors import CellRuntimeError

    sim = Simulation(SimConfig(flags=flags, physics="kinematic"))  # policy "rules", the default
    with pytest.raises(TypeError) as info:
        sim.setup()
    with pytest.raises(CellRuntimeError):
        sim.world  # noqa: B018 - nothing was built
    assert str(info.value) == (
        "the rules policy needs rules=, a rule set: cellbrain.load_rules(FILE, flags=flags) "
        "(SimConfig(rules=...) in a simulation; the packaged rules are "
        "cellbrain.default_path('rules')), or choose another policy"
    )


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        ("probabilty", "unknown policy 'probabilty'; did you mean 'probability'? (valid: bayes, "),
        ("bayes", "the bayes policy needs costs= (a cellbrain.policies.costs.Costs)"),
    ],
)
def test_a_policy_that_cannot_be_built_is_said_at_setup(flags, rules, policy, message):
    sim = Simulation(SimConfig(flags=flags, rules=rules, physics="kinematic", policy=policy))
    with pytest.raises((TypeError, LookupError)) as info:
        sim.setup()
    assert str(info.value).startswith(message)
    sim.close()


def test_the_rules_may_be_given_after_the_simulation_is_made(flags, rules):
    """As examples/custom_cell.py does: its rules use a condition its plugin registers."""
    config = SimConfig(flags=flags, physics="kinematic", max_time=5)
    sim = Simulation(config)
    config.rules = rules
    with sim:
        assert sim.run_episode(0, 1)["makespan_s"] > 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"max_time": -1},
            "SimConfig: max_time must be seconds above 0 and at most 86400, found -1 (an int)",
        ),
        (
            {"max_time": float("nan"), "speed_scale": 2.0},
            "SimConfig: max_time must be seconds above 0 and at most 86400, found nan (a float); "
            "speed_scale must be a fraction of the UR10e's joint speeds above 0 and at most 1, "
            "found 2.0 (a float)",
        ),
    ],
)
def test_numbers_a_simulation_cannot_run_are_refused_when_it_is_made(flags, change, message) -> None:
    """A negative max_time ended every episode at once, unfinished, without a word."""
    with pytest.raises(ValueError) as info:
        Simulation(SimConfig(flags=flags, physics="kinematic", policy="reactive", **change))
    assert str(info.value) == message


def test_fields_of_the_wrong_type_are_refused_when_a_simulation_is_made_all_at_once(flags) -> None:
    """Regression: faults="noise:0.01", plugins="x.py" or layout="my.yaml" (strings where parsed
    values belong) failed later with an AttributeError, or ran without them (noise="yes")."""
    config = SimConfig(flags=flags, physics="kinematic", faults="noise:0.01", plugins="x.py", noise="yes")  # type: ignore[arg-type]
    with pytest.raises(TypeError) as info:
        Simulation(config)
    assert str(info.value) == (
        "SimConfig: noise must be True or False, found 'yes' (a str); faults must be a FaultSpec or "
        "None: cellbrain.faults.parse_faults('noise:0.01'), found 'noise:0.01' (a str); plugins must "
        "be a sequence of Plugin: (cellbrain.plugins.load_plugin(PATH),), found 'x.py' (a str)"
    )
    with pytest.raises(
        TypeError, match=r"^SimConfig: flags must be a FlagSet: cellbrain.load_flags\(PATH\), found"
    ):
        Simulation(SimConfig(flags="flags.yaml", physics="kinematic"))  # type: ignore[arg-type]


def test_an_unknown_rule_backend_is_refused_when_a_simulation_is_made(flags) -> None:
    from cellbrain.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match=r"unknown rule engine backend 'clip'; did you mean 'clips'\?"):
        Simulation(SimConfig(flags=flags, physics="kinematic", engine="clip"))


def test_an_episode_before_setup_says_to_set_up(flags) -> None:
    from cellbrain.errors import CellRuntimeError

    sim = Simulation(SimConfig(flags=flags, policy="reactive", physics="kinematic"))
    with pytest.raises(CellRuntimeError) as info:
        sim.run_episode(0, 0)
    assert str(info.value) == (
        "the simulation is not set up: call setup() first (or use `with Simulation(config) as sim:`)"
    )


def test_a_simulation_reads_no_file_until_setup(flags, monkeypatch) -> None:
    """Regression (stop 45): the constructor read the packaged layout and operator files and
    built the scene; it now only checks names and types, and ``setup()`` does the rest."""
    import cellbrain.sim.episode as episode
    from cellbrain.errors import CellRuntimeError

    read: list[str] = []
    real_layout, real_profile = episode.load_layout, episode.profile
    monkeypatch.setattr(episode, "load_layout", lambda *a: read.append("layout") or real_layout(*a))
    monkeypatch.setattr(episode, "profile", lambda *a: read.append("profile") or real_profile(*a))
    sim = Simulation(SimConfig(flags=flags, policy="reactive", physics="kinematic"))
    assert read == []
    with pytest.raises(CellRuntimeError, match="not set up"):
        sim.world  # noqa: B018 - the property is the test
    with sim:
        assert read == ["layout"] and sim.world.client >= 0
        sim.run_episode(0, 0)
        assert read == ["layout", "profile"]
    sim.close()  # closing twice, or a simulation never set up, is harmless
    Simulation(SimConfig(flags=flags, policy="reactive", physics="kinematic")).close()


@pytest.mark.parametrize(
    ("index", "seed", "what"), [(0, -1, "seed -1"), (0, 1.5, "seed 1.5"), (-2, 0, "episode index -2")]
)
def test_a_seed_or_index_that_is_not_a_whole_number_is_refused(flags, index, seed, what) -> None:
    name, value = what.rsplit(" ", 1)
    with Simulation(SimConfig(flags=flags, policy="probability", physics="kinematic", max_time=1.0)) as sim:
        with pytest.raises(ValueError) as info:
            sim.run_episode(index, seed)
        assert str(info.value) == f"the {name} must be a whole number, 0 or more; found {value}"
        assert sim.run_episode(0, 3)["seed"] == 3  # the simulation is still usable


def test_an_operator_given_by_name_says_how_to_give_a_profile(flags) -> None:
    with pytest.raises(TypeError) as info:
        Simulation(SimConfig(flags=flags, policy="reactive", operator="hasty"))  # type: ignore[arg-type]
    assert str(info.value) == (
        "SimConfig(operator=...) takes an operator Profile, e.g. cellbrain.sim.profile('hasty'); found 'hasty'"
    )


def test_each_episodes_plugin_perception_source_is_closed_after_it(flags, rules, caplog):
    """Regression: a plugin's source (a camera, a file) was built anew every episode and never
    closed; one whose close() fails is logged and the run goes on."""
    from cellbrain.plugins import Plugin

    made: list[Any] = []

    class Source:
        def __init__(self, oracle: Any, fail: bool) -> None:
            self.oracle, self.fail, self.closed = oracle, fail, 0

        def observe(self, t: float) -> Any:
            return self.oracle.observe(t)

        def close(self) -> None:
            self.closed += 1
            if self.fail:
                raise OSError("camera unplugged")

    def factory(*, oracle: Any, **context: Any) -> Source:
        made.append(Source(oracle, fail=len(made) == 1))
        return made[-1]

    plugin = Plugin(name="counting", source="test", perception={"counting": factory})
    cfg = SimConfig(flags=flags, rules=rules, physics="kinematic", perception="counting", plugins=(plugin,))
    with Simulation(cfg) as sim:
        for index in range(3):
            sim.start(index, seed=index, target="Peru")
            assert [s.closed for s in made] == [1] * index + [0]  # the earlier ones, once each
    assert [s.closed for s in made] == [1, 1, 1]  # the last one with the simulation
    assert any("a perception source failed to close" in r.getMessage() for r in caplog.records)
