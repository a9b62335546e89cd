"""The options that say what cell to build, shared by ``simulate`` and ``run``."""

from __future__ import annotations

import argparse
import functools
import math
import sys
from dataclasses import replace
from typing import Any

from ..arguments import SEED
from ..errors import CellbrainError


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number above 0, found {text}")
    return value


def load_plugins(args: argparse.Namespace) -> list[Any]:
    """Load ``--plugin`` modules and installed ones, and register what they add."""
    from ..plugins import activate, installed_plugins, load_plugin

    return activate([*installed_plugins(), *(load_plugin(p) for p in getattr(args, "plugin", None) or ())])


FAULTS_HELP = (
    "inject faults, comma-separated: dropout:LOST/EVERY (s), flicker:P, occlusion:R (m), "
    "noise:SIGMA (m), latency:S, crash:perception@T|crash:policy@T, arm@T, "
    "hang:perception@T (run only) "
    "(e.g. dropout:1/2.5,noise:0.01; see docs/faults.md)"
)


def policy_help() -> str:
    """The --policy help, from the registry (plugins add theirs with --plugin)."""
    from ..policies import POLICIES

    return (
        f"{', '.join(POLICIES.names())} (default rules), a plugin's (cellbrain policies --plugin P), "
        "or gym:FILE, an agent trained on cellbrain/FlagAssembly-v0"
    )


@functools.cache
def operator_help() -> str:
    """The --operator help, from the packaged profiles (read once: three commands show it)."""
    from .. import _yaml
    from ..assets import asset

    root = _yaml.load(asset("sim", "operators.yaml"))
    names = sorted(root.value["profiles"].value) if root is not None else []
    return f"operator profile: {', '.join(names)} (default default; sim/operators.yaml)"


def add_cell_options(p: argparse.ArgumentParser) -> None:
    """The options that say what cell to build (``simulate`` and ``run``)."""
    p.add_argument("--flags", metavar="F", help="flag file (default: the packaged flags/default.yaml)")
    p.add_argument(
        "--rules",
        metavar="R",
        help="rule file (default: the packaged rules/default.yaml; with --flags F, rules generated from F)",
    )
    p.add_argument("--policy", default="rules", help=policy_help())
    p.add_argument(
        "--target", metavar="FLAG", help="every episode builds this flag (default: drawn by weight)"
    )
    p.add_argument("--seed", type=SEED, default=0, metavar="S")
    p.add_argument(
        "--perception",
        metavar="NAME",
        help="oracle (default), camera, or a plugin's; run --arm ur: none (default) or a plugin's",
    )
    p.add_argument(
        "--plugin",
        action="append",
        metavar="PATH.py|MODULE",
        help="load a plugin (rules, machine, policies, conditions, perception); repeatable",
    )
    p.add_argument("--operator", default="default", metavar="PROFILE", help=operator_help())
    p.add_argument("--noise", action="store_true", help="add MediaPipe-like hand detection dropouts")
    p.add_argument("--faults", metavar="SPEC", help=FAULTS_HELP)
    p.add_argument("--layout", metavar="FILE", help="cell layout file (default: the packaged sim/cell.yaml)")
    p.add_argument("--realism", metavar="OPTS", help="camera perception: lighting,noise,occlusion")
    p.add_argument("--gui", action="store_true", help="show the pybullet window")
    p.add_argument(
        "--watch",
        action="store_true",
        help="reload the flag, rule and plugin files when they change (the cell keeps its state)",
    )
    p.add_argument(
        "--physics",
        choices=("physics", "kinematic"),
        default="physics",
        help="kinematic: the arm follows its trajectories exactly, no dynamics (much faster)",
    )
    p.add_argument(
        "--engine",
        choices=("auto", "clips", "experta"),
        default="auto",
        help="the rules' backend: clips (CLIPS 6.4, fast; built-in and YAML rules only), experta "
        "(every rule, plugins' Python rules too) or auto: clips where it can run the rules (default)",
    )
    p.add_argument(
        "--store",
        metavar="URL",
        help="learned and expected policies: SQLAlchemy URL of the flag counts to read and add to, e.g. "
        "sqlite:///$XDG_DATA_HOME/cellbrain/flag_counts.db (default: counted in memory, forgotten at exit)",
    )
    p.add_argument("--operator-id", metavar="NAME", help="learned policy: whose counts (default: default)")
    p.add_argument(
        "--costs",
        metavar="FILE",
        help="bayes policy: the costs file of `cellbrain costs` (default: measured before the first "
        "episode, 110 kinematic episodes)",
    )
    p.add_argument(
        "--prior-strength",
        type=positive_float,
        metavar="N",
        help="learned, expected and bayes policies: the flag file's weights count as N built flags "
        "(default 10)",
    )
    p.add_argument(
        "--anticipate-first",
        action="store_true",
        help="probability, rules and learned policies: fetch a flag's first stripe too (default: "
        "the operator asks for it, as in the thesis)",
    )
    p.add_argument(
        "--operator-flags",
        metavar="FILE",
        help="the simulated operator draws its flags from this file's weights",
    )


