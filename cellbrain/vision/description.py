"""Cameras and colour calibrations as YAML: a layout's ``cameras`` and ``perception`` sections,
and the camera file of a folder of recorded frames (or of a real camera, ``--camera FILE``).

A camera is written either as the simulator places it (``eye``, ``target``, ``up``, ``fov``,
``size``, ``near``, ``far``) or as a calibrated pinhole camera (``size``, ``intrinsics: [fx, fy,
cx, cy]``, optional ``distortion: [k1, k2, p1, p2, k3]``, ``position`` and ``rotation``: the 3x3
matrix from the optical frame, OpenCV's x right / y down / z forward, to the cell frame, and
optional ``near``/``far``: the depth range in metres).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _yaml
from .._validate import Problems, number, numbers
from .camera import PinholeCamera, is_rotation
from .colors import HsvRange
from .lab import LabColour

LOOK_AT_KEYS = ("eye", "target", "up", "fov", "size", "near", "far")
PINHOLE_KEYS = ("size", "intrinsics", "distortion", "position", "rotation", "near", "far")
PERCEPTION_KEYS = ("table", "method", "lab", "hsv")
METHODS = ("lab", "hsv")


@dataclass(frozen=True)
class ColourCalibration:
    """A layout's ``perception`` section: which colour model, its colours, the table's look."""

    method: str = "lab"
    lab: dict[str, LabColour] = field(default_factory=dict)
    hsv: dict[str, HsvRange] = field(default_factory=dict)
    table: tuple[float, float, float] | None = None  # the table's RGB at calibration (0-255)

    @property
    def colours(self) -> tuple[str, ...]:
        """The names of the colours the chosen method has."""
        return tuple(self.lab if self.method == "lab" else self.hsv)


def parse_cameras(node: _yaml.Node | None, problems: Problems) -> dict[str, PinholeCamera]:
    """The ``cameras`` mapping (name -> camera), each problem added to ``problems``."""
    out: dict[str, PinholeCamera] = {}
    if node is None:
        return out
    if not isinstance(node.value, dict):
        problems.add(node, f"expected 'cameras' as a mapping name -> camera, found {node.type_name()}")
        return out
    for name, cam in node.value.items():
        parsed = parse_camera(cam, name, problems)
        if parsed is not None:
            out[name] = parsed
    return out


def parse_camera(cam: _yaml.Node, name: str, problems: Problems) -> PinholeCamera | None:
    """One camera in either form (look-at or calibrated pinhole); ``None`` when it has problems."""
    if not isinstance(cam.value, dict):
        problems.add(cam, f"expected camera {name!r} as a mapping, found {cam.type_name()}")
        return None
    v = cam.value
    pinhole = "intrinsics" in v
    keys = PINHOLE_KEYS if pinhole else LOOK_AT_KEYS
    required = ("size", "intrinsics", "position", "rotation") if pinhole else LOOK_AT_KEYS
    problems.check_keys(cam, keys, f"camera {name!r}", required=required)
    size = numbers(v.get("size"), 2, problems, "'size'")
    near = number(v.get("near"), problems, "'near'") if "near" in v else 0.1
    far = number(v.get("far"), problems, "'far'") if "far" in v else 6.0
    if near is not None and far is not None and near >= far:
        problems.add(v["far"], f"camera {name!r}: 'far' must be beyond 'near'")
        return None
    if size is not None and (min(size) < 1 or any(s != int(s) for s in size)):
        problems.add(
            v["size"], f"camera {name!r}: 'size' must be two whole numbers of pixels, found {list(size)}"
        )
        return None
    if pinhole:
        return _pinhole(v, name, size, near, far, problems)
    eye = numbers(v.get("eye"), 3, problems, "'eye'")
    target = numbers(v.get("target"), 3, problems, "'target'")
    up = numbers(v.get("up"), 3, problems, "'up'")
    fov = number(v.get("fov"), problems, "'fov'")
    if None in (eye, target, up, size, fov, near, far):
        return None
    assert eye and target and up and size and fov and near and far
    if fov >= 180:
        problems.add(v["fov"], f"camera {name!r}: 'fov' must be below 180 degrees, found {fov:g}")
        return None
    if np.linalg.norm(np.cross(np.subtract(target, eye), up)) < 1e-9:
        problems.add(v["up"], f"camera {name!r}: 'up' must not point along the line from 'eye' to 'target'")
        return None
    return PinholeCamera.look_at(eye, target, up, fov, (int(size[0]), int(size[1])), near, far)


def _pinhole(
    v: dict[str, _yaml.Node],
    name: str,
    size: tuple[float, ...] | None,
    near: float | None,
    far: float | None,
    problems: Problems,
) -> PinholeCamera | None:
    k = numbers(v.get("intrinsics"), 4, problems, "'intrinsics' [fx, fy, cx, cy]")
    position = numbers(v.get("position"), 3, problems, "'position'")
    distortion: tuple[float, ...] = ()
    if "distortion" in v:
        dist = v["distortion"]
        n = len(dist.value) if isinstance(dist.value, list) else 0
        if n not in (4, 5, 8):
            problems.add(
                dist,
                f"expected 'distortion' as 4, 5 or 8 numbers (OpenCV's k1, k2, p1, p2, k3...), found {n}",
            )
        else:
            distortion = numbers(dist, n, problems, "'distortion'") or ()
    rot = v.get("rotation")
    rows = rot.value if rot is not None and isinstance(rot.value, list) and len(rot.value) == 3 else None
    if rows is not None and not all(isinstance(r.value, list) for r in rows):
        rows = None
    matrix = None
    if rot is not None:
        parsed = [numbers(r, 3, problems, "a row of 'rotation'") for r in rows] if rows else None
        if not parsed or None in parsed:
            if rows is None:
                problems.add(rot, f"expected 'rotation' as 3 rows of 3 numbers, found {rot.type_name()}")
        elif not is_rotation(np.array(parsed)):
            problems.add(
                rot, f"camera {name!r}: 'rotation' is not a rotation matrix (orthonormal, determinant +1)"
            )
        else:
            matrix = np.array(parsed)
    if k is not None and (k[0] <= 0 or k[1] <= 0):
        problems.add(v["intrinsics"], f"camera {name!r}: focal lengths fx and fy must be positive")
        return None
    if None in (k, position, size, near, far) or matrix is None:
        return None
    assert k and position and size and near and far
    return PinholeCamera.from_description(
        {
            "size": size,
            "intrinsics": k,
            "distortion": distortion,
            "position": position,
            "rotation": matrix,
            "near": near,
            "far": far,
        }
    )


def parse_perception(node: _yaml.Node | None, problems: Problems) -> ColourCalibration:
    """The ``perception`` section: ``table``, ``method`` (lab|hsv), ``lab`` and ``hsv`` colours."""
    if node is None:
        return ColourCalibration()
    if not isinstance(node.value, dict):
        problems.add(node, f"expected 'perception' as a mapping, found {node.type_name()}")
        return ColourCalibration()
    problems.check_keys(node, PERCEPTION_KEYS, "'perception'")
    v = node.value
    hsv, lab = _hsv(v.get("hsv"), problems), _lab(v.get("lab"), problems)
    method = "lab" if lab or not hsv else "hsv"
    if "method" in v:
        m = v["method"]
        if m.value not in METHODS:
            problems.add(m, f"expected 'method' to be one of {', '.join(METHODS)}, found {m.value!r}")
        else:
            method = m.value
            if not (lab if method == "lab" else hsv):
                problems.add(
                    m,
                    f"'method: {method}' needs a '{method}' section; run "
                    f"`cellbrain perception calibrate --method {method}`",
                )
    return ColourCalibration(method, lab, hsv, _table_rgb(v.get("table"), problems))


def _lab(node: _yaml.Node | None, problems: Problems) -> dict[str, LabColour]:
    out: dict[str, LabColour] = {}
    if node is None:
        return out
    if not isinstance(node.value, dict):
        problems.add(
            node, f"expected 'lab' as a mapping colour -> {{centre, covariance}}, found {node.type_name()}"
        )
        return out
    for color, spec in node.value.items():
        if not isinstance(spec.value, dict):
            problems.add(
                spec,
                f"expected the Lab colour of {color!r} as {{centre: [L, a, b], covariance: [[...] x 3]}}",
            )
            continue
        problems.check_keys(
            spec, ("centre", "covariance"), f"Lab colour {color!r}", required=("centre", "covariance")
        )
        centre = numbers(spec.value.get("centre"), 3, problems, f"the centre of {color!r} [L, a, b]")
        cov_node = spec.value.get("covariance")
        rows = cov_node.value if cov_node is not None and isinstance(cov_node.value, list) else None
        if cov_node is not None and (rows is None or len(rows) != 3):
            problems.add(cov_node, f"expected the covariance of {color!r} as 3 rows of 3 numbers")
            continue
        parsed = [numbers(r, 3, problems, f"a row of {color!r}'s covariance") for r in rows or []]
        if centre is None or not parsed or None in parsed:
            continue
        cov = np.array(parsed)
        if not 0 <= centre[0] <= 100:
            problems.add(spec, f"colour {color!r}: L must be 0-100, found {centre[0]:g}")
            continue
        if not np.allclose(cov, cov.T, atol=1e-6) or np.any(np.linalg.eigvalsh((cov + cov.T) / 2) <= 0):
            problems.add(
                cov_node or spec, f"colour {color!r}: the covariance must be symmetric and positive definite"
            )
            continue
        rows3 = tuple(tuple(float(x) for x in r) for r in cov)
        out[color] = LabColour((centre[0], centre[1], centre[2]), rows3)  # type: ignore[arg-type]
    return out


def _hsv(ranges: _yaml.Node | None, problems: Problems) -> dict[str, HsvRange]:
    out: dict[str, HsvRange] = {}
    if ranges is None:
        return out
    if not isinstance(ranges.value, dict):
        problems.add(
            ranges,
            f"expected 'hsv' as a mapping colour -> [[h, s, v], [h, s, v]], found {ranges.type_name()}",
        )
        return out
    for color, spec in ranges.value.items():
        pair = spec.value
        if not isinstance(pair, list) or len(pair) != 2:
            problems.add(
                spec, f"expected the range of {color!r} as [[h, s, v], [h, s, v]], found {spec.type_name()}"
            )
            continue
        lo = numbers(pair[0], 3, problems, f"the lower bound of {color!r}")
        hi = numbers(pair[1], 3, problems, f"the upper bound of {color!r}")
        if lo is not None and hi is not None:
            out[color] = HsvRange(tuple(int(x) for x in lo), tuple(int(x) for x in hi))  # type: ignore[arg-type]
    return out


def _table_rgb(node: _yaml.Node | None, problems: Problems) -> tuple[float, float, float] | None:
    """``perception.table``: the table's median RGB (0-255) under the calibration's light."""
    if node is None:
        return None
    rgb = numbers(node, 3, problems, "'table'")
    if rgb is None:
        return None
    if not all(0 < c <= 255 for c in rgb):
        problems.add(node, "'table' needs RGB values above 0 and at most 255")
        return None
    return (rgb[0], rgb[1], rgb[2])


def load_cameras(path: str | Path) -> dict[str, PinholeCamera]:
    """A camera file: ``cameras: {name: camera, ...}`` (what ``simulate --record DIR --frames``
    writes as ``DIR/cameras.yaml``); ``ConfigError`` with file:line:col on any problem."""
    problems = Problems(path)
    root = _yaml.load(Path(path))
    if root is None or not isinstance(root.value, dict):
        problems.fail(
            root if root is not None else (1, 1), "expected a camera file: a mapping with 'cameras'"
        )
    problems.check_keys(root, ("cameras",), "the camera file", required=("cameras",))
    cameras = parse_cameras(root.value.get("cameras"), problems)
    if not cameras and not problems.items:
        problems.add(root, "the camera file names no camera")
    problems.raise_if_any()
    return cameras


def dump_cameras(cameras: dict[str, PinholeCamera]) -> str:
    """``load_cameras``'s format."""
    lines = ["cameras:"]
    for name, cam in cameras.items():
        d = cam.describe()
        lines.append(f"  {name}:")
        for key in PINHOLE_KEYS:
            value = d[key]
            if key == "distortion" and not value:
                continue
            lines.append(f"    {key}: {_flow(value)}")
    return "\n".join(lines) + "\n"


def _flow(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_flow(x) for x in value) + "]"
    return repr(float(value)) if isinstance(value, float) else str(value)
