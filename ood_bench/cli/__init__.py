"""The ``ood-bench`` command: run, table, report, list, preview, assets, serve, revla, probe; one module per command.

Bad input (an unknown policy, suite or episode, an argument out of range, a missing asset, a results folder
of another run: any ``OodBenchError``) gives one line on stderr and exit status 2; ``--debug`` shows the
traceback instead. Anything else is a bug: exit status 1.
"""

from __future__ import annotations

import os
import sys

from ..benchmark.errors import OodBenchError
from . import assets, listing, preview, probe, report, revla, run, serve, table
from .common import EXIT_BUG, EXIT_USAGE, Parser

COMMANDS = (run, table, report, listing, preview, assets, serve, revla, probe)  # each adds its sub-command to the parser


def build_parser() -> Parser:
    parser = Parser(prog="ood-bench", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # the reader stopped early (``ood-bench list ... | head``): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # so the interpreter's final flush is quiet
        return 0
    except KeyboardInterrupt:
        print("ood-bench: interrupted; recorded episodes are kept (rerun the same command to resume)", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001
        if args.debug:
            raise
        known = isinstance(err, OodBenchError)
        message = " ".join(str(err).split()) or type(err).__name__
        if not known:
            message = f"{type(err).__name__}: {message} (a bug: rerun with --debug for the traceback)"
        print(f"ood-bench: error: {message}", file=sys.stderr)
        return EXIT_USAGE if known else EXIT_BUG
