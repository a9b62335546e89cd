"""``--record DIR``: a video of a camera view and a JSONL trace of every arm command and its cause."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..cell import TickRecord
from .episode import Episode, Simulation

FRAME_EVERY = 2  # ticks (5 frames per simulated second)
SIZE = (480, 360)


class Recorder:
    """Hooks into a ``Simulation``; writes ``episode_NNN.mp4`` and ``episode_NNN.jsonl``."""

    def __init__(self, sim: Simulation, folder: Path) -> None:
        self.sim = sim
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.episode: int | None = None
        self.trace: Any = None
        self.video: Any = None
        self.camera_video: Any = None
        self.frames: list[np.ndarray[Any, Any]] = []
        self.commands_seen = 0
        self.ticks = 0
        sim.on_tick.append(self.on_tick)

    def _open(self, ep: Episode) -> None:
        import cv2

        self.close()
        self.episode = ep.index
        self.commands_seen = 0
        self.ticks = 0
        stem = self.folder / f"episode_{ep.index:03d}"
        self.trace = stem.with_suffix(".jsonl").open("w", encoding="utf-8")
        fourcc = cv2.VideoWriter.fourcc(*"mp4v")
        self.video = cv2.VideoWriter(str(stem.with_suffix(".mp4")), fourcc, 5, SIZE)
        if hasattr(ep.perception, "annotated"):
            spec = ep.perception.top.spec
            path = str(stem) + "_camera.mp4"
            self.camera_video = cv2.VideoWriter(path, fourcc, 5, (spec.width, spec.height))
        self._write(
            {"event": "start", "flag": ep.flag.name, "stripes": list(ep.flag.stripes), "seed": ep.seed}
        )

    def _write(self, doc: dict[str, Any]) -> None:
        self.trace.write(json.dumps(doc, sort_keys=True) + "\n")

    def on_tick(self, ep: Episode, record: TickRecord) -> None:
        if ep.index != self.episode:
            self._open(ep)
        machine = ep.cell.machine
        obs = record.observation
        facts = {
            "stock": obs.stock,
            "hovers": [h.color for h in obs.hovers],
            "user_side": obs.user_side,
            "safety_clear": record.safety.clear,
            "delivered": list(ep.cell.memory.delivered),
            "rejected": list(ep.cell.memory.rejected),
        }
        decisions = [{"kind": type(d).__name__, **d.as_dict()} for d in record.decisions]
        for cmd in machine.commands[self.commands_seen :]:
            pose = None if cmd.pose is None else [round(v, 4) for v in (cmd.pose.x, cmd.pose.y, cmd.pose.z)]
            self._write(
                {
                    "t": round(cmd.t, 3),
                    "command": cmd.name,
                    "pose": pose,
                    "state": cmd.state,
                    "cause": cmd.cause,
                    "decisions": decisions,
                    "facts": facts,
                }
            )
        self.commands_seen = len(machine.commands)
        for tr in record.transitions:
            self._write({"t": round(tr.t, 3), "transition": [tr.source, tr.target], "why": tr.why})
        if self.ticks % FRAME_EVERY == 0:
            frame = render(self.sim)
            self.video.write(frame[:, :, ::-1].copy())
            self.frames.append(frame)
            if self.camera_video is not None:
                self.camera_video.write(ep.perception.annotated()[:, :, ::-1].copy())
        self.ticks += 1

    def close(self) -> None:
        if self.trace is not None:
            self.trace.close()
            self.trace = None
        for video in (self.video, self.camera_video):
            if video is not None:
                video.release()
        self.video = self.camera_video = None


def render(sim: Simulation, size: tuple[int, int] = SIZE) -> np.ndarray[Any, Any]:
    """An RGB image of the cell from above and behind the operator (TinyRenderer, headless)."""
    w = sim.world
    p = w.p
    view = p.computeViewMatrix(
        cameraEyePosition=(0.55, -1.75, 1.65),
        cameraTargetPosition=(0.35, 0.3, 0.0),
        cameraUpVector=(0, 0, 1),
        physicsClientId=w.client,
    )
    proj = p.computeProjectionMatrixFOV(
        fov=50, aspect=size[0] / size[1], nearVal=0.05, farVal=6.0, physicsClientId=w.client
    )
    _, _, rgba, _, _ = p.getCameraImage(
        size[0], size[1], view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=w.client
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(size[1], size[0], 4)[:, :, :3]
