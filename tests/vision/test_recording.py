"""Recorded frames: written as a source delivers them, read back bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cellbrain.errors import CellbrainError, ConfigError
from cellbrain.layout import load_layout
from cellbrain.vision.frames import DEPTH_UNIT, Frame, depth_metres, depth_units
from cellbrain.vision.recording import FrameWriter, RecordedFrames, RecordingSource


class Scripted:
    """A source of made-up frames (what a camera would deliver)."""

    def __init__(self, cameras, n):
        self.cameras, self.n, self.focused = cameras, n, []
        self.rng = np.random.default_rng(0)

    def focus(self, camera, windows, overview):
        self.focused.append((camera, overview))

    def read(self):
        if self.n == 0:
            return None
        self.n -= 1
        out = {}
        for name, cam in self.cameras.items():
            rgb = self.rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
            depth = depth_metres(depth_units(self.rng.uniform(cam.near, cam.far, (cam.height, cam.width))))
            robot = self.rng.random((cam.height, cam.width)) < 0.1 if name == "top" else None
            out[name] = Frame(rgb, depth, cam, 0.1 * (3 - self.n), robot)
        return out


def test_depth_units_keep_a_tenth_of_a_millimetre_and_mark_the_unknown():
    d = np.array([0.0, 0.00004, 1.23456, np.nan, np.inf, 7.0])
    units = depth_units(d)
    assert units.tolist() == [0, 0, 12346, 0, 0, 65535]
    assert depth_metres(units)[2] == pytest.approx(1.2346, abs=DEPTH_UNIT / 2)
    q = depth_metres(depth_units(np.array([2.71828])))
    assert np.array_equal(depth_metres(depth_units(q)), q)  # quantised once, stable after


def test_frames_written_while_read_come_back_identical(tmp_path):
    cameras = dict(load_layout().cameras)
    source = Scripted(cameras, 3)
    writer = FrameWriter(tmp_path / "rec", cameras)
    recording = RecordingSource(source, writer)
    recording.focus("top", [(0, 0, 10, 10)], 4)
    live = [recording.read() for _ in range(3)]
    assert recording.read() is None and source.focused == [("top", 4)]
    writer.close()
    replay = RecordedFrames(tmp_path / "rec")
    assert replay.cameras == cameras
    for captured in live:
        back = replay.read()
        assert back.keys() == captured.keys()
        for name, frame in captured.items():
            assert np.array_equal(back[name].rgb, frame.rgb)
            assert np.array_equal(back[name].depth, frame.depth)
            if frame.robot is None:
                assert back[name].robot is None
            else:
                assert np.array_equal(back[name].robot, frame.robot)  # the robot's own pixels too
            assert back[name].t == frame.t and back[name].camera == frame.camera
    assert replay.read() is None


def test_a_folder_that_is_not_a_recording_says_how_to_make_one(tmp_path):
    with pytest.raises(CellbrainError) as info:
        RecordedFrames(tmp_path).read()
    assert str(info.value) == (
        f"{tmp_path}: not a folder of recorded frames (no cameras.yaml); record one with "
        "`cellbrain simulate --perception camera --record DIR --frames`"
    )


def test_a_broken_index_line_is_reported_at_its_place(tmp_path):
    cameras = dict(load_layout().cameras)
    writer = FrameWriter(tmp_path, cameras)
    writer.write(Scripted(cameras, 1).read())
    writer.close()
    with (tmp_path / "frames.jsonl").open("a") as f:
        f.write('{"seq": 2, "t": {"side": 0.2}}\n')
    replay = RecordedFrames(tmp_path)
    replay.read()
    with pytest.raises(ConfigError) as info:
        replay.read()
    assert str(info.value) == f"{tmp_path / 'frames.jsonl'}:2:1: camera 'side' is not in cameras.yaml"


def test_an_index_that_is_not_utf8_is_refused_at_its_place(tmp_path):
    """Regression: a UnicodeDecodeError traceback (`perception run --source DIR`)."""
    cameras = dict(load_layout().cameras)
    writer = FrameWriter(tmp_path, cameras)
    writer.write(Scripted(cameras, 1).read())
    writer.close()
    index = tmp_path / "frames.jsonl"
    with index.open("ab") as f:
        f.write(b'{"seq": \xff}\n')
    size = len(index.read_bytes())
    with pytest.raises(ConfigError) as info:
        RecordedFrames(tmp_path).read()
    assert str(info.value) == f"{index}:2:9: not UTF-8 text (byte {size - 3})"


def test_a_frame_of_the_wrong_size_is_refused(tmp_path):
    import cv2

    cameras = dict(load_layout().cameras)
    writer = FrameWriter(tmp_path, cameras)
    writer.write(Scripted(cameras, 1).read())
    writer.close()
    cv2.imwrite(str(tmp_path / "top" / "000001.png"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(CellbrainError, match=r"000001.png: expected a 640x480 image, found 10x10"):
        RecordedFrames(tmp_path).read()
    assert json.loads((tmp_path / "frames.jsonl").read_text())["seq"] == 1


@pytest.mark.parametrize(("damage", "found"), [("corrupt", "nothing readable"), ("delete", "no such file")])
def test_a_corrupt_or_missing_frame_is_one_line_and_nothing_else_on_stderr(tmp_path, damage, found):
    # OpenCV's decoder wrote libpng's complaint (or its own warning) to stderr beside the error
    import subprocess
    import sys

    cameras = dict(load_layout().cameras)
    writer = FrameWriter(tmp_path, cameras)
    writer.write(Scripted(cameras, 1).read())
    writer.close()
    png = tmp_path / "top" / "000001.png"
    if damage == "corrupt":  # two bytes of the image data flipped
        data = bytearray(png.read_bytes())
        data[2000] ^= 0xFF
        data[3000] ^= 0x55
        png.write_bytes(bytes(data))
    else:
        png.unlink()
    done = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "run", "--source", str(tmp_path), "--json"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"cellbrain: error: {png}: expected a 640x480 image, found {found}"]


def test_the_robots_own_pixels_follow_crops_and_scaling_and_are_no_colour():
    from cellbrain.vision.perception import without_robot

    cam = load_layout().cameras["top"]
    robot = np.zeros((cam.height, cam.width), bool)
    robot[100:110, 200:220] = True
    frame = Frame(np.zeros((cam.height, cam.width, 3), np.uint8), None, cam, 0.0, robot)
    assert frame.crop((200, 100, 210, 105)).robot.all()
    small = frame.scaled(4).robot
    assert small[25:28, 50:55].all() and small.sum() == 3 * 5  # rows 100-109 touch blocks 25-27
    labels = np.full((cam.height, cam.width), 3, np.int16)
    out = without_robot(labels, robot)
    assert (out[100:110, 200:220] == -1).all()
    assert out[99, 205] == -1 and out[98, 205] == 3  # a one-pixel rim of mixed colours goes too
    assert without_robot(labels, None) is labels
