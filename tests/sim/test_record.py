"""--record: the per-tick timeline, the Gantt chart and the Rerun recording."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import pytest

from cellbrain.errors import CellbrainError
from cellbrain.sim import SimConfig, Simulation
from cellbrain.sim.record import Recorder
from cellbrain.sim.timeline import robot_intervals

SCENE = {
    "/world/table",
    "/world/signals",
    "/world/arm/skeleton",
    "/world/arm/link_1",
    "/world/tool",
    "/world/blocks",
    "/world/operator/hand",
    "/robot/state",
    "/robot/decisions",
    "/metrics/separation_m",
    "/metrics/margin_m",
    "/metrics/tool_speed",
}


def _record(tmp_path, flags, rules, **kw):
    perception = kw.pop("perception", "oracle")
    max_time = kw.pop("max_time", 240.0)
    config = SimConfig(
        flags=flags, rules=rules, physics="kinematic", perception=perception, max_time=max_time
    )
    with Simulation(config) as sim:
        recorder = Recorder(sim, tmp_path, **kw)
        try:
            metrics = sim.run_episode(0, 4, "Italy")
        finally:
            recorder.close()
    return metrics


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, flags, rules):
    """One recorded episode (with a Rerun file when rerun-sdk is installed): its folder, metrics."""
    folder = tmp_path_factory.mktemp("recorded")
    try:
        import rerun  # noqa: F401

        rerun_ok = True
    except ImportError:
        rerun_ok = False
    return folder, _record(folder, flags, rules, rerun=rerun_ok)


def test_the_timeline_has_every_tick_and_what_happened_in_it(recorded):
    tmp_path, metrics = recorded
    rows = [json.loads(x) for x in (tmp_path / "episode_000_timeline.jsonl").read_text().splitlines()]
    assert [r["t"] for r in rows[:3]] == [0.0, 0.1, 0.2]
    assert rows[-1]["t"] >= metrics["makespan_s"] - 0.1
    assert set(rows[0]) >= {"state", "decisions", "tool", "tool_speed", "hand", "separation_m", "margin_m"}
    assert all(abs(sum(v * v for v in r["tool_orientation"]) - 1) < 1e-3 for r in rows)  # unit quaternions
    transitions = [t for r in rows for t in r["transitions"]]
    assert transitions[0] == "idle->picking_up"
    fetched = [d for r in rows for d in r["decisions"] if d.startswith("Fetch(")]
    assert fetched[0] == "Fetch(green)"  # Italy's first stripe (the default rules fetch it)
    moving = [r for r in rows if r["tool_speed"] > 0.05]
    assert moving and all(r["state"] != "idle" or r["transitions"] for r in moving)
    assert min(r["separation_m"] for r in rows) > 0
    busy = robot_intervals(rows)
    assert [s for _, _, s in busy][:1] == ["picking_up"] and all(a < b for a, b, _ in busy)
    gantt = cv2.imread(str(tmp_path / "episode_000_gantt.png"))
    assert gantt is not None and gantt.shape[1] > 600 and gantt.std() > 10


def test_a_parquet_timeline_holds_the_same_rows(tmp_path, flags, rules):
    pq = pytest.importorskip("pyarrow.parquet")
    _record(tmp_path / "j", flags, rules, max_time=8.0)
    _record(tmp_path / "p", flags, rules, timeline="parquet", max_time=8.0)
    rows = pq.read_table(tmp_path / "p" / "episode_000_timeline.parquet").to_pylist()
    jsonl = [json.loads(x) for x in (tmp_path / "j" / "episode_000_timeline.jsonl").read_text().splitlines()]
    assert rows == jsonl


def _entities(path):
    from rerun.chunk import RrdReader

    return set(RrdReader(str(path)).store().schema().entity_paths())


def test_a_rerun_recording_holds_the_scene_the_state_and_the_scalars(recorded):
    pytest.importorskip("rerun")
    tmp_path, _ = recorded
    found = _entities(tmp_path / "episode_000.rrd")
    assert found >= SCENE, SCENE - found
    from rerun.chunk import RrdReader

    summary = RrdReader(str(tmp_path / "episode_000.rrd")).store().summary()
    rows: dict[str, int] = {}
    for line in summary.splitlines():  # one line per chunk
        entity, count = line.split()[0], int(line.split("rows=")[1].split()[0])
        rows[entity] = rows.get(entity, 0) + count
    ticks = len((tmp_path / "episode_000_timeline.jsonl").read_text().splitlines())
    assert rows["/world/blocks"] == ticks  # one scene per tick
    assert "sim_time" in summary


def test_a_camera_episode_records_the_view_and_its_detections(tmp_path, flags, rules):
    pytest.importorskip("rerun")
    _record(tmp_path, flags, rules, rerun=True, perception="camera", max_time=3.0)
    found = _entities(tmp_path / "episode_000.rrd")
    assert {"/camera/top", "/camera/top/detections"} <= found


def test_rerun_needs_record_and_names_its_extra(tmp_path, flags, monkeypatch):
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--rerun"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr == "cellbrain: error: --rerun and --timeline apply to --record DIR or --trace DIR\n"
    monkeypatch.setitem(sys.modules, "rerun", None)
    with Simulation(SimConfig(flags=flags, policy="reactive")) as sim, pytest.raises(CellbrainError) as err:
        Recorder(sim, tmp_path / "r", rerun=True)
    assert str(err.value) == "--rerun needs rerun-sdk: pip install 'cellbrain[rerun]'"
    assert not (tmp_path / "r").exists()


def test_a_state_has_one_colour_in_every_chart():
    """issue 15, item 10: state colours changed from chart to chart."""
    from cellbrain.sim.timeline import KNOWN_ACTIVITIES, activity_colour

    colours = [activity_colour(name) for name in KNOWN_ACTIVITIES]
    assert len(set(colours)) == len(KNOWN_ACTIVITIES)  # the built-in ones never share one
    assert activity_colour("inspecting") == activity_colour("inspecting")
    assert activity_colour("inspecting") not in colours


def test_trace_writes_the_trace_and_timeline_without_video(tmp_path):
    """issue 15, item 7: checking one's rule needed --record, which also encodes an MP4."""
    from cellbrain.cli import main

    out = tmp_path / "trace"
    assert main(["simulate", "--physics", "kinematic", "--trace", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "episode_000.jsonl",
        "episode_000_gantt.png",
        "episode_000_timeline.jsonl",
    ]
