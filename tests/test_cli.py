from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.cli import build_parser, main

FLAGS = str(default_flags_path())
RULES = str(default_rules_path())

UNCHECKED = "; colours not checked: give one flag file with it (cellbrain validate FLAGS RULES)"
KINDS = (
    "a flag file ('inventory' and 'flags'), a rule file ('rules') or a cell layout ('table', 'robot', ...)"
)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_validate_defaults(capsys):
    code, out, err = run(capsys, "validate", FLAGS, RULES)
    assert code == 0, err
    assert out.splitlines() == [
        f"{FLAGS}: ok (14 flags, 10 blocks)",
        f"{RULES}: ok (30 rules against {FLAGS})",
    ]


def test_validate_reports_every_problem_of_every_file(capsys, write):
    flags = write("f.yaml", "inventory: {red: 1}\nflags:\n  A: [red, blu]\n  B: [red, red]\n")
    rules = write("r.yaml", "rules:\n  - {name: x, when: {delivered: [grean]}, then: {fetch: red}}\n")
    code, out, err = run(capsys, "validate", str(flags), str(rules))
    assert code == 2
    assert err.splitlines() == [
        f"{flags}:3:12: unknown colour 'blu'; known: red",
        f"{flags}:4:6: flag 'B' needs 2 'red' blocks but the inventory holds 1; add blocks or drop the flag",
    ]
    # the flag file is broken, so the rules can only be checked for their structure
    assert out.splitlines() == [f"{rules}: ok (1 rule{UNCHECKED})"]


def test_validate_counts_in_the_singular_and_the_plural(capsys, write):
    one = write("one.yaml", "inventory: {red: 1}\nflags:\n  Solo: [red]\n")
    two = write("two.yaml", "inventory: {red: 2}\nflags:\n  A: [red]\n  B: [red, red]\n")
    code, out, _ = run(capsys, "validate", str(one))
    assert code == 0 and out.splitlines() == [f"{one}: ok (1 flag, 1 block)"]
    code, out, _ = run(capsys, "validate", str(two))
    assert code == 0 and out.splitlines() == [f"{two}: ok (2 flags, 2 blocks)"]


def test_rules_checked_against_flags_given(capsys, write):
    rules = write("r.yaml", "rules:\n  - {name: x, when: {delivered: [grean]}, then: {fetch: red}}\n")
    code, _, err = run(capsys, "validate", FLAGS, str(rules))
    assert code == 2
    assert err.splitlines() == [f"{rules}:2:34: unknown colour 'grean'; did you mean 'green'?"]
    code, out, err = run(capsys, "validate", str(rules))
    # issue 15, item 9: alone, the colours were skipped silently
    assert code == 0 and out.strip() == f"{rules}: ok (1 rule{UNCHECKED})"


def test_validate_warns_of_rules_the_inventory_never_lets_fetch(capsys, write):
    """Such rules were "ok": 3 red blocks delivered from an inventory of 2 never happens."""
    rules = write(
        "r.yaml",
        "rules:\n"
        "  - {name: three-reds, when: {delivered: [red, red, red]}, then: {fetch: white}}\n"
        "  - {name: third-red, when: {delivered: [red, red]}, then: {fetch: red}}\n"
        "  - {name: second-red, when: {delivered: [red]}, then: {fetch: red}}\n"
        "  - {name: any, when: {}, then: {fetch: white}}\n",
    )
    code, out, err = run(capsys, "validate", FLAGS, str(rules))
    assert code == 0 and out.splitlines()[-1] == f"{rules}: ok (4 rules against {FLAGS})"
    assert err.splitlines() == [
        f"{rules}:2: warning: rule 'three-reds' never fetches: 'delivered' takes 3 'red' blocks and the "
        "inventory holds 2",
        f"{rules}:3: warning: rule 'third-red' never fetches: it fetches 'red' once 'delivered' has taken "
        "every 'red' block",
    ]
    code, _, err = run(capsys, "validate", FLAGS, RULES)
    assert (code, err) == (0, "")  # the generated rules fetch only what a flag can take


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", f"1:1: file is empty; expected {KINDS}"),
        ("[1, 2]\n", f"1:1: expected {KINDS}, found a list of 2 items"),
        ("rules: []\nflags: {}\n", f"1:1: cannot tell the file's kind from its keys; expected {KINDS}"),
        ("a: [\n", "2:1: invalid YAML: expected the node content, but found '<stream end>'"),
    ],
)
def test_validate_bad_files(capsys, write, text, message):
    """(KINDS: a flag file, a rule file or a cell layout.)"""
    path = write("x.yaml", text)
    code, _, err = run(capsys, "validate", str(path))
    assert code == 2
    assert err.splitlines() == [f"{path}:{message}"]


