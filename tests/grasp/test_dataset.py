from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cellbrain.errors import ConfigError
from cellbrain.grasp import load_dataset, normalise, parse_points, write_dataset
from cellbrain.grasp.dataset import format_points


def hand(offset: float, rng: np.random.Generator) -> np.ndarray:
    return np.c_[rng.uniform(0, 0.1, (21, 2)) + offset, rng.uniform(-0.05, 0.05, 21)]


def printed(points: np.ndarray) -> str:
    return ",".join(np.array2string(p) for p in points)


def test_parse_numpy_printed_points():
    line = "[ 0.461  0.596 -0.009],[4.28e-01 5.95e-01 3.82e-08],[0.5 0.5 0. ]"
    assert parse_points(line).tolist() == [[0.461, 0.596, -0.009], [0.428, 0.595, 3.82e-08], [0.5, 0.5, 0.0]]
    assert parse_points("").shape == (0, 3)
    with pytest.raises(ValueError, match="expected 3 numbers in a point, found 2"):
        parse_points("[0.1 0.2]")


def test_normalisation_as_the_thesis():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(21, 3))
    n = normalise(p)
    assert n.min() >= 0 and n.max() <= 1
    assert np.isclose(np.abs(n - 0.5).max(), 0.5)  # the largest coordinate touches 0 or 1
    assert np.allclose(n.mean(axis=0), 0.5, atol=1e-6)  # centroid at the middle
    assert np.allclose(normalise(p * 3 + 7), n, atol=1e-6)  # invariant to scale and offset


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (21, 3), elements=st.floats(-10, 10)))
def test_normalised_keypoints_stay_in_the_unit_cube(p):
    n = normalise(p)
    assert np.all(np.isfinite(n)) and n.min() >= 0 and n.max() <= 1


def test_loader_reads_the_real_format(tmp_path):
    rng = np.random.default_rng(1)
    d = tmp_path / "hands_keypoints"
    d.mkdir()
    right, left = hand(0.2, rng), hand(0.7, rng)
    lines = [
        printed(right),
        "",
        printed(np.r_[left, right]),
        "[4.28e-01 5.95e-01 3.82e-08]," + printed(right)[0:0],
    ]
    lines[3] = ",".join(["[4.28e-01 5.95e-01 3.82e-08]"] * 21)
    (d / "cube_user2_session3.csv").write_bytes(("\r\n".join(lines) + "\r\n").encode())
    (d / "phone_user1_session1.csv").write_bytes((printed(right) + "\r\n").encode())
    ds = load_dataset(tmp_path)
    assert ds.x.shape == (4, 21, 3)
    assert ds.skipped == {"no hand": 1}
    assert [ds.classes[i] for i in ds.labels] == ["cube", "cube", "cube", "phone"]
    assert [ds.user_names[u] for u in ds.users] == ["user2"] * 3 + ["user1"]
    assert ds.sessions.tolist() == [3, 3, 3, 1]
    assert [ds.files[f] for f in ds.file_ids] == ["cube_user2_session3.csv"] * 3 + [
        "phone_user1_session1.csv"
    ]
    assert ds.times.tolist() == [0.0, 0.2, 0.3, 0.0]  # line index at the thesis's 10 fps
    # without pose files the hand with the smaller x is taken as the right hand
    assert np.allclose(ds.x[1], normalise(right))


def test_pose_lines_pick_the_right_hand(tmp_path):
    rng = np.random.default_rng(2)
    a, b = hand(0.2, rng), hand(0.7, rng)
    pose = np.zeros((33, 3))
    pose[[16, 18, 20, 22], :2] = b[:, :2].mean(axis=0)  # right wrist region near hand b
    pose[[15, 17, 19, 21], :2] = a[:, :2].mean(axis=0)
    for sub, text in (("hands_keypoints", printed(np.r_[a, b])), ("pose_keypoints", printed(pose))):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "bottle_user1_session1.csv").write_bytes((text + "\r\n").encode())
    ds = load_dataset(tmp_path)
    assert np.allclose(ds.x[0], normalise(b))


def test_a_csv_saved_with_a_byte_order_mark_reads_as_without(tmp_path):
    rng = np.random.default_rng(3)
    write_dataset(tmp_path, {("bottle", 1, 1): [hand(0.5, rng), hand(0.4, rng)]})
    path = tmp_path / "hands_keypoints" / "bottle_user1_session1.csv"
    before = load_dataset(tmp_path).x
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert np.array_equal(load_dataset(tmp_path).x, before)


def test_writer_and_loader_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    frames = {
        ("screwdriver", 1, 2): [hand(0.3, rng), None, hand(0.4, rng)],
        ("bottle", 3, 1): [hand(0.5, rng)],
    }
    write_dataset(tmp_path, frames)
    raw = (tmp_path / "hands_keypoints" / "screwdriver_user1_session2.csv").read_bytes()
    assert raw.count(b"\r\n") == 3
    ds = load_dataset(tmp_path)
    assert len(ds) == 3 and ds.skipped["no hand"] == 1
    assert np.allclose(ds.x[0], normalise(frames[("bottle", 3, 1)][0]), atol=1e-4)
    assert format_points(np.array([[0.46123, 0.5, -0.009]]), precision=3) == "[ 0.461  0.5   -0.009]"


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "cube_user1_session1.csv",
            "[0.1 0.2 0.3],[0.1 0.2]\r\n",
            ":1:1: expected 3 numbers in a point, found 2: [0.1 0.2]",
        ),
        ("cube_user1_session1.csv", "[0.1 0.2 0.3]\r\n", ":1:1: expected 0, 21 or 42 points, found 1"),
        ("cube_user1_session1.csv", "hello\r\n", ":1:1: expected points like [ 0.46  0.59 -0.01]"),
        # it was placed at 1:1 whatever the line
        ("cube_user1_session1.csv", "\r\n[0.1 \udcff", ":2:6: not UTF-8 text (byte 7)"),
        (
            "mug_user1_session1.csv",
            "\r\n",
            ":1:1: file name must be <object>_user<N>_session<M>.csv with object in bottle, cube, phone, screwdriver",
        ),
    ],
)
def test_malformed_files_give_file_and_line(tmp_path, name, text, message):
    d = tmp_path / "hands_keypoints"
    d.mkdir()
    (d / name).write_bytes(text.encode(errors="surrogateescape"))
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    assert str(info.value.problems[0]) == f"{d / name}{message}"


def test_missing_layout_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_dataset(tmp_path)
    assert str(info.value) == (
        f"{tmp_path}:1:1: no keypoint dataset here: expected hands_keypoints/*.csv (thesis layout) or "
        "<object>_<user>_<session>.json files (LARCC layout, also under preprocessed/ or raw/)"
    )
    with pytest.raises(ConfigError, match="no hands_keypoints/ folder"):
        load_dataset(tmp_path, layout="thesis")
