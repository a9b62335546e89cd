from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from cellbrain.errors import ConfigError
from cellbrain.grasp.dataset import normalise
from cellbrain.grasp.models import GraspCNN
from cellbrain.grasp.store import load_model, save_model
from cellbrain.grasp.stream import GraspStream
from cellbrain.grasp.temporal import GraspGRU
from cellbrain.observations import GraspedObject


class Fixed(torch.nn.Module):
    """A stand-in classifier whose output is set by the test."""

    def __init__(self) -> None:
        super().__init__()
        self.logits = torch.zeros(4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.logits.expand(len(x), 4)


CLASSES = ("bottle", "cube", "phone", "screwdriver")
FRAME = np.random.default_rng(0).normal(size=(21, 3))


def test_commits_above_the_threshold_and_holds_until_the_release():
    model = Fixed()
    s = GraspStream(model, CLASSES, window=4, threshold=0.7, release=0.5, hold=3)
    model.logits = torch.tensor([0.0, 0.0, 0.0, 4.0])  # screwdriver, p ~ 0.95
    assert s.update(FRAME) == GraspedObject(object="screwdriver", confidence=0.9479)
    model.logits = torch.tensor([0.0, 0.0, 0.0, 0.0])  # no idea: p = 0.25 each
    # mean 0.599: below the threshold but above the release, so the commitment holds
    assert s.update(FRAME) == GraspedObject(object="screwdriver", confidence=0.599)
    # mean 0.483 < 0.5: released; the hand is seen, its object unsure
    assert s.update(FRAME) == GraspedObject(object="screwdriver", confidence=0.4826, unsure=True)
    s2 = GraspStream(model, CLASSES, window=4, threshold=0.7, hold=3)
    assert s2.update(FRAME) == GraspedObject(object="bottle", confidence=0.25, unsure=True)


def test_a_temporal_model_sees_the_dropouts_in_its_window():
    model = GraspGRU(window=3)
    s = GraspStream(model, CLASSES, threshold=0.0)
    frames = [FRAME, None, FRAME]
    got = [s.update(f) for f in frames]
    gap = np.full((21, 3), np.nan, dtype=np.float32)
    third = np.stack([normalise(FRAME), gap, normalise(FRAME)])[None]
    first = np.stack([gap, gap, normalise(FRAME)])[None]
    with torch.no_grad():
        p3, p1 = (torch.softmax(model(torch.from_numpy(w)), -1)[0].numpy() for w in (third, first))
    assert not np.allclose(p3, p1)  # the gap and the earlier frame change what the model says
    assert got[1] == got[0]  # a dropout keeps the decision
    # the third frame's probabilities are the model's over (frame, gap, frame), voted with the first's
    k = CLASSES.index(got[0].object)
    assert got[2].object == got[0].object and got[2].confidence == pytest.approx(
        (p1[k] + p3[k]) / 2, abs=1e-4
    )


def test_short_dropouts_do_not_flicker():
    model = Fixed()
    model.logits = torch.tensor([5.0, 0.0, 0.0, 0.0])
    s = GraspStream(model, CLASSES, window=4, threshold=0.7, hold=3)
    s.update(FRAME)
    assert [getattr(s.update(None), "object", None) for _ in range(4)] == ["bottle"] * 3 + [None]


@pytest.mark.parametrize(
    "bad",
    [
        np.full((21, 3), np.nan),
        np.where(np.arange(63).reshape(21, 3) == 5, np.inf, FRAME),
        np.where(np.arange(63).reshape(21, 3) == 5, 1e30, FRAME),
        FRAME[:20],
        [["a", "b", "c"]] * 21,
    ],
    ids=["nan", "inf", "huge", "20 points", "not numbers"],
)
def test_keypoints_it_cannot_read_are_no_hand_not_a_grasp(bad):
    model = Fixed()
    model.logits = torch.tensor([0.0, 0.0, 0.0, 4.0])
    s = GraspStream(model, CLASSES, window=4, threshold=0.7, hold=1)
    seen = s.update(FRAME)
    assert s.update(bad) == seen  # a dropout: the last decision is kept for `hold` frames
    assert s.update(bad) is None  # then the hand is gone; never a crash, never a new object
    frame_model = GraspStream(GraspGRU(window=3), CLASSES, threshold=0.0, hold=0)
    assert frame_model.update(bad) is None


def test_probabilities_that_are_not_finite_count_as_no_frame():
    s = GraspStream(Fixed(), CLASSES, window=4, threshold=0.7, hold=0)
    assert s.update_probabilities(np.array([0.0, 0.0, 0.0, 1.0])) == GraspedObject(
        object="screwdriver", confidence=1.0
    )
    assert s.update_probabilities(np.array([np.nan, 0.0, 0.0, 1.0])) is None


def test_save_and_load_round_trip(tmp_path):
    model = GraspCNN()
    save_model(model, tmp_path / "m.pt", {"arch": "cnn", "classes": list(CLASSES)})
    loaded, classes, card = load_model(tmp_path / "m.pt")
    assert classes == CLASSES and card["parameters"] == 156644
    x = torch.rand(2, 21, 3)
    assert torch.allclose(loaded(x), model.eval()(x))


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"not a torch file", "not a readable torch file"), (None, "model file not found")],
)
def test_bad_model_files(tmp_path, content, message):
    path = tmp_path / "bad.pt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConfigError, match=message):
        load_model(path)


def test_foreign_torch_file(tmp_path):
    torch.save({"weights": [1, 2, 3]}, tmp_path / "other.pt")
    with pytest.raises(ConfigError, match="not a cellbrain grasp model"):
        load_model(tmp_path / "other.pt")


def test_shipped_models_load():
    from cellbrain.assets import asset

    for name, params in (("grasp_cnn.pt", 156644), ("grasp_transformer.pt", 16384), ("grasp_mlp.pt", 29060)):
        _, classes, card = load_model(asset("models", name))
        assert classes == CLASSES and card["parameters"] == params
        assert card["test"]["accuracy"] > 0.9 and card["data"]["source"].startswith("synth")
    # the base model for new operators is synthetic-only and its card says how it does on real hands
    _, _, card = load_model(asset("models", "grasp_mlp.pt"))
    assert card["data"]["generator"]["users"] == 8 and all(
        o.startswith("user") for o in card["data"]["operators"]
    )
    [real] = card["evaluations"]
    assert (
        real["data"] == "larcc-grasps" and real["operators"] == ["joel", "manuel"] and real["frames"] > 6000
    )


def test_cli_predict_with_a_bad_model_exits_2(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"xx")
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "grasp", "predict", "--model", str(bad), "--data", "."],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stderr.startswith(f"{bad}:1:1: not a readable torch file")


def test_live_landmarker_model_file_errors(tmp_path):
    from cellbrain.grasp.live import HandLandmarker

    missing = HandLandmarker(tmp_path / "hand_landmarker.task")  # constructing does no I/O
    with pytest.raises(ConfigError, match="hand landmarker model not found"):
        missing.setup()
    bad = tmp_path / "bad.task"
    bad.write_bytes(b"not a bundle")
    with pytest.raises(ConfigError) as info:
        HandLandmarker(bad).setup()
    assert str(info.value) == f"{bad}:1:1: not a MediaPipe .task model (expected a zip bundle)"
