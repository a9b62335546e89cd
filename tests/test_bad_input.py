"""Bad input gets one line, exit 2, no traceback, and nothing written is lost (issue 14, items 13-16)."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cellbrain
from cellbrain import _yaml
from cellbrain.cli import main
from cellbrain.counts import FlagCounts, flag_set_id
from cellbrain.errors import CellbrainError, ConfigError


def _run(capsys, *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    err = capsys.readouterr().err
    return code, err


def _one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# -- files that validate but could not be built (item 13) -------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("inventory: " + "[" * 500 + "]" * 500 + "\nflags: {}\n", "1:76: nesting deeper than 64 levels"),
        (
            "inventory:\n  red: " + "9" * 5000 + "\nflags:\n  A: [red]\n",
            "2:8: number with 5000 digits is too large (at most 18)",
        ),
        (
            "inventory:\n  red: 100000000000000000000000000000000\nflags:\n  A: [red]\n",
            "2:8: number with 33 digits is too large (at most 18)",
        ),
        (
            "inventory:\n  red: 1000000\nflags:\n  A: [red]\n",
            "2:8: 1000000 'red' blocks is more than a cell holds (at most 1000 per colour)",
        ),
        (
            "inventory:\n  red: 1\nflags:\n  A: {stripes: [red], weight: 1e309}\n",
            "4:31: number 1e309 is too large (beyond a double); write a smaller one",
        ),
        (
            "inventory:\n  red: 1\nflags:\n  A: {stripes: [red], weight: .inf}\n",
            "4:31: expected a positive weight of at most 1e+12 for flag 'A', found the number inf",
        ),
    ],
)
@pytest.mark.parametrize("command", [("validate",), ("rules", "generate")])
def test_flag_files_that_cannot_be_built_are_refused(capsys, write, text, message, command):
    path = write("flags.yaml", text)
    code, err = _run(capsys, *command, str(path))
    assert code == 2 and _one_line(err) == f"{path}:{message}"


def test_a_nan_coordinate_in_a_dataset_is_bad_input():
    from cellbrain.grasp.dataset import parse_points

    with pytest.raises(ValueError, match=r"a coordinate is not a finite number: \[nan 0.5 0.1\]"):
        parse_points("[nan 0.5 0.1]")


def test_a_point_with_a_control_character_is_shown_escaped():
    # a NEL (U+0085) split a number in two; printed raw, it broke the one-line message
    from cellbrain.grasp.dataset import parse_points

    with pytest.raises(ValueError) as err:
        parse_points("[0.1 0.2 0.0\x8512]")
    assert str(err.value) == "expected 3 numbers in a point, found 4: [0.1 0.2 0.0\\x8512]"


def test_a_model_with_nan_weights_is_refused(tmp_path):
    torch = pytest.importorskip("torch")
    from cellbrain.grasp.models import ARCHITECTURES
    from cellbrain.grasp.store import load_model, save_model

    model = ARCHITECTURES["mlp"](4)
    with torch.no_grad():
        for p in model.parameters():
            p.fill_(float("nan"))
    path = tmp_path / "nan.pt"
    save_model(model, path, {"arch": "mlp", "classes": ["bottle", "cube", "phone", "screwdriver"]})
    with pytest.raises(ConfigError, match="weights contain NaN or infinity"):
        load_model(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{broken", "synth.json:1:2: invalid JSON: Expecting property name enclosed in double quotes"),
        ("[1]", "synth.json:1:1: expected a JSON object (how `grasp synth` made the folder), found [1]"),
    ],
)
def test_a_broken_synth_manifest_is_refused_before_training(tmp_path, capsys, text, message):
    """Regression: a JSONDecodeError traceback *after* training, and the model was lost."""
    pytest.importorskip("torch")
    data = tmp_path / "syn"
    assert main(["grasp", "synth", "--users", "1", "--out", str(data)]) == 0
    capsys.readouterr()
    (data / "synth.json").write_text(text)
    out = tmp_path / "m.pt"
    code, err = _run(capsys, "grasp", "train", "--data", str(data), "--out", str(out))
    assert code == 2 and _one_line(err) == f"{data}/{message}"
    assert not out.exists()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"classes": None}, "expected 'classes' as a list of distinct object names, found None"),
        ({"classes": 5}, "expected 'classes' as a list of distinct object names, found 5"),
        ({"classes": "abcd"}, "expected 'classes' as a list of distinct object names, found 'abcd'"),
        ({"classes": []}, "expected 'classes' as a list of distinct object names, found []"),
        (
            {"classes": [1, 2, 3, 4]},
            "expected 'classes' as a list of distinct object names, found [1, 2, 3, 4]",
        ),
        (
            {"classes": ["a", "a", "b", "c"]},
            "expected 'classes' as a list of distinct object names, found ['a', 'a', 'b', 'c']",
        ),
        (
            {"state_dict": 3},
            "weights do not fit the mlp architecture of 4 classes: Expected state_dict to be dict-like, "
            "got <class 'int'>.",
        ),
        # torch's header line alone ("Error(s) in loading state_dict for GraspMLP:") said nothing
        (
            {"classes": ["a", "b"]},
            "weights do not fit the mlp architecture of 2 classes: size mismatch for net.6.weight: copying a "
            "param with shape torch.Size([4, 128]) from checkpoint, the shape in current model is "
            "torch.Size([2, 128]). (and 1 more)",
        ),
        ({"temperature": True}, "temperature must be a positive number, found True"),
        ({"temperature": float("nan")}, "temperature must be a positive number, found nan"),
        ({"window": 0}, "window must be a whole number of frames, found 0"),
    ],
)
def test_a_model_file_with_bad_contents_is_refused_in_one_line(tmp_path, change, message):
    # found by crafting model files: a missing or non-list 'classes' and a non-dict state crashed
    torch = pytest.importorskip("torch")
    from cellbrain.grasp.models import ARCHITECTURES
    from cellbrain.grasp.store import load_model, save_model

    path = tmp_path / "m.pt"
    save_model(ARCHITECTURES["mlp"](4), path, {"arch": "mlp", "classes": ["a", "b", "c", "d"]})
    blob = torch.load(path, weights_only=True)
    blob.update(change)
    blob = {k: v for k, v in blob.items() if v is not None}
    torch.save(blob, path)
    with pytest.raises(ConfigError) as err:
        load_model(path)
    assert str(err.value) == f"{path}:1:1: {message}"


def test_a_corrupt_model_card_is_bad_input(tmp_path):
    pytest.importorskip("torch")
    from cellbrain.grasp.models import ARCHITECTURES
    from cellbrain.grasp.store import card_path, load_model, save_model

    path = tmp_path / "m.pt"
    save_model(ARCHITECTURES["mlp"](4), path, {"arch": "mlp", "classes": ["a", "b", "c", "d"]})
    card = card_path(path)
    card.write_text('{"arch": "mlp",\n  not json}')
    with pytest.raises(ConfigError) as err:
        load_model(path)
    assert (
        str(err.value)
        == f"{card}:2:3: model card is not valid JSON: Expecting property name enclosed in double quotes"
    )
    card.write_bytes(b'{"arch": "ml\xe9p"}')
    with pytest.raises(ConfigError) as err:
        load_model(path)
    assert str(err.value) == f"{card}:1:13: not UTF-8 text (byte 12); a model card is UTF-8 JSON"
    card.write_bytes(b'\xef\xbb\xbf{"arch": "mlp", "note": "saved by a Windows editor"}')
    assert load_model(path)[2]["note"] == "saved by a Windows editor"


# -- arguments (item 14) -------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--seed", "-1"], "argument --seed: expected a seed of 0 or more, found -1"),
        (["simulate", "--max-time", "0"], "argument --max-time: expected a number above 0 and at most 86400"),
        (
            ["simulate", "--max-time", "nan"],
            "argument --max-time: expected a number above 0 and at most 86400",
        ),
        (
            ["simulate", "--max-time", "inf"],
            "argument --max-time: expected a number above 0 and at most 86400",
        ),
        (["sweep", "--first-seed", "-3"], "argument --first-seed: expected a seed of 0 or more, found -3"),
        (["grasp", "synth", "--users", "999999999999", "--out", "x"], "expected at most 100"),
    ],
)
def test_arguments_out_of_bounds_are_one_line(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    if exit_.value.code is None:
        pytest.fail("no exit code")
    assert exit_.value.code == 2 and message in _one_line(err)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("dropout:2/1", "--faults: 'dropout:2/1': expected LOST as a number in [0, 1], found '2'"),
        ("nois:0.1", "--faults: unknown fault 'nois' in 'nois:0.1'; did you mean 'noise'?"),
        ("crash:engine@3", "--faults: 'crash:engine@3': expected crash:STAGE@T with STAGE one of"),
        # a second fault of a kind replaced the first without a word
        ("noise:0.01,noise:0.02", "--faults: 'noise:0.02' repeats 'noise:0.01': give each fault once"),
        (
            "crash:perception@5,crash:policy@9",
            "--faults: 'crash:policy@9' repeats 'crash:perception@5': give each fault once",
        ),
        ("arm@3, arm@4", "--faults: 'arm@4' repeats 'arm@3': give each fault once"),
        # the bounds said "in [0, inf]" and refused inf
        (
            "crash:perception@inf",
            "--faults: 'crash:perception@inf': expected the time as a number of at least 0 (finite), found 'inf'",
        ),
    ],
)
def test_a_fault_spec_error_exits_2(capsys, spec, message):
    code, err = _run(capsys, "simulate", "--faults", spec, "--physics", "kinematic")
    assert code == 2 and _one_line(err).startswith(f"cellbrain: error: {message}")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--record", "{file}"], "--record {file}: is a file; give a folder"),
        (["simulate", "--record", "{file}/sub"], "--record {file}/sub: {file} is a file, not a folder"),
        (["rules", "generate", "{flags}", "-o", "{dir}"], "-o {dir}: is a folder; give a file path"),
        (["rules", "generate", "{flags}", "-o", "{file}/x.yaml"], "-o {file}/x.yaml: {file} is a file"),
        (["grasp", "synth", "--out", "{file}"], "--out {file}: is a file; give a folder"),
        (["grasp", "train", "--out", "{dir}"], "--out {dir}: is a folder; give a file path"),
        (["report", "{db}", "--out", "{file}"], "--out {file}: is a file; give a folder"),
        (["sweep", "--seeds", "1", "--out", "{file}/x.db"], "{file} is a file, not a folder"),
        (["perception", "calibrate", "--out", "{dir}"], "--out {dir}: is a folder; give a file path"),
        (["grasp", "evaluate", "--plot", "{file}"], "--plot {file}: is a file; give a folder"),
    ],
)
def test_output_paths_that_cannot_be_written_are_refused_first(capsys, tmp_path, argv, message):
    from cellbrain.assets import default_flags_path

    names = {
        "file": str(tmp_path / "a_file"),
        "dir": str(tmp_path),
        "flags": str(default_flags_path()),
        "db": str(tmp_path / "r.db"),
    }
    (tmp_path / "a_file").write_text("keep me")
    code, err = _run(capsys, *(a.format(**names) for a in argv))
    assert code == 2 and message.format(**names) in _one_line(err)
    assert (tmp_path / "a_file").read_text() == "keep me"


def test_report_on_a_missing_database_creates_nothing(capsys, tmp_path):
    url = f"sqlite:///{tmp_path}/nonexist/deep/x.db"
    code, err = _run(capsys, "report", url, "--out", str(tmp_path / "rep"))
    assert code == 2 and "holds no sweep results" in _one_line(err)
    assert not (tmp_path / "nonexist").exists()


# -- stores (item 15) ----------------------------------------------------------------


def test_a_corrupt_store_is_found_before_the_first_run(capsys, tmp_path):
    db = tmp_path / "corrupt.db"
    db.write_bytes(b"not a database " * 100)
    for extra in ([], ["--dry-run"]):
        code, err = _run(
            capsys,
            "sweep",
            "--seeds",
            "1",
            "--physics",
            "kinematic",
            "--workers",
            "0",
            "--out",
            str(db),
            *extra,
        )
        assert code == 2
        assert (
            _one_line(err) == f"cellbrain: error: store sqlite:///{db} is unreachable: file is not a database"
        )
    assert db.read_bytes() == b"not a database " * 100


def test_a_store_with_another_schema_is_refused(capsys, tmp_path):
    db = tmp_path / "wrong.db"
    with sqlite3.connect(db) as conn:
        conn.execute("create table sweep_results(key text, foo text)")
    for argv in (
        ["sweep", "--seeds", "1", "--workers", "0", "--out", str(db)],
        ["report", str(db), "--out", str(tmp_path / "r")],
    ):
        code, err = _run(capsys, *argv)
        assert code == 2 and "table 'sweep_results' lacks the columns config, episode" in _one_line(err)


def test_non_json_metrics_in_a_store_are_one_line(capsys, tmp_path):
    from cellbrain.sweep import Grid, ResultStore, run_sweep

    db = tmp_path / "s.db"
    store = ResultStore(str(db))
    store.setup()
    run_sweep(Grid(seeds=[0], physics="kinematic"), store, workers=0)
    store.close()
    with sqlite3.connect(db) as conn:
        conn.execute("update sweep_results set metrics = 'not json'")
    code, err = _run(capsys, "report", str(db), "--out", str(tmp_path / "r"))
    assert code == 2 and "has metrics that are not a JSON object" in _one_line(err)


def test_a_store_that_cannot_take_a_run_keeps_it_and_says_where(tmp_path, monkeypatch):
    from cellbrain.sweep import Grid, ResultStore, run_sweep, runner
    from cellbrain.sweep.store import StoreWriteError

    monkeypatch.chdir(tmp_path)
    store = ResultStore(str(tmp_path / "s.db"))
    store.setup()

    def full(run, metrics, error, wall):  # the disk fills up after the run finished
        raise StoreWriteError(
            "store s.db: storing a run failed: database or disk is full", {"key": run.key, "metrics": metrics}
        )

    monkeypatch.setattr(store, "put", full)
    with pytest.raises(
        CellbrainError, match=r"disk is full; the run is kept in .*cellbrain-unsaved-runs.jsonl"
    ):
        run_sweep(Grid(seeds=[0], physics="kinematic"), store, workers=0)
    (kept,) = (tmp_path / runner.UNSAVED).read_text().splitlines()
    assert json.loads(kept)["metrics"]["completed"] is True
    store.close()


def test_negative_flag_counts_are_refused(tmp_path, flags):
    url = f"sqlite:///{tmp_path}/counts.db"
    counts = FlagCounts(url)
    counts.setup()
    counts.record("ana", flag_set_id(flags), "Peru")
    counts.close()
    with sqlite3.connect(tmp_path / "counts.db") as conn:
        conn.execute("update flag_counts set count = -14000")
    counts = FlagCounts(url)
    counts.setup()
    with pytest.raises(CellbrainError, match="flag 'Peru' has the count -14000; counts are whole numbers"):
        counts.counts("ana", flag_set_id(flags))
    counts.close()


# -- plugins (item 16) ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "what"),
    [
        ("import sys\nsys.exit(3)\n", "called sys.exit(3)"),
        ("raise KeyboardInterrupt\n", "raised KeyboardInterrupt"),
    ],
)
def test_a_plugin_may_not_exit_on_import(capsys, write, body, what):
    path = write("p.py", body)
    code, err = _run(capsys, "simulate", "--plugin", str(path))
    assert code == 2
    assert _one_line(err) == (
        f"cellbrain: error: {path}: the plugin {what} while being imported; a plugin must not exit"
    )


# -- open-ended input: YAML never crashes the loader ------------------------------------


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet=st.sampled_from(list("[]{}:-, \n'\"#&*!|>9.e+aZ")), max_size=200))
def test_any_text_is_a_node_tree_or_a_config_error(text):
    try:
        _yaml.parse(text, "x.yaml")
    except ConfigError as exc:
        assert all(p.line >= 1 and p.column >= 1 for p in exc.problems)


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=1, max_value=400))
def test_deep_nesting_of_any_depth_fails_cleanly(depth):
    text = "a: " + "[" * depth + "]" * depth
    if depth <= 64:
        assert _yaml.parse(text, "x.yaml") is not None
    else:
        with pytest.raises(ConfigError, match="nesting deeper than 64 levels"):
            _yaml.parse(text, "x.yaml")


def test_the_cli_never_prints_a_traceback_for_a_bad_flag_file(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_text("inventory: " + "[" * 3000 + "]" * 3000 + "\n")
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "validate", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == f"{path}:1:76: nesting deeper than 64 levels"
    assert cellbrain.CellbrainError  # the root error stays public


@pytest.mark.parametrize(
    ("display", "message"),
    [
        (
            None,
            "cellbrain: error: --gui needs a display and DISPLAY is not set: run without --gui, under "
            "xvfb-run, or record the episode (--record DIR)",
        ),
        (
            ":4242",
            "cellbrain: error: --gui cannot open the X display ':4242': run without --gui, under "
            "xvfb-run, or record the episode (--record DIR)",
        ),
    ],
)
@pytest.mark.parametrize("command", ["simulate", "run"])
def test_gui_without_a_display_is_one_line_not_a_silent_exit(capsys, monkeypatch, display, message, command):
    """pybullet's window without an X display ended the process: exit 1, nothing said."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the X display is Linux's")
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:
        monkeypatch.setenv("DISPLAY", display)
    assert (
        main(
            [
                command,
                "--gui",
                "--physics",
                "kinematic",
                "--duration" if command == "run" else "--episodes",
                "1",
            ]
        )
        == 2
    )
    assert capsys.readouterr().err.splitlines() == [message]


