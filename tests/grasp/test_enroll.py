"""Stream replay of recordings, operator enrolment, and the predict/enroll commands."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
import torch

from cellbrain.errors import ConfigError
from cellbrain.grasp import GraspDataset, load_dataset, write_dataset
from cellbrain.grasp.enroll import choose, enroll, first_seconds
from cellbrain.grasp.store import save_model
from cellbrain.grasp.stream import GraspStream, commit_summary, replay
from cellbrain.grasp.synth import generate
from cellbrain.grasp.train import predict, train

CLASSES = ("bottle", "cube", "phone", "screwdriver")


class ByLabel(torch.nn.Module):
    """Says 'cube' for every frame whose first coordinate is below 0.5, else 'phone'."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        cube = (x[:, 0, 0] < 0.5).float()[:, None]
        return torch.cat([torch.zeros_like(cube), 6 * cube, 6 * (1 - cube), torch.zeros_like(cube)], 1)


def recording(values: list[float], times: list[float], label: int) -> GraspDataset:
    x = np.full((len(values), 21, 3), 0.5, dtype=np.float32)
    x[:, 0, 0] = values
    n = len(values)
    return GraspDataset(
        x,
        np.full(n, label),
        np.zeros(n, dtype=np.int64),
        np.ones(n, dtype=np.int64),
        CLASSES,
        Counter(),
        ("ana",),
        ("cube_ana_1.json",),
        np.zeros(n, dtype=np.int64),
        np.array(times),
    )


def test_replay_judges_frames_after_the_first_window_and_feeds_gaps_as_dropouts():
    # 4 'phone' frames, then 'cube' from frame 4 on; frames 6..9 are missing
    ds = recording([0.9] * 4 + [0.1] * 2 + [0.1] * 4, [k / 30 for k in (*range(6), *range(10, 14))], label=1)
    [got] = replay(ByLabel(), CLASSES, ds, window=2, threshold=0.9, release=0.9, hold=2)
    # fed: p p p p c c _ _ _ _ c c c c (14 slots); with a window of 2, judging starts at slot 1
    assert got["frames"] == 14 and got["dropouts"] == 4
    assert got["first_correct_s"] == pytest.approx(5 / 30, abs=1e-3)  # the window is all cube at slot 5
    probs = predict(ByLabel(), ds.x)
    stream = GraspStream(ByLabel(), CLASSES, window=2, threshold=0.9, release=0.9, hold=2)
    slot_of = {k: i for i, k in enumerate((*range(6), *range(10, 14)))}
    reports = []
    for k in range(14):
        o = stream.update_probabilities(probs[slot_of[k]] if k in slot_of else None)
        reports.append(None if o is None else "unsure" if o.unsure else o.object)
    # p p p p ? c c c - - c c c c: the mixed window is unsure, the dropouts past `hold` have no hand
    assert reports == ["phone"] * 4 + ["unsure"] + ["cube"] * 3 + [None] * 2 + ["cube"] * 4
    assert got["stream_accuracy"] == pytest.approx(reports[1:].count("cube") / 13, abs=1e-4)
    # 11 committed frames, 7 of them right; no slot after the first second (the recording is 0.47 s)
    assert (got["committed"], got["right_commits"]) == (11, 7)
    assert got["commit_precision"] == pytest.approx(7 / 11, abs=1e-4) and got["first_commit_s"] == 0.0
    assert (got["settled"], got["commit_coverage"]) == (0, 0.0)


def test_first_seconds_counts_from_each_recordings_start():
    ds = recording([0.1] * 5, [2.0, 2.5, 3.0, 3.5, 4.0], label=1)
    assert first_seconds(ds, 1.2).tolist() == [True, True, True, False, False]


