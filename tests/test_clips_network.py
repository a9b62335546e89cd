"""The clips backend decides as the experta backend does, and is chosen only where it can run."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cellbrain
from cellbrain._experta import Rule
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.clips_network import quote, yaml_rule
from cellbrain.conditions import CONDITIONS
from cellbrain.engine import Engine, RobotSnapshot
from cellbrain.errors import UnknownNameError
from cellbrain.facts import Ask, Hover, Tick
from cellbrain.flags import WRONG_BLOCK
from cellbrain.memory import TaskMemory
from cellbrain.networks import BackendError
from cellbrain.observations import GraspedObject, HoverEvent, Observation
from cellbrain.rules import RuleSet, RuleSpec, When, parse_rules
from cellbrain.safety import SafetyStatus

FLAGS = cellbrain.load_flags(default_flags_path())
RULES = cellbrain.load_rules(default_rules_path(), flags=FLAGS)
COLORS = sorted(FLAGS.colors)


def decided(decisions) -> list[tuple]:
    return [(type(d).__name__, *sorted(d.as_dict().items())) for d in decisions]


def pair(policy: str = "rules", rules=RULES) -> tuple[Engine, Engine]:
    def make() -> cellbrain.Policy:
        return cellbrain.make_policy(policy, flags=FLAGS, rules=rules, target="Peru")

    return Engine(make(), backend="experta"), Engine(make(), backend="clips")


# -- one situation after another, both backends side by side ---------------------------------

colour = st.sampled_from(COLORS)
ticks = st.lists(
    st.fixed_dictionaries(
        {
            "hovers": st.lists(st.sampled_from([*COLORS, WRONG_BLOCK]), max_size=3),
            "stock": st.dictionaries(colour, st.integers(0, 2)),
            "uncertain": st.lists(colour, max_size=2, unique=True),
            "user_side": st.sampled_from([None, "left", "right"]),
            "in_hand": st.sampled_from([None, *COLORS]),
            "grasped": st.sampled_from([None, "phone", "screwdriver"]),
            "unsure": st.booleans(),
            "delivered": st.lists(colour, max_size=3),
            "rejected": st.lists(colour, max_size=2, unique=True),
            "requests": st.lists(colour, max_size=3),
            "state": st.sampled_from(["idle", "picking_up", "moving_to_handover"]),
            "fetching": st.sampled_from(["", *COLORS]),
            "holding": st.sampled_from(["", *COLORS]),
            "side": st.sampled_from(["", "left", "right"]),
            "flags": st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()),
            "clear": st.booleans(),
        }
    ),
    min_size=1,
    max_size=12,
)


def situation(spec: dict, t: float, seq: int) -> tuple[Observation, TaskMemory, RobotSnapshot, SafetyStatus]:
    obs = Observation(
        t=t,
        stock={c: spec["stock"].get(c, 1) for c in COLORS},
        hovers=tuple(HoverEvent(color=c, seq=seq + i) for i, c in enumerate(spec["hovers"])),
        uncertain=tuple(spec["uncertain"]),
        user_side=spec["user_side"],
        in_hand=spec["in_hand"],
        grasped=GraspedObject(object=spec["grasped"], confidence=0.9, unsure=spec["unsure"])
        if spec["grasped"]
        else None,
    )
    memory = TaskMemory(delivered=list(spec["delivered"]), rejected=list(spec["rejected"]))
    for c in spec["requests"]:
        memory.apply(Ask(color=c))
    moving, abortable, takes, approaching = spec["flags"]
    robot = RobotSnapshot(
        state=spec["state"],
        fetching=spec["fetching"],
        holding=spec["holding"],
        side=spec["side"],
        moving=moving,
        abortable=abortable,
        takes_requests=takes,
        approaching=approaching,
    )
    safety = SafetyStatus(clear=spec["clear"], reason="" if spec["clear"] else "hand unseen")
    return obs, memory, robot, safety


@pytest.mark.parametrize("policy", ["rules", "probability", "reactive", "oracle"])
@settings(max_examples=30, deadline=None)
@given(stream=ticks)
def test_both_backends_decide_the_same_on_any_stream_of_situations(policy: str, stream: list[dict]) -> None:
    experta, clips = pair(policy)
    for i, spec in enumerate(stream):
        obs, memory, robot, safety = situation(spec, 0.1 * i, 10 * i)
        expected = decided(experta.tick(obs, copy.deepcopy(memory), robot, safety))
        assert decided(clips.tick(obs, memory, robot, safety)) == expected, f"tick {i}: {spec}"


def test_an_unsure_grasp_fires_no_grasped_rule_on_either_backend() -> None:
    rules = parse_rules(
        "rules:\n  - {name: g, when: {grasped: phone, min_confidence: 0.5}, then: {fetch: red}}\n",
        flags=FLAGS,
    )
    experta, clips = pair("rules", rules)
    memory = TaskMemory(delivered=["white"])
    fired = []
    for unsure in (True, False):
        obs = Observation(
            stock=dict(FLAGS.inventory), grasped=GraspedObject(object="phone", confidence=0.9, unsure=unsure)
        )
        a, b = experta.tick(obs, copy.deepcopy(memory)), clips.tick(obs, copy.deepcopy(memory))
        assert decided(a) == decided(b)
        fired.append([d.as_dict() for d in b])
    assert fired == [[], [{"color": "red", "why": "anticipated by rule:g"}]]


def test_several_fetchable_requests_are_served_in_experta_order() -> None:
    """The case the chooser rules exist for: three requests the robot can fetch at once."""
    experta, clips = pair("reactive")
    robot = RobotSnapshot(takes_requests=True)
    for requests in (["red", "dark_blue", "white"], ["white", "red"], ["dark_blue", "white", "red"]):
        memory = TaskMemory()
        for c in requests:
            memory.apply(Ask(color=c))
        obs = Observation(stock=dict(FLAGS.inventory))
        a, b = experta.tick(obs, copy.deepcopy(memory), robot), clips.tick(obs, memory, robot)
        assert decided(a) == decided(b)
        assert [type(d).__name__ for d in b] == ["Fetch"]


def test_recorded_episodes_give_the_same_decisions_tick_by_tick() -> None:
    """Ticks recorded from kinematic episodes (three policies, noisy hands, two operators)
    replayed through both backends."""
    from cellbrain.sim import SimConfig, Simulation, profile

    recorded: list[tuple] = []
    original = Engine.tick

    def record(self, obs, memory, robot=None, safety=cellbrain.safety.CLEAR):
        recorded.append((obs, copy.deepcopy(memory), robot, safety, self.policy.name))
        return original(self, obs, memory, robot, safety)

    Engine.tick = record  # type: ignore[method-assign]
    try:
        for policy, operator in (("rules", "default"), ("probability", "hasty"), ("expected", "careful")):
            config = SimConfig(
                flags=FLAGS,
                rules=RULES,
                policy=policy,
                physics="kinematic",
                noise=True,
                operator=profile(operator),
            )
            with Simulation(config) as sim:
                for seed in range(2):
                    sim.run_episode(0, seed)
    finally:
        Engine.tick = original  # type: ignore[method-assign]
    assert len(recorded) > 500
    engines: dict[str, tuple[Engine, Engine]] = {}
    changed = 0
    for obs, memory, robot, safety, name in recorded:
        if name not in engines:
            engines[name] = pair(name if name != "expected" else "probability")
        experta, clips = engines[name]
        a = decided(experta.tick(obs, copy.deepcopy(memory), robot, safety))
        assert decided(clips.tick(obs, memory, robot, safety)) == a
        changed += bool(a)
    assert changed > 20  # the streams did decide things


def test_a_whole_simulate_run_is_byte_identical_on_both_backends() -> None:
    from cellbrain.sim import SimConfig, Simulation

    out = {}
    for backend in ("experta", "clips"):
        config = SimConfig(flags=FLAGS, rules=RULES, policy="rules", physics="kinematic", engine=backend)
        with Simulation(config) as sim:
            out[backend] = [sim.run_episode(0, seed) for seed in range(3)]
    assert out["clips"] == out["experta"]


# -- which backend runs --------------------------------------------------------------------


def test_auto_takes_clips_for_builtin_and_yaml_rules_and_experta_for_python_rules() -> None:
    @Rule(Hover(color="red"), Tick())
    def beep(engine) -> None:  # a plugin's Python rule
        pass

    assert Engine(cellbrain.make_policy("rules", flags=FLAGS, rules=RULES)).network == "clips"
    assert Engine(cellbrain.make_policy("probability", flags=FLAGS)).network == "clips"
    assert Engine(cellbrain.make_policy("reactive"), extra_rules=[beep]).network == "experta"
    assert Engine(cellbrain.make_policy("reactive"), backend="experta").network == "experta"


def test_asking_clips_for_python_rules_says_why_not() -> None:
    @Rule(Hover(color="red"), Tick())
    def beep(engine) -> None:
        pass

    engine = Engine(cellbrain.make_policy("reactive"), extra_rules=[beep], backend="clips")
    with pytest.raises(BackendError) as err:
        engine.setup()
    assert str(err.value) == (
        "the clips backend cannot run this cell: Python rules (beep) run on experta only; "
        "use backend 'experta' or 'auto'"
    )


def test_an_unknown_backend_is_named_with_a_suggestion() -> None:
    with pytest.raises(UnknownNameError) as err:
        Engine(backend="clip")
    assert str(err.value) == (
        "unknown rule engine backend 'clip'; did you mean 'clips'? (valid: auto, clips, experta)"
    )


# -- YAML rules are data: quoted, never spliced ------------------------------------------


def test_names_and_reasons_are_quoted_as_clips_strings() -> None:
    assert quote('a "b" \\ c') == '"a \\"b\\" \\\\ c"'
    spec = RuleSpec('x") (assert (Fetch', When(delivered=("red",)), "white")
    text = yaml_rule(spec, 0, 5000)
    assert '"rule:x\\") (assert (Fetch"' in text
    rules = parse_rules(
        'rules:\n  - name: \'evil") (assert (Fetch (color "red")))\'\n    when: {delivered: [red]}\n'
        "    then: {fetch: white}\n",
        flags=FLAGS,
    )
    experta, clips = pair("rules", rules)
    memory = TaskMemory(delivered=["red"])
    obs = Observation(stock=dict(FLAGS.inventory))
    robot = RobotSnapshot(takes_requests=True)
    a, b = experta.tick(obs, copy.deepcopy(memory), robot), clips.tick(obs, memory, robot)
    assert (
        decided(a)
        == decided(b)
        == [("Fetch", ("color", "white"), ("why", "anticipated by rule:" + rules.rules[0].name))]
    )


@pytest.mark.parametrize("char", ["\x00", "\x08"])
def test_a_rule_name_clips_cannot_hold_runs_on_experta(char: str) -> None:
    # NUL ends a CLIPS string and a backspace eats what precedes it: found by fuzzing rule files
    spec = RuleSpec(f"red{char}first", When(), "red")
    policy = cellbrain.make_policy("rules", flags=FLAGS, rules=RuleSet([spec]))
    assert Engine(policy).network == "experta"
    engine = Engine(policy, backend="clips")
    with pytest.raises(BackendError) as err:
        engine.setup()
    code = f"U+{ord(char):04X}"
    assert str(err.value) == (
        f"the clips backend cannot run this cell: CLIPS strings cannot hold the character {code} "
        f"(in {'rule:red' + char + 'first'!r}); use backend 'experta' or 'auto'"
    )


def test_conditions_with_ranges_and_declines_match_alike() -> None:
    cond = cellbrain.Condition("fatigue", lambda o, m: o.extras.get("fatigue"), float)
    cellbrain.register_condition(cond, source="test")
    try:
        rules = parse_rules(
            "rules:\n"
            "  - {name: tired, when: {fatigue: {min: 0.5}}, then: {decline: too tired}}\n"
            "  - {name: fresh, when: {fatigue: {max: 0.2}, delivered: [red]}, then: {fetch: white}}\n"
            "  - {name: exact, when: {fatigue: 0.3}, then: {anticipate: false}}\n",
            flags=FLAGS,
        )
        for value in (0.1, 0.3, 0.7, None):
            experta, clips = pair("rules", rules)
            memory = TaskMemory(delivered=["red"])
            memory.apply(Ask(color="dark_blue"))
            extras = {} if value is None else {"fatigue": value}
            obs = Observation(stock=dict(FLAGS.inventory), extras=extras)
            robot = RobotSnapshot(takes_requests=False)
            a, b = experta.tick(obs, copy.deepcopy(memory), robot), clips.tick(obs, memory, robot)
            assert decided(a) == decided(b), value
    finally:
        CONDITIONS.unregister("fatigue")


def test_engines_leave_no_clips_output_behind() -> None:
    """CLIPS reports memory still held when an environment goes, on stdout; nothing may be."""
    code = (
        "import copy, cellbrain\n"
        "from cellbrain.assets import default_flags_path\n"
        "from cellbrain.engine import Engine, RobotSnapshot\n"
        "from cellbrain.facts import Ask\n"
        "from cellbrain.memory import TaskMemory\n"
        "from cellbrain.observations import Observation, HoverEvent\n"
        "flags = cellbrain.load_flags(default_flags_path())\n"
        "for i in range(3):\n"
        "    e = Engine(cellbrain.make_policy('probability', flags=flags), backend='clips')\n"
        "    m = TaskMemory(delivered=['red']); m.apply(Ask(color='dark_blue'))\n"
        "    for t in range(4):\n"
        "        o = Observation(t=t, stock=dict(flags.inventory), hovers=(HoverEvent(color='red', seq=t),))\n"
        "        e.tick(o, m, RobotSnapshot())\n"
        "    del e\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ""


def test_simulate_with_clips_and_a_plugins_python_rules_is_bad_input() -> None:
    from pathlib import Path

    plugin = Path(__file__).resolve().parents[1] / "examples" / "custom_cell.py"
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--physics", "kinematic", "--plugin", str(plugin),
         "--policy", "fits", "--engine", "clips"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "cellbrain: error: the clips backend cannot run this cell: Python rules (hurry_when_close) "
        "run on experta only; use backend 'experta' or 'auto'"
    )


def test_after_a_quick_rebuild_clips_errors_still_carry_their_message(capfd):
    """A reset rebuilds the rules with CLIPS's error router off (white box: it must be on again)."""
    import clips

    from cellbrain.clips_network import ClipsNetwork

    network = ClipsNetwork()
    network.reset()
    with pytest.raises(clips.CLIPSError) as info:
        network._env.build("(defrule broken")
    assert str(info.value).startswith("[PRNTUTIL2] Syntax Error:")
    capfd.readouterr()  # CLIPS also printed it
