"""Shared pieces of the CLI subcommands: argument types, parameter loading, output, errors."""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "firmware"
if str(FIRMWARE) not in sys.path:
    sys.path.insert(0, str(FIRMWARE))

import kinematics  # noqa: E402  (firmware module, float-only)
import params as fw_params  # noqa: E402

DEFAULT_PARAMS = ROOT / "shared_params.json"
# argparse takes "-1e-3", "-inf" or "-nan" for options; these patterns make them values
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class UsageError(Exception):
    """Bad input from the user: printed as one line on stderr, exit status 2."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr and exit status 2."""

    def __init__(self, *a: Any, **kw: Any) -> None:
        super().__init__(*a, **kw)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def finite(text: str) -> float:
    """argparse type: a finite float (nan and inf refused with a clear message)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def bounded(lo: float, hi: float, unit: str = "") -> Callable[[str], float]:
    """argparse type factory: a finite float in [lo, hi] (a number past what the arm can take
    is refused here, before it overflows the maths).

    >>> bounded(0, 1000, "kg")("0.2")
    0.2
    """
    def parse(text: str) -> float:
        v = finite(text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} is outside [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
        return v
    parse.__name__ = "number"      # argparse names the type in its messages
    return parse


MAX_JOINT = 1e6      # deg or mm: far past any joint's travel, short of overflowing a product

# argparse type of a joint value (deg, l2 mm): one outside the limits is still drawn or
# computed (with a note), one of 1e308 would overflow the Jacobian's determinant
joint_value = bounded(-MAX_JOINT, MAX_JOINT)


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return v


def positive(text: str) -> float:
    """argparse type: a finite float > 0."""
    v = finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return v


def rpy_pose(values: Sequence[float]) -> tuple[tuple, tuple]:
    """(R, p) of X Y Z (mm) ROLL PITCH YAW (deg), R = Rz(yaw) Ry(pitch) Rx(roll)."""
    import rotation
    x, y, z, roll, pitch, yaw = values
    d = math.pi / 180.0
    return rotation.rpy_to_R(roll * d, pitch * d, yaw * d), (x, y, z)


def numbers(values: Sequence[Any], count: int, what: str) -> list[float]:
    """Check a decoded list (JSON) holds exactly `count` finite numbers."""
    if not isinstance(values, list):
        raise UsageError(f"{what}: expected a JSON array of {count} numbers")
    if len(values) != count:
        raise UsageError(f"{what}: expected {count} numbers, got {len(values)}")
    out = []
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UsageError(f"{what}: item {i + 1} ({v!r}) is not a number")
        if not math.isfinite(v):
            raise UsageError(f"{what}: item {i + 1} ({v!r}) is not a finite number")
        out.append(float(v))
    return out


def output_path(path: str | Path) -> Path:
    """The file a command will write, checked before any work: UsageError when it cannot be
    written (a directory, no such folder, no permission)."""
    out = Path(path)
    if out.is_dir():
        raise UsageError(f"cannot write {out}: it is a directory")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"cannot write {out}: no directory {parent}")
    if not os.access(parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise UsageError(f"cannot write {out}: permission denied")
    return out


def save(write: Callable[[], Any], out: Path) -> None:
    """Run write() (which writes out); an OSError becomes a UsageError naming out."""
    try:
        write()
    except OSError as e:
        raise UsageError(f"cannot write {out}: {e.strerror or e}") from None


def common_options() -> argparse.ArgumentParser:
    """Options every subcommand takes: --params FILE and --json."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--params", metavar="FILE", default=str(DEFAULT_PARAMS),
                   help="robot parameter file (default: shared_params.json)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    return p


def load_params(path: str) -> dict:
    try:
        return fw_params.load(path)
    except fw_params.ParamsError as e:
        raise UsageError(f"bad parameters: {e}") from None


def load_arm(args: argparse.Namespace) -> "kinematics.Arm":
    return kinematics.Arm(load_params(args.params))


def emit(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")


def r(v: float, nd: int = 6) -> float:
    """Round for output; -0.0 printed as 0.0."""
    x = round(float(v), nd)
    return 0.0 if x == 0 else x


@contextlib.contextmanager
def board_port(args: argparse.Namespace, who: str) -> Iterator[tuple[str, bool]]:
    """(port, virtual): args.port, or a virtual board started for the command (stopped
    afterwards) when no --port is given; its port is said on stderr as [who]."""
    if getattr(args, "port", None):
        yield args.port, False
        return
    from host.vboard import VBoardError, VBoardProcess
    try:
        vb = VBoardProcess(params=args.params if getattr(args, "params", None) else None)
    except VBoardError as e:
        raise UsageError(f"cannot start the virtual board: {e}") from None
    sys.stderr.write(f"[{who}] virtual board on {vb.port}\n")
    try:
        yield vb.port, True
    finally:
        vb.stop()


def open_link(port: str, baud: int, virtual: bool, on_event: Callable[[str], None] | None = None,
              restart: bool = True):
    """An open host.console.Link on port, past the board's banner: a virtual board's is
    waited for (it may still be booting), and the banner's [MSG:...] lines are drained. A board
    found at its MicroPython REPL (main.py stopped, as mpremote leaves it) is soft-reset so the
    firmware runs, when restart (else link.at_repl tells). UsageError when the port cannot be
    opened or the firmware does not come back."""
    from host.console import AT_REPL, Link
    link = Link(port, baud, on_event=on_event)
    try:
        link.open(timeout=10.0 if virtual else 2.0)
    except OSError as e:
        raise UsageError(str(e)) from None
    if virtual:
        link.wait_banner(15.0)
    time.sleep(0.3)
    link.drain()
    if link.probe() == "repl" and restart:
        link.on_event("restarting the firmware with a soft reset")
        if not link.restart_firmware():
            link.close()
            raise UsageError(AT_REPL + ", and a soft reset did not start it (no banner in 15 s)")
        time.sleep(0.3)
        link.drain()
    return link
