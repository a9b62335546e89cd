"""cellbrain sweep: the grid, the results store, resuming, failures, bad input."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from cellbrain.errors import CellbrainError, UnknownNameError
from cellbrain.sweep import Grid, ResultStore, Worker, export_parquet, read_results, run_sweep
from cellbrain.sweep.runner import check_address, import_ray

BROKEN_PLUGIN = '''
class Broken:
    """The oracle, until its lens cap falls on at t = 1 s."""

    def __init__(self, oracle):
        self.oracle = oracle

    def observe(self, t):
        if t >= 1.0:
            raise RuntimeError("lens cap on")
        return self.oracle.observe(t)


perception = {"broken": lambda world, operator, oracle, rng: Broken(oracle)}
'''


def _grid(**kw):
    base = {
        "policies": ("rules", "probability"),
        "seeds": range(2),
        "physics": "kinematic",
        "max_time": 120.0,
    }
    return Grid(**{**base, **kw})


@pytest.fixture
def store(tmp_path):
    s = ResultStore(str(tmp_path / "results.db"))
    s.setup()
    yield s
    s.close()


def _cellbrain(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "cellbrain", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_runs_are_keyed_by_their_whole_configuration(tmp_path):
    runs = list(_grid().runs())
    assert [(r.policy, r.seed) for r in runs] == [
        ("rules", 0),
        ("rules", 1),
        ("probability", 0),
        ("probability", 1),
    ]
    assert len({r.key for r in runs}) == 4
    assert [r.key for r in _grid().runs()] == [r.key for r in runs]  # stable
    assert {r.key for r in _grid(max_time=100.0).runs()}.isdisjoint(r.key for r in runs)
    flags = tmp_path / "flags.yaml"
    flags.write_text(Path("flags/default.yaml").read_text())
    before = [r.key for r in _grid(flags=[str(flags)]).runs()]
    flags.write_text(Path("flags/default.yaml").read_text() + "\n# edited\n")
    assert [r.key for r in _grid(flags=[str(flags)]).runs()] != before  # the file's content counts
    import cellbrain

    assert runs[0].config()["cellbrain"] == cellbrain.__version__  # a new version runs again


def test_a_resumed_sweep_reruns_no_finished_run(store):
    first = run_sweep(_grid(), store, workers=0)
    assert first.as_dict() == {"ran": 4, "skipped": 0, "failed": 0, "rows": 4}
    stamps = {r["key"]: r["finished"] for r in store.rows()}
    second = run_sweep(_grid(seeds=range(3)), store, workers=0)
    assert second.as_dict() == {"ran": 2, "skipped": 4, "failed": 0, "rows": 6}
    rows = store.rows()
    assert all(stamps[r["key"]] == r["finished"] for r in rows if r["key"] in stamps)  # untouched
    assert sorted((r["policy"], r["seed"]) for r in rows if r["key"] not in stamps) == [
        ("probability", 2),
        ("rules", 2),
    ]
    assert all(r["status"] == "ok" and r["completed"] for r in rows)
    assert run_sweep(_grid(seeds=range(3)), store, workers=0).ran == 0


def test_stored_metrics_are_those_of_the_episode(store):
    run_sweep(_grid(policies=("rules",), seeds=[5]), store, workers=0)
    (row,) = store.rows()
    worker = Worker()
    try:
        _, metrics, error, _ = worker.run(next(iter(_grid(policies=("rules",), seeds=[5]).runs())))
    finally:
        worker.close()
    assert error == ""
    assert row["makespan_s"] == metrics["makespan_s"] and row["wrong_fetches"] == metrics["wrong_fetches"]
    assert json.loads(row["built"]) == metrics["built"]


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path, store):
    plugin = tmp_path / "broken.py"
    plugin.write_text(BROKEN_PLUGIN)
    grid = _grid(policies=("rules",), perceptions=("broken", "oracle"), plugins=[str(plugin)])
    result = run_sweep(grid, store, workers=0)
    assert result.as_dict() == {"ran": 4, "skipped": 0, "failed": 2, "rows": 4}
    rows = {(r["perception"], r["seed"]): r for r in store.rows()}
    for seed in (0, 1):
        failed = rows[("broken", seed)]
        assert failed["status"] == "failed"
        assert failed["error"].startswith("RuntimeError: lens cap on (broken.py:")
        assert rows[("oracle", seed)]["status"] == "ok" and rows[("oracle", seed)]["completed"]
    again = run_sweep(grid, store, workers=0)  # failures are retried, finished runs are not
    assert again.as_dict() == {"ran": 2, "skipped": 2, "failed": 2, "rows": 4}


def test_grid_names_are_checked_before_anything_runs():
    with pytest.raises(UnknownNameError, match="unknown policy 'rulez'"):
        _grid(policies=("rules", "rulez")).validate()
    with pytest.raises(UnknownNameError, match="unknown operator profile 'hastey'"):
        _grid(operators=("hastey",)).validate()
    with pytest.raises(CellbrainError, match=r"flag file nowhere\.yaml does not exist"):
        _grid(flags=["nowhere.yaml"]).validate()


def test_export_and_read_back_parquet(tmp_path, store):
    run_sweep(_grid(policies=("rules",)), store, workers=0)
    out = tmp_path / "results.parquet"
    export_parquet(store.rows(), out)
    back = read_results(str(out))
    assert [r["key"] for r in back] == [r["key"] for r in store.rows()]
    assert [r["makespan_s"] for r in back] == [r["makespan_s"] for r in store.rows()]


def test_sweep_cli_json_counts_and_resume(tmp_path):
    db = tmp_path / "sweep.db"
    args = ["sweep", "--policies", "rules", "--seeds", "2", "--physics", "kinematic", "--workers", "0"]
    proc = _cellbrain(*args, "--out", str(db), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"ran": 2, "skipped": 0, "failed": 0, "rows": 2}
    proc = _cellbrain(*args, "--out", str(db), "--json", "--seeds", "3")
    assert json.loads(proc.stdout) == {"ran": 1, "skipped": 2, "failed": 0, "rows": 3}
    with sqlite3.connect(db) as conn:
        assert conn.execute("select count(*) from sweep_results where status = 'ok'").fetchone() == (3,)


HINT = "expected a URL such as sqlite:///cell.db or postgresql://user@host/dbname"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--policies", "rules,rulez"],
            "cellbrain: error: unknown policy 'rulez'; did you mean 'rules'? "
            "(valid: bayes, expected, learned, oracle, probability, reactive, rules)",
        ),
        (
            ["--operators", "hastey"],
            "cellbrain: error: unknown operator profile 'hastey'; did you mean 'hasty'? "
            "(valid: careful, default, erratic, hasty, human, intruder, starts_flags)",
        ),
        (["--flags", "nowhere.yaml"], "cellbrain: error: flag file nowhere.yaml does not exist"),
        (["--flags", "/"], "cellbrain: error: flag file / is a folder, not a file"),
        (["--policies", ","], "cellbrain: error: --policies ',': no name given; give at least one"),
        (
            ["--operators", " ", "--operators", ","],
            "cellbrain: error: --operators ' ,,': no name given; give at least one",
        ),
        (["--out", "not a url://x"], f"cellbrain: error: malformed store URL 'not a url://x'; {HINT}"),
        (
            ["--out", "postgresql+nodriver://x/y"],
            f"cellbrain: error: no database driver for postgresql+nodriver://x/y; {HINT}",
        ),
        (["--export", "out.csv"], "cellbrain: error: --export out.csv: expected a .parquet file"),
        (["--realism", "noise"], "cellbrain: error: --realism applies to --perception camera"),
        (
            ["--perceptions", "camera", "--realism", "fog"],
            "cellbrain: error: unknown realism option 'fog'; expected lighting, noise, occlusion",
        ),
        (
            ["--workers", "-1"],
            "cellbrain sweep: error: argument --workers: expected 0 (this process) or more, found -1 "
            "(see cellbrain sweep --help)",
        ),
        (
            ["--workers", "1", "--address", "127.0.0.1:9"],
            "cellbrain: error: --address 127.0.0.1:9: no Ray cluster answers there (Connection refused)",
        ),
    ],
)
def test_sweep_bad_input_is_one_line_and_runs_nothing(tmp_path, extra, message):
    db = tmp_path / "sweep.db"
    proc = _cellbrain(
        "sweep", "--physics", "kinematic", "--seeds", "1", "--workers", "0", "--out", str(db), *extra
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr == message + "\n"
    if "--out" not in extra:
        assert not db.exists()  # checked before the store is even created


ONE_RUN = ("sweep", "--physics", "kinematic", "--seeds", "1", "--workers", "0")  # in this process


def test_a_rule_file_wrong_for_the_packaged_flags_is_refused_before_any_run(tmp_path):
    """Without --flags the rule file was never checked: every run failed, into the store."""
    rules = tmp_path / "rules.yaml"
    rules.write_text("rules:\n- name: first\n  when: {delivered: []}\n  then: {fetch: purpel}\n")
    db = tmp_path / "sweep.db"
    proc = _cellbrain(*ONE_RUN, "--out", str(db), "--rules", str(rules))
    assert (proc.returncode, proc.stdout) == (2, "")
    assert proc.stderr.startswith(f"{rules}:4:") and proc.stderr.count("\n") == 1
    assert "'purpel'" in proc.stderr and not db.exists()


def test_colours_the_cell_cannot_draw_are_refused_before_any_run_and_a_layout_draws_them(tmp_path):
    """Every run of such a flag set failed into the store (exit 1), and sweep took no --layout."""
    from cellbrain.assets import asset

    flags = tmp_path / "tools.yaml"
    flags.write_text("inventory: {screws: 2, lid: 1}\nflags:\n  kit: [screws, lid]\n")
    db = tmp_path / "sweep.db"
    args = [*ONE_RUN, "--out", str(db), "--flags", str(flags)]
    refused = _cellbrain(*args)
    assert (refused.returncode, refused.stdout) == (2, "") and not db.exists()
    assert [line.split(": ")[1] for line in refused.stderr.splitlines()] == [
        "unknown colour 'screws' (valid",
        "unknown colour 'lid' (valid",
    ]
    assert refused.stderr.startswith(f"{flags}:1:13: ")
    layout = tmp_path / "cell.yaml"
    packaged = asset("sim", "cell.yaml").read_text(encoding="utf-8")
    layout.write_text(
        packaged.replace("palette:", "palette:\n  screws: [0.6, 0.6, 0.65]\n  lid: [0.2, 0.4, 0.9]", 1)
    )
    ran = _cellbrain(*args, "--layout", str(layout), "--json")
    assert ran.returncode == 0, ran.stderr
    assert json.loads(ran.stdout) == {"ran": 1, "skipped": 0, "failed": 0, "rows": 1}
    plain, drawn = (next(iter(Grid(flags=[str(flags)], layout=lay).runs())) for lay in ("", str(layout)))
    assert plain.key != drawn.key  # another layout is another run, never taken for a stored one


def test_missing_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(CellbrainError) as err:
        import_ray()
    assert str(err.value) == "sweeps on Ray need ray: pip install 'cellbrain[ray]' (or --workers 0)"


def test_check_address_wants_host_and_port():
    with pytest.raises(CellbrainError) as err:
        check_address("localhost")
    assert str(err.value) == "--address 'localhost': expected host:port (or ray://host:port, or auto)"


@pytest.mark.slow
def test_a_small_sweep_on_a_local_ray_cluster_stores_what_in_process_runs_give(tmp_path):
    pytest.importorskip("ray")
    grid = _grid(seeds=range(3))
    on_ray = ResultStore(str(tmp_path / "ray.db"))
    inline = ResultStore(str(tmp_path / "inline.db"))
    for s in (on_ray, inline):
        s.setup()
    try:
        assert run_sweep(grid, on_ray, workers=2).as_dict() == {
            "ran": 6,
            "skipped": 0,
            "failed": 0,
            "rows": 6,
        }
        run_sweep(grid, inline, workers=0)
        keep = ("key", "makespan_s", "wrong_fetches", "explicit_requests", "completed", "built")
        assert [{k: r[k] for k in keep} for r in on_ray.rows()] == [
            {k: r[k] for k in keep} for r in inline.rows()
        ]
        assert run_sweep(grid, on_ray, workers=2).ran == 0
    finally:
        on_ray.close()
        inline.close()


def test_the_cli_offers_every_physics_mode():
    from cellbrain.sim.world import PHYSICS_MODES
    from cellbrain.sweep.command import PHYSICS_CHOICES

    assert PHYSICS_CHOICES == PHYSICS_MODES


def test_a_sweep_into_postgresql_resumes_there(postgres):
    store = ResultStore(postgres)
    store.setup()
    try:
        grid = _grid(policies=("reactive",), max_time=119.0)  # a configuration no other test stores
        before = store.count()
        first = run_sweep(grid, store, workers=0)
        assert (first.ran, first.failed, first.rows) == (2, 0, before + 2)
        again = run_sweep(grid, store, workers=0)
        assert (again.ran, again.skipped) == (0, 2)
    finally:
        store.close()


def test_learning_policies_in_a_sweep_do_not_depend_on_run_order(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    grid = _grid(policies=("learned",), seeds=range(3))
    forward, backward = ResultStore(str(tmp_path / "f.db")), ResultStore(str(tmp_path / "b.db"))
    for s in (forward, backward):
        s.setup()
    try:
        run_sweep(grid, forward, workers=0)
        for seed in (2, 1, 0):
            run_sweep(_grid(policies=("learned",), seeds=[seed]), backward, workers=0)
        assert [(r["key"], r["makespan_s"]) for r in forward.rows()] == [
            (r["key"], r["makespan_s"]) for r in backward.rows()
        ]
    finally:
        forward.close()
        backward.close()
    assert not (tmp_path / "data").exists()  # nothing learned into the user's default store


CRASHING_PLUGIN = """
import os


