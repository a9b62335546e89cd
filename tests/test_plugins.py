"""Plugins: a module with known names extends a cell through public APIs only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import cellbrain
from cellbrain.conditions import CONDITIONS
from cellbrain.errors import PluginError
from cellbrain.plugins import activate, installed_plugins, load_plugin
from cellbrain.policies import POLICIES, POLICY_SOURCES
from cellbrain.statemachine import StateMachine

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_cell.py"


@pytest.fixture
def clean_registries():
    yield
    for name in ("fits", "entry_policy"):
        if POLICY_SOURCES.get(name, "built-in") != "built-in":
            POLICIES.unregister(name)
            POLICY_SOURCES.pop(name, None)
    CONDITIONS.unregister("reach")


def test_the_example_plugin_defines_each_kind(clean_registries):
    plugin = load_plugin(EXAMPLE)
    assert issubclass(plugin.machine, StateMachine)
    assert "waiting_ready" in plugin.machine.states and "waiting_ready" not in StateMachine.states
    assert list(plugin.rules) == ["hurry_when_close"]
    assert [c.name for c in plugin.conditions] == ["reach"]
    activate([plugin])
    activate([plugin])  # again: nothing registered twice
    assert POLICY_SOURCES["fits"] == str(EXAMPLE) and "reach" in CONDITIONS


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x = (\n", "{p}:1:5: syntax error in plugin: '(' was never closed"),
        (
            "import os\nimport no_such_module_xyz\n",
            "{p}:2: plugin imports 'no_such_module_xyz', which is not installed",
        ),
        ("\npolicies = ['fits']\n", "{p}:2: 'policies' must be a mapping name -> factory, found list"),
        ("machine = dict\n", "{p}:1: 'machine' must be a cellbrain.StateMachine subclass, found type"),
        ("conditions = [1]\n", "{p}:1: 'conditions' must be a list of cellbrain.Condition, found list"),
        (
            "rules = 'x'\n",
            "{p}:1: 'rules' must be a list of Experta rules (cellbrain.experta.Rule) or name -> rule, found str",
        ),
        ("raise RuntimeError('boom')\n", "{p}:1: plugin failed on import: RuntimeError: boom"),
        (
            "def f(**k):\n    'x'\n\npolicies = {'gym:x': f}\n",
            "{p}:4: 'policies': a policy name must be a non-empty string without spaces or ':' (it is "
            "written in YAML files and on the command line), found 'gym:x'",
        ),
        (
            "def f(**k):\n    'x'\n\nperception = {'my camera': f}\n",
            "{p}:4: 'perception': a perception source name must be a non-empty string without spaces "
            "or ':' (it is written in YAML files and on the command line), found 'my camera'",
        ),
    ],
)
def test_a_broken_plugin_is_one_line_naming_file_and_line(tmp_path, text, message):
    path = tmp_path / "broken.py"
    path.write_text(text)
    with pytest.raises(PluginError) as err:
        load_plugin(path)
    assert str(err.value) == message.format(p=path)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--plugin", str(path)], capture_output=True, text=True
    )
    assert (proc.returncode, proc.stdout) == (2, "")
    assert proc.stderr == f"cellbrain: error: {message.format(p=path)}\n"


def test_a_policy_without_a_docstring_is_listed_with_no_help(tmp_path, clean_registries):
    """Regression: a factory whose docstring was blank (or, from Python, missing) raised IndexError."""
    path = tmp_path / "blank.py"
    path.write_text('def f(flags=None, **k):\n    """   """\n\npolicies = {"blank": f}\n')
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "policies", "--plugin", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert [line.split() for line in proc.stdout.splitlines() if line.startswith("blank")] == [
        ["blank", f"[{path}]"]
    ]


def test_register_policy_refuses_names_no_file_or_command_line_can_give():
    from cellbrain import make_policy, register_policy
    from cellbrain.policies import POLICY_HELP

    for name in (3, "", "my policy", "gym:agent"):
        with pytest.raises(
            ValueError, match=r"^a policy name must be a non-empty string without spaces or ':'"
        ):
            register_policy(name)(lambda **k: None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^policy 'rules' is already registered$"):
        register_policy("rules")(lambda **k: None)
    assert POLICY_HELP["rules"] == "the YAML rules (compiled into Experta rules)"  # not overwritten
    register_policy("undocumented")(lambda **k: None)
    try:
        assert POLICY_HELP["undocumented"] == ""
        with pytest.raises(cellbrain.UnknownNameError, match="did you mean 'rules'"):
            make_policy("rulez")  # a number among the names once made this a TypeError
    finally:
        POLICIES.unregister("undocumented")
        POLICY_SOURCES.pop("undocumented", None)
        POLICY_HELP.pop("undocumented", None)


def test_missing_plugins_are_named():
    with pytest.raises(
        PluginError, match=r"^plugin file nope\.py does not exist \(give a plugin's \.py file\)$"
    ):
        load_plugin("nope.py")
    with pytest.raises(
        PluginError, match=r"^no plugin module named 'nope_xyz' \(give a file path ending in \.py\)$"
    ):
        load_plugin("nope_xyz")


def test_a_folder_or_device_given_as_a_plugin_is_named_for_what_it_is(tmp_path):
    """Regression: both were reported as "no such plugin file"."""
    with pytest.raises(PluginError) as folder:
        load_plugin(str(tmp_path))
    assert str(folder.value) == f"plugin file {tmp_path} is a folder, not a file (give a plugin's .py file)"
    with pytest.raises(PluginError) as device:
        load_plugin("/dev/null")
    assert str(device.value) == "plugin file /dev/null is not a regular file (give a plugin's .py file)"


def test_installed_plugins_come_from_the_entry_point_group(tmp_path, monkeypatch, clean_registries):
    (tmp_path / "my_cell_plugin.py").write_text(
        "def entry_policy(flags=None, **context):\n    '''from an entry point'''\n\npolicies = {'entry_policy': entry_policy}\n"
    )
    dist = tmp_path / "my_cell_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-cell-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[cellbrain.plugins]\nmine = my_cell_plugin\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    (plugin,) = installed_plugins()
    assert plugin.source == "entry point mine (my_cell_plugin)"
    activate([plugin])
    assert POLICY_SOURCES["entry_policy"] == plugin.source


def test_policies_lists_where_each_comes_from():
    out = subprocess.run(
        [sys.executable, "-m", "cellbrain", "policies", "--plugin", str(EXAMPLE)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    assert f"fits         the next stripe of the flags that still fit (plugin example) [{EXAMPLE}]" in out
    assert "reactive     never anticipates: every stripe is requested by the operator [built-in]" in out


@pytest.mark.parametrize(
    ("args", "cause"),
    [
        (["--policy", "fits"], "(anticipated by fits)"),
        (
            ["--policy", "rules", "--rules", str(ROOT / "examples" / "custom_cell_rules.yaml")],
            "(anticipated by rule:",
        ),
    ],
)
def test_a_plugin_runs_in_the_pybullet_cell(tmp_path, args, cause):
    cmd = [sys.executable, "-m", "cellbrain", "simulate", "--plugin", str(EXAMPLE), "--seed", "5"]
    proc = subprocess.run(
        [*cmd, *args, "--json", "--trace", str(tmp_path)], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["summary"]["completed"] == 1.0
    trace = [json.loads(line) for line in (tmp_path / "episode_000.jsonl").read_text().splitlines()]
    transitions = [t["transition"] for t in trace if "transition" in t]
    assert ["idle", "waiting_ready"] in transitions and ["waiting_ready", "picking_up"] in transitions
    assert any(cause in t.get("cause", "") for t in trace)


def test_a_simulation_takes_back_the_plugins_it_activated(flags):
    """issue 15, item 13: plugins activated by one Simulation stayed active."""
    from cellbrain.sim import SimConfig, Simulation

    plugin = load_plugin(EXAMPLE)
    name = next(iter(plugin.policies))
    sim = Simulation(SimConfig(flags=flags, policy="reactive", plugins=[plugin], physics="kinematic"))
    assert name in POLICIES
    sim.close()
    assert name not in POLICIES and "reach" not in CONDITIONS
    activate([plugin])  # held elsewhere too: a simulation's close leaves it
    Simulation(SimConfig(flags=flags, policy="reactive", plugins=[plugin], physics="kinematic")).close()
    assert name in POLICIES


def test_a_policy_factory_returning_half_a_policy_is_refused_where_it_is_defined(tmp_path):
    """Regression: a plugin policy without ``anticipates_first`` (and ``name``) ran, and the
    first tick faulted: "engine: AttributeError: 'Half' object has no attribute
    'anticipates_first' (engine.py:328)", exit 1. Now the factory's file and line, exit 2."""
    path = tmp_path / "half_policy.py"
    path.write_text(
        "class Half:\n"
        "    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):\n"
        "        return []\n\n\n"
        "def half(flags=None, rules=None, **context):\n"
        "    return Half()\n\n\n"
        "policies = {'half': half}\n"
    )
    argv = [
        "simulate",
        "--physics",
        "kinematic",
        "--episodes",
        "1",
        "--plugin",
        str(path),
        "--policy",
        "half",
    ]
    proc = subprocess.run([sys.executable, "-m", "cellbrain", *argv], capture_output=True, text=True)
    assert (proc.returncode, proc.stdout) == (2, "")
    assert proc.stderr == (
        f"cellbrain: error: {path}:6: policy 'half': its factory returned a Half without a str 'name' "
        "and a bool 'anticipates_first' (may it propose a flag's first stripe?); give it those "
        "(see cellbrain.Policy)\n"
    )
