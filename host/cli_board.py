"""CLI subcommands vboard and flash: a virtual board on a pseudo-terminal, firmware onto a board."""
from __future__ import annotations

import argparse
import sys

from host.cliutil import UsageError, emit


def heap_size(text: str) -> int:
    from host.vboard import parse_size
    try:
        return parse_size(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "vboard", parents=[common], help="the firmware on a virtual board (a pseudo-terminal)",
        description="Run the firmware under the MicroPython unix port with the mock machine "
                    "(sim/), in a folder playing the board's flash, on a pseudo-terminal. The "
                    "first line printed is the serial port (with --json: a JSON object with "
                    "port, flash, heap, pid). Runs until SIGINT/SIGTERM. See docs/vboard.md.")
    p.add_argument("--target", choices=tuple(BOARDS), default="unix",
                   help="what runs the firmware: unix (default) the MicroPython unix port; qemu "
                        "MicroPython's bare-metal build for ARMv6-M under QEMU (docs/board.md); "
                        "pico MicroPython's rp2 firmware in an RP2040 emulator")
    p.add_argument("--chip", choices=("esp32", "rp2"), default="esp32",
                   help="whose pins the simulated arm is wired to (default esp32: its encoder "
                        "is cheap to simulate in real time; rp2 runs the PIO emulator)")
    p.add_argument("--blank", action="store_true",
                   help="start with an empty flash (REPL only), e.g. to try `flash`")
    p.add_argument("--heap", type=heap_size, default=None, metavar="SIZE",
                   help="MicroPython heap as a 32-bit board has it, e.g. 192K (default: 224K, an "
                        "RP2040's 192K plus 32K for the simulated arm, which shares the heap "
                        "here); scaled to the unix port's word size (x2 on 64-bit hosts)")
    p.add_argument("--flash", metavar="DIR",
                   help="keep the flash in DIR (created; filled with the firmware when empty, "
                        "unless --blank); default: a temporary folder removed at exit")
    p.set_defaults(func=cmd_vboard)

    p = sub.add_parser(
        "flash", parents=[common], help="compile and copy the firmware onto a board, check it",
        description="Compile firmware modules with mpy-cross for the board's .mpy version, "
                    "copy them, main.py (source) and the parameters with mpremote, reset the "
                    "board and check that the firmware answers `?`. Works on a real Pico/ESP32 "
                    "and on `vboard`. Exit 1 with a one-line error when it cannot.")
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyACM0 or /dev/pts/5")
    p.add_argument("--mpy", action=argparse.BooleanOptionalAction, default=True,
                   help="compile modules to .mpy (default) or copy .py sources (--no-mpy)")
    p.add_argument("--firmware", metavar="DIR", default=None,
                   help="folder of the firmware sources (default: firmware/)")
    p.add_argument("--cal", action="append", default=[], metavar="FILE",
                   help="a calibration file to copy too (repeatable); servo_cal.json at the "
                        "repository root is copied when it exists")
    p.add_argument("--timeout", type=float, default=20.0, metavar="S",
                   help="seconds to wait for the firmware's status answer after the reset")
    p.add_argument("--no-check", action="store_true",
                   help="do not wait for the firmware to answer `?` after the reset")
    p.set_defaults(func=cmd_flash)


# --target: the supervisor class of each kind of virtual board (module, class)
BOARDS = {"unix": ("host.vboard", "VirtualBoard"), "qemu": ("host.vboard_qemu", "QemuBoard"),
          "pico": ("host.vboard_pico", "PicoBoard")}


def cmd_vboard(args: argparse.Namespace) -> int:
    import importlib

    from host.vboard import VBoardError
    module, name = BOARDS[args.target]
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        sys.stderr.write(f"robotworks vboard: error: --target {args.target} is not available here\n")
        return 1
    try:
        kw = {"heap": args.heap} if args.heap else {}
        board = cls(flash=args.flash, blank=args.blank, params=args.params, chip=args.chip, **kw)
        if sys.stderr.isatty():
            sys.stderr.write("virtual board: connect to the port printed below; stop with Ctrl-C\n")
        board.run(announce=sys.stdout, json_line=args.json)
    except VBoardError as e:
        sys.stderr.write(f"robotworks vboard: error: {e}\n")
        return 1
    return 0


def cmd_flash(args: argparse.Namespace) -> int:
    from host import flash
    try:
        result = flash.flash(port=args.port, mpy=args.mpy, params=args.params,
                             firmware=args.firmware, cal=args.cal,
                             check=not args.no_check, timeout=args.timeout,
                             progress=None if args.json else flash.print_progress)
    except flash.FlashError as e:
        sys.stderr.write(f"robotworks flash: error: {e}\n")
        return 1
    except FileNotFoundError as e:
        raise UsageError(str(e)) from None
    if args.json:
        emit(result)
    return 0
