"""Compare the four anticipation policies in the pybullet flag cell over the same seeds.

Every policy builds the same flags (drawn from the flag set's weights with each seed) with
the same simulated operator; the table shows mean time per flag, explicit requests, wrong
fetches and Hoffman's fluency metrics, and how much of the reactive -> oracle time gap each
policy closes.
"""

from __future__ import annotations

from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.sim.compare import compare_policies


def compare(seeds: range, episodes: int = 2) -> dict[str, dict[str, Any]]:
    """Summary per policy over ``episodes`` episodes for each seed."""
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    return compare_policies(flags, rules, seeds, episodes)


def main(seeds: range = range(3), episodes: int = 2) -> dict[str, dict[str, Any]]:
    out = compare(seeds, episodes)
    print(
        f"{'policy':<12} {'time/flag':>9} {'requests':>8} {'wrong':>6} {'h idle':>6} {'r idle':>6} "
        f"{'conc':>5} {'delay':>5} {'gap closed':>10}"
    )
    for policy, s in out.items():
        print(
            f"{policy:<12} {s['mean_makespan_s']:>8.1f}s {s['mean_explicit_requests']:>8.2f} "
            f"{s['mean_wrong_fetches']:>6.2f} {s['mean_human_idle']:>6.2f} {s['mean_robot_idle']:>6.2f} "
            f"{s['mean_concurrent_activity']:>5.2f} {s['mean_functional_delay']:>5.2f} "
            f"{s['gap_closed']:>10.0%}"
        )
    print(f"flags built: {', '.join(out['reactive']['flags'])}")
    return out


if __name__ == "__main__":
    import argparse

    from cellbrain.arguments import whole_number

    ap = argparse.ArgumentParser(description="Compare the anticipation policies over the same seeds.")
    ap.add_argument("seeds", nargs="?", type=whole_number(1, most=100), default=3, help="1-100, default 3")
    main(range(ap.parse_args().seeds))
