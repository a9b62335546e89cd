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
    """Matrices of a ``CameraSpec`` (column-major as OpenGL/pybullet give them) and the maths on them."""

    spec: CameraSpec
    view: Array = field(init=False)
    proj: Array = field(init=False)

    def __post_init__(self) -> None:
        self.view = _look_at(self.spec.eye, self.spec.target, self.spec.up)
        self.proj = _perspective(
            self.spec.fov, self.spec.width / self.spec.height, self.spec.near, self.spec.far
        )
        h, w = self.spec.height, self.spec.width
        v, u = np.mgrid[0:h, 0:w]
        # world offset from the eye of every pixel's point at optical-axis distance 1
        self.rays = (
            self.unproject(u.ravel(), v.ravel(), np.ones(h * w)) - np.asarray(self.spec.eye)
        ).reshape(h, w, 3)

    @property
    def fx(self) -> float:
        """Focal length in pixels (fx = fy for square pixels)."""
        return float(self.proj[1, 1] * self.spec.height / 2)

    def gl_matrices(self) -> tuple[list[float], list[float]]:
        """(view, projection) flattened column-major, as ``getCameraImage`` takes them."""
        return self.view.T.reshape(-1).tolist(), self.proj.T.reshape(-1).tolist()

    def project(self, points: Array) -> Array:
        """Pixel coordinates (u, v) of world points (N, 3)."""
        pts = np.atleast_2d(points)
        h = np.c_[pts, np.ones(len(pts))] @ (self.proj @ self.view).T
        ndc = h[:, :3] / h[:, 3:4]
        u = (ndc[:, 0] + 1) / 2 * self.spec.width
        v = (1 - ndc[:, 1]) / 2 * self.spec.height
        out: Array = np.c_[u, v]
        return out

    def depth_to_metres(self, depth: Array) -> Array:
        """Distance along the optical axis from the depth buffer (0..1)."""
        n, f = self.spec.near, self.spec.far
        out: Array = f * n / (f - (f - n) * depth)
        return out

    def unproject(self, u: Array, v: Array, z: Array) -> Array:
        """World points (N, 3) of pixels (u, v) at optical-axis distances z (metres)."""
        x_ndc = 2 * (np.asarray(u) + 0.5) / self.spec.width - 1
        y_ndc = 1 - 2 * (np.asarray(v) + 0.5) / self.spec.height
        z = np.asarray(z)
        eye = np.c_[x_ndc * z / self.proj[0, 0], y_ndc * z / self.proj[1, 1], -z, np.ones_like(z)]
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
        w, h = self.spec.width, self.spec.height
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