def test_validate_missing_file(capsys, tmp_path):
    code, _, err = run(capsys, "validate", str(tmp_path / "nope.yaml"))
    assert (code, err.strip()) == (2, f"{tmp_path / 'nope.yaml'}:1:1: file not found")


def test_generate_to_stdout_matches_default(capsys):
    code, out, _ = run(capsys, "rules", "generate", FLAGS)
    assert code == 0
    assert out == default_rules_path().read_text()


def test_generate_writes_atomically_and_keeps_old_file_on_error(capsys, tmp_path, write):
    out = tmp_path / "gen.yaml"
    assert run(capsys, "rules", "generate", FLAGS, "-o", str(out))[0] == 0
    assert out.read_text() == default_rules_path().read_text()
    out.write_text("precious\n")
    bad = write("bad.yaml", "inventory: {red: 1}\nflags: {A: [blue]}\n")
    code, _, err = run(capsys, "rules", "generate", str(bad), "-o", str(out))
    assert code == 2 and err.strip() == f"{bad}:2:13: unknown colour 'blue'; known: red"
    assert out.read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "gen.yaml"]


def test_generate_refuses_to_overwrite_its_input(capsys, tmp_path):
    flags = tmp_path / "f.yaml"
    flags.write_text(default_flags_path().read_text())
    code, _, err = run(capsys, "rules", "generate", str(flags), "-o", str(flags))
    assert code == 2 and "refusing to overwrite the flag file" in err
    assert flags.read_text() == default_flags_path().read_text()


def test_policies_lists_the_registry(capsys):
    code, out, _ = run(capsys, "policies")
    assert code == 0
    assert [line.split()[0] for line in out.splitlines()] == [
        "bayes",
        "expected",
        "learned",
        "oracle",
        "probability",
        "reactive",
        "rules",
    ]


@pytest.mark.parametrize("fmt", ["flags", "rules"])
def test_schema_is_json(capsys, fmt):
    code, out, _ = run(capsys, "schema", fmt)
    schema = json.loads(out)
    assert code == 0 and schema["type"] == "object" and schema["additionalProperties"] is False


def test_schema_accepts_the_defaults(capsys):
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    for fmt, path in (("flags", FLAGS), ("rules", RULES)):
        run(capsys, "schema", fmt)
        jsonschema.validate(yaml.safe_load(Path(path).read_text()), json.loads(run(capsys, "schema", fmt)[1]))


def test_bad_arguments_exit_2_on_one_line(capsys):
    code, _, err = run(capsys, "schema", "nope")
    assert code == 2
    assert err.splitlines() == [
        "cellbrain schema: error: argument format: invalid choice: 'nope' (choose from 'flags', 'rules') "
        "(see cellbrain schema --help)"
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # the command's own parser answers, with the closest of its options (it was cellbrain's,
        # "unrecognized arguments: --polcy rules (see cellbrain --help)")
        (
            ["simulate", "--polcy", "rules"],
            "cellbrain simulate: error: unrecognized arguments: --polcy rules; did you mean --policy? "
            "(see cellbrain simulate --help)",
        ),
        (
            ["grasp", "train", "--out", "m.pt", "--archh=mlp"],
            "cellbrain grasp train: error: unrecognized arguments: --archh=mlp; did you mean --arch? "
            "(see cellbrain grasp train --help)",
        ),
        (
            ["simulate", "--zzz"],
            "cellbrain simulate: error: unrecognized arguments: --zzz (see cellbrain simulate --help)",
        ),
        (
            ["simulat"],
            "cellbrain: error: argument command: invalid choice: 'simulat' (choose from 'validate', 'rules', "
            "'policies', 'simulate', 'run', 'learn', 'costs', 'sweep', 'report', 'perception', 'grasp', "
            "'schema'); did you mean 'simulate'? (see cellbrain --help)",
        ),
        (
            ["simulate", "--log-level", "inf"],
            "cellbrain simulate: error: argument --log-level: invalid choice: 'inf' (choose from 'debug', "
            "'info', 'warning', 'error'); did you mean 'info'? (see cellbrain simulate --help)",
        ),
    ],
)
def test_an_unknown_option_or_command_is_told_the_closest_one(capsys, argv, message):
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.splitlines() == [message]