@pytest.fixture(scope="module")
def two_operators(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two")
    write_dataset(folder, generate(users=2, sessions=2, frames=40, seed=3))
    return folder, load_dataset(folder)


def test_choose_needs_an_operator_and_every_object(two_operators):
    _, ds = two_operators
    with pytest.raises(ConfigError) as info:
        choose(ds, None, None, 10)
    assert str(info.value) == (
        "<input>:1:1: the data holds 2 operators (user1, user2); choose one with --operator"
    )
    with pytest.raises(ConfigError, match="operator user2 has no session 7; found 1, 2"):
        choose(ds, "user2", 7, 10)
    plan = choose(ds, "user2", None, 0.5)
    assert plan.session == 1 and set(ds.users[plan.enrol]) == {1} and set(ds.sessions[plan.test]) == {2}
    assert len(plan.enrol) < len(np.flatnonzero(ds.user("user2") & (ds.sessions == 1)))


def test_a_session_is_chosen_by_the_token_its_files_are_named_with(tmp_path):
    """Files may be named with any session token (`rt1`, a date), but `--session` took a number
    only, and the error listed numbers no file was named with."""
    frames = json.dumps([{"points": [[0.1 * i, 0.2 + 0.01 * k, 0.0] for i in range(21)]} for k in range(40)])
    for obj in CLASSES:
        for token in ("2024-04-09", "rt1"):
            (tmp_path / f"{obj}_ana_{token}.json").write_text(frames)
    ds = load_dataset(tmp_path, layout="larcc")
    assert ds.session_names == {1: "2024-04-09", 2: "rt1"}
    plan = choose(ds, None, "rt1", 1.0)
    assert plan.session == 2 and set(ds.sessions[plan.enrol]) == {2} and set(ds.sessions[plan.test]) == {1}
    assert choose(ds, None, "2024-04-09", 1.0).session == choose(ds, None, None, 1.0).session == 1
    with pytest.raises(ConfigError) as info:
        choose(ds, None, "rt2", 1.0, source=tmp_path)
    assert str(info.value) == f"{tmp_path}:1:1: operator ana has no session rt2; found 2024-04-09, rt1"
    assert ds.subset(ds.sessions == 2).session_names == ds.session_names


def test_enrolment_learns_the_operators_way_and_leaves_the_base_alone(two_operators):
    _, ds = two_operators
    # a base model that learnt user1 with bottle and cube swapped: wrong for them on user2
    swapped = np.array([1, 0, 2, 3])[ds.labels]
    one = np.flatnonzero(ds.user("user1"))
    base = train("mlp", ds.x[one], swapped[one], ds.x[one[:0]], swapped[one[:0]], seed=0).model
    plan = choose(ds, "user2", 1, 2.0)
    before = predict(base, ds.x[plan.test]).argmax(1)
    adapted = enroll(base, "mlp", ds, plan.enrol)
    after = predict(adapted, ds.x[plan.test]).argmax(1)
    y = ds.labels[plan.test]
    assert np.mean(before == y) < 0.6 < 0.9 < np.mean(after == y)
    assert np.array_equal(predict(base, ds.x[plan.test]).argmax(1), before)  # the base is unchanged


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cellbrain", "grasp", *args], capture_output=True, text=True)


def test_predict_json_and_stream(two_operators, tmp_path):
    folder, ds = two_operators
    model = train("mlp", ds.x, ds.labels, ds.x[:0], ds.labels[:0], seed=0, max_epochs=5).model
    save_model(model, tmp_path / "m.pt", {"arch": "mlp", "classes": list(CLASSES)})
    proc = run("predict", "--model", str(tmp_path / "m.pt"), "--data", str(folder), "--json", "--stream")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    pred = predict(model, ds.x).argmax(1)
    assert doc["frames"] == len(ds) == sum(f["frames"] for f in doc["per_file"])
    assert doc["accuracy"] == pytest.approx(np.mean(pred == ds.labels), abs=1e-4)
    assert len(doc["per_file"]) == len(ds.files) == 16
    first = doc["per_file"][0]
    assert set(first) == {
        "file",
        "object",
        "frames",
        "accuracy",
        "stream_accuracy",
        "first_correct_s",
        "commit_precision",
        "commit_coverage",
        "first_commit_s",
    }
    # the overall commit figures are the stream's, pooled over the files, at the default threshold
    judged = replay(model, CLASSES, ds, threshold=0.8)
    assert doc["threshold"] == 0.8
    assert {k: doc[k] for k in ("commit_precision", "commit_coverage", "median_commit_s")} == {
        k: v for k, v in commit_summary(judged).items() if k != "never_committed"
    }
    assert first["commit_precision"] == judged[0]["commit_precision"]
    model.temperature = 6.0  # a softer model: the threshold decides what it commits to
    save_model(model, tmp_path / "soft.pt", {"arch": "mlp", "classes": list(CLASSES)})
    soft = ["predict", "--model", str(tmp_path / "soft.pt"), "--data", str(folder), "--json", "--stream"]
    low, high = (json.loads(run(*soft, "--threshold", t).stdout) for t in ("0.3", "0.6"))
    assert (low["threshold"], high["threshold"]) == (0.3, 0.6)
    assert high["commit_coverage"] < low["commit_coverage"] and high["accuracy"] == low["accuracy"]
    assert first["file"] == "bottle_user1_session1.csv" and first["object"] == "bottle"
    mask = ds.file_ids == 0
    assert first["accuracy"] == pytest.approx(np.mean(pred[mask] == ds.labels[mask]), abs=1e-4)
    assert 0 <= doc["stream_accuracy"] <= 1 and "f1" in doc
    plain = json.loads(
        run("predict", "--model", str(tmp_path / "m.pt"), "--data", str(folder), "--json").stdout
    )
    assert "stream_accuracy" not in plain and "stream_accuracy" not in plain["per_file"][0]


def test_enroll_command_writes_a_model_and_its_card(two_operators, tmp_path):
    folder, ds = two_operators
    one = np.flatnonzero(ds.user("user1"))
    base = train("mlp", ds.x[one], ds.labels[one], ds.x[one[:0]], ds.labels[one[:0]], seed=0).model
    save_model(base, tmp_path / "base.pt", {"arch": "mlp", "classes": list(CLASSES), "data": {"source": "x"}})
    out = tmp_path / "ana.pt"
    args = ["enroll", "--model", str(tmp_path / "base.pt"), "--data", str(folder), "--out", str(out)]
    proc = run(*args, "--operator", "user2", "--seconds", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["operator"] == "user2" and doc["sessions"] == [2] and doc["accuracy_after"] >= 0.9
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["enrolment"]["seconds_per_object"] == 2.0 and "fine-tune" in card["enrolment"]["method"]
    assert card["base"]["model"] == "base.pt"
    before = out.read_bytes()
    bad = run(*args)
    assert bad.returncode == 2
    assert (
        bad.stderr == f"{folder}:1:1: the data holds 2 operators (user1, user2); choose one with --operator\n"
    )
    assert out.read_bytes() == before  # a refused enrolment leaves the earlier model as it was


def test_train_a_gru_writes_its_temperature_and_commit_threshold(two_operators, tmp_path):
    from cellbrain.grasp.inference import probabilities

    folder, ds = two_operators
    out = tmp_path / "g.pt"
    proc = run("train", "--data", str(folder), "--out", str(out), "--max-epochs", "3")
    assert proc.returncode == 0, proc.stderr
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["arch"] == "gru" and card["training"]["epochs"] == 3
    assert card["commit"]["threshold"] == 0.8
    # two sessions per operator: the temperature was fitted on the second, not left at 1
    assert card["calibration"]["temperature"] != 1.0 and "last session" in card["calibration"]["method"]
    from cellbrain.grasp.store import load_model

    model, _, _ = load_model(out)
    assert model.temperature == card["calibration"]["temperature"]
    plain = tmp_path / "p.pt"
    args = ["train", "--data", str(folder), "--out", str(plain), "--max-epochs", "3", "--no-calibrate"]
    run(*args, "--window", "7")
    assert json.loads(plain.with_suffix(".json").read_text())["calibration"]["temperature"] == 1.0
    assert load_model(plain)[0].window == 7  # the window travels with the weights
    # every frame gets the object the gru gives it over the window ending there
    lines = run("predict", "--model", str(out), "--data", str(folder)).stdout.splitlines()
    probs = probabilities(model, ds)
    assert len(lines) == len(ds) and lines[5] == f"{CLASSES[int(probs[5].argmax())]} {probs[5].max():.3f}"
    enrolled = tmp_path / "ana.pt"
    got = run(
        "enroll",
        "--model",
        str(out),
        "--data",
        str(folder),
        "--operator",
        "user2",
        "--out",
        str(enrolled),
        "--json",
    )
    assert got.returncode == 0, got.stderr
    doc = json.loads(got.stdout)
    assert doc["accuracy_after"] >= doc["accuracy_before"] and load_model(enrolled)[0].window == 20
    bad = run(*args, "--arch", "mlp", "--window", "7")
    assert (bad.returncode, bad.stderr) == (
        2,
        "cellbrain: error: --window is the gru's; --arch mlp reads one frame at a time\n",
    )
