"""``cellbrain costs``: measure what a request, a wrong fetch and a right guess cost in the
simulated cell, for the ``bayes`` policy (``--costs FILE``), and the bound they imply."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..arguments import SEED, whole_number
from ..files import check_output_file


def add_parser(sub: Any) -> None:
    """Add ``costs``."""
    from .cell_options import operator_help

    p = sub.add_parser(
        "costs",
        help="measure anticipation costs in the simulator for the bayes policy (--costs FILE)",
        description=(
            "Seven counterfactual runs over the same seeds on the kinematic cell (fetch right, wait, "
            "fetch wrong then right, fetch wrong then wait; first stripe and later ones) give the "
            "seconds a request and a wrong fetch add to a stripe (cellbrain.sim.cost_calibration). "
            "Prints the costs and the share of the reactive -> oracle gap that any policy seeing "
            "only the flag prior can close at most under them."
        ),
    )
    p.add_argument("--out", metavar="FILE", help="write the costs file (JSON) here, whole or not at all")
    p.add_argument("--flags", metavar="F", help="flag file (default: the packaged flags)")
    p.add_argument("--layout", metavar="FILE", help="cell layout (default: the packaged sim/cell.yaml)")
    p.add_argument("--operator", default="default", help=operator_help())
    p.add_argument("--operator-flags", metavar="FILE", help="the operator draws its flags from this file")
    p.add_argument(
        "--episodes", type=whole_number(2), default=10, metavar="N", help="episodes per run (default 10)"
    )
    p.add_argument("--seed", type=SEED, default=0, metavar="S", help="first seed (default 0)")
    p.add_argument("--json", action="store_true", help="print {costs, bound, out} as one JSON document")
    p.set_defaults(func=cmd_costs)


def cmd_costs(args: argparse.Namespace) -> int:
    from ..assets import default_flags_path
    from ..flags import load_flags
    from ..policies.bayes import prior_bound
    from ..sim import SimConfig, load_layout, profile
    from ..sim.cost_calibration import calibrate_costs

    out = check_output_file(args.out, "--out", folder_exists=True) if args.out else None
    flags = load_flags(args.flags or default_flags_path())
    operator_flags = load_flags(args.operator_flags) if args.operator_flags else None
    config = SimConfig(
        flags=flags,
        rules=None,
        policy="oracle",
        layout=load_layout(args.layout),
        operator=profile(args.operator),
        operator_flags=operator_flags,
        physics="kinematic",
    )
    costs = calibrate_costs(config, episodes=args.episodes, seed=args.seed)
    weights = {n: f.weight for n, f in (operator_flags or flags).flags.items()}
    bound = prior_bound(flags, costs, weights)
    with_intent = prior_bound(flags, costs, weights, intent=True)
    if out is not None:
        costs.save(out)
    doc = json.loads(costs.to_json())
    if args.json:
        print(
            json.dumps(
                {
                    "costs": doc,
                    "prior_bound": bound,
                    "intent_bound": with_intent,
                    "out": str(out) if out else None,
                }
            )
        )
        return 0
    if out is None:
        print(costs.to_json())
        return 0
    rows = [
        f"  {k:<20} first {doc[k]['first']:>6.2f} s   later {doc[k]['next']:>6.2f} s"
        for k in ("request", "wrong", "request_after_wrong", "request_with_intent")
    ]
    print(f"wrote {out} (operator {args.operator!r}, {args.episodes} episodes per run):")
    print("\n".join(rows))
    print(
        f"a policy that sees only the flag prior closes at most {bound['gap_closed']:.0%} of the "
        f"reactive -> oracle gap ({bound['extra_s']:.1f} of {bound['reactive_extra_s']:.1f} s per flag "
        "left); "
        f"one that also reads each request as the hand sets off, at most {with_intent['gap_closed']:.0%}"
    )
    return 0


__all__ = ["add_parser", "cmd_costs"]