@pytest.mark.parametrize("where", ["before", "after"])
def test_cellbrains_own_options_may_follow_the_command(where):
    """Regression: `cellbrain validate F --log-level info` was "unrecognized arguments"."""
    own = ["--log-level", "error", "--log-json"]
    argv = [*own, "validate", FLAGS] if where == "before" else ["validate", FLAGS, *own]
    args = build_parser().parse_args(argv)
    assert (args.log_level, args.log_json, args.command) == ("error", True, "validate")
    plain = build_parser().parse_args(["validate", FLAGS])
    assert (plain.log_level, plain.log_json) == ("warning", False)  # a command leaves the defaults be
    assert not any(k.startswith("_cellbrain") for k in vars(args))


def test_version(capsys):
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.startswith("cellbrain 0.")


def test_console_script_has_no_traceback_on_bad_input(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "validate", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr == f"{bad}:1:1: binary file, expected YAML text\n"


def test_log_json(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "--log-json", "--log-level", "info", "validate", FLAGS],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0


def test_validate_checks_a_layouts_safety_terms(capsys, write):
    """Regression (issue 14, item 6): a layout at 1e-9 s switched the monitor off."""
    from cellbrain.assets import asset

    text = asset("sim", "cell.yaml").read_text().replace("stopping_time: 0.3 ", "stopping_time: 1e-9")
    path = write("cell.yaml", text)
    code, _, err = run(capsys, "validate", str(path))
    assert code == 2
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "stopping_time" in t)
    assert err.strip() == (
        f"{path}:{line}:18: safety 'stopping_time' must be at least 0.1 s (a UR arm at speed needs "
        "0.16-0.53 s to stop), found 1e-09"
    )


def test_a_layout_may_raise_the_speed_a_resting_hand_is_presumed_to_set_off_at(capsys, write):
    """A noisier sensor hides a reach's start longer: the layout can presume a faster set-off
    (the arm then slows sooner near a resting hand), never a slower one than 0.3 m/s."""
    from cellbrain.assets import asset
    from cellbrain.layout import load_layout
    from cellbrain.safety import SeparationMonitor

    base = asset("sim", "cell.yaml").read_text()
    anchor = "  uncertainty: 0.05"
    assert anchor in base
    raised = write("raised.yaml", base.replace(anchor, "  assumed_hand_speed: 0.6\n" + anchor))
    params = load_layout(raised).safety
    assert params.assumed_hand_speed == 0.6 and params.problems() == []
    limits = []
    for monitor in (SeparationMonitor(), SeparationMonitor(params)):
        for k in range(5):  # a still hand 1.1 m from a resting tool
            status = monitor.update(k * 0.1, (1.4, 0.0, 0.3), (0.3, 0.0, 0.3), (0.0, 0.0, 0.0))
        limits.append(status.speed_limit)
    assert limits == pytest.approx([(1.1 - 0.15 - 0.3 * 0.8) / 0.35, (1.1 - 0.15 - 0.6 * 0.8) / 0.35])
    text = base.replace(anchor, "  assumed_hand_speed: 0.1\n" + anchor)
    lowered = write("lowered.yaml", text)
    code, _, err = run(capsys, "validate", str(lowered))
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "assumed_hand_speed" in t)
    assert code == 2 and err.strip() == (
        f"{lowered}:{line}:23: safety 'assumed_hand_speed' must be at least 0.3 m/s (a resting hand "
        "may set off at least this fast), found 0.1"
    )


def test_simulate_help_lists_the_registered_policies_and_profiles(capsys):
    """issue 15, item 8: --help listed four of six policies and no profile."""
    from cellbrain.policies import POLICIES

    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"{', '.join(POLICIES.names())} (default rules)" in text
    assert "careful, default, erratic, hasty, human, intruder, starts_flags" in text


def test_validate_hints_at_a_plugin_for_an_unknown_condition(capsys, write):
    rules = write("r.yaml", "rules:\n  - {name: x, when: {elapsed: {min: 3}}, then: {fetch: red}}\n")
    code, _, err = run(capsys, "validate", str(rules))
    assert code == 2
    assert err.strip().endswith("if it is a plugin's condition, load the plugin (--plugin)")


