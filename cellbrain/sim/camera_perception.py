"""Camera perception: rendered RGB-D frames -> OpenCV pipeline -> observations, scored against the truth.

Top camera (RGB-D over the table): blocks in the stock and on the handover tables (HSV
ranges, close, connected components, a height band from depth, pooled over 3 frames; a slot
hidden by the arm or a hand keeps its last state), hover gestures over the signal blocks
(see ``cellbrain.vision.hover``), the operator's side (highest point in the operator's
region of the depth image) and the hand's position for separation monitoring. Front camera:
the colour of a block in the operator's hand, from a crop around the skin-coloured hand.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..observations import HoverEvent, Observation
from ..vision.blobs import Blob, coverage, segment
from ..vision.camera import Camera
from ..vision.colors import HsvRange
from ..vision.hover import HoverDetector, Pool, SideDetector
from .calibrate import SKIN
from .operator import Operator
from .perception import OraclePerception
from .world import SimWorld

BLOCK_BAND = (0.03, 0.07)  # heights of a big block's top face (m)
SIGNAL_BAND = (0.012, 0.05)
OCCLUDED_ABOVE = 0.085  # something this high over a slot hides it
SLOT_TOL = 0.03  # m between a blob and a slot centre


@dataclass(frozen=True)
class Realism:
    """Options that make the images harder: light changes, sensor noise, occluding arm."""

    lighting: bool = False
    noise: float = 0.0  # RGB noise standard deviation (0-255 scale)
    occlusion: bool = False

    @classmethod
    def parse(cls, text: str | None) -> Realism:
        if not text:
            return cls()
        names = {t.strip() for t in text.split(",") if t.strip()}
        unknown = names - {"lighting", "noise", "occlusion"}
        if unknown:
            raise ValueError(
                f"unknown realism option {sorted(unknown)[0]!r}; expected lighting, noise, occlusion"
            )
        return cls("lighting" in names, 20.0 if "noise" in names else 0.0, "occlusion" in names)


@dataclass
class Quality:
    """Perception scores against the simulator's ground truth, and time per stage."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    side_ok: int = 0
    side_n: int = 0
    detected: list[tuple[float, str]] = field(default_factory=list)
    times: dict[str, float] = field(default_factory=lambda: {"render": 0.0, "segment": 0.0, "events": 0.0})
    ticks: int = 0

    def report(self, gestures: list[tuple[float, str]]) -> dict[str, float]:
        matched_true, matched_det = set(), set()
        for i, (td, cd) in enumerate(self.detected):
            for j, (tg, cg) in enumerate(gestures):
                if j not in matched_true and cd == cg and -0.3 <= td - tg <= 1.5:
                    matched_true.add(j)
                    matched_det.add(i)
                    break
        prec = len(matched_det) / len(self.detected) if self.detected else 1.0
        rec = len(matched_true) / len(gestures) if gestures else 1.0
        f1_den = 2 * self.tp + self.fp + self.fn
        n = max(1, self.ticks)
        return {
            "hover_precision": round(prec, 4),
            "hover_recall": round(rec, 4),
            "side_accuracy": round(self.side_ok / self.side_n, 4) if self.side_n else 1.0,
            "block_detection_f1": round(2 * self.tp / f1_den, 4) if f1_den else 1.0,
            "mean_time_ms": round(1000 * sum(self.times.values()) / n, 2),
            **{f"mean_{k}_ms": round(1000 * v / n, 2) for k, v in self.times.items()},
        }


