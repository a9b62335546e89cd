"""Camera perception: frames from any ``FrameSource`` -> OpenCV pipeline -> observations.

It knows the cell's layout (where slots, signal blocks, handover mats and the operator's
places are) and sees the scene only through frames: RGB, metric depth and a calibrated camera
(:mod:`cellbrain.vision.frames`), from the simulator, recorded frames or a real camera alike.
Per frame of the ``top`` camera it reads windows at full resolution over the stock, the mats
and the signal blocks, and the whole view at a quarter of the resolution for the hand and the
operator's side; a ``front`` camera, when the source has one, shows the block in the
operator's hand. A source that can (the simulator's renderer) is told which windows are read.

Robustness: each frame is white-balanced so that the table looks as it did at calibration
(gains from the table's median colour; the colours were calibrated on that look; a channel the
sensor may have clipped is anywhere from its darkened value up, ``white_balance``), denoised (3x3
median), and judged with temporal filters. A slot the camera has not seen clearly for
``UNSURE_AFTER`` seconds (hidden, or its detections disagree) is reported as uncertain
(``Observation.uncertain``) instead of guessed, and so is the stock before the first frames.
Without depth (a colour-only camera) height checks are skipped and the side is not judged.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import CellbrainError, ConfigError
from ..flags import FlagSet
from ..intent import IntentEstimator
from ..layout import HANDOVER_HALF, Layout
from ..observations import HoverEvent, Observation
from .blobs import Blob, Heights, coverage, in_band, one_per_block, segment
from .camera import PinholeCamera
from .colour_model import SKIN, Balanced, denoise, mean_colour, table_gains, white_balance
from .frames import Capture, FocusedSource, Frame, FrameSource, Window
from .hover import HoverDetector, Pool, SideDetector

__all__ = ["CameraPerception", "EndOfFrames"]

BLOCK_BAND = (0.03, 0.07)  # heights of a big block's top face (m)
SIGNAL_BAND = (0.012, 0.05)
HAND_BAND = (0.04, 0.5)
ABOVE_TABLE = (0.004, math.inf)  # heights (m) of what stands on the table (a block, a hand)
HAND_PLANE = 0.1  # m: where a hand is taken to be when depth is unknown
OCCLUDED_ABOVE = 0.085  # something this high over a slot hides it
SLOT_TOL = 0.03  # m between a blob and a slot centre
UNSURE_AFTER = 2.0  # s without a clear view before a slot is uncertain
OVERVIEW_SCALE = 4  # the overview reads the top camera at 1/4 of its resolution
FRONT_SCALE = 2  # the front camera at half: a held block is still ~8 px
MIN_BLOCK_FRACTION = 0.15  # of a block's top face: a block half hidden by the arm is still seen
HAND_MIN_PX = 5  # overview pixels of the smallest hand (a 9 cm hand is ~12)
HAND_KEEP_PX = 3  # ... of a hand already tracked, seen again where it was (a dim light darkens half of it)
HAND_GATE = 0.08  # m: how far from its last reading a small blob may be and still be that hand
NEAR_MIN_PX = 8  # full-resolution skin pixels next to a signal block that mean a hand is there
OVER_PX = 10  # the hand's centre within this of a signal block's: the hand is over it
OVER_MIN_PX = 3  # skin pixels over the board that may be a hand over a hidden block (its edge)
FRONT_HAND_MIN_PX = 6  # front-camera pixels (half resolution) of the smallest hand it may see
HELD_FRAMES = 3  # the block in the hand: the colour seen in most of these last frames
MARGIN_PX = 14  # around crops: a hand next to a signal block is seen, blocks are never cut
FACE_PX = 5  # side of the square at a block face's centre whose mean colour names the block
FACE_MIN_PX = 8  # of its pixels showing a block colour, or the pixels' own colour stands


class EndOfFrames(CellbrainError):
    """The frame source has no more frames (a recording or a video ended, a camera closed)."""


@dataclass
class Timing:
    """Seconds spent per stage over ``ticks`` ticks."""

    ticks: int = 0
    stages: dict[str, float] = field(default_factory=lambda: {"read": 0.0, "segment": 0.0, "events": 0.0})

    def report(self) -> dict[str, float]:
        """Mean milliseconds per tick, in all and per stage."""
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


@dataclass(frozen=True)
class View:
    """A window of the top camera: its pixels, its camera, and where it sits in the frame."""

    window: Window
    camera: PinholeCamera


def without_robot(labels: NDArray[np.int16], robot: NDArray[np.bool_] | None) -> NDArray[np.int16]:
    """``labels`` with the robot's own pixels (and the one-pixel rim of mixed colours around
    them) set to -1, none of the colours: nothing of the arm can be a hand."""
    if robot is None or not robot.any():
        return labels
    rim = cv2.dilate(robot.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    out = labels.copy()
    out[rim] = -1
    return out


def could_be_held(
    colour: str, stock: Mapping[str, int], uncertain: Iterable[str], inventory: Mapping[str, int]
) -> bool:
    """Whether a block of ``colour`` can be in the operator's hand: not when every block of it
    is seen in its slot (the operator takes blocks from the handover mats, not the stock)."""
    return colour in uncertain or stock.get(colour, 0) < inventory.get(colour, 0)


class CameraPerception:
    """A ``PerceptionSource`` that sees the cell only through frames of a ``FrameSource``.

    Construction does no I/O; the first ``observe`` reads the first frames.
    """

    def __init__(self, layout: Layout, flags: FlagSet, source: FrameSource) -> None:
        model = layout.colour_model()
        if not model.names:
            raise ConfigError(
                "the cell layout has no calibrated colours for camera perception; "
                "run `cellbrain perception calibrate`",
                path=layout.source,
            )
        signals = layout.signal_colors(flags)
        missing = [c for c in [*signals, SKIN] if c not in model.names]
        if missing:
            raise ConfigError(
                f"no calibrated colour for {', '.join(map(repr, missing))}; re-run "
                "`cellbrain perception calibrate` with this flag set",
                path=layout.source,
            )
        if "top" not in source.cameras:
            raise ConfigError(
                "the frame source has no camera 'top' "
                f"(it has {', '.join(sorted(source.cameras)) or 'none'})",
                path=layout.source,
            )
        self.layout, self.flags, self.source = layout, flags, source
        self.model = model
        self.index = {n: i for i, n in enumerate(model.names)}
        self.block_colours = {c: self.index[c] for c in flags.inventory if c in self.index}
        self.reference = layout.table_rgb
        self.top = source.cameras["top"]
        self.overview = self.top.scaled(OVERVIEW_SCALE)
        front = source.cameras.get("front")
        self.front = front.scaled(FRONT_SCALE) if front is not None else None
        ws = layout.workspace(flags)
        self.slots = {s.block: SlotBelief((s.pose.x, s.pose.y)) for s in ws.slots}
        self.signal_at = layout.signal_positions(flags)
        size = layout.block_size
        self.stock_view = self._view(
            [(x, y, size) for x, y in (b.position for b in self.slots.values())], MARGIN_PX
        )
        self.mat_views = {
            side: self._view(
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
            name: tuple(round(c) for c in self.stock_view.camera.project(np.array([[*s.position, size]]))[0])
            for name, s in self.slots.items()
        }
        self.plan = {s.block: s.color for s in ws.slots}
        self.signal_view = self._view(
            [(x, y, layout.signal_size) for x, y in self.signal_at.values()], MARGIN_PX
        )
        self.intent = IntentEstimator.for_layout(layout, flags)
        self.windows = {
            c: self._window(self.signal_view.camera, x, y, layout.signal_size)
            for c, (x, y) in self.signal_at.items()
        }
        side_px = size * self.top.pixels_per_metre(float(self.top.eye[2]) - size)
        self.min_area = max(4, int(MIN_BLOCK_FRACTION * side_px * side_px))
        self.pool = Pool(3, hold=True)
        self.hover = {c: HoverDetector() for c in signals}
        self.side = SideDetector()
        self.timing = Timing()
        self._seq = 0
        self._focused = False
        self.hand_position: tuple[float, float, float] | None = None
        self._held: list[str | None] = []  # the block in the hand, last frames
        self.detections: list[tuple[float, str]] = []  # (t, colour) of every hover reported
        self.last_seen: set[tuple[str, str]] = set()
        self.last_blobs: list[Blob] = []
        self.last_side: str | None = None
        self.last_capture: Capture | None = None
        self.gains: NDArray[np.float32] | None = None

    # -- geometry -----------------------------------------------------------------------

    def _view(self, points: list[tuple[float, float, float]], margin: int) -> View:
        uv = self.top.project(np.array(points))
        w, h = self.top.width, self.top.height
        u0, v0 = (int(c) for c in np.clip(np.floor(uv.min(axis=0)) - margin, 0, None))
        u1, v1 = (int(c) for c in np.ceil(uv.max(axis=0)) + margin + 1)
        window = (u0, v0, min(w, u1), min(h, v1))
        return View(window, self.top.crop(*window))

    @staticmethod
    def _window(cam: PinholeCamera, x: float, y: float, z: float) -> Window:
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

    def _focus(self) -> None:
        """Tell a source that can use it which windows are read at full resolution."""
        self._focused = True
        if isinstance(self.source, FocusedSource):
            views = [self.stock_view, self.signal_view, *self.mat_views.values()]
            self.source.focus("top", [v.window for v in views], OVERVIEW_SCALE)
            if self.front is not None:
                self.source.focus("front", [], FRONT_SCALE)

    # -- images -------------------------------------------------------------------------

    def _look(
        self, frame: Frame, view: View, *, robot_free: bool = False
    ) -> tuple[NDArray[np.int16], Heights, Balanced]:
        """(colour labels; heights; the pixels, white-balanced and denoised) of one window of
        the top frame; ``robot_free``: the robot's own pixels and their rim are no colour (where
        a hand is looked for: the rim would take pixels from a block beside the arm)."""
        u0, v0, u1, v1 = view.window
        clean = white_balance(denoise(frame.rgb[v0:v1, u0:u1]), self.gains)
        heights = None if frame.depth is None else view.camera.heights(frame.depth[v0:v1, u0:u1])
        labels = clean.classify(self.model, in_band(heights, ABOVE_TABLE, clean.rgb.shape[:2]))
        if robot_free and frame.robot is not None:
            labels = without_robot(labels, frame.robot[v0:v1, u0:u1])
        return labels, heights, clean

    def _skin(self, labels: NDArray[np.int16], heights: Heights) -> NDArray[np.bool_]:
        """Skin-coloured pixels at a hand's heights."""
        out: NDArray[np.bool_] = (labels == self.index[SKIN]) & in_band(heights, HAND_BAND, labels.shape)
        return out

    # -- one frame ----------------------------------------------------------------------

    def observe(self, t: float | None = None) -> Observation:
        """The observation of the next frames at time ``t`` (default: the top frame's capture
        time); ``EndOfFrames`` when the source has none."""
        if not self._focused:
            self._focus()
        tm = self.timing
        t0 = time.perf_counter()
        capture = self.source.read()
        if capture is None or "top" not in capture:
            raise EndOfFrames("the frame source has no more frames")
        tm.ticks += 1
        top = capture["top"]
        now = top.t if t is None else t
        over = top.scaled(OVERVIEW_SCALE)
        over_rgb = denoise(over.rgb)
        points = None if over.depth is None else self.overview.points(over.depth)
        over_heights = None if points is None else points[..., 2]
        gains = table_gains(over_rgb, over_heights, self.reference)
        if gains is not None:
            self.gains = gains
        at_hand = in_band(over_heights, HAND_BAND, over_rgb.shape[:2])
        over_labels = white_balance(over_rgb, self.gains).classify(self.model, at_hand)
        over_labels = without_robot(over_labels, over.robot)
        stock = self._look(top, self.stock_view)
        mats = {side: self._look(top, v) for side, v in self.mat_views.items()}
        signal_labels, signal_heights, _ = self._look(top, self.signal_view, robot_free=True)
        t1 = time.perf_counter()
        blobs = self._blobs(self.stock_view, *stock)
        for side, view in self.mat_views.items():
            blobs += self._blobs(view, *mats[side])
        blobs = one_per_block(blobs, self.layout.block_size)
        counts, uncertain = self._stock(now, blobs, stock[1])
        t2 = time.perf_counter()
        self.hand_position = self._hand(over_labels, points)
        intent = self.intent.update(now, self.hand_position)
        hovers = self._hovers(now, signal_labels, signal_heights)
        user_side = self._side(points)
        held = self._in_hand(capture)
        self._held = [*self._held[-(HELD_FRAMES - 1) :], held]
        # a block in the hand is one seen in most of the last frames: noise, or a glimpse of
        # something behind the hand, does not start a flag
        in_hand = held if held is not None and self._held.count(held) > HELD_FRAMES // 2 else None
        if in_hand is not None and not could_be_held(in_hand, counts, uncertain, self.flags.inventory):
            in_hand = None  # every block of that colour is seen in its slot: something dark, not a block
        t3 = time.perf_counter()
        tm.stages["read"] += t1 - t0
        tm.stages["segment"] += t2 - t1
        tm.stages["events"] += t3 - t2
        self.last_blobs, self.last_side, self.last_capture = blobs, user_side, capture
        return Observation(
            t=now,
            stock=counts,
            uncertain=uncertain,
            hovers=hovers,
            user_side=user_side,  # type: ignore[arg-type]
            in_hand=in_hand,
            hand=self.hand_position,
            hand_t=top.t,
            intent=intent,
            intent_evidence=self.intent.evidence,
            intent_progress=self.intent.progress,
        )

    def _blobs(self, view: View, labels: NDArray[np.int16], heights: Heights, clean: Balanced) -> list[Blob]:
        """The blocks of one window, each named by its face (``_face_colour``)."""
        found = segment(
            labels,
            self.block_colours,
            heights,
            view.camera,
            band=BLOCK_BAND,
            min_area=self.min_area,
            top=self.layout.block_size,
            offset=view.window[:2],
        )
        return [self._face_colour(clean, view, b) for b in found]

    def _face_colour(self, clean: Balanced, view: View, blob: Blob) -> Blob:
        """``blob`` with the colour of its face's mean: pixels close to two colours (yellow
        and gold under a bright light, its noise spreading them across the border) split a
        block's face between them; their mean is the block's colour, the pixels' votes are
        not. The mean is taken over the face's centre (``FACE_PX`` square) where its pixels
        show a block colour (a hand or the arm over part of it stays out), in ``clean``, the
        pixels of ``view`` as ``_look`` cleaned them."""
        u, v, half = round(blob.u) - view.window[0], round(blob.v) - view.window[1], FACE_PX // 2
        face = clean[max(0, v - half) : v + half + 1, max(0, u - half) : u + half + 1]
        if face.rgb.shape[:2] != (FACE_PX, FACE_PX):
            return blob  # at the window's edge
        name = mean_colour(face, self.model, self.block_colours, FACE_MIN_PX)
        return blob if name is None or name == blob.color else replace(blob, color=name)

    def _stock(self, t: float, blobs: list[Blob], heights: Heights) -> tuple[dict[str, int], tuple[str, ...]]:
        """Stock counts of the slots seen clearly, and the colours some unsure slot may hold."""
        current = {(p, b.color) for b in blobs if (p := self._place_of(b.x, b.y)) is not None}
        pooled = self.pool.update(frozenset(current))
        self.last_seen = set(pooled)
        settled = len(self.pool.frames) >= self.pool.n
        for name, slot in self.slots.items():
            u0, v0 = self._slot_px[name]
            if heights is not None:
                window = heights[max(0, v0 - 4) : v0 + 5, max(0, u0 - 4) : u0 + 5]
                if window.size and window.max() > OCCLUDED_ABOVE:
                    slot.touched = True
                    continue  # hidden: keep what was last seen
            colours = {c for p, c in pooled if p == name}
            if len(colours) == 1:
                slot.color, slot.known, slot.seen_at, slot.touched = colours.pop(), True, t, False
            elif not colours and settled and self._block_there(heights, u0, v0):
                # a block stands in the slot but shows none of the colours (a light that
                # saturates it): it is the colour the slot was stocked with
                slot.color, slot.known, slot.seen_at, slot.touched = self.plan[name], True, t, False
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
                # what it was last seen to hold, and what belongs there (a close colour may
                # have been taken for it)
                unsure.update(c for c in (slot.color, self.plan[name]) if c is not None)
        return counts, tuple(sorted(unsure))

    @staticmethod
    def _block_there(heights: Heights, u: int, v: int) -> bool:
        """Whether the 3 x 3 pixels at a slot's centre (in the stock window) are all at the
        height of a block's top face."""
        if heights is None:
            return False
        centre = heights[max(0, v - 1) : v + 2, max(0, u - 1) : u + 2]
        return bool(centre.size) and bool(((centre > BLOCK_BAND[0]) & (centre < BLOCK_BAND[1])).all())

    def _hand(
        self, labels: NDArray[np.int16], points: NDArray[np.float64] | None
    ) -> tuple[float, float, float] | None:
        """The largest skin-coloured blob at a hand's heights, if it is big enough to be a hand."""
        mask = self._skin(labels, None if points is None else points[..., 2])
        n, components, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
        if n < 2:
            return None
        areas = stats[1:, cv2.CC_STAT_AREA]
        best = 1 + int(np.argmax(areas))
        if stats[best, cv2.CC_STAT_AREA] >= HAND_MIN_PX:
            return self._blob_position(best, components, centroids, points)
        # specks (noise, mixed pixels at edges) are not a hand, but the hand seen last tick,
        # seen again where it was with fewer pixels (under a dim light), is still that hand
        last = self.hand_position
        if last is None:
            return None
        for i in 1 + np.argsort(-areas):
            if stats[i, cv2.CC_STAT_AREA] < HAND_KEEP_PX:
                break
            where = self._blob_position(int(i), components, centroids, points)
            if math.dist(where, last) <= HAND_GATE:
                return where
        return None

    def _blob_position(
        self,
        index: int,
        components: NDArray[Any],
        centroids: NDArray[Any],
        points: NDArray[np.float64] | None,
    ) -> tuple[float, float, float]:
        """Where in the cell overview blob ``index`` is (the mean of its points)."""
        if points is None:
            cu, cv = (float(c) for c in centroids[index])
            return self.overview.on_plane(cu, cv, HAND_PLANE)
        return tuple(float(c) for c in points[components == index].mean(axis=0))  # type: ignore[return-value]

    def _hovers(self, t: float, labels: NDArray[np.int16], heights: Heights) -> tuple[HoverEvent, ...]:
        hand_mask = self._skin(labels, heights)
        under = self._under_hand(hand_mask)
        events = []
        for color, window in self.windows.items():
            visible = coverage(labels, self.index[color], heights, window, SIGNAL_BAND)
            u0, v0, u1, v1 = window
            near = hand_mask[max(0, v0 - 6) : v1 + 6, max(0, u0 - 6) : u1 + 6].sum() >= NEAR_MIN_PX
            if self.hover[color].update(visible, bool(near), under == color):
                self._seq += 1
                events.append(HoverEvent(color=color, seq=self._seq))
                self.detections.append((t, color))
        return tuple(events)

    def _under_hand(self, hand_mask: NDArray[np.bool_]) -> str | None:
        """The signal block under the centre of the hand's pixels over the signal board (the
        nearest, within ``OVER_PX``), if the hand is there."""
        vs, us = np.nonzero(hand_mask)
        if len(us) < OVER_MIN_PX:
            return None
        cu, cv = float(us.mean()), float(vs.mean())
        dist = {c: math.hypot(w[0] + 1 - cu, w[1] + 1 - cv) for c, w in self.windows.items()}
        best = min(dist, key=dist.__getitem__)
        return best if dist[best] <= OVER_PX else None

    def _side(self, points: NDArray[np.float64] | None) -> str | None:
        """The operator's nearest point to the camera (highest) in the operator's region."""
        if points is None:
            return self.side.update(None)
        xs = [p[0] for p in self.layout.operator.values()]
        pts = points.reshape(-1, 3)
        region = (pts[:, 0] > min(xs) - 0.2) & (pts[:, 0] < max(xs) + 0.3) & (pts[:, 2] > 0.5)
        if not region.any():
            return self.side.update(None)
        i = int(np.argmax(np.where(region, pts[:, 2], -1)))
        return self.side.update(float(pts[i, 1]))

    def _in_hand(self, capture: Capture) -> str | None:
        if self.front is None or "front" not in capture:
            return None
        frame = capture["front"].scaled(FRONT_SCALE)
        depth = frame.depth
        # the table's brown is close to skin: only what stands above the table, and only real
        # surfaces (a pixel at the far end of the depth range returned nothing)
        above = None
        if depth is not None:
            surface = (depth > 0) & (depth < self.front.far * 0.99)
            above = surface & (self.front.heights(depth) > 0.06)
        clean = white_balance(denoise(frame.rgb), self.gains)
        labels = without_robot(clean.classify(self.model, above), frame.robot)
        skin = (labels == self.index[SKIN]) & (above if above is not None else True)
        n, components, stats, centroids = cv2.connectedComponentsWithStats(skin.astype(np.uint8))
        if n < 2:
            return None
        i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[i, cv2.CC_STAT_AREA] < FRONT_HAND_MIN_PX:
            return None  # specks are not a hand
        u, v = centroids[i]
        r = int(max(stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT]) * 1.6) + 2
        u0, v0 = max(0, int(u) - r), max(0, int(v) - r)
        window = (slice(v0, int(v) + 2 * r), slice(u0, int(u) + r))
        crop = labels[window]
        near: NDArray[np.bool_] | bool = True
        if depth is not None and above is not None:
            hand_dist = float(np.median(depth[components == i]))
            # at the hand, not behind it, and off the table (a mat or a block lying there)
            near = (np.abs(depth[window] - hand_dist) < 0.12) & above[window]
        best, best_area = None, max(3, r // 2)
        for color, index in self.block_colours.items():
            area = int(((crop == index) & near).sum())
            if area > best_area:
                best, best_area = color, area
        return best

    def overlay(self) -> list[tuple[str, tuple[int, int, int, int], tuple[int, int, int]]]:
        """The last tick's detections in top-view pixels: (label, (u0, v0, u1, v1), RGB) each.

        Blocks seen (labelled by colour), the windows read, the signal blocks' hover windows
        (red while covered) and the hand.
        """
        out: list[tuple[str, tuple[int, int, int, int], tuple[int, int, int]]] = []
        for b in self.last_blobs:
            u, v = b.u, b.v
            out.append((b.color, (int(u) - 7, int(v) - 7, int(u) + 7, int(v) + 7), (255, 255, 255)))
        for view in (self.stock_view, self.signal_view, *self.mat_views.values()):
            out.append(("window", view.window, (200, 200, 200)))
        su, sv = self.signal_view.window[:2]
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
        """The last top frame with the last tick's detections drawn on it (RGB)."""
        if self.last_capture is None:
            raise CellbrainError("nothing observed yet: call observe() first")
        img = np.ascontiguousarray(self.last_capture["top"].rgb.copy())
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
        """Where the time went (``Timing.report``)."""
        return self.timing.report()

    def close(self) -> None:
        """Release the frame source (a camera device, a video file)."""
        close = getattr(self.source, "close", None)
        if callable(close):
            close()
