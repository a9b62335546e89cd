"""``cellbrain learn``: train a tabular agent on cellbrain/FlagAssembly-v0 and save it, to run
as ``--policy gym:FILE``."""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from ..arguments import bounded_float, whole_number
from ..files import check_output_file


def add_parser(sub: Any) -> None:
    """Add ``learn``."""
    p = sub.add_parser(
        "learn",
        help="train a tabular agent on cellbrain/FlagAssembly-v0 (run it with --policy gym:FILE)",
        description=(
            "Every-visit Monte Carlo on the kinematic cell, one step per decision point; the agent "
            "file is written when training is done (whole or not at all)."
        ),
    )
    p.add_argument("--out", required=True, metavar="FILE", help="the agent file to write (JSON)")
    p.add_argument("--episodes", type=whole_number(1), default=600, metavar="N", help="default 600")
    p.add_argument("--seed", type=whole_number(0), default=1, metavar="S", help="default 1")
    p.add_argument("--flags", metavar="FILE", help="flag file (default: the packaged flags)")
    p.add_argument(
        "--layout",
        metavar="FILE",
        help="cell layout file (default: the packaged sim/cell.yaml; e.g. one whose palette draws "
        "the flags' colours)",
    )
    p.add_argument(
        "--operator",
        action="append",
        metavar="PROFILE",
        help="operator profile, one drawn per episode (repeat it; default: default)",
    )
    p.add_argument(
        "--epsilon",
        type=bounded_float(0.0, 1.0, "a probability"),
        default=0.2,
        metavar="P",
        help="how often an episode's step explores a random legal action (default 0.2)",
    )
    p.add_argument(
        "--prepare",
        action="store_true",
        help="also learn the prepare actions (wait with the arm above a colour's slots)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON document")
    p.set_defaults(func=cmd_learn)


def cmd_learn(args: argparse.Namespace) -> int:
    from ..gym import FlagAssemblyEnv, train_tabular
    from ..progress import Progress

    out = check_output_file(args.out, "--out", folder_exists=True)  # before training, not after it
    env = FlagAssemblyEnv(args.flags, operators=tuple(args.operator or ("default",)), layout=args.layout)
    t0 = time.perf_counter()
    try:
        with Progress(args.episodes, "episode", desc="learning") as bar:
            agent = train_tabular(
                env,
                args.episodes,
                seed=args.seed,
                epsilon=args.epsilon,
                prepare=args.prepare,
                on_episode=lambda i: bar.update(),
            )
    finally:
        env.close()
    agent.save(out)
    summary = {
        "out": str(out),
        "episodes": args.episodes,
        "states": len(agent.cost),
        "wall_s": round(time.perf_counter() - t0, 1),
        "seed": args.seed,
        "prepare": agent.prepare,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"wrote {out}: {summary['states']} states from {args.episodes} episodes in {summary['wall_s']} s"
        )
    return 0


__all__ = ["add_parser", "cmd_learn"]
