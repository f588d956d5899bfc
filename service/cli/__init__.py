"""The ``scalewatch`` command line: one module per command group, registered by make_parser (and
errors, demo). May import everything in the service; nothing imports it; no command imports another.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from service.cli.errors import EXIT_USAGE, UsageError


def make_parser() -> argparse.ArgumentParser:
    """The ``scalewatch`` parser with every command group (each imported only here)."""
    parser = argparse.ArgumentParser(
        prog="scalewatch",
        description="Scalewatch: wayside wheel-defect (metal scale) monitoring.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from service.cli.simulate import add_simulate

    add_simulate(sub)
    from service.cli.serve import add_commands as add_service_commands

    add_service_commands(sub)
    from service.cli.synth import add_synth

    add_synth(sub)
    from service.cli.upload import add_command as add_upload_command

    add_upload_command(sub)
    from service.cli.library import add_library

    add_library(sub)
    from service.cli.assess import add_assess

    add_assess(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command (the console script ``scalewatch``); its exit code."""
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except UsageError as exc:
        print(f"scalewatch {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
