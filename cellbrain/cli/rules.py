"""`cellbrain rules generate`: rules that rank like the probability table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..files import check_output_file, write_atomic
from .parsing import CommandParser


def cmd_rules_generate(args: argparse.Namespace) -> int:
    from ..flags import load_flags
    from ..generate import render

    if args.output is not None:
        check_output_file(args.output, "-o")
    flags = load_flags(args.flags)
    text = render(flags, include_first=not args.no_first)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    if out.resolve() == Path(args.flags).resolve():
        raise ConfigError(f"refusing to overwrite the flag file {args.flags} with rules", path=out)
    write_atomic(out, text)
    print(f"wrote {out}", file=sys.stderr)
    return 0


def add_parser(sub: Any) -> None:
    """Add the command to the subparsers ``sub``."""
    rules = sub.add_parser("rules", help="work with rule files")
    rsub = rules.add_subparsers(dest="rules_command", required=True, parser_class=CommandParser)
    g = rsub.add_parser("generate", help="write rules that rank like the probability table")
    g.add_argument("flags", metavar="FLAGS")
    g.add_argument("-o", "--output", metavar="OUT", help="write here (atomically) instead of stdout")
    g.add_argument("--no-first", action="store_true", help="no rules for the first stripe")
    g.set_defaults(func=cmd_rules_generate)
