"""The `python -m host` / `robotworks` command line: one subcommand module per concern."""
from __future__ import annotations

import importlib
import logging
import sys
from typing import Sequence

from host.cliutil import Parser, UsageError, common_options

# Each module has register(subparsers, common) adding its subcommands with set_defaults(func=...);
# func(args) returns the exit status. A module that is not there yet is skipped.
COMMAND_MODULES = (
    "host.cli_kinematics",
    "host.cli_motion",
    "host.cli_board",
    "host.cli_plot",
    "host.cli_console",
    "host.cli_stream",
    "host.cli_tasks",
)

log = logging.getLogger("robotworks")


def build_parser() -> Parser:
    parser = Parser(prog="robotworks", description="RobotWorks arm: kinematics, motion, boards.")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log what happens (-vv: also every byte to and from a virtual board)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    common = common_options()
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        mod.register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose > 1 else logging.INFO if args.verbose else logging.WARNING,
                        format="%(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except UsageError as e:
        sys.stderr.write(f"robotworks {args.command}: error: {e}\n")
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
