"""Collaboration fluency metrics (Hoffman 2019) from logged activity intervals."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

Interval = tuple[float, float]


def merge(intervals: Iterable[Interval], t_end: float) -> list[Interval]:
    """Sorted, non-overlapping intervals clipped to [0, t_end]."""
    out: list[Interval] = []
    for s, e in sorted((max(0.0, s), min(t_end, e)) for s, e in intervals):
        if e <= s:
            continue
        if out and s <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], e))
        else:
            out.append((s, e))
    return out


def total(intervals: Sequence[Interval]) -> float:
    return sum(e - s for s, e in intervals)


def overlap(a: Sequence[Interval], b: Sequence[Interval]) -> float:
    i = j = 0
    out = 0.0
    while i < len(a) and j < len(b):
        s, e = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        out += max(0.0, e - s)
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def waits(starts_of: Sequence[Interval], ends_of: Sequence[Interval]) -> float:
    """Time one agent waited for the other: for each of its actions that starts after an idle
    spell, the gap since the other agent's last action ended (if that end fell in the spell)."""
    delay = 0.0
    prev_end = 0.0
    for s, e in starts_of:
        other_ends = [oe for _, oe in ends_of if prev_end <= oe <= s]
        if other_ends:
            delay += s - max(other_ends)
        prev_end = e
    return delay


def fluency(human: Iterable[Interval], robot: Iterable[Interval], t_end: float) -> dict[str, float]:
    """Human idle, robot idle, concurrent activity and functional delay as fractions of t_end."""
    if t_end <= 0:
        return {"human_idle": 0.0, "robot_idle": 0.0, "concurrent_activity": 0.0, "functional_delay": 0.0}
    h, r = merge(human, t_end), merge(robot, t_end)
    delay = waits(h, r) + waits(r, h)
    return {
        "human_idle": round(1 - total(h) / t_end, 4),
        "robot_idle": round(1 - total(r) / t_end, 4),
        "concurrent_activity": round(overlap(h, r) / t_end, 4),
        "functional_delay": round(delay / t_end, 4),
    }


def intervals_from_samples(samples: Sequence[tuple[float, bool]], dt: float) -> list[Interval]:
    """Intervals where a sampled boolean was true (each sample covers [t, t + dt))."""
    out: list[Interval] = []
    start: float | None = None
    for t, on in samples:
        if on and start is None:
            start = t
        elif not on and start is not None:
            out.append((start, t))
            start = None
    if start is not None and samples:
        out.append((start, samples[-1][0] + dt))
    return out
