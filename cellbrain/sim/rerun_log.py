"""``--record DIR --rerun``: an episode as a Rerun recording (``episode_NNN.rrd``).

Entities: ``world/table``, ``world/signals`` (static); per tick on the ``sim_time`` timeline
``world/arm/link_K`` (link frames) and ``world/arm/skeleton``, ``world/tool``, ``world/blocks``,
``world/operator/hand``; ``robot/state`` and ``robot/decisions`` (text logs);
``metrics/separation_m``, ``metrics/margin_m``, ``metrics/tool_speed`` (scalars); with camera
perception, ``camera/top`` (the top view) and ``camera/top/detections`` (boxes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CellbrainError


def import_rerun() -> Any:
    """rerun-sdk, or a one-line error naming the extra to install."""
    try:
        import rerun
    except ImportError:
        raise CellbrainError("--rerun needs rerun-sdk: pip install 'cellbrain[rerun]'") from None
    return rerun


def _rgb(colour: tuple[float, float, float]) -> list[int]:
    return [round(255 * c) for c in colour]


class RerunLog:
    """One episode's Rerun recording, saved to ``path`` as it is logged."""

    def __init__(self, sim: Any, ep: Any, path: Path) -> None:
        rr = self.rr = import_rerun()
        self.sim = sim
        self.rec = rr.RecordingStream("cellbrain", recording_id=f"episode-{ep.index}-seed-{ep.seed}")
        self.rec.save(str(path))
        self.state = ""
        w = sim.world
        self.links = list(range(w.p.getNumJoints(w.robot, physicsClientId=w.client)))
        lay = w.layout
        (cx, cy), (sx, sy), th = lay.table_center, lay.table_size, lay.table_thickness
        self.rec.log(
            "world/table",
            rr.Boxes3D(
                centers=[[cx, cy, -th / 2]], half_sizes=[[sx / 2, sy / 2, th / 2]], colors=[[140, 107, 76]]
            ),
            static=True,
        )
        colours = lay.signal_colors(w.flags)
        if colours:
            self.rec.log(
                "world/signals",
                rr.Boxes3D(
                    centers=[lay.signal_position(i) for i in range(len(colours))],
                    half_sizes=[[lay.signal_size / 2] * 3] * len(colours),
                    colors=[_rgb(lay.color(c)) for c in colours],
                    labels=list(colours),
                ),
                static=True,
            )

    def tick(self, ep: Any, record: Any, row: dict[str, Any], image: Any = None) -> None:
        """Log one tick: the scene, state changes, decisions, scalars, the camera view if given."""
        rr, rec, w = self.rr, self.rec, self.sim.world
        rec.set_time("sim_time", duration=float(record.t))
        p, c = w.p, w.client
        points = []
        for link in self.links:
            state = p.getLinkState(w.robot, link, computeForwardKinematics=True, physicsClientId=c)
            pos, orn = state[4], state[5]
            points.append(pos)
            rec.log(
                f"world/arm/link_{link}", rr.Transform3D(translation=pos, quaternion=rr.Quaternion(xyzw=orn))
            )
        rec.log("world/arm/skeleton", rr.LineStrips3D([points], radii=0.03, colors=[[90, 110, 140]]))
        rec.log("world/tool", rr.Points3D([row["tool"]], radii=0.02, colors=[[255, 160, 0]]))
        blocks = list(w.blocks.values())
        half = w.layout.block_size / 2
        rec.log(
            "world/blocks",
            rr.Boxes3D(
                centers=[w.position(b.body) for b in blocks],
                half_sizes=[[half] * 3] * len(blocks),
                colors=[_rgb(w.layout.color(b.color)) for b in blocks],
                labels=[b.name for b in blocks],
            ),
        )
        rec.log("world/operator/hand", rr.Points3D([row["hand"]], radii=0.045, colors=[[237, 191, 158]]))
        if record.state != self.state:
            self.state = record.state
            rec.log("robot/state", rr.TextLog(record.state))
        for d in row["decisions"]:
            rec.log("robot/decisions", rr.TextLog(d))
        rec.log("metrics/separation_m", rr.Scalars(min(row["separation_m"], 10.0)))
        rec.log("metrics/margin_m", rr.Scalars(min(row["margin_m"], 10.0)))
        rec.log("metrics/tool_speed", rr.Scalars(row["tool_speed"]))
        if image is not None:
            rec.log("camera/top", rr.Image(image))
            boxes = ep.perception.overlay()
            if boxes:
                rec.log(
                    "camera/top/detections",
                    rr.Boxes2D(
                        array=np.array([b for _, b, _ in boxes], dtype=float),
                        array_format=rr.Box2DFormat.XYXY,
                        labels=[label for label, _, _ in boxes],
                        colors=[colour for _, _, colour in boxes],
                    ),
                )

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
