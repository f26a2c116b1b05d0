"""CLI subcommand `console`: the jog console, on a board's serial port or a virtual board."""
from __future__ import annotations

import argparse
import logging
import sys

from host.cliutil import UsageError, board_port, load_arm, open_link

log = logging.getLogger("robotworks.console")


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("console", parents=[common], help="jog console (no --port: a virtual board)",
                       description="Jog the arm from the keyboard, or (stdin not a terminal) send each "
                                   "input line and print the answers; exit 1 if any line was refused.")
    p.add_argument("--port", help="serial port of the board (default: start a virtual board)")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--wait", action="store_true",
                   help="batch mode: after each accepted line wait until the arm is Idle again "
                        "(so a motion finishes before the next line), and print the final pose")
    p.add_argument("--view", action="store_true",
                   help="interactive mode: open the live 3D view at start (needs a display; key v)")
    p.add_argument("--pictures", metavar="DIR",
                   help="interactive mode: where the p key saves pictures "
                        "(default $XDG_PICTURES_DIR/robotworks or ~/Pictures/robotworks)")
    # --json (common): batch mode prints one JSON object per input line (host.console.BatchOutput)
    p.set_defaults(func=cmd_console)


def cmd_console(args: argparse.Namespace) -> int:
    from host.console import run_batch
    arm = load_arm(args)
    if args.json and sys.stdin.isatty():
        raise UsageError("--json is for batch mode (input lines from a pipe or a file): one JSON "
                         "object per line sent")
    with board_port(args, "console") as (port, virtual):
        interactive = sys.stdin.isatty()
        link = open_link(port, args.baud, virtual, lambda m: sys.stderr.write(f"[console] {m}\n"),
                         restart=not interactive)     # the console offers Ctrl-D instead
        try:
            if interactive:
                from host.tui import Tui
                tui = Tui(link, arm=arm, pictures=args.pictures)
                if args.view:
                    tui.toggle_view()
                return tui.run()
            return run_batch(link, sys.stdin, sys.stdout, wait=args.wait, json_lines=args.json)
        finally:
            link.close()
