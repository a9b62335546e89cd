"""Anticipation policies against each other: every policy x operator profile x flag set over
the same seeds, with 95 % confidence intervals (gap closed, makespan / oracle makespan,
requests, wrong fetches, Hoffman's fluency metrics), the bounds the measured costs imply (the
prior alone; the prior and a perfect reading of the moving hand), the intent estimate's
accuracy against the fraction of the reach (``benchmarks/intent.py``), and a learning curve of
``learned`` against the static table for an operator whose habits the flag file does not know.
Prints one JSON document and writes ``anticipation.png`` and ``anticipation_learning.png``.

    python benchmarks/anticipation.py [--seeds 20] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
POLICIES = ("reactive", "probability", "rules", "learned", "expected", "bayes", "oracle")
FIRST_SEED = 1000  # the benchmark's own seeds; the issue's protocol starts at 101 (default cell)
ISSUE_SEED = 101
PROFILES = ("default", "hasty", "careful")
METRICS = (
    "explicit_requests",
    "wrong_fetches",
    "human_idle",
    "robot_idle",
    "concurrent_activity",
    "functional_delay",
)


def flag_sets() -> dict[str, Path]:
    from cellbrain.assets import default_flags_path

    return {"default": default_flags_path(), "long": HERE / "long_flags.yaml"}


def run_cell(job: tuple[str, str, str, int, int]) -> dict[str, Any]:
    """Every seed of one (policy, profile, flag set): per-episode figures; for ``bayes`` also
    its measured costs (seeds 0-9, none of the benchmark's) and the bounds they imply."""
    import dataclasses

    import cellbrain
    from cellbrain.generate import rules_from_flags
    from cellbrain.policies.bayes import prior_bound
    from cellbrain.sim import SimConfig, Simulation, profile
    from cellbrain.sim.cost_calibration import measured_costs

    policy, prof, fset, seeds, first = job
    flags = cellbrain.load_flags(flag_sets()[fset])
    rules = rules_from_flags(flags)
    out: dict[str, Any] = {"policy": policy, "profile": prof, "flags": fset, "first_seed": first}
    with tempfile.TemporaryDirectory() as tmp:
        config = SimConfig(
            flags=flags, rules=rules, policy=policy, operator=profile(prof), store=f"sqlite:///{tmp}/c.db"
        )
        if policy == "bayes":
            costs = measured_costs(config)
            config = dataclasses.replace(config, costs=costs)
            out["costs"] = json.loads(costs.to_json())
            out["bound"] = {
                "prior_only": prior_bound(flags, costs),
                "prior_and_perfect_intent": prior_bound(flags, costs, intent=True),
            }
        with Simulation(config) as sim:
            out["episodes"] = [sim.run_episode(i, first + i) for i in range(seeds)]
    return out


def ci(values: list[float]) -> list[float]:
    """Mean and the half-width of its 95 % confidence interval (normal approximation)."""
    a = np.asarray(values, dtype=float)
    half = 1.96 * a.std(ddof=1) / np.sqrt(len(a)) if len(a) > 1 else 0.0
    return [round(float(a.mean()), 4), round(float(half), 4)]


def gap_closed(
    policy: list[float], reactive: list[float], oracle: list[float], rng: np.random.Generator
) -> list[float]:
    """Share of the reactive -> oracle makespan gap closed, and a 95 % bootstrap interval half-width."""
    p, r, o = (np.asarray(x, dtype=float) for x in (policy, reactive, oracle))

    def closed(idx: np.ndarray) -> float:
        gap = r[idx].mean() - o[idx].mean()
        return float((r[idx].mean() - p[idx].mean()) / gap) if gap else 0.0

    boots = [closed(rng.integers(0, len(p), len(p))) for _ in range(1000)]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return [round(closed(np.arange(len(p))), 4), round(float(hi - lo) / 2, 4)]


def learning_curve(episodes: int, out: Path) -> dict[str, Any]:
    """learned vs the static table for an operator who builds Peru nine times in ten."""
    import cellbrain
    from cellbrain.assets import default_flags_path, default_rules_path
    from cellbrain.flags import parse_flags
    from cellbrain.sim import SimConfig, Simulation

    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    text = (
        default_flags_path()
        .read_text()
        .replace("Peru: [red, white, red]", "Peru: {stripes: [red, white, red], weight: 120}")
    )
    skewed = parse_flags(text, "skewed operator")
    curves: dict[str, list[int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for policy in ("probability", "learned"):
            config = SimConfig(
                flags=flags, rules=rules, policy=policy, operator_flags=skewed, store=f"sqlite:///{tmp}/c.db"
            )
            with Simulation(config) as sim:
                curves[policy] = [sim.run_episode(i, 7)["wrong_fetches"] for i in range(episodes)]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.4))
    for policy, ys in curves.items():
        smooth = np.convolve(ys, np.ones(5) / 5, mode="valid")
        ax.plot(range(5, len(ys) + 1), smooth, label=policy)
    ax.set(
        xlabel="episode",
        ylabel="wrong fetches per flag (5-episode mean)",
        title="an operator who mostly builds Peru",
    )
    ax.legend()
    fig.tight_layout()
    png = out / "anticipation_learning.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    late = slice(30, 50)
    return {
        "episodes": episodes,
        "wrong_fetches_31_50": {p: round(float(np.mean(ys[late])), 4) for p, ys in curves.items()},
        "png": str(png),
    }


def plot(doc: dict[str, Any], out: Path) -> Path:
    """Gap closed and wrong fetches per flag of every policy, per profile (default flags), with 95 % CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for ax, (key, label) in zip(
        axes,
        (
            ("gap_closed", "gap closed"),
            ("explicit_requests", "requests / flag"),
            ("wrong_fetches", "wrong fetches / flag"),
        ),
        strict=True,
    ):
        for k, prof in enumerate(PROFILES):
            entry = doc["results"][f"default/{prof}"]
            xs = np.arange(len(POLICIES)) + (k - 1) * 0.27
            ax.bar(
                xs,
                [entry[p][key][0] for p in POLICIES],
                0.27,
                yerr=[entry[p][key][1] for p in POLICIES],
                label=prof,
            )
        ax.set_xticks(range(len(POLICIES)), POLICIES, rotation=35, fontsize=8)
        ax.set_title(label)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"default flags, {doc['seeds']} seeds, 95 % intervals")
    fig.tight_layout()
    png = out / "anticipation.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def main() -> dict[str, Any]:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--curve", type=int, default=50, help="episodes of the learning curve (0: none)")
    parser.add_argument("--profiles", default=",".join(PROFILES), help="operator profiles, comma-separated")
    parser.add_argument("--reach-episodes", type=int, default=30, help="episodes of the intent measure")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    profiles = [p for p in args.profiles.split(",") if p]
    jobs = [(p, prof, f, args.seeds, FIRST_SEED) for f in flag_sets() for prof in profiles for p in POLICIES]
    jobs += [(p, "default", "default", args.seeds, ISSUE_SEED) for p in POLICIES]
    with ProcessPoolExecutor(args.workers) as pool:
        cells = list(pool.map(run_cell, jobs))
    rng = np.random.default_rng(0)
    table: dict[str, Any] = {}
    cases = [(f, prof, FIRST_SEED) for f in flag_sets() for prof in profiles] + [
        ("default", "default", ISSUE_SEED)
    ]
    for f, prof, first in cases:
        mine = [c for c in cells if c["flags"] == f and c["profile"] == prof and c["first_seed"] == first]
        by = {c["policy"]: c["episodes"] for c in mine}
        per = {p: [e["makespan_s"] for e in rows] for p, rows in by.items()}
        entry = {}
        for p, rows in by.items():
            entry[p] = {
                "completed": round(float(np.mean([e["completed"] for e in rows])), 4),
                "makespan_s": ci(per[p]),
                "makespan_over_oracle": ci(
                    [a / b for a, b in zip(per[p], per["oracle"], strict=True) if b > 0]
                ),
                "gap_closed": gap_closed(per[p], per["reactive"], per["oracle"], rng),
                **{m: ci([e[m] for e in rows]) for m in METRICS},
            }
        bayes = next(c for c in mine if c["policy"] == "bayes")
        entry["bound"] = bayes["bound"]
        entry["costs"] = {k: v for k, v in bayes["costs"].items() if k not in ("format", "version")}
        name = f"{f}/{prof}" if first == FIRST_SEED else f"{f}/{prof}/seeds-from-{first}"
        table[name] = entry
        print(
            f"{name}: "
            + ", ".join(f"{p} {entry[p]['gap_closed'][0]:.2f}" for p in POLICIES)
            + f"; bounds {entry['bound']['prior_only']['gap_closed']:.2f} (prior), "
            f"{entry['bound']['prior_and_perfect_intent']['gap_closed']:.2f} (prior + perfect intent)",
            file=sys.stderr,
        )
    curve = learning_curve(args.curve, args.out) if args.curve > 0 else None
    w = curve["wrong_fetches_31_50"] if curve else None

    def best_of(cell: str, target: float) -> dict[str, Any]:
        """The best non-oracle policy of a cell against the target and the cell's bounds."""
        e = table[cell]
        best = max((p for p in POLICIES if p != "oracle"), key=lambda p: e[p]["gap_closed"][0])
        return {
            "policy": best,
            "gap_closed": e[best]["gap_closed"],
            "requests_per_flag": e[best]["explicit_requests"][0],
            "wrong_fetches_per_flag": e[best]["wrong_fetches"][0],
            "target": target,
            "met": e[best]["gap_closed"][0] >= target
            and e[best]["explicit_requests"][0] <= 1.2
            and e[best]["wrong_fetches"][0] <= 0.3,
            "bound_prior_only": e["bound"]["prior_only"]["gap_closed"],
            "bound_prior_and_perfect_intent": e["bound"]["prior_and_perfect_intent"]["gap_closed"],
        }

    sys.path.insert(0, str(HERE))
    from intent import follow  # accuracy vs fraction of the reach, human-like reaches

    reach = {name: follow(name, args.reach_episodes, 2000) for name in ("human", "default")}
    doc: dict[str, Any] = {
        "seeds": args.seeds,
        "intent_accuracy_by_fraction_of_reach": reach,
        "results": table,
        "learning_curve": curve,
        "targets": {
            "default/default": best_of("default/default", 0.8),
            f"default/default/seeds-from-{ISSUE_SEED}": best_of(
                f"default/default/seeds-from-{ISSUE_SEED}", 0.8
            ),
            "long/default": best_of("long/default", 0.7),
            "bayes_never_slower": {
                cell: all(
                    e["bayes"]["makespan_s"][0] - e["bayes"]["makespan_s"][1]
                    <= e[p]["makespan_s"][0] + e[p]["makespan_s"][1]
                    for p in ("probability", "expected")
                )
                for cell, e in table.items()
            },
            "learned_half_the_static_wrong_fetches_31_50": None
            if w is None
            else {
                "value": w["learned"],
                "static": w["probability"],
                "met": w["learned"] <= 0.5 * w["probability"],
            },
        },
    }
    if set(PROFILES) <= set(profiles):
        doc["chart"] = str(plot(doc, args.out))
    return doc


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
