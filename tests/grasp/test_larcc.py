"""The LARCC JSON layouts: fixtures written here; the shared recordings only where marked."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.errors import ConfigError
from cellbrain.grasp import load_dataset, normalise
from cellbrain.grasp.dataset import LEFT_POSE, RIGHT_POSE

SHARED = Path(
    os.environ.get("CELLBRAIN_LARCC", Path(__file__).resolve().parents[3] / "shared/data/larcc-grasps")
)
skip_without = pytest.mark.skipif(not SHARED.is_dir(), reason=f"the LARCC recordings are not at {SHARED}")


def hand(centre: tuple[float, float], rng: np.random.Generator) -> list[list[float]]:
    pts = np.c_[rng.uniform(-0.05, 0.05, (21, 2)) + centre, rng.uniform(-0.03, 0.03, 21)]
    return pts.tolist()


def pose(right: tuple[float, float], left: tuple[float, float]) -> dict[str, list[list[float]]]:
    body = np.zeros((33, 3))
    body[list(RIGHT_POSE), :2] = right
    body[list(LEFT_POSE), :2] = left
    return {"pose_landmarks": body.tolist(), "pose_world_landmarks": body.tolist()}


def raw_frame(hands: list[list[list[float]]], body: dict | None) -> dict:
    entries = [
        {"handedness": "right", "hand_landmarks": h, "hand_world_landmarks": (np.array(h) * 0.1).tolist()}
        for h in hands
    ]
    return {"hands": entries, "pose": body}


def test_a_recording_saved_with_a_byte_order_mark_reads_as_without(tmp_path):
    rng = np.random.default_rng(0)
    frames = [{"points": normalise(np.array(hand((0.5, 0.5), rng))).tolist()} for _ in range(2)]
    (tmp_path / "cube_ana_1.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(frames).encode())
    (tmp_path / "phone_ana_1.json").write_bytes(b"\xef\xbb\xbf[\xff]")
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    assert str(info.value) == f"{tmp_path / 'phone_ana_1.json'}:1:2: not UTF-8 text (byte 4)"
    (tmp_path / "phone_ana_1.json").unlink()
    assert np.allclose(load_dataset(tmp_path).x[1], np.array(frames[1]["points"]))


def test_preprocessed_files_keep_operator_names_and_recording_order(tmp_path):
    rng = np.random.default_rng(0)
    frames = [{"points": normalise(np.array(hand((0.5, 0.5), rng))).tolist()} for _ in range(3)]
    (tmp_path / "cube_manuel_2.json").write_text(json.dumps(frames))
    short = [*frames[:1], {"points": frames[0]["points"][:20]}, *frames[1:]]
    (tmp_path / "phone_joel_1.json").write_text(json.dumps(short, indent=1))
    ds = load_dataset(tmp_path)
    assert ds.user_names == ("joel", "manuel")
    assert [ds.user_names[u] for u in ds.users] == ["manuel"] * 3 + ["joel"] * 3
    assert [ds.classes[c] for c in ds.labels] == ["cube"] * 3 + ["phone"] * 3
    assert ds.sessions.tolist() == [2, 2, 2, 1, 1, 1]
    assert ds.skipped == {"not 21 points": 1}
    # frames keep their place in the file (30 Hz): the skipped entry leaves a gap
    assert ds.times[3:].tolist() == pytest.approx([0.0, 2 / 30, 3 / 30])
    assert np.allclose(ds.x[0], np.array(frames[0]["points"]))
    assert ds.world is None


def test_raw_frames_pick_the_right_hand_by_pose(tmp_path):
    rng = np.random.default_rng(1)
    a, b = hand((0.3, 0.5), rng), hand((0.7, 0.5), rng)
    frames = [
        raw_frame([a, b], pose(right=(0.7, 0.5), left=(0.3, 0.5))),  # two hands: b is the right one
        raw_frame([], pose((0.7, 0.5), (0.3, 0.5))),  # no hand
        raw_frame([a], pose(right=(0.7, 0.5), left=(0.3, 0.5))),  # only the left hand
        raw_frame([a], pose(right=(0.3, 0.5), left=(0.9, 0.5))),  # one hand, the right one
        raw_frame([b], None),  # no pose: cannot tell
    ]
    (tmp_path / "bottle_ana_1.json").write_text(json.dumps(frames))
    ds = load_dataset(tmp_path)
    assert len(ds) == 2
    assert np.allclose(ds.x[0], normalise(np.array(b))) and np.allclose(ds.x[1], normalise(np.array(a)))
    assert np.allclose(ds.world[0], np.array(b) * 0.1)
    assert ds.times.tolist() == pytest.approx([0.0, 3 / 30])
    assert ds.skipped == {"no hand": 1, "no right hand": 1, "no pose": 1}


def test_timestamps_when_frames_have_them(tmp_path):
    rng = np.random.default_rng(2)
    frames = [
        dict(raw_frame([hand((0.5, 0.5), rng)], pose((0.5, 0.5), (0.9, 0.9))), timestamp=t)
        for t in (1.5, 1.6)
    ]
    (tmp_path / "cube_ana_3.json").write_text(json.dumps(frames))
    assert load_dataset(tmp_path).times.tolist() == [1.5, 1.6]


def test_a_root_with_both_layouts_reads_preprocessed_unless_asked(tmp_path):
    rng = np.random.default_rng(3)
    (tmp_path / "preprocessed").mkdir()
    (tmp_path / "raw").mkdir()
    pts = hand((0.4, 0.5), rng)
    (tmp_path / "preprocessed" / "cube_ana_1.json").write_text(json.dumps([{"points": pts}] * 2))
    (tmp_path / "raw" / "cube_ana_1.json").write_text(
        json.dumps([raw_frame([pts], pose((0.4, 0.5), (0.9, 0.5)))])
    )
    assert len(load_dataset(tmp_path)) == 2
    assert len(load_dataset(tmp_path, layout="larcc-raw")) == 1
    assert len(load_dataset(tmp_path / "raw")) == 1  # detected from the content


@pytest.mark.parametrize(
    ("text", "raw", "message"),
    [
        (
            '[{"points": [[1, 2, 3]]},\n {"points": 5}]',
            False,
            ":2:2: frame 1: 'points' must be 21 points of 3 numbers, found a scalar",
        ),
        (
            '[{"points": []},\n {"pts": []}]',
            False,
            ":2:2: frame 1: expected {'points': [[x, y, z] * 21]}, found pts",
        ),
        ('[{"points": [[1, 2, 3]]}', False, ":1:25: expected ',' or ']' between frames"),
        ("[{'points': 1}]", False, ":1:3: invalid JSON: Expecting property name enclosed in double quotes"),
        ('{"frames": []}', False, ":1:1: expected a JSON list of frames"),
        (
            '[{"hands": [{"hand_landmarks": [[0, 0]]}]}]',
            True,
            ":1:2: frame 0: hand 0 'hand_landmarks' must be 21 points of 3 numbers, found 1x2",
        ),
        (
            '[{"hands": [], "pose": {}},\n{"hands": "x"}]',
            True,
            ":2:1: frame 1: 'hands' must be a list of hands, found the string 'x'",
        ),
        ('[{"hands": null}]', True, ":1:2: frame 0: 'hands' must be a list of hands, found nothing (null)"),
        (
            '[{"pose": {}}]',
            True,
            ":1:2: frame 0: expected a MediaPipe frame {'hands': [...], 'pose': {...}}, found pose",
        ),
        (
            "[" + json.dumps({"points": [[0.5, 0.5, 0.5]] * 20 + [[1e308, 0.5, 0.5]]}) + "]",
            False,
            ":1:2: frame 0: 'points' has a value of 1e+308, far outside MediaPipe's normalised"
            " coordinates (expected at most 1e+06 in size)",
        ),
        (
            "[" + json.dumps({"points": [[0.5, 0.5, 0.5]] * 20 + [[0.5, -2.5e7, 0.5]]}) + "]",
            False,
            ":1:2: frame 0: 'points' has a value of 2.5e+07, far outside MediaPipe's normalised"
            " coordinates (expected at most 1e+06 in size)",
        ),
        (
            "[" + json.dumps({"points": [[0.5, 0.5, 0.5]] * 20 + [[0.5, True, 0.5]]}) + "]",
            False,
            ":1:2: frame 0: 'points' must be a list of [x, y, z] numbers, found true or false",
        ),
    ],
)
def test_a_broken_file_is_one_line_naming_the_file_and_frame(tmp_path, text, raw, message):
    folder = tmp_path / ("raw" if raw else "preprocessed")
    folder.mkdir()
    path = folder / "cube_ana_1.json"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path, layout="larcc-raw" if raw else "larcc")
    assert str(info.value) == f"{path}{message}"


def test_file_names_and_empty_folders(tmp_path):
    (tmp_path / "cube.json").write_text("[]")
    (tmp_path / "lamp_ana_1.json").write_text("[]")
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    expected = (
        "file name must be <object>_<user>_<session>.json with object in bottle, cube, phone, screwdriver"
    )
    assert [p.message for p in info.value.problems] == [expected, f"{expected}; found object 'lamp'"]
    with pytest.raises(ConfigError, match="unknown dataset layout 'csv'; expected one of auto, thesis"):
        load_dataset(tmp_path, layout="csv")
    with pytest.raises(ConfigError, match="dataset folder not found"):
        load_dataset(tmp_path / "nowhere")


def test_an_object_is_read_in_any_case_and_a_near_miss_is_suggested(tmp_path):
    rng = np.random.default_rng(1)
    frames = [{"points": normalise(np.array(hand((0.5, 0.5), rng))).tolist()} for _ in range(2)]
    (tmp_path / "Bottle_ana_1.json").write_text(json.dumps(frames))
    assert [load_dataset(tmp_path).classes[c] for c in load_dataset(tmp_path).labels] == ["bottle"] * 2
    (tmp_path / "phones_ana_2.json").write_text(json.dumps(frames))
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    assert str(info.value) == (
        f"{tmp_path / 'phones_ana_2.json'}:1:1: file name must be <object>_<user>_<session>.json with "
        "object in bottle, cube, phone, screwdriver; found object 'phones' (did you mean 'phone'?)"
    )


def test_a_recording_without_a_right_hand_beside_others_is_left_out_and_said(tmp_path, caplog):
    """Regression: it vanished from `grasp predict`'s files without a word."""
    rng = np.random.default_rng(2)
    frames = [{"points": normalise(np.array(hand((0.5, 0.5), rng))).tolist()} for _ in range(2)]
    (tmp_path / "cube_ana_1.json").write_text(json.dumps(frames))
    (tmp_path / "cube_ana_2.json").write_text("[]")
    ds = load_dataset(tmp_path)
    assert len(ds) == 2 and set(ds.file_ids.tolist()) == {0}  # the frames of the first file only
    said = [r.getMessage() for r in caplog.records if r.name == "cellbrain.grasp"]
    assert len(said) == 1 and "no frame with a right hand in this file: it is left out" in said[0]
    assert "cube_ana_2.json" in said[0]