def test_validate_warns_of_a_colour_the_simulator_cannot_draw(capsys, write):
    flags = write("f.yaml", "inventory: {zorro: 1, red: 1}\nflags:\n  A: [zorro, red]\n")
    code, _, err = run(capsys, "validate", str(flags))
    assert code == 0
    assert err.strip() == (
        f"{flags}: warning: colour 'zorro' has no RGB in the packaged layout: simulate will refuse it; "
        "copy sim/cell.yaml, add it to the palette and pass --layout COPY"
    )
    code, _, err = run(capsys, "simulate", "--flags", str(flags), "--physics", "kinematic")
    assert code == 2 and "pass --layout COPY" in err and "violet" not in err


@pytest.mark.parametrize(
    "rule",
    [
        {"name": "a", "when": {}, "then": {"fetch": "red"}},
        {"name": "  ", "when": {}, "then": {"fetch": "red"}},
        {"name": "a", "when": {}, "then": {"anticipate": False}},
        {"name": "a", "when": {}, "then": {"anticipate": True}},
        {"name": "a", "when": {}, "then": {"decline": "too late"}},
        {"name": "a", "when": {}, "then": {"fetch": "red", "anticipate": False}},
        {"name": "a", "when": {}, "then": {}},
    ],
)
def test_the_rules_schema_and_the_loader_agree(capsys, rule):
    """issue 15, item 13: the JSON Schema accepted a rule named "  " that the loader refused."""
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    from cellbrain.errors import ConfigError
    from cellbrain.rules import parse_rules

    schema = json.loads(run(capsys, "schema", "rules")[1])
    try:
        jsonschema.validate({"rules": [rule]}, schema)
        by_schema = True
    except jsonschema.ValidationError:
        by_schema = False
    try:
        parse_rules(yaml.safe_dump({"rules": [rule]}), "r.yaml")
        by_loader = True
    except ConfigError:
        by_loader = False
    assert by_schema == by_loader


@pytest.mark.parametrize("policy", ["learned", "expected", "bayes"])
def test_simulate_without_a_store_learns_in_memory_and_repeats_itself(capsys, tmp_path, monkeypatch, policy):
    from cellbrain.policies.costs import Costs

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    Costs((3.0, 3.7), (4.2, 8.0), (2.8, 1.7), (1.8, 2.4)).save(tmp_path / "costs.json")
    costs = ["--costs", str(tmp_path / "costs.json")] if policy == "bayes" else []
    argv = [
        "simulate",
        "--physics",
        "kinematic",
        "--episodes",
        "2",
        "--seed",
        "7",
        "--policy",
        policy,
        *costs,
        "--json",
    ]
    first = run(capsys, *argv)
    second = run(capsys, *argv)
    assert first[0] == 0
    assert first == second  # byte-identical: the first run taught the second nothing
    assert not (tmp_path / "data").exists()  # the user's default store was not written


def test_a_first_stripe_rule_fires_only_with_anticipate_first_and_is_noted_without(capsys, write):
    """Regression: a rule for a flag's first stripe (`delivered: []`) on a signal never fired in
    `simulate` and said nothing; the CLI had no way to let it fire."""
    rules = write(
        "r.yaml",
        "rules:\n"
        "  - name: start-right-red\n"
        "    when: {delivered: [], user_side: right}\n"
        "    then: {fetch: red}\n"
        "  - name: red-white\n"
        "    when: {delivered: [red]}\n"
        "    then: {fetch: white}\n",
    )
    argv = ["simulate", "--physics", "kinematic", "--rules", str(rules), "--target", "Peru", "--json"]
    code, out, err = run(capsys, *argv)
    assert code == 0
    assert err == (
        f"cellbrain: note: rule 'start-right-red' ({rules}:2) is for a flag's first stripe, which the "
        "operator asks for: it fires only with --anticipate-first\n"
    )
    first = json.loads(out)["episodes"][0]["decisions"][0]
    assert (first["color"], first["why"]) == ("red", "requested")
    code, out, err = run(capsys, *argv, "--anticipate-first")
    assert (code, err) == (0, "")
    first = json.loads(out)["episodes"][0]["decisions"][0]
    assert (first["color"], first["why"]) == ("red", "anticipated by rule:start-right-red")


def test_a_reader_that_went_away_ends_the_command_without_a_traceback():
    """`cellbrain ... --json | head -1` printed a BrokenPipeError traceback once head had gone."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "cellbrain", "schema", "rules"],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
        )
    finally:
        os.close(write)
    assert (proc.returncode, proc.stderr) == (1, "")
