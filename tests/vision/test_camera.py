"""The pinhole camera: OpenCV's conventions, crops, downsampling, distortion, descriptions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.vision.camera import PinholeCamera

CAM = PinholeCamera.look_at((0.4, 0.2, 3.0), (0.4, 0.2, 0.0), (-1, 0, 0), 40, (320, 240), 1.0, 4.0)


def test_a_look_at_camera_has_the_focal_length_of_its_field_of_view():
    assert CAM.fy == pytest.approx(120 / math.tan(math.radians(20)))
    assert (CAM.fx, CAM.cx, CAM.cy) == (CAM.fy, 159.5, 119.5)
    assert CAM.project(np.array([[0.4, 0.2, 0.0]]))[0] == pytest.approx([159.5, 119.5])
    # looking down with 'up' = -x: +y in the cell is to the right of the image, -x is up
    right, up = CAM.project(np.array([[0.4, 0.3, 0.0], [0.3, 0.2, 0.0]]))
    assert right[0] > 159.5 and up[1] < 119.5


def test_project_unproject_round_trip():
    pts = np.array([[0.1, 0.3, 0.0], [0.9, -0.4, 0.05], [0.4, 0.2, 0.5]])
    uv = CAM.project(pts)
    z = 3.0 - pts[:, 2]  # looking straight down: depth is the height below the camera
    assert np.allclose(CAM.unproject(uv[:, 0], uv[:, 1], z), pts, atol=1e-9)


def test_points_and_heights_of_a_flat_depth_image():
    depth = np.full((CAM.height, CAM.width), 3.0)  # the table, 3 m below
    assert np.allclose(CAM.heights(depth), 0.0, atol=1e-9)
    pts = CAM.points(depth)
    assert np.allclose(pts[119, 159], CAM.unproject(np.array([159]), np.array([119]), np.array([3.0]))[0])


def test_a_crop_sees_the_same_pixels_and_points_as_the_full_camera():
    crop = CAM.crop(40, 30, 140, 110)
    assert (crop.width, crop.height) == (100, 80)
    pts = np.array([[0.3, 0.25, 0.0], [0.5, 0.1, 0.05]])
    assert np.allclose(crop.project(pts), CAM.project(pts) - [40, 30], atol=1e-9)
    assert np.allclose(crop.rays, CAM.rays[30:110, 40:140], atol=1e-12)
    with pytest.raises(ValueError, match=r"crop \(300, 0, 400, 10\) is not inside the 320x240 image"):
        CAM.crop(300, 0, 400, 10)


def test_a_scaled_camera_sees_the_centre_of_each_block_of_pixels():
    small = CAM.scaled(4)
    assert (small.width, small.height) == (80, 60)
    # pixel (0, 0) of the 1/4 image covers pixels 0..3 of the full one: its centre is at 1.5
    p = CAM.unproject(np.array([1.5]), np.array([1.5]), np.array([3.0]))
    assert small.project(p)[0] == pytest.approx([0.0, 0.0], abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    k1=st.floats(-0.3, 0.3),
    k2=st.floats(-0.1, 0.1),
    u=st.floats(20, 300),
    v=st.floats(20, 220),
)
def test_distortion_round_trips_through_project_and_unproject(k1, k2, u, v):
    cam = PinholeCamera(
        320, 240, 300.0, 300.0, 160.0, 120.0, CAM.rotation, CAM.position, (k1, k2, 0.0, 0.0, 0.0)
    )
    p = cam.unproject(np.array([u]), np.array([v]), np.array([2.5]))
    assert cam.project(p)[0] == pytest.approx([u, v], abs=0.05)


def test_distortion_moves_pixels_away_from_the_ideal_projection():
    barrel = PinholeCamera(
        320, 240, 300.0, 300.0, 160.0, 120.0, CAM.rotation, CAM.position, (-0.2, 0, 0, 0, 0)
    )
    ideal = PinholeCamera(320, 240, 300.0, 300.0, 160.0, 120.0, CAM.rotation, CAM.position)
    corner = ideal.unproject(np.array([10.0]), np.array([10.0]), np.array([3.0]))
    du, dv = barrel.project(corner)[0] - [160, 120]
    assert abs(du) < 150 and abs(dv) < 110  # barrel distortion pulls the corner inwards


def test_a_description_reads_back_as_the_same_camera():
    cam = PinholeCamera(
        640, 480, 610.5, 611.25, 318.2, 241.7, CAM.rotation, (0.1, -0.2, 1.5), (0.1, -0.05, 0.001, 0.0, 0.01)
    )
    back = PinholeCamera.from_description(cam.describe())
    assert back == cam