def test_a_simulated_world_without_a_display_says_why_instead_of_exiting(monkeypatch, flags):
    from cellbrain.errors import CellRuntimeError
    from cellbrain.layout import load_layout
    from cellbrain.sim.world import SimWorld

    if not sys.platform.startswith("linux"):
        pytest.skip("the X display is Linux's")
    monkeypatch.delenv("DISPLAY", raising=False)
    world = SimWorld(load_layout(None), flags, gui=True)
    with pytest.raises(CellRuntimeError) as err:
        world.setup()
    assert str(err.value) == (
        "--gui needs a display and DISPLAY is not set: run without --gui, under xvfb-run, "
        "or record the episode (--record DIR)"
    )


@pytest.mark.parametrize("policy", ["reactive", "rules", "oracle"])
def test_prior_strength_is_refused_where_no_policy_reads_it(capsys, policy):
    """It was ignored by every policy but learned, expected and bayes."""
    assert main(["simulate", "--policy", policy, "--prior-strength", "3"]) == 2
    assert capsys.readouterr().err == (
        "cellbrain: error: --prior-strength applies to --policy learned, expected or bayes\n"
    )


@pytest.mark.parametrize("policy", ["reactive", "oracle", "expected", "bayes"])
def test_anticipate_first_is_refused_where_the_policy_decides_it_itself(capsys, policy):
    assert main(["simulate", "--policy", policy, "--anticipate-first"]) == 2
    assert capsys.readouterr().err == (
        "cellbrain: error: --anticipate-first applies to --policy probability, rules or learned "
        f"(--policy {policy} decides that itself)\n"
    )