class Crash:
    def __init__(self, oracle):
        self.oracle = oracle

    def observe(self, t):
        if t >= 1.0:
            os._exit(3)  # the whole worker process dies, as on a segfault
        return self.oracle.observe(t)


perception = {"crash": lambda world, operator, oracle, rng: Crash(oracle)}
"""


@pytest.mark.slow
def test_a_worker_that_dies_is_a_failed_run_and_is_replaced(tmp_path):
    pytest.importorskip("ray")
    plugin = tmp_path / "crash.py"
    plugin.write_text(CRASHING_PLUGIN)
    store = ResultStore(str(tmp_path / "r.db"))
    store.setup()
    try:
        grid = _grid(policies=("rules",), perceptions=("crash", "oracle"), plugins=[str(plugin)])
        result = run_sweep(grid, store, workers=1)
        assert result.as_dict() == {"ran": 4, "skipped": 0, "failed": 2, "rows": 4}
        rows = {(r["perception"], r["seed"]): r for r in store.rows()}
        assert all(rows[("crash", s)]["error"].startswith("ActorDiedError") for s in (0, 1)), rows
        assert all(rows[("oracle", s)]["status"] == "ok" for s in (0, 1))
    finally:
        store.close()


@pytest.mark.slow
def test_a_sweep_on_an_existing_cluster_by_address(tmp_path):
    pytest.importorskip("ray")
    import shutil
    import socket

    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    if ray_cli is None:
        pytest.skip("no ray command beside this Python")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import tempfile

    temp = tempfile.mkdtemp(prefix="ray-")  # short: Ray's socket paths must fit in 107 characters
    start = [ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false"]
    subprocess.run([*start, f"--temp-dir={temp}"], check=True, capture_output=True, timeout=120)
    try:
        db = tmp_path / "r.db"
        args = ["sweep", "--policies", "rules", "--seeds", "2", "--physics", "kinematic", "--out", str(db)]
        proc = _cellbrain(*args, "--address", f"127.0.0.1:{port}", "--json")
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout) == {"ran": 2, "skipped": 0, "failed": 0, "rows": 2}
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)


def test_a_dry_run_counts_and_writes_nothing(tmp_path):
    db = tmp_path / "s.db"
    args = [
        "sweep",
        "--policies",
        "rules,reactive",
        "--seeds",
        "3",
        "--physics",
        "kinematic",
        "--workers",
        "0",
    ]
    proc = _cellbrain(*args, "--out", str(db), "--dry-run", "--json")
    assert proc.returncode == 0 and json.loads(proc.stdout) == {"runs": 6, "finished": 0, "to_run": 6}
    assert not db.exists()
    ran = _cellbrain(*args, "--seeds", "1", "--out", str(db))  # the last --seeds counts
    assert ran.returncode == 0, ran.stderr
    before = db.read_bytes()
    proc = _cellbrain(*args, "--out", str(db), "--dry-run")
    assert proc.stdout == "6 runs, 2 finished, 4 to run\n"
    assert db.read_bytes() == before


INTERRUPTING_PLUGIN = '''
import os
import signal
from pathlib import Path

from cellbrain.policies import make_policy

BUILT = Path(__file__).with_suffix(".built")


def interrupting(flags=None, **options):
    """The reactive policy; building it for the fourth run interrupts the sweep (once)."""
    built = int(BUILT.read_text()) if BUILT.exists() else 0
    BUILT.write_text(str(built + 1))
    if built == 3:
        os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C would, at a known point: no timing
    return make_policy("reactive", flags=flags)


policies = {"interrupting": interrupting}
'''


def test_an_interrupted_sweep_keeps_what_finished_and_resumes(tmp_path):
    db = tmp_path / "s.db"
    plugin = tmp_path / "interrupting.py"
    plugin.write_text(INTERRUPTING_PLUGIN)
    args = [
        *("sweep", "--seeds", "30", "--physics", "kinematic", "--workers", "0"),
        *("--plugin", str(plugin), "--policies", "interrupting", "--out", str(db), "--json"),
    ]
    # Ctrl-C's default action in the child whatever this process inherited (a job started in
    # the background by a shell ignores SIGINT, and Python then never raises KeyboardInterrupt)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", *args],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.returncode == 130 and proc.stdout == "", proc.stderr
    assert _ok_rows(db) == 3  # the three runs that finished before the interrupt
    with sqlite3.connect(db) as conn:
        assert all(json.loads(m)["completed"] for (m,) in conn.execute("select metrics from sweep_results"))
    again = _cellbrain(*args)
    assert json.loads(again.stdout) == {"ran": 27, "skipped": 3, "failed": 0, "rows": 30}


def _ok_rows(db):
    try:
        with sqlite3.connect(db) as conn:
            return conn.execute("select count(*) from sweep_results where status = 'ok'").fetchone()[0]
    except sqlite3.OperationalError:  # not created yet
        return 0


def test_the_documented_command_line_and_episodes_numbered_as_simulate_numbers_them(tmp_path):
    db = tmp_path / "r.db"
    proc = _cellbrain(
        *("sweep", "--policies", "rules,reactive", "--operators", "default,hasty", "--seeds", "1"),
        *("--episodes", "2", "--workers", "0", "--out", str(db), "--physics", "kinematic", "--json"),
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"ran": 8, "skipped": 0, "failed": 0, "rows": 8}
    rows = {(r["policy"], r["operator"], r["episode"]): r for r in read_results(str(db))}
    assert sorted(rows) == [
        (p, o, e) for p in ("reactive", "rules") for o in ("default", "hasty") for e in (0, 1)
    ]
    sim = _cellbrain(
        *("simulate", "--policy", "rules", "--operator", "hasty", "--seed", "0", "--episodes", "2"),
        *("--physics", "kinematic", "--json"),
    )
    episodes = json.loads(sim.stdout)["episodes"]
    for e in (0, 1):
        row = rows[("rules", "hasty", e)]
        assert (row["flag"], row["makespan_s"], json.loads(row["built"])) == (
            episodes[e]["flag"],
            episodes[e]["makespan_s"],
            episodes[e]["built"],
        )
