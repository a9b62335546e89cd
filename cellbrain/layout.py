"""The cell layout file (sim/cell.yaml): table, stock grid, signal blocks, handover, palette.

A description of the cell, in the core: the simulator builds its scene from it and a real cell
takes its workspace from it (``load_workspace``); nothing here imports the simulator.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import _yaml
from ._validate import Problems
from ._validate import number as _number
from ._validate import numbers as _numbers
from .arm import Pose
from .assets import asset
from .errors import UnknownNameError
from .flags import WRONG_BLOCK, FlagSet
from .hand_tracking import Zone
from .safety import SafetyParams
from .vision.camera import PinholeCamera
from .vision.colors import HsvModel
from .vision.colour_model import ColourModel
from .vision.description import ColourCalibration, parse_cameras, parse_perception
from .vision.lab import LabModel
from .vision.palette import NAMED_COLOURS
from .workspace import Slot, Workspace

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
RGB = tuple[float, float, float]


Safety = SafetyParams  # the layout's ``safety`` section
HANDOVER_HALF = 0.09  # half the side of a handover mat (m)


@dataclass(frozen=True)
class Layout:
    """Positions and sizes of everything in the cell (metres, robot base frame)."""

    table_center: Vec2
    table_size: Vec2
    table_thickness: float
    home: Vec3
    block_size: float
    block_mass: float
    approach: float
    stock_origin: Vec2
    stock_rows: int
    row_step: float
    column_step: float
    signal_origin: Vec2
    signal_step: float
    signal_size: float
    handover: Mapping[str, Vec2]
    flag_area: Vec2
    operator: Mapping[str, Vec2]
    hand_rest: Vec3
    palette: Mapping[str, RGB]
    safety: Safety
    cameras: Mapping[str, PinholeCamera] = field(default_factory=dict)
    perception: ColourCalibration = field(default_factory=ColourCalibration)
    source: str = "<memory>"

    @property
    def table_rgb(self) -> tuple[float, float, float] | None:
        """The table's look (RGB 0-255) at colour calibration: the white balance's reference."""
        return self.perception.table

    def colour_model(self) -> ColourModel:
        """The calibrated colours as the model ``perception.method`` names (Lab or HSV)."""
        cal = self.perception
        return LabModel(cal.lab) if cal.method == "lab" else HsvModel(cal.hsv)

    def slot_position(self, i: int) -> Vec3:
        row, column = i % self.stock_rows, i // self.stock_rows
        x = self.stock_origin[0] + row * self.row_step
        y = self.stock_origin[1] + column * self.column_step
        return (x, y, self.block_size / 2)

    def signal_position(self, i: int) -> Vec3:
        return (self.signal_origin[0], self.signal_origin[1] + i * self.signal_step, self.signal_size / 2)

    def flag_position(self, i: int, n: int) -> Vec3:
        gap = self.block_size * 1.1
        return (self.flag_area[0], self.flag_area[1] + (i - (n - 1) / 2) * gap, self.block_size / 2)

    def workspace(self, flags: FlagSet) -> Workspace:
        """Stock slots for the flag set's inventory (in file order) and the handover poses."""
        slots, i = [], 0
        for color, count in flags.inventory.items():
            for k in range(count):
                x, y, z = self.slot_position(i)
                slots.append(Slot(f"{color}#{k + 1}", color, Pose(x, y, z)))
                i += 1
        z = self.block_size / 2
        handover = {side: Pose(x, y, z) for side, (x, y) in self.handover.items()}
        return Workspace(tuple(slots), handover, Pose(*self.home), self.approach)

    def signal_colors(self, flags: FlagSet) -> list[str]:
        """One signal block per inventory colour, then violet."""
        return [*flags.inventory, WRONG_BLOCK]

    def signal_positions(self, flags: FlagSet) -> dict[str, Vec2]:
        """Where each signal block stands on the table (x, y), by colour."""
        out: dict[str, Vec2] = {}
        for i, color in enumerate(self.signal_colors(flags)):
            x, y, _ = self.signal_position(i)
            out[color] = (x, y)
        return out

    def color(self, name: str) -> RGB:
        """The RGB of a colour name: the layout's palette first, then ``NAMED_COLOURS``."""
        if name in self.palette:
            return self.palette[name]
        if name in NAMED_COLOURS:
            return NAMED_COLOURS[name]
        raise UnknownNameError("colour", name, self.known_colours())

    def known_colours(self) -> list[str]:
        return sorted({*self.palette, *NAMED_COLOURS})

    def block_colours(self) -> list[str]:
        """The colours a stock block may have: every known colour but the wrong-block signal's."""
        return [c for c in self.known_colours() if c != WRONG_BLOCK]