def sim_config(args: argparse.Namespace, plugins: list[Any]) -> Any:
    """The ``SimConfig`` of ``simulate``'s and ``run``'s cell options (bad input: exit 2)."""
    from ..assets import default_flags_path
    from ..faults import parse_faults
    from ..flags import load_flags
    from ..policies import GYM_PREFIX, POLICIES, make_policy
    from ..policies.costs import Costs
    from ..sim import SimConfig, load_layout, profile
    from ..sim.config import FIRST_STRIPE_POLICIES, LEARNING_POLICIES, simulation_rules
    from ..sim.render import check_realism

    check_realism(args.realism, [args.perception])
    if args.noise and args.perception == "camera":
        raise CellbrainError(
            "--noise drops the oracle's hand readings; --perception camera finds the hand in the "
            "rendered frames: give it --realism lighting,noise,occlusion instead"
        )
    if args.gui:
        from ..sim.world import gui_unavailable

        if (why := gui_unavailable()) is not None:
            raise CellbrainError(why)
    flags = load_flags(args.flags or default_flags_path())
    rules = simulation_rules(flags, flags_file=args.flags, rules_file=args.rules, policy=args.policy)
    if args.flags and not args.rules and args.policy == "rules":
        print(f"cellbrain: no --rules given: using rules generated from {args.flags}", file=sys.stderr)
    if args.target is not None:
        flags.flag(args.target)  # unknown flag: one-line error with a suggestion
    if (args.store or args.operator_id) and args.policy not in LEARNING_POLICIES:
        raise CellbrainError("--store and --operator-id apply to --policy learned, expected or bayes")
    if args.prior_strength is not None and args.policy not in LEARNING_POLICIES:
        raise CellbrainError("--prior-strength applies to --policy learned, expected or bayes")
    if args.anticipate_first and args.policy not in FIRST_STRIPE_POLICIES:
        raise CellbrainError(
            f"--anticipate-first applies to --policy {', '.join(FIRST_STRIPE_POLICIES[:-1])} or "
            f"{FIRST_STRIPE_POLICIES[-1]} (--policy {args.policy} decides that itself)"
        )
    if args.policy == "rules" and rules is not None and not args.anticipate_first:
        for rule in rules.first_stripe_signals():
            print(
                f"cellbrain: note: rule {rule.name!r} ({rules.source}:{rule.line}) is for a flag's "
                "first stripe, which the operator asks for: it fires only with --anticipate-first",
                file=sys.stderr,
            )
    if args.costs and args.policy != "bayes":
        raise CellbrainError("--costs applies to --policy bayes")
    costs = Costs.load(args.costs) if args.costs else None
    operator_flags = load_flags(args.operator_flags) if args.operator_flags else None
    if args.policy.startswith(GYM_PREFIX):
        make_policy(args.policy, flags=flags)  # a bad agent file: file:line:col, exit 2
    else:
        POLICIES.get(args.policy)
    config = SimConfig(
        flags=flags,
        rules=rules,
        policy=args.policy,
        perception=args.perception,
        layout=load_layout(args.layout),
        operator=profile(args.operator),
        noise=args.noise,
        gui=args.gui,
        max_time=getattr(args, "max_time", 240.0),
        realism=args.realism,
        plugins=plugins,
        store=args.store,
        operator_id=args.operator_id or "default",
        prior_strength=10.0 if args.prior_strength is None else args.prior_strength,
        anticipate_first=args.anticipate_first,
        operator_flags=operator_flags,
        physics=args.physics,
        faults=parse_faults(args.faults) if args.faults else None,
        engine=args.engine,
        costs=costs,
    )
    if config.policy == "bayes" and config.costs is None:
        from ..sim.cost_calibration import measured_costs

        config = replace(config, costs=measured_costs(config))
    return config


__all__ = ["FAULTS_HELP", "add_cell_options", "load_plugins", "positive_float", "sim_config"]
