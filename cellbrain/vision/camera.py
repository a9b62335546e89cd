"""A calibrated pinhole camera: intrinsics, lens distortion and its pose in the cell frame.

The conventions are OpenCV's, so that a camera calibrated with ``cv2.calibrateCamera`` (or read
from a RealSense) is described as it comes: pixel (u, v) has its centre at integer coordinates,
the optical frame has x to the right, y down and z forward, ``distortion`` holds OpenCV's
(k1, k2, p1, p2[, k3]) and ``rotation``/``position`` map optical-frame coordinates into the cell
frame. Depth images are metric: metres along the optical axis (z), 0 or NaN where unknown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class PinholeCamera:
    """What a camera sees and from where (pixels, metres)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    rotation: Matrix3  # optical frame -> cell frame
    position: tuple[float, float, float]  # the optical centre in the cell frame
    distortion: tuple[float, ...] = ()
    near: float = 0.1  # depth range the camera measures (m)
    far: float = 6.0

    @classmethod
    def look_at(
        cls,
        eye: Sequence[float],
        target: Sequence[float],
        up: Sequence[float],
        fov: float,
        size: tuple[int, int],
        near: float = 0.1,
        far: float = 6.0,
    ) -> PinholeCamera:
        """An ideal camera at ``eye`` looking at ``target`` with a vertical field of view ``fov``
        (degrees) and square pixels: the simulator's cameras."""
        e, t, u = (np.asarray(a, dtype=float) for a in (eye, target, up))
        forward = (t - e) / np.linalg.norm(t - e)
        right = np.cross(forward, u)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rot = np.c_[right, down, forward]
        w, h = int(size[0]), int(size[1])
        f = h / 2 / math.tan(math.radians(fov) / 2)
        return cls(
            w,
            h,
            f,
            f,
            (w - 1) / 2,
            (h - 1) / 2,
            _matrix(rot),
            (float(e[0]), float(e[1]), float(e[2])),
            (),
            near,
            far,
        )

    # -- derived cameras ----------------------------------------------------------------

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> PinholeCamera:
        """The camera seeing only pixels [u0, u1) x [v0, v1) of this one's image."""
        if not (0 <= u0 < u1 <= self.width and 0 <= v0 < v1 <= self.height):
            raise ValueError(f"crop {(u0, v0, u1, v1)} is not inside the {self.width}x{self.height} image")
        return replace(self, width=u1 - u0, height=v1 - v0, cx=self.cx - u0, cy=self.cy - v0)

    def scaled(self, factor: int) -> PinholeCamera:
        """The camera whose pixel is ``factor`` x ``factor`` of this one's (a downsampled image)."""
        k = float(factor)
        return replace(
            self,
            width=self.width // factor,
            height=self.height // factor,
            fx=self.fx / k,
            fy=self.fy / k,
            cx=(self.cx + 0.5) / k - 0.5,
            cy=(self.cy + 0.5) / k - 0.5,
        )

    # -- geometry -----------------------------------------------------------------------

    @property
    def eye(self) -> Array:
        """The optical centre in the cell frame (3,)."""
        return np.asarray(self.position, dtype=float)

    @cached_property
    def matrix(self) -> Array:
        """The 3x3 intrinsic matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @cached_property
    def _rot(self) -> Array:
        return np.asarray(self.rotation, dtype=float)

    @cached_property
    def rays(self) -> Array:
        """Cell-frame offset from the optical centre of each pixel's point at depth 1 (H, W, 3)."""
        v, u = np.mgrid[0 : self.height, 0 : self.width]
        xy = self.normalised(u.ravel().astype(float), v.ravel().astype(float))
        optical = np.c_[xy, np.ones(len(xy))]
        out: Array = np.asarray(optical @ self._rot.T, dtype=float).reshape(self.height, self.width, 3)
        return out

    def normalised(self, u: NDArray[Any], v: NDArray[Any]) -> Array:
        """Undistorted normalised image coordinates (x/z, y/z) of pixels (N, 2)."""
        if not any(self.distortion):
            flat: Array = np.c_[
                (np.asarray(u, dtype=float) - self.cx) / self.fx,
                (np.asarray(v, dtype=float) - self.cy) / self.fy,
            ]
            return flat
        import cv2

        pts = np.c_[u, v].astype(np.float64).reshape(-1, 1, 2)
        # iterated to convergence: OpenCV's default 5 steps leave pixels off by ~0.1 px near the
        # corners of a strongly distorted lens
        stop = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
        und = cv2.undistortPoints(
            pts, self.matrix, np.asarray(self.distortion, dtype=float), None, None, None, stop
        )
        return np.asarray(und, dtype=float).reshape(-1, 2)

    def project(self, points: NDArray[Any]) -> Array:
        """Pixel coordinates (u, v) of cell-frame points (N, 3), lens distortion applied."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        optical = (pts - self.eye) @ self._rot  # cell -> optical frame
        if any(self.distortion):
            import cv2

            image, _ = cv2.projectPoints(
                optical.reshape(-1, 1, 3),
                np.zeros(3),
                np.zeros(3),
                self.matrix,
                np.asarray(self.distortion, dtype=float),
            )
            return np.asarray(image, dtype=float).reshape(-1, 2)
        z = optical[:, 2]
        uv: Array = np.c_[self.fx * optical[:, 0] / z + self.cx, self.fy * optical[:, 1] / z + self.cy]
        return uv

    def unproject(self, u: NDArray[Any], v: NDArray[Any], z: NDArray[Any]) -> Array:
        """Cell-frame points (N, 3) of pixels (u, v) at depths z (metres along the optical axis)."""
        xy = self.normalised(np.atleast_1d(u).astype(float), np.atleast_1d(v).astype(float))
        optical = np.c_[xy, np.ones(len(xy))] * np.atleast_1d(z)[:, None]
        out: Array = np.asarray(optical @ self._rot.T + self.eye, dtype=float)
        return out

    def on_plane(self, u: float, v: float, height: float) -> tuple[float, float, float]:
        """The cell point seen at pixel (u, v) on the horizontal plane z = ``height``."""
        ray = self.unproject(np.array([u]), np.array([v]), np.array([1.0]))[0] - self.eye
        t = (height - self.eye[2]) / ray[2]
        p = self.eye + t * ray
        return float(p[0]), float(p[1]), float(height)

    def points(self, depth: NDArray[Any]) -> Array:
        """Cell point (H, W, 3) of every pixel of a metric depth image."""
        out: Array = self.eye + np.asarray(depth, dtype=float)[..., None] * self.rays
        return out

    def heights(self, depth: NDArray[Any]) -> Array:
        """Height above z = 0 (the table) of every pixel of a metric depth image (H, W)."""
        out: Array = self.eye[2] + np.asarray(depth, dtype=float) * self.rays[..., 2]
        return out

    def pixels_per_metre(self, distance: float) -> float:
        """Pixels across one metre seen face-on at ``distance`` metres."""
        return self.fy / distance

    # -- description --------------------------------------------------------------------

    def describe(self) -> dict[str, Any]:
        """The camera as a YAML/JSON mapping (what ``from_description`` reads back)."""
        return {
            "size": [self.width, self.height],
            "intrinsics": [self.fx, self.fy, self.cx, self.cy],
            "distortion": list(self.distortion),
            "position": list(self.position),
            "rotation": [list(r) for r in self.rotation],
            "near": self.near,
            "far": self.far,
        }

    @classmethod
    def from_description(cls, d: dict[str, Any]) -> PinholeCamera:
        """A camera from ``describe``'s mapping (values already checked by the caller)."""
        fx, fy, cx, cy = (float(x) for x in d["intrinsics"])
        rot = np.asarray(d["rotation"], dtype=float)
        return cls(
            int(d["size"][0]),
            int(d["size"][1]),
            fx,
            fy,
            cx,
            cy,
            _matrix(rot),
            (float(d["position"][0]), float(d["position"][1]), float(d["position"][2])),
            tuple(float(x) for x in d.get("distortion") or ()),
            float(d.get("near", 0.1)),
            float(d.get("far", 6.0)),
        )


def _matrix(rot: Array) -> Matrix3:
    r = [tuple(float(x) for x in row) for row in rot]
    return (r[0], r[1], r[2])  # type: ignore[return-value]


def is_rotation(rot: Array, tol: float = 1e-3) -> bool:
    """Whether a 3x3 matrix is a proper rotation (orthonormal, determinant +1)."""
    m = np.asarray(rot, dtype=float)
    return m.shape == (3, 3) and bool(np.allclose(m @ m.T, np.eye(3), atol=tol)) and np.linalg.det(m) > 0
