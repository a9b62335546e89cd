from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cellbrain.grasp import load_dataset, write_dataset
from cellbrain.grasp.evaluate import PROTOCOLS, evaluate, splits
from cellbrain.grasp.synth import generate
from cellbrain.grasp.train import predict, scores, stratified_split, train


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("synth")
    write_dataset(folder, generate(users=3, sessions=2, frames=25, seed=4))
    return load_dataset(folder)


def test_generator_is_deterministic_and_drops_frames():
    a, b = generate(users=1, sessions=1, frames=40, seed=9), generate(users=1, sessions=1, frames=40, seed=9)
    assert a.keys() == b.keys()
    for key in a:
        assert all(
            (x is None and y is None) or np.array_equal(x, y) for x, y in zip(a[key], b[key], strict=True)
        )
    dropped = sum(r is None for rows in a.values() for r in rows)
    assert 0 < dropped < 0.3 * 160
    c = generate(users=1, sessions=1, frames=40, seed=10)
    assert not np.array_equal(
        next(r for r in a[("cube", 1, 1)] if r is not None),
        next(r for r in c[("cube", 1, 1)] if r is not None),
    )


def test_classes_are_separable_but_not_trivially(small):
    # nearest class mean on normalised keypoints: well above chance, below perfect
    means = np.stack([small.x[small.labels == c].mean(axis=0) for c in range(4)])
    d = ((small.x[:, None] - means[None]) ** 2).sum(axis=(2, 3))
    acc = float((d.argmin(axis=1) == small.labels).mean())
    assert 0.5 < acc < 1.0


def test_short_training_beats_chance(small):
    tr, va, te = stratified_split(small.labels, 0)
    fit = train(
        "cnn", small.x[tr], small.labels[tr], small.x[va], small.labels[va], max_epochs=40, patience=10
    )
    s = scores(small.labels[te], predict(fit.model, small.x[te]).argmax(axis=1))
    assert s["accuracy"] > 0.6
    assert fit.best_epoch <= fit.epochs and len(fit.curve) == fit.epochs


def test_training_is_seeded(small):
    tr, va, _ = stratified_split(small.labels, 0)
    a = train(
        "transformer", small.x[tr], small.labels[tr], small.x[va], small.labels[va], max_epochs=3, seed=5
    )
    b = train(
        "transformer", small.x[tr], small.labels[tr], small.x[va], small.labels[va], max_epochs=3, seed=5
    )
    assert a.curve == b.curve


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_protocol_splits_keep_test_data_out(small, protocol):
    for name, tr, va, te in splits(small, protocol, 0):
        assert not (set(tr) | set(va)) & set(te), name
        if protocol == "louo":
            assert len(set(small.users[te])) == 1 and set(small.users[te]).isdisjoint(small.users[tr])
        if protocol == "session":
            assert set(small.sessions[te]).isdisjoint(small.sessions[tr])


def test_each_protocol_runs(small):
    for protocol in PROTOCOLS:
        doc = evaluate(small, "cnn", protocol, runs=1, max_epochs=2, patience=2)
        assert set(doc["summary"]) >= {"accuracy", "precision", "recall", "f1", "confusion"}
        assert sum(map(sum, doc["summary"]["confusion"])) == sum(r["test_frames"] for r in doc["runs"])


def test_scores_by_hand():
    s = scores(np.array([0, 0, 1, 1]), np.array([0, 1, 1, 1]), classes=2)
    assert s["accuracy"] == 0.75 and s["confusion"] == [[1, 1], [0, 2]]
    assert s["precision"] == pytest.approx((1 + 2 / 3) / 2, abs=1e-4)


def test_cli_evaluate_json(tmp_path):
    write_dataset(tmp_path, generate(users=2, sessions=2, frames=10, seed=1))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "grasp",
            "evaluate",
            "--arch",
            "cnn",
            "--protocol",
            "louo",
            "--data",
            str(tmp_path),
            "--max-epochs",
            "2",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert {"accuracy", "precision", "recall", "f1"} <= set(doc["summary"]) and len(doc["runs"]) == 2


def test_cli_bad_dataset_folder(tmp_path):
    (tmp_path / "hands_keypoints").mkdir()
    (tmp_path / "hands_keypoints" / "cube_user1_session1.csv").write_text("[1 2]\r\n")
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "grasp", "evaluate", "--data", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith(
        "cube_user1_session1.csv:1:1: expected 3 numbers in a point, found 2: [1 2]"
    )


def test_cli_table_and_plots(tmp_path):
    data = tmp_path / "data"
    write_dataset(data, generate(users=2, sessions=2, frames=10, seed=1))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "grasp",
            "evaluate",
            "--protocol",
            "session",
            "--runs",
            "2",
            "--data",
            str(data),
            "--max-epochs",
            "2",
            "--plot",
            str(tmp_path / "png"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].split() == ["split", "run", "accuracy", "precision", "recall", "F1", "epochs"]
    assert (
        lines[1].startswith("session 1") and lines[2].startswith("session 2") and lines[3].startswith("mean")
    )
    pngs = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert pngs == ["cnn_session_confusion.png", "cnn_session_learning_curves.png"]


@pytest.mark.parametrize("arch", ["mlp", "gru"])
def test_the_calibration_twin_trains_as_long_as_the_model(tmp_path, monkeypatch, arch):
    """`grasp train --max-epochs N --patience P`: the twin that fits the temperature is trained
    the same way, not for the architecture's default epochs."""
    import cellbrain.grasp.train as train_module
    from cellbrain.cli import main

    folder = tmp_path / "data"
    write_dataset(folder, generate(users=2, sessions=2, frames=30, seed=5))
    calls = []
    real_fit = train_module.fit

    def recording_fit(*args, **kwargs):
        calls.append((kwargs.get("max_epochs"), kwargs.get("patience")))
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(train_module, "fit", recording_fit)
    out = tmp_path / "m.pt"
    argv = ["grasp", "train", "--arch", arch, "--data", str(folder), "--max-epochs", "2", "--patience", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    assert calls == [(2, 1), (2, 1)]  # the model, then its calibration twin
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["calibration"]["temperature"] > 0


@pytest.mark.parametrize(
    ("protocol", "message"),
    [
        (
            "louo",
            "--protocol louo holds each operator out in turn and needs two or more; the data has only operator user1",
        ),
        (
            "session",
            "--protocol session holds one session out and needs two or more; the data has only session 1",
        ),
    ],
)
def test_a_protocol_the_data_cannot_be_split_by_is_one_line(tmp_path, protocol, message):
    """One operator's one session: `grasp evaluate --protocol louo|session` trained on nothing and
    ended in a torch RuntimeError (cannot reshape a tensor of 0 elements)."""
    write_dataset(tmp_path, generate(users=1, sessions=1, frames=20, seed=2))
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "grasp", "evaluate", "--arch", "mlp", "--protocol", protocol,
         "--data", str(tmp_path), "--max-epochs", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert (done.returncode, done.stdout, done.stderr) == (2, "", f"{tmp_path}:1:1: {message}\n")
