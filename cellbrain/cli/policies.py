"""`cellbrain policies`: the registered anticipation policies, with a plugin's."""

from __future__ import annotations

import argparse
from typing import Any

from .cell_options import load_plugins


def cmd_policies(args: argparse.Namespace) -> int:
    from ..policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    load_plugins(args)
    width = max(len(n) for n in POLICIES)
    for name in POLICIES:
        source = POLICY_SOURCES.get(name, "python")
        print(f"{name:<{width}}  {POLICY_HELP.get(name, '')} [{source}]")
    return 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    p = sub.add_parser("policies", help="list the registered anticipation policies")
    p.add_argument("--plugin", action="append", metavar="PATH.py|MODULE", help="also list a plugin's")
    p.set_defaults(func=cmd_policies)
