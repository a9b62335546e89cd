"""A pinhole camera given by OpenGL view/projection matrices: world <-> pixel, depth -> metres."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CameraSpec:
    """Where a camera is and what it sees (metres, degrees, pixels)."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float
    width: int
    height: int
    near: float = 0.1
    far: float = 6.0


@dataclass
class Camera:
    """Matrices of a ``CameraSpec`` (column-major as OpenGL/pybullet give them) and the maths on them.

    ``window`` (u0, v0, u1, v1) makes this camera a crop of the spec's image: it renders only
    those pixels (an off-axis frustum), at the same pixel size, and its pixel (0, 0) is the
    full image's (u0, v0).
    """

    spec: CameraSpec
    window: tuple[int, int, int, int] | None = None
    view: Array = field(init=False)
    proj: Array = field(init=False)

    def __post_init__(self) -> None:
        full_w, full_h = self.spec.width, self.spec.height
        self.view = _look_at(self.spec.eye, self.spec.target, self.spec.up)
        self.proj = _perspective(self.spec.fov, full_w / full_h, self.spec.near, self.spec.far)
        if self.window is not None:
            u0, v0, u1, v1 = self.window
            if not (0 <= u0 < u1 <= full_w and 0 <= v0 < v1 <= full_h):
                raise ValueError(f"crop {self.window} is not inside the {full_w}x{full_h} image")
            # clip' = a * clip + b * w per axis maps the crop's pixels onto NDC [-1, 1]
            ax, ay = full_w / (u1 - u0), full_h / (v1 - v0)
            bx = ax - 2 * u0 / (u1 - u0) - 1
            by = 1 - ay + 2 * v0 / (v1 - v0)
            p = self.proj.copy()
            p[0] = ax * self.proj[0] + bx * self.proj[3]
            p[1] = ay * self.proj[1] + by * self.proj[3]
            self.proj = p
        h, w = self.height, self.width
        v, u = np.mgrid[0:h, 0:w]
        # world offset from the eye of every pixel's point at optical-axis distance 1
        self.rays = (
            self.unproject(u.ravel(), v.ravel(), np.ones(h * w)) - np.asarray(self.spec.eye)
        ).reshape(h, w, 3)

    @property
    def width(self) -> int:
        return self.spec.width if self.window is None else self.window[2] - self.window[0]

    @property
    def height(self) -> int:
        return self.spec.height if self.window is None else self.window[3] - self.window[1]

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> Camera:
        """The camera seeing only pixels [u0, u1) x [v0, v1) of this (uncropped) camera's image."""
        if self.window is not None:
            raise ValueError("crop the full camera, not a crop")
        return Camera(self.spec, (u0, v0, u1, v1))

    @property
    def fx(self) -> float:
        """Focal length in pixels (fx = fy for square pixels)."""
        return float(self.proj[1, 1] * self.height / 2)

    def gl_matrices(self) -> tuple[list[float], list[float]]:
        """(view, projection) flattened column-major, as ``getCameraImage`` takes them."""
        return self.view.T.reshape(-1).tolist(), self.proj.T.reshape(-1).tolist()

    def project(self, points: Array) -> Array:
        """Pixel coordinates (u, v) of world points (N, 3)."""
        pts = np.atleast_2d(points)
        h = np.c_[pts, np.ones(len(pts))] @ (self.proj @ self.view).T
        ndc = h[:, :3] / h[:, 3:4]
        u = (ndc[:, 0] + 1) / 2 * self.width
        v = (1 - ndc[:, 1]) / 2 * self.height
        out: Array = np.c_[u, v]
        return out

    def depth_to_metres(self, depth: Array) -> Array:
        """Distance along the optical axis from the depth buffer (0..1)."""
        n, f = self.spec.near, self.spec.far
        out: Array = f * n / (f - (f - n) * depth)
        return out

    def unproject(self, u: Array, v: Array, z: Array) -> Array:
        """World points (N, 3) of pixels (u, v) at optical-axis distances z (metres)."""
        x_ndc = 2 * (np.asarray(u) + 0.5) / self.width - 1
        y_ndc = 1 - 2 * (np.asarray(v) + 0.5) / self.height
        z = np.asarray(z)
        p = self.proj  # x_ndc = (p00 x + p02 z_eye) / -z_eye, with p02 != 0 for a crop
        x = (x_ndc + p[0, 2]) * z / p[0, 0]
        y = (y_ndc + p[1, 2]) * z / p[1, 1]
        eye = np.c_[x, y, -z, np.ones_like(z)]
        world: Array = eye @ np.linalg.inv(self.view).T
        return world[:, :3]

    def points(self, depth: Array) -> Array:
        """World point (H, W, 3) of every pixel of a depth image."""
        z = self.depth_to_metres(depth)
        out: Array = np.asarray(self.spec.eye) + z[..., None] * self.rays
        return out

    def heights(self, depth: Array) -> Array:
        """Height above z = 0 of every pixel (H, W) of a depth image."""
        out: Array = self.spec.eye[2] + self.depth_to_metres(depth) * self.rays[..., 2]
        return out

    def pixels_per_metre(self, distance: float) -> float:
        return self.fx / distance

    def render(self, p: Any, client: int, **light: Any) -> tuple[NDArray[np.uint8], Array]:
        """RGB (H, W, 3) and depth buffer (H, W) from pybullet's TinyRenderer."""
        view, proj = self.gl_matrices()
        w, h = self.width, self.height
        _, _, rgba, depth, _ = p.getCameraImage(
            w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client, **light
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(depth, dtype=np.float64).reshape(h, w)


def _look_at(eye: tuple[float, ...], target: tuple[float, ...], up: tuple[float, ...]) -> Array:
    e, t, u = (np.asarray(a, dtype=float) for a in (eye, target, up))
    f = t - e
    f /= np.linalg.norm(f)
    s = np.cross(f, u)
    s /= np.linalg.norm(s)
    u2 = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u2, -f
    m[:3, 3] = -m[:3, :3] @ e
    return m


def _perspective(fov: float, aspect: float, near: float, far: float) -> Array:
    f = 1 / math.tan(math.radians(fov) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1
    return m
