"""``--record DIR``: per episode, a video, a JSONL trace of every arm command and its cause, a
per-tick timeline with its Gantt chart, and (``rerun=True``) a Rerun recording."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..cell import TickRecord
from .episode import Episode, Simulation
from .timeline import Timeline, sample

FRAME_EVERY = 2  # ticks (5 frames per simulated second)
SIZE = (480, 360)


class Recorder:
    """Hooks into a ``Simulation``; writes per episode ``episode_NNN.mp4`` (with the state and
    decisions written on it), ``episode_NNN.jsonl`` (commands), ``episode_NNN_timeline.jsonl``
    (or ``.parquet``: every tick), ``episode_NNN_gantt.png``, and with ``rerun``
    ``episode_NNN.rrd``; ``episode_NNN_camera.mp4`` under camera perception, and with ``frames``
    the camera frames themselves (``episode_NNN_frames/``, :mod:`cellbrain.vision.recording`)."""

    def __init__(
        self,
        sim: Simulation,
        folder: Path,
        *,
        rerun: bool = False,
        timeline: str = "jsonl",
        video: bool = True,
        frames: bool = False,
    ) -> None:
        if rerun:
            from .rerun_log import import_rerun

            import_rerun()  # a missing extra is an error before anything runs
        if timeline == "parquet":
            from ..sweep.store import parquet_modules

            parquet_modules("--timeline parquet")
        self.sim = sim
        self.folder = folder
        self.rerun = rerun
        self.with_video = video  # False: trace and timeline only (much faster)
        self.timeline_format = timeline
        folder.mkdir(parents=True, exist_ok=True)
        self.timeline = Timeline(timeline)
        self.rerun_log: Any = None
        self.current: Episode | None = None
        self.episode: int | None = None
        self.trace: Any = None
        self.video: Any = None
        self.camera_video: Any = None
        self.frames: list[np.ndarray[Any, Any]] = []
        self.commands_seen = 0
        self.ticks = 0
        self.frame_writer: Any = None
        if frames:
            sim.record_frames = self._frame_writer
        sim.on_tick.append(self.on_tick)

    def _frame_writer(self, index: int, cameras: Any) -> Any:
        """The writer of an episode's camera frames (``episode_NNN_frames/``)."""
        from ..vision.recording import FrameWriter

        if self.frame_writer is not None:
            self.frame_writer.close()
        self.frame_writer = FrameWriter(self.folder / f"episode_{index:03d}_frames", cameras)
        return self.frame_writer

    def _open(self, ep: Episode) -> None:
        import cv2

        self.close(frames=False)  # the new episode's frame writer is already open
        self.episode = ep.index
        self.current = ep
        self.commands_seen = 0
        self.ticks = 0
        stem = self.folder / f"episode_{ep.index:03d}"
        self.timeline = Timeline(self.timeline_format)
        if self.rerun:
            from .rerun_log import RerunLog

            self.rerun_log = RerunLog(self.sim, ep, stem.with_suffix(".rrd"))
        self.trace = stem.with_suffix(".jsonl").open("w", encoding="utf-8")
        fourcc = cv2.VideoWriter.fourcc(*"mp4v")
        if self.with_video:
            self.video = cv2.VideoWriter(str(stem.with_suffix(".mp4")), fourcc, 5, SIZE)
        if self.with_video and hasattr(ep.perception, "annotated"):
            top = ep.perception.top
            path = str(stem) + "_camera.mp4"
            self.camera_video = cv2.VideoWriter(path, fourcc, 5, (top.width, top.height))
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
        row = sample(ep, record, self.sim.arm)
        self.timeline.add(row)
        camera = None
        if self.frame_writer is not None:
            self.frame_writer.observation(obs)
        if self.video is not None and self.ticks % FRAME_EVERY == 0:
            frame = np.ascontiguousarray(render(self.sim))
            _caption(frame, row)
            self.video.write(frame[:, :, ::-1].copy())
            self.frames.append(frame)
            if self.camera_video is not None:
                camera = ep.perception.annotated()
                self.camera_video.write(camera[:, :, ::-1].copy())
        if self.rerun_log is not None:
            self.rerun_log.tick(ep, record, row, camera)
        self.ticks += 1

    def close(self, frames: bool = True) -> None:
        """Finish the episode being recorded (its timeline, chart, Rerun file and frames)."""
        if self.current is not None:
            ep = self.current
            title = f"{ep.flag.name} · policy {self.sim.config.policy} · seed {ep.seed} · episode {ep.index}"
            self.timeline.write(self.folder / f"episode_{ep.index:03d}", ep.operator.activity, title)
            self.current = None
        if self.rerun_log is not None:
            self.rerun_log.close()
            self.rerun_log = None
        if self.trace is not None:
            self.trace.close()
            self.trace = None
        if frames and self.frame_writer is not None:
            self.frame_writer.close()
            self.frame_writer = None
        for video in (self.video, self.camera_video):
            if video is not None:
                video.release()
        self.video = self.camera_video = None


def _caption(frame: np.ndarray[Any, Any], row: dict[str, Any]) -> None:
    """Time, state, the operator's task and this tick's decisions, written on a video frame."""
    import cv2

    lines = [f"t {row['t']:6.1f} s  robot: {row['state']}", f"operator: {row['operator'] or 'idle'}"]
    if row["decisions"]:
        lines.append(" ".join(row["decisions"])[:60])
    for i, text in enumerate(lines):
        y = 16 + 15 * i
        cv2.putText(frame, text, (6, y), cv2.FONT_HERSHEY_PLAIN, 1.0, (0, 0, 0), 3)
        cv2.putText(frame, text, (6, y), cv2.FONT_HERSHEY_PLAIN, 1.0, (255, 255, 255), 1)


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
