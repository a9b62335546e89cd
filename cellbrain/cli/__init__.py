"""The ``cellbrain`` command line."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from .. import __version__
from ..arguments import whole_number
from ..errors import CellbrainError, ConfigError
from ..logs import configure
from . import costs, grasp, learn, perception, policies, rules, run, schema, simulate, validate
from .cell_options import add_cell_options
from .parsing import EXIT_BAD_INPUT, CommandParser, OneLineParser, add_global_options

Command = Callable[[argparse.Namespace], int]


def build_parser() -> argparse.ArgumentParser:
    """The ``cellbrain`` command line: one module of ``cellbrain.cli`` per command."""
    parser = OneLineParser(
        prog="cellbrain", description="Run a human-robot collaborative cell from a rule engine."
    )
    parser.add_argument("--version", action="version", version=f"cellbrain {__version__}")
    add_global_options(parser, defaults=True)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=CommandParser)
    validate.add_parser(sub)
    rules.add_parser(sub)
    policies.add_parser(sub)
    simulate.add_parser(sub)
    run.add_parser(sub, add_cell_options)
    learn.add_parser(sub)
    costs.add_parser(sub)
    from ..sweep.command import add_parsers as add_sweep_parsers

    add_sweep_parsers(sub, whole_number)
    perception.add_parser(sub, CommandParser)
    grasp.add_parser(sub)
    schema.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure(args.log_level, json=args.log_json)
    func: Command = args.func
    try:
        return func(args)
    except ConfigError as exc:
        for p in exc.problems:
            print(p, file=sys.stderr)
        return EXIT_BAD_INPUT
    except CellbrainError as exc:
        print(f"cellbrain: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `cellbrain ... --json | head`: the reader has gone, and so do we
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
