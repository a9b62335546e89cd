"""Real-camera sources: a video file through OpenCV, the RealSense without its SDK, and
``perception run`` pointed at them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cellbrain.errors import CellbrainError
from cellbrain.layout import load_layout
from cellbrain.vision.description import dump_cameras
from cellbrain.vision.sources import OpenCVSource, open_source


@pytest.fixture(scope="module")
def video(tmp_path_factory, flags):
    """A video of the simulated cell's top camera (MJPEG: lossy, as a real camera's would be)."""
    import cv2

    from cellbrain.sim.render import SceneRenderer
    from cellbrain.sim.world import SimWorld

    folder = tmp_path_factory.mktemp("video")
    world = SimWorld(load_layout(), flags)
    world.setup()
    try:
        frame = SceneRenderer(world).frame("top")
    finally:
        world.close()
    path = folder / "table.avi"
    out = cv2.VideoWriter(
        str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10, (frame.camera.width, frame.camera.height)
    )
    for _ in range(5):
        out.write(np.ascontiguousarray(frame.rgb[:, :, ::-1]))
    out.release()
    cams = folder / "cameras.yaml"
    cams.write_text(dump_cameras({"top": frame.camera}))
    return path, cams


def test_a_video_file_is_read_with_its_timestamps(video):
    path, _ = video
    source = OpenCVSource(str(path), load_layout().cameras["top"])
    times = []
    while (capture := source.read()) is not None:
        frame = capture["top"]
        assert frame.depth is None and frame.rgb.shape == (480, 640, 3)
        times.append(frame.t)
    source.close()
    assert times == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])


def test_perception_run_on_a_video_counts_the_stock(video, flags):
    path, cams = video
    cmd = [
        sys.executable,
        "-m",
        "cellbrain",
        "perception",
        "run",
        "--source",
        str(path),
        "--camera",
        str(cams),
    ]
    proc = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(lines) == 5
    last = lines[-1]
    assert last["stock"] == dict(flags.inventory) and last["uncertain"] == []
    assert last["user_side"] is None  # a colour-only camera cannot judge the side
    assert [h for line in lines for h in line["hovers"]] == []
    assert proc.stderr.strip() == "5 frames, 0 hovers: -"


def test_a_video_that_does_not_match_its_camera_is_refused(video):
    path, _ = video
    small = load_layout().cameras["front"]
    with pytest.raises(CellbrainError, match=r"frames are 640x480 but camera 'top' is described as 240x180"):
        OpenCVSource(str(path), small).read()


def test_the_realsense_without_its_sdk_is_one_line():
    pytest.importorskip("cellbrain")
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("pyrealsense2 is installed here")
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "run", "--source", "realsense"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr == (
        "cellbrain: error: --source realsense needs the RealSense SDK's Python package: "
        "pip install 'cellbrain[realsense]' (pyrealsense2)\n"
    )


def test_a_camera_that_is_not_there_is_one_line_on_stderr():
    # OpenCV's own two warnings (V4L2, FFMPEG) used to come before the error
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "run", "--source", "opencv:97", "--json"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr
        == "cellbrain: error: cannot open camera 97 with OpenCV: not found or not a format it reads\n"
    )


def test_a_video_file_that_is_not_one_is_one_line_on_stderr(tmp_path):
    # FFmpeg's own log ("[mov,mp4,m4a,3gp,3g2,mj2 @ 0x...] moov atom not found") came first
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(bytes(range(256)) * 4)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "run", "--source", str(broken), "--json"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr == (
        f"cellbrain: error: cannot open video {broken} with OpenCV: not found or not a format it reads\n"
    )


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("opencv:front", "--source opencv:N needs a camera number N, found 'opencv:front'"),
        (
            "nowhere.mp4",
            "--source 'nowhere.mp4': no such folder or video file; expected a folder of recorded "
            "frames, a video file, opencv:N or realsense",
        ),
    ],
)
def test_a_source_that_is_not_one_says_what_is_expected(spec, message):
    with pytest.raises(CellbrainError) as info:
        open_source(spec, load_layout().cameras["top"])
    assert str(info.value) == message


def test_a_live_camera_stamps_its_frames_with_the_cells_clock_and_a_video_with_its_own(video):
    path, _ = video
    cam = load_layout().cameras["top"]
    assert open_source("opencv:3", cam, clock=lambda: 42.0).clock() == 42.0
    source = open_source(str(path), cam, clock=lambda: 42.0)
    assert source.clock is None and source.read()["top"].t == 0.0
