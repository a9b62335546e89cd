"""Camera perception: rendered RGB-D frames -> OpenCV pipeline -> observations.

It knows the cell's layout (where slots, signal blocks, handover mats and the operator's
places are) and sees the scene only through a ``Renderer``: nothing of the simulated
operator or the true stock. Per tick it renders only what it needs (crops of the top camera
at full resolution over the stock, the mats and the signal blocks; the whole view at a
quarter of the resolution for the hand and the operator's side; a small front camera for the
block in the operator's hand).

Robustness: each frame is white-balanced so that the table looks as it did at calibration
(gains from the table's median colour; the ranges were fitted on that look), denoised (3x3
median), and judged with temporal filters. A slot the camera has not seen clearly for
``UNSURE_AFTER`` seconds (hidden, or its detections disagree) is reported as uncertain
(``Observation.uncertain``) instead of guessed, and so is the stock before the first frames.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..flags import FlagSet
from ..intent import IntentEstimator
from ..layout import Layout
from ..observations import HoverEvent, Observation
from ..vision.blobs import Blob, coverage, segment
from ..vision.camera import Camera
from ..vision.colors import HsvRange
from ..vision.hover import HoverDetector, Pool, SideDetector
from .calibrate import SKIN, TABLE_BAND
from .render import Realism, Renderer
from .world import HANDOVER_HALF

__all__ = ["CameraPerception", "Realism"]

BLOCK_BAND = (0.03, 0.07)  # heights of a big block's top face (m)
SIGNAL_BAND = (0.012, 0.05)
HAND_BAND = (0.04, 0.5)
OCCLUDED_ABOVE = 0.085  # something this high over a slot hides it
SLOT_TOL = 0.03  # m between a blob and a slot centre
UNSURE_AFTER = 2.0  # s without a clear view before a slot is uncertain
OVERVIEW_SCALE = 4  # the overview renders the top camera at 1/4 of its resolution
MIN_BLOCK_FRACTION = 0.15  # of a block's top face: a block half hidden by the arm is still seen
HAND_MIN_PX = 5  # overview pixels of the smallest hand (a 9 cm hand is ~12)
NEAR_MIN_PX = 8  # full-resolution skin pixels next to a signal block that mean a hand is there
MARGIN_PX = 14  # around crops: a hand next to a signal block is seen, blocks are never cut


@dataclass
class Timing:
    """Seconds spent per stage over ``ticks`` ticks."""

    ticks: int = 0
    stages: dict[str, float] = field(default_factory=lambda: {"render": 0.0, "segment": 0.0, "events": 0.0})

    def report(self) -> dict[str, float]:
        n = max(1, self.ticks)
        return {
            "mean_time_ms": round(1000 * sum(self.stages.values()) / n, 2),
            **{f"mean_{k}_ms": round(1000 * v / n, 2) for k, v in self.stages.items()},
        }


@dataclass
class SlotBelief:
    """What the camera believes of one stock slot."""

    position: tuple[float, float]
    color: str | None = None
    known: bool = False  # seen clearly at least once
    seen_at: float = -math.inf  # last clear view
    touched: bool = False  # something was over it since the last clear view


class CameraPerception:
    """A ``PerceptionSource`` that sees the cell only through rendered camera frames.

    Construction does no rendering; the first ``observe`` does.
    """

    def __init__(self, layout: Layout, flags: FlagSet, renderer: Renderer) -> None:
        if not layout.hsv:
            raise ConfigError(
                "the cell layout has no HSV ranges for camera perception; "
                "run `cellbrain perception calibrate`",
                path=layout.source,
            )
        signals = layout.signal_colors(flags)
        missing = [c for c in [*signals, SKIN] if c not in layout.hsv]
        if missing:
            raise ConfigError(
                f"no HSV range for {', '.join(map(repr, missing))}; re-run `cellbrain perception calibrate` "
                "with this flag set",
                path=layout.source,
            )
        if "top" not in layout.cameras or "front" not in layout.cameras:
            raise ConfigError("the cell layout needs cameras 'top' and 'front'", path=layout.source)
        self.layout, self.flags, self.renderer = layout, flags, renderer
        self.ranges: dict[str, HsvRange] = dict(layout.hsv)
        self.block_ranges = {c: r for c, r in self.ranges.items() if c in flags.inventory}
        self.reference = layout.table_rgb
        top = layout.cameras["top"]
        self.top = Camera(top)
        self.overview = Camera(
            replace(top, width=top.width // OVERVIEW_SCALE, height=top.height // OVERVIEW_SCALE)
        )
        front = layout.cameras["front"]  # at half resolution: a held block is still ~8 px
        self.front = Camera(replace(front, width=front.width // 2, height=front.height // 2))
        ws = layout.workspace(flags)
        self.slots = {s.block: SlotBelief((s.pose.x, s.pose.y)) for s in ws.slots}
        self.signal_at = layout.signal_positions(flags)
        size = layout.block_size
        stock_pts = [(x, y, size) for x, y in (b.position for b in self.slots.values())]
        self.stock_cam = self._crop(stock_pts, MARGIN_PX)
        self.mat_cams = {
            side: self._crop(
                [
                    (x + dx, y + dy, size)
                    for dx in (-HANDOVER_HALF, HANDOVER_HALF)
                    for dy in (-HANDOVER_HALF, HANDOVER_HALF)
                ],
                6,
            )
            for side, (x, y) in layout.handover.items()
        }
        self._slot_px = {
            name: tuple(round(c) for c in self.stock_cam.project(np.array([[*s.position, size]]))[0])
            for name, s in self.slots.items()
        }
        self.plan = {s.block: s.color for s in ws.slots}
        self.signal_cam = self._crop(
            [(x, y, layout.signal_size) for x, y in self.signal_at.values()], MARGIN_PX
        )
        self.intent = IntentEstimator.for_layout(layout, flags)
        self.windows = {
            c: self._window(self.signal_cam, x, y, layout.signal_size) for c, (x, y) in self.signal_at.items()
        }
        d = top.eye[2] - size
        side_px = size * self.top.pixels_per_metre(d)
        self.min_area = max(4, int(MIN_BLOCK_FRACTION * side_px * side_px))
        self.pool = Pool(3, hold=True)
        self.hover = {c: HoverDetector() for c in signals}
        self.side = SideDetector()
        self.timing = Timing()
        self._seq = 0
        self.hand_position: tuple[float, float, float] | None = None
        self.detections: list[tuple[float, str]] = []  # (t, colour) of every hover reported
        self.last_seen: set[tuple[str, str]] = set()
        self.last_blobs: list[Blob] = []
        self.last_side: str | None = None
        self.last_frame: NDArray[Any] | None = None
        self.gains = np.ones(3, dtype=np.float32)

    # -- geometry -----------------------------------------------------------------------

    def _crop(self, points: list[tuple[float, float, float]], margin: int) -> Camera:
        uv = self.top.project(np.array(points))
        w, h = self.top.spec.width, self.top.spec.height
        u0, v0 = np.clip(np.floor(uv.min(axis=0)) - margin, 0, None).astype(int)
        u1, v1 = np.ceil(uv.max(axis=0)) + margin + 1
        return self.top.crop(int(u0), int(v0), int(min(w, u1)), int(min(h, v1)))

    @staticmethod
    def _window(cam: Camera, x: float, y: float, z: float) -> tuple[int, int, int, int]:
        u, v = cam.project(np.array([[x, y, z]]))[0]
        u0, v0 = round(u), round(v)
        return (u0 - 1, v0 - 1, u0 + 2, v0 + 2)

    def _place_of(self, x: float, y: float) -> str | None:
        for name, slot in self.slots.items():
            if math.hypot(x - slot.position[0], y - slot.position[1]) < SLOT_TOL:
                return name
        for side, (hx, hy) in self.layout.handover.items():
            if abs(x - hx) < HANDOVER_HALF and abs(y - hy) < HANDOVER_HALF:
                return f"handover_{side}"
        return None

    # -- images -------------------------------------------------------------------------

    def _look(self, cam: Camera) -> tuple[NDArray[Any], NDArray[np.float64]]:
        """(white-balanced, denoised RGB; heights) of one camera or crop."""
        rgb, depth = self.renderer.render(cam)
        return self._clean(rgb), cam.heights(depth)

    def _clean(self, rgb: NDArray[Any]) -> NDArray[Any]:
        """Denoised (3x3 median: a 5x5 one loses the half-hidden blocks beside the arm, measured)
        and white-balanced with the current gains."""
        return self._gain(cv2.medianBlur(rgb, 3))

    def _gain(self, rgb: NDArray[Any]) -> NDArray[Any]:
        if self.reference is None:
            return rgb
        out: NDArray[Any] = np.clip(rgb * self.gains, 0, 255).astype(np.uint8)
        return out

    def _skin(self, hsv: NDArray[Any], heights: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Skin-coloured pixels at a hand's heights."""
        out: NDArray[np.bool_] = (
            self.ranges[SKIN].mask(hsv) & (heights > HAND_BAND[0]) & (heights < HAND_BAND[1])
        )
        return out

    def _balance(self, rgb: NDArray[Any], heights: NDArray[np.float64]) -> None:
        """Gains that make the table's median colour the calibration's (grey-world on the table)."""
        if self.reference is None:
            return
        table = rgb[np.abs(heights) < TABLE_BAND]
        if len(table) < 50:
            return
        seen = np.median(table.astype(np.float32), axis=0)
        self.gains = (np.asarray(self.reference, dtype=np.float32) / np.maximum(seen, 1.0)).astype(np.float32)

    # -- one frame ----------------------------------------------------------------------

    def observe(self, t: float) -> Observation:
        tm = self.timing
        tm.ticks += 1
        t0 = time.perf_counter()
        raw, depth = self.renderer.render(self.overview)
        points = self.overview.points(depth)
        denoised = cv2.medianBlur(raw, 3)
        self._balance(denoised, points[..., 2])
        over = self._gain(denoised)
        stock = self._look(self.stock_cam)
        mats = {side: self._look(cam) for side, cam in self.mat_cams.items()}
        signal = self._look(self.signal_cam)
        t1 = time.perf_counter()
        blobs = self._blobs(self.stock_cam, *stock)
        for mat, cam in self.mat_cams.items():
            blobs += self._blobs(cam, *mats[mat])
        counts, uncertain = self._stock(t, blobs, stock[1])
        t2 = time.perf_counter()
        self.hand_position = self._hand(over, points)
        intent = self.intent.update(t, self.hand_position)
        hovers = self._hovers(t, signal[0], signal[1])
        side = self._side(points)
        in_hand = self._in_hand()
        t3 = time.perf_counter()
        tm.stages["render"] += t1 - t0
        tm.stages["segment"] += t2 - t1
        tm.stages["events"] += t3 - t2
        self.last_blobs, self.last_side, self.last_frame = blobs, side, stock[0]
        return Observation(
            t=t,
            stock=counts,
            uncertain=uncertain,
            hovers=hovers,
            user_side=side,  # type: ignore[arg-type]
            in_hand=in_hand,
            hand=self.hand_position,
            intent=intent,
            intent_evidence=self.intent.evidence,
            intent_progress=self.intent.progress,
        )

    def _blobs(self, cam: Camera, rgb: NDArray[Any], heights: NDArray[np.float64]) -> list[Blob]:
        return segment(rgb, heights, self.block_ranges, cam, band=BLOCK_BAND, min_area=self.min_area)

    def _stock(
        self, t: float, blobs: list[Blob], heights: NDArray[np.float64]
    ) -> tuple[dict[str, int], tuple[str, ...]]:
        """Stock counts of the slots seen clearly, and the colours some unsure slot may hold."""
        current = {(p, b.color) for b in blobs if (p := self._place_of(b.x, b.y)) is not None}
        pooled = self.pool.update(frozenset(current))
        self.last_seen = set(pooled)
        settled = len(self.pool.frames) >= self.pool.n
        for name, slot in self.slots.items():
            u0, v0 = self._slot_px[name]
            window = heights[max(0, v0 - 4) : v0 + 5, max(0, u0 - 4) : u0 + 5]
            if window.size and window.max() > OCCLUDED_ABOVE:
                slot.touched = True
                continue  # hidden: keep what was last seen
            colours = {c for p, c in pooled if p == name}
            if len(colours) == 1:
                slot.color, slot.known, slot.seen_at, slot.touched = colours.pop(), True, t, False
            elif not colours and settled and (slot.touched or not slot.known):
                slot.color, slot.known, slot.seen_at, slot.touched = None, True, t, False
            # else: detections disagree, or a block went unseen with nothing over its slot (a
            # missed detection, not a removal): keep the belief, but it grows unsure
        counts = dict.fromkeys(self.flags.inventory, 0)
        unsure: set[str] = set()
        for name, slot in self.slots.items():
            if slot.known and slot.color is not None:
                counts[slot.color] = counts.get(slot.color, 0) + 1
            if not slot.known or t - slot.seen_at > UNSURE_AFTER:
                unsure.add(slot.color or self.plan[name])  # what it held, or what belongs there
        return counts, tuple(sorted(unsure))

    def _hand(self, rgb: NDArray[Any], points: NDArray[np.float64]) -> tuple[float, float, float] | None:
        mask = self._skin(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), points[..., 2])
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
        if n < 2:
            return None
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[best, cv2.CC_STAT_AREA] < HAND_MIN_PX:
            return None  # specks (noise, mixed pixels at edges) are not a hand
        return tuple(float(c) for c in points[labels == best].mean(axis=0))  # type: ignore[return-value]

    def _hovers(self, t: float, rgb: NDArray[Any], heights: NDArray[np.float64]) -> tuple[HoverEvent, ...]:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        hand_mask = self._skin(hsv, heights)
        events = []
        for color, window in self.windows.items():
            visible = coverage(hsv, heights, self.ranges[color], window, SIGNAL_BAND)
            u0, v0, u1, v1 = window
            near = hand_mask[max(0, v0 - 6) : v1 + 6, max(0, u0 - 6) : u1 + 6].sum() >= NEAR_MIN_PX
            if self.hover[color].update(visible, bool(near)):
                self._seq += 1
                events.append(HoverEvent(color=color, seq=self._seq))
                self.detections.append((t, color))
        return tuple(events)

    def _side(self, points: NDArray[np.float64]) -> str | None:
        """The operator's nearest point to the camera (highest) in the operator's region."""
        xs = [p[0] for p in self.layout.operator.values()]
        pts = points.reshape(-1, 3)
        region = (pts[:, 0] > min(xs) - 0.2) & (pts[:, 0] < max(xs) + 0.3) & (pts[:, 2] > 0.5)
        if not region.any():
            return self.side.update(None)
        i = int(np.argmax(np.where(region, pts[:, 2], -1)))
        return self.side.update(float(pts[i, 1]))

    def _in_hand(self) -> str | None:
        rgb, depth = self.renderer.render(self.front)
        hsv = cv2.cvtColor(self._clean(rgb), cv2.COLOR_RGB2HSV)
        dist = self.front.depth_to_metres(depth)
        above_table = self.front.heights(depth) > 0.06  # the table's brown is close to skin
        skin = (self.ranges[SKIN].mask(hsv) & above_table).astype(np.uint8)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(skin)
        if n < 2:
            return None
        i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        u, v = centroids[i]
        hand_dist = float(np.median(dist[labels == i]))
        r = int(max(stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT]) * 1.6) + 2
        u0, v0 = max(0, int(u) - r), max(0, int(v) - r)
        window = (slice(v0, int(v) + 2 * r), slice(u0, int(u) + r))
        crop, near = hsv[window], np.abs(dist[window] - hand_dist) < 0.12  # at the hand, not behind it
        best, best_area = None, max(3, r // 2)
        for color, rng in self.block_ranges.items():
            area = int((rng.mask(crop) & near).sum())
            if area > best_area:
                best, best_area = color, area
        return best

    def overlay(self) -> list[tuple[str, tuple[int, int, int, int], tuple[int, int, int]]]:
        """The last tick's detections in top-view pixels: (label, (u0, v0, u1, v1), RGB) each.

        Blocks seen (labelled by colour), the crop windows, the signal blocks' hover windows
        (red while covered) and the hand.
        """
        out: list[tuple[str, tuple[int, int, int, int], tuple[int, int, int]]] = []
        for b in self.last_blobs:
            u, v = self.top.project(np.array([[b.x, b.y, b.z]]))[0]
            out.append((b.color, (int(u) - 7, int(v) - 7, int(u) + 7, int(v) + 7), (255, 255, 255)))
        for cam in (self.stock_cam, self.signal_cam, *self.mat_cams.values()):
            u0, v0, u1, v1 = cam.window or (0, 0, 1, 1)
            out.append(("window", (u0, v0, u1, v1), (200, 200, 200)))
        su, sv = self.signal_cam.window[:2] if self.signal_cam.window else (0, 0)
        for color, (u0, v0, u1, v1) in self.windows.items():
            covered = self.hover[color].covered
            box = (su + u0 - 3, sv + v0 - 3, su + u1 + 3, sv + v1 + 3)
            out.append(
                (
                    f"hover {color}" if covered else f"signal {color}",
                    box,
                    (255, 60, 60) if covered else (60, 255, 60),
                )
            )
        if self.hand_position is not None:
            u, v = self.top.project(np.array([self.hand_position]))[0]
            out.append(("hand", (int(u) - 9, int(v) - 9, int(u) + 9, int(v) + 9), (255, 200, 0)))
        return out

    def annotated(self) -> NDArray[Any]:
        """The whole top view, rendered now, with the last tick's detections drawn on it (RGB).

        Perception itself never renders the whole view; this is for recordings.
        """
        rgb, _ = self.renderer.render(self.top)
        img = np.ascontiguousarray(rgb)
        for label, (u0, v0, u1, v1), colour in self.overlay():
            if label == "hand":
                cv2.circle(img, ((u0 + u1) // 2, (v0 + v1) // 2), 9, colour, 1)
                continue
            cv2.rectangle(img, (u0, v0), (u1, v1), colour, 1)
            if label not in ("window",) and not label.startswith(("signal", "hover")):
                cv2.putText(img, label[:2], (u0, v0 - 2), cv2.FONT_HERSHEY_PLAIN, 0.7, colour, 1)
        white = (255, 255, 255)
        cv2.putText(img, f"side: {self.last_side}", (8, 16), cv2.FONT_HERSHEY_PLAIN, 1.0, white, 1)
        return img

    def report(self) -> dict[str, float]:
        return self.timing.report()