def test_a_commit_threshold_without_the_stream_is_refused(capsys, tmp_path):
    """`grasp predict --threshold P` without `--stream` judged frames only: P was ignored."""
    argv = [
        "grasp",
        "predict",
        "--model",
        str(tmp_path / "m.pt"),
        "--data",
        str(tmp_path),
        "--threshold",
        "0.9",
    ]
    assert main(argv) == 2
    assert (
        capsys.readouterr().err
        == "cellbrain: error: --threshold is the stream's commit threshold; give --stream too\n"
    )


def test_hand_dropouts_of_the_oracle_are_refused_for_the_camera(capsys):
    """`--noise --perception camera` ran as if --noise were not given."""
    assert main(["simulate", "--noise", "--perception", "camera"]) == 2
    assert capsys.readouterr().err == (
        "cellbrain: error: --noise drops the oracle's hand readings; --perception camera finds the hand "
        "in the rendered frames: give it --realism lighting,noise,occlusion instead\n"
    )


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("droputicknshlaymfer:@/,.0123456789-+eNIn ")), max_size=60))
def test_any_fault_spec_is_parsed_or_refused_in_one_line(text):
    """An open-ended input: parsed, or one line naming the spec; and what a spec says of itself
    (``str``) reads back as it (it rounded to 6 digits: ``noise:0.1234567`` said ``0.123457``)."""
    from cellbrain.faults import parse_faults

    try:
        spec = parse_faults(text)
    except CellbrainError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("--faults: ")
        return
    assert parse_faults(str(spec)) == spec  # what it says is what it parsed


_FAULT_ITEMS = st.sampled_from(
    [
        "dropout:1/2.5",
        "dropout:0.25/4",
        "flicker:0.1",
        "occlusion:0.35",
        "noise:0.012",
        "noise:0.1234567",
        "latency:0.033",
        "crash:perception@8",
        "crash:policy@2.5",
        "arm@10",
        "hang:perception@4",
    ]
)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(_FAULT_ITEMS, min_size=1, max_size=5, unique_by=lambda item: item.split(":")[0].split("@")[0])
)
def test_a_valid_fault_spec_reads_back_as_itself(items):
    from cellbrain.faults import parse_faults

    spec = parse_faults(",".join(items))
    assert parse_faults(str(spec)) == spec and spec.touches_perception == any(
        not item.startswith("arm@") and not item.startswith("crash:policy") for item in items
    )
