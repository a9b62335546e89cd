"""A per-tick timeline of an episode (JSONL or Parquet) and a Gantt chart of who did what."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

TIMELINE_FORMATS = ("jsonl", "parquet")
IDLE_STATES = frozenset({"idle"})


def sample(ep: Any, record: Any, arm: Any) -> dict[str, Any]:
    """What one tick of ``ep`` looked like: state, decisions, tool, hand, separation."""
    status = arm.status()
    hand = ep.operator.hand
    return {
        "t": round(record.t, 3),
        "state": record.state,
        "transitions": [f"{tr.source}->{tr.target}" for tr in record.transitions],
        "decisions": [_decision(d) for d in record.decisions],
        "tool": [round(v, 4) for v in status.tool],
        "tool_orientation": [round(v, 4) for v in arm.tcp_state()[5]],  # quaternion x, y, z, w
        "tool_speed": round(ep.tool_speed, 4),
        "holding": arm.holding or "",
        "hand": [round(v, 4) for v in hand],
        "hand_seen": record.observation.hand is not None,
        "operator": ep.operator.doing,
        "separation_m": round(ep.separation, 4),
        "margin_m": round(ep.margin, 4),
        "safety": "clear" if record.safety.clear else record.safety.reason,
        "hovers": [h.color for h in record.observation.hovers],
    }


def _decision(d: Any) -> str:
    """A decision as text: its kind and colour, e.g. ``Fetch(green)``."""
    doc = d.as_dict()
    what = doc.get("color") or doc.get("side") or ""
    return f"{type(d).__name__}({what})"


class Timeline:
    """Collects an episode's samples; ``write(stem)`` saves them and the Gantt chart."""

    def __init__(self, fmt: str = "jsonl") -> None:
        if fmt not in TIMELINE_FORMATS:
            raise ValueError(f"timeline format must be one of {TIMELINE_FORMATS}, not {fmt!r}")
        self.fmt = fmt
        self.samples: list[dict[str, Any]] = []
        self.human: list[tuple[float, float, str]] = []

    def add(self, row: dict[str, Any]) -> None:
        self.samples.append(row)

    def write(self, stem: Path, human: Sequence[tuple[float, float, str]], title: str = "") -> list[Path]:
        """``<stem>_timeline.jsonl|parquet`` and ``<stem>_gantt.png``; the paths written."""
        if not self.samples:
            return []
        path = Path(f"{stem}_timeline.{self.fmt}")
        tmp = path.with_name(f".{path.name}.tmp")
        if self.fmt == "jsonl":
            with tmp.open("w", encoding="utf-8") as f:
                for row in self.samples:
                    f.write(json.dumps(row, sort_keys=True) + "\n")
        else:
            from ..sweep.store import parquet_modules

            pa, pq = parquet_modules("--timeline parquet")
            pq.write_table(pa.Table.from_pylist(self.samples), tmp)
        tmp.replace(path)
        gantt = Path(f"{stem}_gantt.png")
        write_gantt(self.samples, human, gantt, title)
        return [path, gantt]


def robot_intervals(samples: Sequence[dict[str, Any]]) -> list[tuple[float, float, str]]:
    """(start, end, state) of each stretch of ticks in one non-idle state."""
    out: list[tuple[float, float, str]] = []
    for row, nxt in zip(samples, [*samples[1:], None], strict=True):
        end = nxt["t"] if nxt is not None else row["t"] + 0.1
        if row["state"] in IDLE_STATES:
            continue
        if out and out[-1][2] == row["state"] and abs(out[-1][1] - row["t"]) < 1e-6:
            out[-1] = (out[-1][0], end, row["state"])
        else:
            out.append((row["t"], end, row["state"]))
    return out


KNOWN_ACTIVITIES = (
    "idle",
    "picking_up",
    "moving_closer",
    "putting_down",
    "stop_side_switch",
    "stop_wrong_guess",
    "protective_stop",
    "fault",
    "hover",
    "take",
    "intrude",
    "walk",
)


def activity_colour(name: str) -> Any:
    """The same colour for the same state or activity in every chart (tab20)."""
    import zlib

    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20")
    if name in KNOWN_ACTIVITIES:
        return cmap(KNOWN_ACTIVITIES.index(name))
    spare = 20 - len(KNOWN_ACTIVITIES)
    return cmap(len(KNOWN_ACTIVITIES) + zlib.crc32(name.encode()) % spare)


def write_gantt(
    samples: Sequence[dict[str, Any]],
    human: Sequence[tuple[float, float, str]],
    path: Path,
    title: str = "",
) -> None:
    """Operator and robot activity as bars over time, the separation margin below them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    robot = robot_intervals(samples)
    human = [(s, e, w.split()[0] if w else "task") for s, e, w in human]  # "take white#1" -> "take"
    labels = sorted({w for _, _, w in human} | {w for _, _, w in robot})
    colour = {w: activity_colour(w) for w in labels}
    fig, (ax, low) = plt.subplots(
        2, 1, figsize=(11, 4.2), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]}
    )
    for lane, intervals in ((1, human), (0, robot)):
        for start, end, what in intervals:
            ax.barh(lane, end - start, left=start, height=0.6, color=colour[what], edgecolor="none")
    for row in samples:
        if row["decisions"]:  # the first decision of the tick, marked above the robot's lane
            ax.plot(row["t"], 0.5, marker="v", color="black", markersize=4)
            ax.annotate(row["decisions"][0], (row["t"], 0.52), fontsize=7, rotation=45)
    ax.set_yticks([0, 1], ["robot", "operator"], fontsize=10)
    if title:
        fig.suptitle(title, fontsize=10, y=0.995)
    handles = [Rectangle((0, 0), 1, 1, color=colour[w]) for w in labels]
    if labels:
        ax.legend(
            handles,
            labels,
            fontsize=8,
            ncol=min(6, len(labels)),
            loc="upper center",
            bbox_to_anchor=(0.5, 1.35),
            frameon=False,
        )
    ts = [r["t"] for r in samples]
    margins = [min(r["margin_m"], 2.0) for r in samples]
    low.plot(ts, margins, lw=0.8, color="tab:red")
    low.axhline(0.0, color="black", lw=0.5)
    low.set_ylabel("margin (m)", fontsize=8)
    low.set_xlabel("simulated time (s)")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)
