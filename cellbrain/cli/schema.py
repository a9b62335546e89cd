"""`cellbrain schema`: the JSON Schema of a file format, for editors."""

from __future__ import annotations

import argparse
import json
from typing import Any


def cmd_schema(args: argparse.Namespace) -> int:
    from ..schema import SCHEMAS

    print(json.dumps(SCHEMAS[args.format](), indent=2))
    return 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    p = sub.add_parser("schema", help="print the JSON Schema of a file format")
    p.add_argument("format", choices=("flags", "rules"))
    p.set_defaults(func=cmd_schema)