class CameraPerception:
    """A ``PerceptionSource`` that sees the simulated cell only through its rendered cameras."""

    def __init__(
        self,
        world: SimWorld,
        operator: Operator,
        oracle: OraclePerception,
        *,
        realism: Realism | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        layout = world.layout
        if not layout.hsv:
            raise ConfigError(
                "the cell layout has no HSV ranges for camera perception; "
                "run `cellbrain perception calibrate`",
                path=layout.source,
            )
        missing = [c for c in [*layout.signal_colors(world.flags), SKIN] if c not in layout.hsv]
        if missing:
            raise ConfigError(
                f"no HSV range for {', '.join(map(repr, missing))}; re-run `cellbrain perception calibrate` "
                "with this flag set",
                path=layout.source,
            )
        if "top" not in layout.cameras or "front" not in layout.cameras:
            raise ConfigError("the cell layout needs cameras 'top' and 'front'", path=layout.source)
        self.world, self.operator, self.oracle = world, operator, oracle
        self.realism = realism or Realism()
        self.rng = rng or np.random.default_rng(0)
        self.top = Camera(layout.cameras["top"])
        self.front = Camera(layout.cameras["front"])
        self.ranges: dict[str, HsvRange] = dict(layout.hsv)
        self.block_ranges = {c: r for c, r in self.ranges.items() if c in world.flags.inventory}
        d = self.top.spec.eye[2] - layout.block_size
        side_px = layout.block_size * self.top.pixels_per_metre(d)
        self.min_area = max(4, int(0.3 * side_px * side_px))
        self.slot_state: dict[str, str | None] = {name: b.color for name, b in world.blocks.items()}
        self.touched: set[str] = set()
        self.pool = Pool(3)
        self.hover = {c: HoverDetector() for c in world.signals}
        self.windows = self._signal_windows()
        self.roi = self._block_roi()
        self.side = SideDetector()
        self.quality = Quality()
        self._seq = 0
        self._light: dict[str, Any] = {}
        self._hand_last: tuple[float, float, float] | None = None
        self.hand_position: tuple[float, float, float] | None = None
        if self.realism.lighting:
            az = self.rng.uniform(0, 2 * math.pi)
            self._light = {
                "lightDirection": [math.cos(az), math.sin(az), self.rng.uniform(0.6, 1.5)],
                "lightAmbientCoeff": float(self.rng.uniform(0.25, 0.8)),
                "lightDiffuseCoeff": float(self.rng.uniform(0.3, 0.8)),
            }
        self._occluder = -1
        self.last_frame: NDArray[Any] = np.zeros((self.top.spec.height, self.top.spec.width, 3), np.uint8)
        self.last_blobs: list[Blob] = []
        self.last_side: str | None = None

    def _block_roi(self) -> tuple[int, int, int, int]:
        """Pixel box around the stock slots and the handover tables (where blocks are looked for)."""
        lay = self.world.layout
        pts = [(b.slot.x, b.slot.y, lay.block_size) for b in self.world.blocks.values()]
        for x, y in lay.handover.values():
            pts += [(x + dx, y + dy, lay.block_size) for dx in (-0.1, 0.1) for dy in (-0.1, 0.1)]
        uv = self.top.project(np.array(pts))
        w, h = self.top.spec.width, self.top.spec.height
        u0, v0 = np.clip(uv.min(axis=0) - 12, 0, None).astype(int)
        u1, v1 = uv.max(axis=0) + 12
        return int(u0), int(v0), int(min(w, u1)), int(min(h, v1))

    def _signal_windows(self) -> dict[str, tuple[int, int, int, int]]:
        out = {}
        for color, body in self.world.signals.items():
            x, y, _ = self.world.position(body)
            u, v = self.top.project(np.array([[x, y, self.world.layout.signal_size]]))[0]
            u0, v0 = round(u), round(v)
            out[color] = (u0 - 1, v0 - 1, u0 + 2, v0 + 2)
        return out

    # -- one frame ----------------------------------------------------------------------

    def observe(self, t: float) -> Observation:
        q = self.quality
        q.ticks += 1
        t0 = time.perf_counter()
        self._update_occluder(t)
        rgb, depth = self.top.render(self.world.p, self.world.client, **self._light)
        rgb = self._noisy(rgb)
        t1 = time.perf_counter()
        points = self._points = self.top.points(depth)
        heights = points[..., 2]
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        u0, v0, u1, v1 = self.roi
        blobs = segment(
            rgb[v0:v1, u0:u1],
            heights[v0:v1, u0:u1],
            self.block_ranges,
            self.top,
            band=BLOCK_BAND,
            min_area=self.min_area,
            offset=(u0, v0),
        )
        stock, seen = self._places(blobs, heights)
        t2 = time.perf_counter()
        hovers = self._hovers(t, hsv, heights)
        side = self._side(points)
        in_hand = self._in_hand()
        t3 = time.perf_counter()
        q.times["render"] += t1 - t0
        q.times["segment"] += t2 - t1
        q.times["events"] += t3 - t2
        self._score(seen, side)
        self.last_frame, self.last_blobs, self.last_side = rgb, blobs, side
        if self.hand_position is not None:
            self._hand_last = self.hand_position
        return Observation(
            t=t,
            stock=stock,
            hovers=hovers,
            user_side=side,  # type: ignore[arg-type]
            in_hand=in_hand,
            hand=self.hand_position,
        )

    def _noisy(self, rgb: NDArray[Any]) -> NDArray[Any]:
        if self.realism.noise <= 0:
            return rgb
        noise = self.rng.normal(0, self.realism.noise, rgb.shape)
        return np.clip(rgb.astype(float) + noise, 0, 255).astype(np.uint8)

    def _places(
        self, blobs: list[Blob], heights: NDArray[np.float64]
    ) -> tuple[dict[str, int], set[tuple[str, str]]]:
        """Stock counts (slots keep their state while hidden) and every (place, colour) seen."""
        current: set[tuple[str, str]] = set()
        for b in blobs:
            place = self._place_of(b.x, b.y)
            if place is not None:
                current.add((place, b.color))
        pooled = self.pool.update(frozenset(current))
        for name, block in self.world.blocks.items():
            u, v = self.top.project(np.array([[block.slot.x, block.slot.y, self.world.layout.block_size]]))[0]
            u0, v0 = round(u), round(v)
            window = heights[max(0, v0 - 4) : v0 + 5, max(0, u0 - 4) : u0 + 5]
            if window.size and window.max() > OCCLUDED_ABOVE:
                self.touched.add(name)
                continue  # hidden: keep what was last seen
            colours = [c for p, c in pooled if p == name]
            if colours:
                self.slot_state[name] = colours[0]
                self.touched.discard(name)
            elif name in self.touched:
                self.slot_state[name] = None
        stock = dict.fromkeys(self.world.flags.inventory, 0)
        for color in self.slot_state.values():
            if color is not None:
                stock[color] = stock.get(color, 0) + 1
        return stock, set(pooled)

    def _place_of(self, x: float, y: float) -> str | None:
        for name, block in self.world.blocks.items():
            if math.hypot(x - block.slot.x, y - block.slot.y) < SLOT_TOL:
                return name
        side = self.world.handover_side((x, y, 0.0), resting=False)
        return f"handover_{side}" if side is not None else None

    def _hovers(self, t: float, hsv: NDArray[Any], heights: NDArray[np.float64]) -> tuple[HoverEvent, ...]:
        skin = self.ranges[SKIN]
        events = []
        hand_mask = skin.mask(hsv) & (heights > 0.04) & (heights < 0.5)
        ys, xs = np.nonzero(hand_mask)
        self.hand_position = None
        if len(xs) >= 6:
            self.hand_position = tuple(float(c) for c in self._points[ys, xs].mean(axis=0))  # type: ignore[assignment]
        for color, window in self.windows.items():
            visible = coverage(hsv, heights, self.ranges[color], window, SIGNAL_BAND)
            u0, v0, u1, v1 = window
            near = hand_mask[max(0, v0 - 6) : v1 + 6, max(0, u0 - 6) : u1 + 6].any()
            if self.hover[color].update(visible, bool(near)):
                self._seq += 1
                events.append(HoverEvent(color=color, seq=self._seq))
                self.quality.detected.append((t, color))
        return tuple(events)

    def _side(self, points: NDArray[np.float64]) -> str | None:
        """The operator's nearest point to the camera (highest) in the operator's region."""
        lay = self.world.layout
        xs = [p[0] for p in lay.operator.values()]
        pts = points[::2, ::2].reshape(-1, 3)
        region = (pts[:, 0] > min(xs) - 0.2) & (pts[:, 0] < max(xs) + 0.3) & (pts[:, 2] > 0.5)
        if not region.any():
            return self.side.update(None)
        i = int(np.argmax(np.where(region, pts[:, 2], -1)))
        return self.side.update(float(pts[i, 1]))

    def _in_hand(self) -> str | None:
        rgb, depth = self.front.render(self.world.p, self.world.client, **self._light)
        rgb = self._noisy(rgb)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        dist = self.front.depth_to_metres(depth)
        above_table = self.front.heights(depth) > 0.06  # the table's brown is close to skin
        skin = (self.ranges[SKIN].mask(hsv) & above_table).astype(np.uint8)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(skin)
        if n < 2:
            return None
        i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        u, v = centroids[i]
        hand_dist = float(np.median(dist[labels == i]))
        r = int(max(stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT]) * 1.6) + 4
        u0, v0 = max(0, int(u) - r), max(0, int(v) - r)
        window = (slice(v0, int(v) + 2 * r), slice(u0, int(u) + r))
        crop, near = hsv[window], np.abs(dist[window] - hand_dist) < 0.12  # at the hand, not behind it
        best, best_area = None, max(6, r // 2)
        for color, rng in self.block_ranges.items():
            area = int((rng.mask(crop) & near).sum())
            if area > best_area:
                best, best_area = color, area
        return best

    def _update_occluder(self, t: float) -> None:
        """Realism: the operator's other arm rests over a signal block now and then."""
        if not self.realism.occlusion:
            return
        w = self.world
        if self._occluder < 0:
            vis = w.p.createVisualShape(
                w.p.GEOM_BOX,
                halfExtents=(0.05, 0.12, 0.03),
                rgbaColor=(0.25, 0.35, 0.55, 1),
                physicsClientId=w.client,
            )
            self._occluder = w.p.createMultiBody(
                0, -1, vis, basePosition=(3, 3, -1), physicsClientId=w.client
            )
        phase = int(t // 4)
        rng = np.random.default_rng([phase, 99])
        if rng.random() < 0.4:
            color = list(w.signals)[int(rng.integers(len(w.signals)))]
            x, y, _ = w.position(w.signals[color])
            w.move_body(self._occluder, (x + 0.02, y, 0.12))
        else:
            w.move_body(self._occluder, (3, 3, -1))

    def _score(self, seen: set[tuple[str, str]], side: str | None) -> None:
        w, q = self.world, self.quality
        truth: set[tuple[str, str]] = set()
        for name, block in w.blocks.items():
            if w.in_stock(name):
                truth.add((name, block.color))
            elif (mat := w.handover_side(w.position(block.body))) is not None:
                truth.add((f"handover_{mat}", block.color))
        q.tp += len(seen & truth)
        q.fp += len(seen - truth)
        q.fn += len(truth - seen)
        true_side = min(
            w.layout.operator, key=lambda s: math.dist(w.layout.operator[s], self.operator.body[:2])
        )
        q.side_n += 1
        q.side_ok += int(side == true_side)

    def annotated(self) -> NDArray[Any]:
        """The last top-camera frame with what was detected drawn on it (RGB)."""
        img = np.ascontiguousarray(self.last_frame.copy())
        for b in self.last_blobs:
            r = 7
            cv2.rectangle(img, (int(b.u) - r, int(b.v) - r), (int(b.u) + r, int(b.v) + r), (255, 255, 255), 1)
            cv2.putText(
                img,
                b.color[:2],
                (int(b.u) - r, int(b.v) - r - 2),
                cv2.FONT_HERSHEY_PLAIN,
                0.7,
                (255, 255, 255),
                1,
            )
        for color, (u0, v0, u1, v1) in self.windows.items():
            covered = self.hover[color].covered
            cv2.rectangle(
                img, (u0 - 3, v0 - 3), (u1 + 3, v1 + 3), (255, 60, 60) if covered else (60, 255, 60), 1
            )
        if self.hand_position is not None:
            u, v = self.top.project(np.array([self.hand_position]))[0]
            cv2.circle(img, (int(u), int(v)), 9, (255, 200, 0), 1)
        u0, v0, u1, v1 = self.roi
        cv2.rectangle(img, (u0, v0), (u1, v1), (200, 200, 200), 1)
        cv2.putText(img, f"side: {self.last_side}", (8, 16), cv2.FONT_HERSHEY_PLAIN, 1.0, (255, 255, 255), 1)
        return img

    def report(self) -> dict[str, float]:
        return self.quality.report([(g.t, g.color) for g in self.operator.gestures])
