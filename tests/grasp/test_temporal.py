"""The temporal model, its windows at real timing, calibration, and the commit figures."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import torch

from cellbrain.grasp import GraspDataset, load_dataset, write_dataset
from cellbrain.grasp.calibration import (
    calibrated_fit,
    expected_calibration_error,
    fit_temperature,
    session_holdout,
)
from cellbrain.grasp.enroll import choose, enroll
from cellbrain.grasp.inference import probabilities
from cellbrain.grasp.store import load_model, save_model
from cellbrain.grasp.stream import commit_summary, replay
from cellbrain.grasp.synth import generate
from cellbrain.grasp.temporal import GraspGRU, gather, train_temporal, windows

CLASSES = ("bottle", "cube", "phone", "screwdriver")


def recording(times: list[float], file_ids: list[int] | None = None) -> GraspDataset:
    n = len(times)
    x = np.random.default_rng(0).random((n, 21, 3)).astype(np.float32)
    return GraspDataset(
        x,
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.ones(n, dtype=np.int64),
        CLASSES,
        Counter(),
        ("ana",),
        ("a.json", "b.json"),
        np.array(file_ids or [0] * n),
        np.array(times),
    )


def test_windows_put_dropouts_at_their_time_and_never_cross_recordings_or_splits():
    # frames at slots 0, 1, 4, 5 of one recording (slots 2-3 are dropouts), then another recording
    ds = recording([0, 1 / 30, 4 / 30, 5 / 30, 0, 1 / 30], [0, 0, 0, 0, 1, 1])
    got = windows(ds, np.arange(6), 4)
    assert got.tolist() == [
        [-1, -1, -1, 0],
        [-1, -1, 0, 1],
        [1, -1, -1, 2],
        [-1, -1, 2, 3],
        [-1, -1, -1, 4],  # the second recording starts afresh
        [-1, -1, 4, 5],
    ]
    # a frame outside the chosen frames (frame 2, say in a test split) never fills a window
    assert windows(ds, np.array([0, 1, 3]), 4).tolist() == [[-1, -1, -1, 0], [-1, -1, 0, 1], [-1, -1, -1, 3]]
    w = gather(ds.x, got[2:3])
    assert torch.isnan(w[0, 1:3]).all() and torch.equal(w[0, 3], torch.from_numpy(ds.x[2]))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("syn")
    write_dataset(folder, generate(users=3, sessions=2, frames=40, seed=5, drop=0.1))
    return load_dataset(folder)


def test_the_gru_learns_a_new_synthetic_operator_and_is_seeded(synthetic):
    ds = synthetic
    train_frames = np.flatnonzero(~ds.user("user3"))
    a, _ = train_temporal(ds, train_frames, seed=1)
    b, _ = train_temporal(ds, train_frames, seed=1)
    test = np.flatnonzero(ds.user("user3"))
    pa, pb = probabilities(a, ds, test), probabilities(b, ds, test)
    assert np.array_equal(pa, pb)  # the same seed gives the same model
    assert np.mean(pa.argmax(1) == ds.labels[test]) > 0.8  # chance is 0.25
    untrained = probabilities(GraspGRU(), ds, test)
    assert np.mean(untrained.argmax(1) == ds.labels[test]) < 0.6


def test_a_saved_gru_predicts_the_same_with_its_temperature(synthetic, tmp_path):
    model, temperature, _ = calibrated_fit("gru", synthetic, np.arange(len(synthetic)), seed=0)
    assert temperature != 1.0  # two sessions per operator: fitted on the second
    save_model(model, tmp_path / "g.pt", {"arch": "gru", "classes": list(CLASSES)})
    loaded, classes, _ = load_model(tmp_path / "g.pt")
    assert isinstance(loaded, GraspGRU) and loaded.temperature == temperature and classes == CLASSES
    assert np.allclose(probabilities(loaded, synthetic), probabilities(model, synthetic), atol=1e-6)


def test_enrolment_fine_tunes_a_gru_and_keeps_the_base(synthetic):
    ds = synthetic
    swapped = ds.subset(np.arange(len(ds)))
    swapped.labels = np.array([1, 0, 2, 3])[ds.labels]  # a base that learnt bottle and cube swapped
    base, _ = train_temporal(swapped, np.flatnonzero(~ds.user("user3")), seed=0)
    plan = choose(ds, "user3", 1, 2.0)
    before = probabilities(base, ds, plan.test).argmax(1)
    adapted = enroll(base, "gru", ds, plan.enrol)
    y = ds.labels[plan.test]
    assert np.mean(before == y) < 0.6 < 0.85 < np.mean(probabilities(adapted, ds, plan.test).argmax(1) == y)
    assert np.array_equal(probabilities(base, ds, plan.test).argmax(1), before)


def test_fit_temperature_recovers_the_temperature_that_made_the_labels():
    rng = np.random.default_rng(0)
    logits = rng.normal(0, 3, size=(4000, 4))
    p_true = np.exp(logits / 2.5) / np.exp(logits / 2.5).sum(1, keepdims=True)
    labels = np.array([rng.choice(4, p=p) for p in p_true])
    over = np.exp(logits) / np.exp(logits).sum(1, keepdims=True)  # the model says T = 1
    t = fit_temperature(over, labels)
    assert t == pytest.approx(2.5, rel=0.1)
    scaled = np.exp(np.log(over) / t) / np.exp(np.log(over) / t).sum(1, keepdims=True)
    assert expected_calibration_error(scaled, labels) < expected_calibration_error(over, labels) / 2
    assert fit_temperature(over[:0], labels[:0]) == 1.0


def test_session_holdout_keeps_each_operators_last_session(synthetic):
    fit, held = session_holdout(synthetic, np.arange(len(synthetic)))
    assert set(synthetic.sessions[held]) == {2} and set(synthetic.sessions[fit]) == {1}
    assert len(fit) + len(held) == len(synthetic)
    one = np.flatnonzero(synthetic.sessions == 1)
    fit, held = session_holdout(synthetic, one)
    assert len(held) == 0 and np.array_equal(fit, one)


def test_commit_summary_pools_recordings_by_their_frames():
    judged = [
        {"committed": 10, "right_commits": 10, "settled": 20, "covered": 10, "first_commit_s": 0.5},
        {"committed": 30, "right_commits": 15, "settled": 20, "covered": 20, "first_commit_s": 1.5},
        {"committed": 0, "right_commits": 0, "settled": 20, "covered": 0, "first_commit_s": None},
    ]
    assert commit_summary(judged) == {
        "commit_precision": 0.625,
        "commit_coverage": 0.5,
        "median_commit_s": 1.0,
        "never_committed": 1,
    }


def test_a_higher_threshold_commits_less_and_more_precisely(synthetic):
    ds = synthetic
    model, _, _ = calibrated_fit("gru", ds, np.flatnonzero(~ds.user("user3")))
    sub = ds.subset(ds.user("user3"))
    low = commit_summary(replay(model, CLASSES, sub, threshold=0.3))
    high = commit_summary(replay(model, CLASSES, sub, threshold=0.99))
    assert high["commit_coverage"] < low["commit_coverage"]
    assert (high["commit_precision"] or 1.0) >= low["commit_precision"]


def test_a_mirrored_hand_is_the_same_hand_with_its_palm_normal_reversed():
    from cellbrain.grasp.dataset import mirror, normalise
    from cellbrain.grasp.features import canonical, features

    x = np.random.default_rng(3).random((5, 21, 3))
    q, m = (canonical(torch.from_numpy(normalise(p))) for p in (x, mirror(x)))
    assert torch.allclose(m, q * torch.tensor([1.0, 1.0, -1.0]), atol=1e-5)
    # bends and distances do not change; the points' z does
    assert torch.allclose(features(m)[:, 63:], features(q)[:, 63:], atol=1e-5)
    assert not torch.allclose(features(m), features(q), atol=1e-3)
