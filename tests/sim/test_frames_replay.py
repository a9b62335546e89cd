"""``simulate --record DIR --frames`` then ``perception run --source DIR``: the replay sees what
the live episode saw."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from cellbrain.sim import SimConfig, Simulation
from cellbrain.vision.perception import CameraPerception, EndOfFrames
from cellbrain.vision.recording import FrameWriter, RecordedFrames, observation_record


def test_a_recorded_stretch_of_an_episode_replays_observation_for_observation(tmp_path, flags, rules):
    writers = []

    def writer(index, cameras):
        writers.append(FrameWriter(tmp_path / f"ep{index}", cameras))
        return writers[-1]

    config = SimConfig(flags=flags, rules=rules, policy="reactive", perception="camera", max_time=6.0)
    live = []
    with Simulation(config) as sim:
        sim.record_frames = writer
        sim.on_tick.append(lambda ep, record: live.append(observation_record(record.observation)))
        sim.run_episode(0, 4, target="Italy")
    writers[0].close()
    replay = CameraPerception(sim.layout, flags, RecordedFrames(tmp_path / "ep0"))
    again = []
    while True:
        try:
            again.append(observation_record(replay.observe()))
        except EndOfFrames:
            break
    assert len(again) == len(live) >= 50
    assert again == live


@pytest.mark.slow
def test_recorded_frames_replay_to_the_live_hovers_and_stock(tmp_path):
    base = [sys.executable, "-m", "cellbrain"]
    live = subprocess.run(
        [
            *base,
            "simulate",
            "--perception",
            "camera",
            "--policy",
            "reactive",
            "--target",
            "Italy",
            "--seed",
            "4",
            "--trace",
            str(tmp_path / "rec"),
            "--frames",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert live.returncode == 0, live.stderr[-500:]
    episode = json.loads(live.stdout)["episodes"][0]
    frames = tmp_path / "rec" / "episode_000_frames"
    seen = [json.loads(line) for line in (frames / "observations.jsonl").read_text().splitlines()]
    replay = subprocess.run(
        [*base, "perception", "run", "--source", str(frames), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert replay.returncode == 0, replay.stderr[-500:]
    again = [json.loads(line) for line in replay.stdout.splitlines()]
    assert len(again) == len(seen) > 100
    live_hovers = [h for obs in seen for h in obs["hovers"]]
    assert [h for obs in again for h in obs["hovers"]] == live_hovers
    assert len(live_hovers) == episode["explicit_requests"] == 3  # reactive: every stripe asked for
    assert [obs["stock"] for obs in again] == [obs["stock"] for obs in seen]
    assert [obs["t"] for obs in again] == [obs["t"] for obs in seen]  # frames carry their capture time
    assert again == seen  # everything else too: the same frames give the same observations
