"""Cameras and colour calibrations as YAML: both camera forms, camera files, errors with places."""

from __future__ import annotations

import numpy as np
import pytest

from cellbrain.assets import asset
from cellbrain.errors import ConfigError
from cellbrain.layout import load_layout
from cellbrain.vision.camera import PinholeCamera
from cellbrain.vision.description import dump_cameras, load_cameras

PINHOLE = """cameras:
  top:
    size: [640, 480]
    intrinsics: [610.0, 612.0, 321.5, 238.25]
    distortion: [0.08, -0.12, 0.001, 0.0, 0.03]
    position: [0.45, 0.22, 4.0]
    rotation: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
"""


def test_a_camera_file_with_a_calibrated_camera(tmp_path):
    path = tmp_path / "cameras.yaml"
    path.write_text(PINHOLE)
    cam = load_cameras(path)["top"]
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (610.0, 612.0, 321.5, 238.25)
    assert cam.distortion == (0.08, -0.12, 0.001, 0.0, 0.03)
    # the optical axis looks straight down onto the table
    assert cam.project(np.array([[0.45, 0.22, 0.0]]))[0] == pytest.approx([321.5, 238.25])


def test_dump_and_load_give_back_the_same_cameras(tmp_path):
    layout = load_layout()
    path = tmp_path / "cameras.yaml"
    path.write_text(dump_cameras(dict(layout.cameras)))
    assert load_cameras(path) == dict(layout.cameras)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("rotation: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]", None),
        (
            "rotation: [[1, 1, 0], [1, 0, 0], [0, 0, -1]]",
            "7:15: camera 'top': 'rotation' is not a rotation matrix",
        ),
        (
            "rotation: [[0, 1, 0], [1, 0, 0], [0, 0, 1]]",
            "7:15: camera 'top': 'rotation' is not a rotation matrix",
        ),
        ("rotation: [0, 1, 0]", "7:15: expected 'rotation' as 3 rows of 3 numbers, found a list"),
    ],
)
def test_a_rotation_must_be_a_rotation(tmp_path, change, message):
    path = tmp_path / "cameras.yaml"
    path.write_text(PINHOLE.replace("rotation: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]", change))
    if message is None:
        assert "top" in load_cameras(path)
        return
    with pytest.raises(ConfigError) as info:
        load_cameras(path)
    assert str(info.value.problems[0]).startswith(f"{path}:{message}")


def test_every_problem_of_a_camera_file_at_once(tmp_path):
    path = tmp_path / "cameras.yaml"
    path.write_text(
        PINHOLE.replace("intrinsics: [610.0, 612.0, 321.5, 238.25]", "intrinsics: [610.0, 612.0]").replace(
            "distortion: [0.08, -0.12, 0.001, 0.0, 0.03]", "distortion: [0.1, 0.2]"
        )
    )
    with pytest.raises(ConfigError) as info:
        load_cameras(path)
    assert [str(p) for p in info.value.problems] == [
        f"{path}:4:17: expected 'intrinsics' [fx, fy, cx, cy] as a list of 4 finite numbers, found a list of 2 items",
        f"{path}:5:17: expected 'distortion' as 4, 5 or 8 numbers (OpenCV's k1, k2, p1, p2, k3...), found 2",
    ]


def test_a_layout_may_describe_its_top_camera_as_calibrated(tmp_path):
    text = asset("sim", "cell.yaml").read_text()
    start = text.index("  top: {eye:")
    end = text.index("\n", start)
    calibrated = (
        "  top: {size: [640, 480], intrinsics: [697.0, 697.0, 319.5, 239.5], position: [0.45, 0.22, 4.0], "
        "rotation: [[0, 1, 0], [1, 0, 0], [0, 0, -1]], near: 2.5, far: 4.5}"
    )
    path = tmp_path / "cell.yaml"
    path.write_text(text[:start] + calibrated + text[end:])
    mine, packaged = load_layout(path).cameras["top"], load_layout().cameras["top"]
    assert isinstance(mine, PinholeCamera)
    pts = np.array([[0.3, 0.1, 0.0], [0.9, 0.5, 0.05]])
    assert np.allclose(mine.project(pts), packaged.project(pts), atol=0.01)


def test_the_lab_section_is_checked(tmp_path):
    text = asset("sim", "cell.yaml").read_text()
    start = text.index("    red: {centre:")
    end = text.index("\n", start)
    bad = "    red: {centre: [140, 0, 0], covariance: [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}"
    path = tmp_path / "cell.yaml"
    path.write_text(text[:start] + bad + text[end:])
    with pytest.raises(ConfigError) as info:
        load_layout(path)
    line = text[:start].count("\n") + 1
    assert str(info.value.problems[0]) == f"{path}:{line}:10: colour 'red': L must be 0-100, found 140"


def test_a_method_without_its_colours_is_an_error(tmp_path):
    text = asset("sim", "cell.yaml").read_text()
    start = text.index("  hsv:\n")
    path = tmp_path / "cell.yaml"
    path.write_text(text[:start].replace("  method: lab", "  method: hsv") + "\n")
    with pytest.raises(ConfigError) as info:
        load_layout(path)
    assert str(info.value.problems[0]).endswith(
        "'method: hsv' needs a 'hsv' section; run `cellbrain perception calibrate --method hsv`"
    )