def test_a_recording_that_is_not_utf8_is_refused_at_the_byte(tmp_path):
    (tmp_path / "cube_ana_1.json").write_bytes(b'[\n  {"points": \xff}]')
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    assert str(info.value) == f"{tmp_path / 'cube_ana_1.json'}:2:14: not UTF-8 text (byte 15)"


def test_a_recording_without_a_right_hand_is_named_at_its_place(tmp_path):
    """Found by the property test below: an empty recording was reported at the folder, not the file."""
    (tmp_path / "cube_ana_1.json").write_text("[]")
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path, layout="larcc")
    assert str(info.value) == (
        f"{tmp_path / 'cube_ana_1.json'}:1:1: no frame with a right hand in this file, nor in any file of the dataset"
    )


@settings(max_examples=40, deadline=None)
@given(st.text(alphabet='[]{}":,0123456789.e- \npointshand', max_size=60))
def test_any_text_is_read_or_refused_with_a_place(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("any")
    (folder / "cube_ana_1.json").write_text(text)
    try:
        ds = load_dataset(folder, layout="larcc")
    except ConfigError as exc:
        assert str(exc).startswith(f"{folder / 'cube_ana_1.json'}:") and "\n" not in str(exc)
    else:
        assert ds.x.shape[1:] == (21, 3) and np.all(np.isfinite(ds.x))


@pytest.mark.larcc
@skip_without
def test_reading_a_raw_recording_reproduces_its_preprocessed_file():
    pre = load_dataset(SHARED)
    raw = load_dataset(SHARED, layout="larcc-raw")
    assert pre.user_names == raw.user_names == ("joel", "manuel")
    assert len(raw.files) == 8
    for name in raw.files:
        a = raw.x[np.array(raw.files)[raw.file_ids] == name]
        b = pre.x[np.array(pre.files)[pre.file_ids] == name]
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-5, name


def test_session_tokens_need_not_be_numbers(tmp_path):
    """issue 15, item 11: bottle_pedro_rt1.json was refused although it is <object>_<user>_<session>."""
    from cellbrain.grasp.larcc import session_numbers

    assert session_numbers(["2", "rt1", "1", "morning", "rt1"]) == {"1": 1, "2": 2, "morning": 3, "rt1": 4}
    frame = json.dumps([{"points": [[0.1 * i, 0.2, 0.0] for i in range(21)]}])
    for name in ("bottle_pedro_rt1.json", "cube_pedro_2.json"):
        (tmp_path / name).write_text(frame)
    ds = load_dataset(tmp_path, layout="larcc")
    assert sorted(ds.sessions.tolist()) == [2, 3]


def test_a_date_is_a_session_token_too(tmp_path):
    frame = json.dumps([{"points": [[0.1 * i, 0.2, 0.0] for i in range(21)]}])
    for name in ("bottle_ana_2024-04-09.json", "phone_ana_2024-04-10.json", "cube_ana_rt1.json"):
        (tmp_path / name).write_text(frame)
    ds = load_dataset(tmp_path, layout="larcc")
    assert ds.user_names == ("ana",)
    # non-numeric tokens are numbered in sorted order after the numeric ones (none here)
    assert dict(zip(ds.files, ds.sessions.tolist(), strict=True)) == {
        "bottle_ana_2024-04-09.json": 1,
        "cube_ana_rt1.json": 3,
        "phone_ana_2024-04-10.json": 2,
    }