SECTIONS: dict[str, tuple[str, ...]] = {
    "table": ("center", "size", "thickness"),
    "robot": ("home",),
    "block": ("size", "mass"),
    "approach": (),
    "stock": ("origin", "rows", "row_step", "column_step"),
    "signal_blocks": ("origin", "step", "size"),
    "handover": ("left", "right"),
    "flag_area": (),
    "operator": ("left", "right", "hand_rest"),
    "palette": (),
    "safety": (
        "reaction_time",
        "stopping_time",
        "intrusion",
        "uncertainty",
        "max_hand_speed",
        "max_hand_age",
        "assumed_hand_speed",
        "zone",
    ),
    "cameras": (),
    "perception": (),
}
REQUIRED = {"safety": ("reaction_time", "stopping_time", "intrusion", "uncertainty")}
ZONE_MARGIN = 0.6  # m: the default monitored zone is the table grown by this much


def load_workspace(flags: FlagSet, path: str | Path | None = None) -> Workspace:
    """The stock slots, handover poses and home of a cell layout file (default: the packaged one).

    Slots are filled in inventory order along the layout's stock grid.
    """
    return load_layout(path).workspace(flags)


def load_layout(path: str | Path | None = None) -> Layout:
    """Load and validate a cell layout file (default: the packaged ``sim/cell.yaml``)."""
    path = Path(path) if path is not None else asset("sim", "cell.yaml")
    problems = Problems(path)
    root = _yaml.load(path)
    if root is None:
        problems.fail((1, 1), "file is empty; expected a cell layout mapping")
    if not isinstance(root.value, dict):
        problems.fail(root, f"expected a cell layout mapping, found {root.type_name()}")
    optional = ("palette", "cameras", "perception")
    problems.check_keys(
        root, SECTIONS, "the cell layout", required=[k for k in SECTIONS if k not in optional]
    )
    top: dict[str, Any] = root.value
    sec: dict[str, dict[str, _yaml.Node]] = {}
    for name, keys in SECTIONS.items():
        node = top.get(name)
        if not keys or node is None:
            continue
        if not isinstance(node.value, dict):
            problems.add(node, f"expected '{name}' as a mapping, found {node.type_name()}")
            continue
        problems.check_keys(node, keys, f"'{name}'", required=REQUIRED.get(name, keys))
        sec[name] = node.value

    def g(section: str, key: str) -> _yaml.Node | None:
        return sec.get(section, {}).get(key)

    palette: dict[str, RGB] = {}
    pal: _yaml.Node | None = top.get("palette")
    if pal is not None and isinstance(pal.value, dict):
        for color, rgb in pal.value.items():
            rgb_values = _numbers(rgb, 3, problems, f"colour {color!r}")
            if rgb_values is not None:
                if not all(0 <= c <= 1 for c in rgb_values):
                    problems.add(rgb, f"colour {color!r} needs RGB values between 0 and 1")
                else:
                    palette[color] = (rgb_values[0], rgb_values[1], rgb_values[2])
    rows = g("stock", "rows")
    if rows is not None and (
        isinstance(rows.value, bool) or not isinstance(rows.value, int) or rows.value < 1
    ):
        problems.add(rows, f"expected 'rows' as a whole number of at least 1, found {rows.type_name()}")
    values: dict[str, Any] = {
        "table_center": _numbers(g("table", "center"), 2, problems, "'center'"),
        "table_size": _numbers(g("table", "size"), 2, problems, "'size'"),
        "table_thickness": _number(g("table", "thickness"), problems, "'thickness'"),
        "home": _numbers(g("robot", "home"), 3, problems, "'home'"),
        "block_size": _number(g("block", "size"), problems, "'size'"),
        "block_mass": _number(g("block", "mass"), problems, "'mass'"),
        "approach": _number(top.get("approach"), problems, "'approach'"),
        "stock_origin": _numbers(g("stock", "origin"), 2, problems, "'origin'"),
        "row_step": _number(g("stock", "row_step"), problems, "'row_step'", positive=False),
        "column_step": _number(g("stock", "column_step"), problems, "'column_step'", positive=False),
        "signal_origin": _numbers(g("signal_blocks", "origin"), 2, problems, "'origin'"),
        "signal_step": _number(g("signal_blocks", "step"), problems, "'step'", positive=False),
        "signal_size": _number(g("signal_blocks", "size"), problems, "'size'"),
        "left": _numbers(g("handover", "left"), 2, problems, "'left'"),
        "right": _numbers(g("handover", "right"), 2, problems, "'right'"),
        "flag_area": _numbers(top.get("flag_area"), 2, problems, "'flag_area'"),
        "op_left": _numbers(g("operator", "left"), 2, problems, "'left'"),
        "op_right": _numbers(g("operator", "right"), 2, problems, "'right'"),
        "hand_rest": _numbers(g("operator", "hand_rest"), 3, problems, "'hand_rest'"),
    }
    terms = [k for k in SECTIONS["safety"] if k != "zone"]
    safety = {k: _number(g("safety", k), problems, f"'{k}'") for k in terms}
    zone = _zone(g("safety", "zone"), problems)
    cameras = parse_cameras(top.get("cameras"), problems)
    perception = parse_perception(top.get("perception"), problems)
    if zone is None and values["table_center"] is not None and values["table_size"] is not None:
        (cx, cy), (sx, sy) = values["table_center"], values["table_size"]
        hx, hy = sx / 2 + ZONE_MARGIN, sy / 2 + ZONE_MARGIN
        zone = Zone((cx - hx, cy - hy, -1.0), (cx + hx, cy + hy, 2.5))
    params = Safety(**{k: float(x) for k, x in safety.items() if x is not None}, zone=zone)
    for term, message in params.problems():
        node = g("safety", term)
        problems.add(node if node is not None else (1, 1), message)
    problems.raise_if_any()
    v: dict[str, Any] = values
    return Layout(
        table_center=v["table_center"],
        table_size=v["table_size"],
        table_thickness=v["table_thickness"],
        home=v["home"],
        block_size=v["block_size"],
        block_mass=v["block_mass"],
        approach=v["approach"],
        stock_origin=v["stock_origin"],
        stock_rows=int(rows.value) if rows is not None else 2,
        row_step=v["row_step"],
        column_step=v["column_step"],
        signal_origin=v["signal_origin"],
        signal_step=v["signal_step"],
        signal_size=v["signal_size"],
        handover={"left": v["left"], "right": v["right"]},
        flag_area=v["flag_area"],
        operator={"left": v["op_left"], "right": v["op_right"]},
        hand_rest=v["hand_rest"],
        palette=palette,
        safety=params,
        cameras=cameras,
        perception=perception,
        source=str(path),
    )


def _zone(node: _yaml.Node | None, problems: Problems) -> Zone | None:
    """``safety.zone``: ``{min: [x, y, z], max: [x, y, z]}``, the box perception watches."""
    if node is None:
        return None
    if not isinstance(node.value, dict):
        problems.add(node, f"expected 'zone' as a mapping with 'min' and 'max', found {node.type_name()}")
        return None
    problems.check_keys(node, ("min", "max"), "'zone'", required=("min", "max"))
    low = _numbers(node.value.get("min"), 3, problems, "'min'")
    high = _numbers(node.value.get("max"), 3, problems, "'max'")
    if low is None or high is None:
        return None
    if not all(a < b for a, b in zip(low, high, strict=True)):
        problems.add(node.value["max"], "'zone': each coordinate of 'max' must be above that of 'min'")
        return None
    return Zone((low[0], low[1], low[2]), (high[0], high[1], high[2]))
