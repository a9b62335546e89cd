"""reactive, probability, rules and oracle over the same seeds: time per flag, explicit
requests, wrong fetches, Hoffman's fluency metrics, and the share of the reactive -> oracle
gap each policy closes. Prints JSON and a table; writes a PNG bar chart.

    python benchmarks/policies.py [SEEDS] [--perception oracle|camera] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim.compare import compare_policies

METRICS = (
    ("mean_makespan_s", "time per flag (s)"),
    ("mean_explicit_requests", "explicit requests per flag"),
    ("mean_wrong_fetches", "wrong fetches per flag"),
    ("mean_human_idle", "human idle"),
    ("mean_robot_idle", "robot idle"),
    ("mean_concurrent_activity", "concurrent activity"),
    ("mean_functional_delay", "functional delay"),
)


def plot(result: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    policies = list(result)
    fig, axes = plt.subplots(1, len(METRICS), figsize=(3.0 * len(METRICS), 3.2))
    colours = ["#888888", "#3a78b5", "#4fa35b", "#d08a2c"]
    for ax, (key, label) in zip(axes, METRICS, strict=True):
        ax.bar(policies, [result[p][key] for p in policies], color=colours[: len(policies)])
        ax.set_title(label, fontsize=9)
        ax.tick_params(axis="x", labelrotation=45, labelsize=8)
        ax.tick_params(axis="y", labelsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser()
    ap.add_argument("seeds", nargs="?", type=int, default=8)
    ap.add_argument("--perception", default="oracle")
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args(argv)
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    result = compare_policies(flags, rules, range(args.seeds), perception=args.perception)
    out = Path(args.out)
    plot(result, out / "policies.png")
    for policy, s in result.items():
        print(
            f"{policy:<12} {s['mean_makespan_s']:6.1f} s/flag  {s['mean_explicit_requests']:.2f} requests  "
            f"{s['mean_wrong_fetches']:.2f} wrong  gap closed {s['gap_closed']:.0%}",
            file=sys.stderr,
        )
    doc = {
        "seeds": args.seeds,
        "perception": args.perception,
        "policies": result,
        "chart": str(out / "policies.png"),
    }
    print(json.dumps(doc, indent=2))
    return doc


if __name__ == "__main__":
    main()
