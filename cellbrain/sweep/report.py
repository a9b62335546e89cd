"""``cellbrain report``: charts (PNG) and a Markdown table of a sweep's results."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from ..errors import CellbrainError
from ..files import write_atomic

METRICS = (
    ("makespan_s", "makespan (s per flag)"),
    ("explicit_requests", "explicit requests (per flag)"),
    ("wrong_fetches", "wrong fetches (per flag)"),
    ("completed", "completed (fraction of runs)"),
    ("human_idle", "human idle (fraction of makespan)"),
    ("robot_idle", "robot idle (fraction of makespan)"),
    ("concurrent_activity", "concurrent activity (fraction of makespan)"),
    ("functional_delay", "functional delay (fraction of makespan)"),
)
FRACTIONS = {"completed", "human_idle", "robot_idle", "concurrent_activity", "functional_delay"}


def bounds(metric: str) -> tuple[float, float]:
    """The values ``metric`` can take: counts and times are never negative, fractions within 0..1."""
    return (0.0, 1.0) if metric in FRACTIONS else (0.0, math.inf)


def interval(metric: str, value: tuple[float, float]) -> tuple[float, float]:
    """The 95 % interval of ``value`` (mean, half-width) clipped to what ``metric`` can take."""
    mean, ci = value
    low, high = bounds(metric)
    if math.isnan(ci):
        return mean, mean
    return max(low, mean - ci), min(high, mean + ci)


# two-sided 95 % Student t quantiles by degrees of freedom (then the normal's 1.96)
_T95 = {
    **{1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262},
    **{10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 25: 2.060, 30: 2.042, 40: 2.021, 60: 2.000, 120: 1.980},
}


def t95(df: int) -> float:
    """The 95 % two-sided t quantile for ``df`` degrees of freedom (the next tabled ``df`` below)."""
    if df < 1:
        return math.nan
    return _T95[max(k for k in _T95 if k <= df)] if df <= 120 else 1.96


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of its 95 % confidence interval (nan for fewer than 2 values)."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, math.nan
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return mean, t95(n - 1) * sd / math.sqrt(n)


def _axes(rows: list[dict[str, Any]]) -> list[str]:
    """Grid axes besides policy and operator that vary in these rows (they split the groups)."""
    return [a for a in ("flags", "perception", "physics") if len({r.get(a) for r in rows}) > 1]


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per (policy, operator, varying axes): n, failed and mean ± CI of each metric."""
    ok = [r for r in rows if r.get("status") == "ok"]
    axes = ["policy", "operator", *_axes(rows)]
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[tuple(r.get(a) for a in axes)].append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple(str(v) for v in k)):
        members = [r for r in groups[key] if r in ok]
        line: dict[str, Any] = dict(zip(axes, key, strict=True))
        line["n"] = len(members)
        line["failed"] = len(groups[key]) - len(members)
        for metric, _ in METRICS:
            values = [float(r[metric]) for r in members if r.get(metric) is not None]
            line[metric] = mean_ci(values) if values else (math.nan, math.nan)
        out.append(line)
    return out


def _cell(metric: str, value: tuple[float, float]) -> str:
    """``mean ± half-width``, or ``mean [low, high]`` when the interval is clipped to the range."""
    mean, ci = value
    if math.isnan(mean):
        return "–"
    if math.isnan(ci):
        return f"{mean:.3g}"
    low, high = interval(metric, value)
    if low > mean - ci or high < mean + ci:
        return f"{mean:.3g} [{low:.2g}, {high:.2g}]"
    return f"{mean:.3g} ± {ci:.2g}"


def markdown(lines: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table (mean ± 95 % CI half-width)."""
    axes = [k for k in lines[0] if k not in ("n", "failed") and k not in dict(METRICS)]
    head = [*axes, "n", "failed", *(label for _, label in METRICS)]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for line in lines:
        cells = [str(line[a]) for a in axes] + [str(line["n"]), str(line["failed"])]
        cells += [_cell(m, line[m]) for m, _ in METRICS]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _series(line: dict[str, Any]) -> tuple[str, ...]:
    """What one bar colour stands for: the operator and any other varying axis."""
    return tuple(str(v) for k, v in line.items() if k in ("operator", "flags", "perception", "physics"))


def chart(lines: list[dict[str, Any]], metric: str, label: str, path: Path) -> None:
    """Bars of ``metric`` per policy, one colour per operator (and other varying axes), with
    their 95 % intervals clipped to what the metric can take and each bar's n above it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    policies = sorted({line["policy"] for line in lines})
    series = sorted({_series(line) for line in lines})
    axes = [k for k in lines[0] if k in ("operator", "flags", "perception", "physics")]
    width = 0.8 / len(series)
    fig, ax = plt.subplots(figsize=(max(5.5, 1.4 * len(policies) + 2.5), 4.0))
    for i, s in enumerate(series):
        xs, ys, below, above, ns = [], [], [], [], []
        for j, policy in enumerate(policies):
            match = [ln for ln in lines if ln["policy"] == policy and _series(ln) == s]
            if match and not math.isnan(match[0][metric][0]):
                mean = match[0][metric][0]
                low, high = interval(metric, match[0][metric])
                xs.append(j - 0.4 + width * (i + 0.5))
                ys.append(mean)
                below.append(mean - low)
                above.append(high - mean)
                ns.append(match[0]["n"])
        name = " / ".join(Path(v).stem if "/" in v else v for v in s)
        ax.bar(xs, ys, width, yerr=[below, above], capsize=3, label=name)
        for x, y, up, n in zip(xs, ys, above, ns, strict=True):
            ax.annotate(f"n={n}", (x, y + up), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(policies)), policies, fontsize=10)
    ax.set_xlabel("policy")
    ax.set_ylabel(label)
    if bounds(metric)[1] == 1.0:
        ax.set_ylim(0.0, 1.1)
    else:
        ax.set_ylim(bottom=0.0)
    ax.set_title(f"{label}: mean and 95 % interval")
    ax.legend(title=" / ".join(axes), fontsize=8, title_fontsize=8, frameon=False)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def write_report(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``report.md`` and one PNG per metric in ``out``; the paths written."""
    if not rows:
        raise CellbrainError("the results hold no rows: run a sweep into them first")
    lines = summarize(rows)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for metric, label in METRICS:
        path = out / f"{metric}.png"
        chart(lines, metric, label, path)
        written.append(path)
    md = out / "report.md"
    charts = "\n".join(f"![{label}]({metric}.png)" for metric, label in METRICS)
    write_atomic(
        md,
        f"# Sweep report\n\n{len(rows)} runs; mean ± 95 % CI half-width, or mean [low, high] where "
        f"the interval is clipped to what the metric can take (no negative counts, fractions in 0..1).\n\n"
        f"{markdown(lines)}\n{charts}\n",
    )
    written.append(md)
    return written
