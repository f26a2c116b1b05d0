"""The emulated RP2040 running build/robotworks-pico.uf2: pico/runner.js (Node, rp2040js) as a child.

PicoChip owns emulated time, counted in cycles of the RP2040's 125 MHz clock. Each run(until,
edges) advances the chip to cycle `until`, setting input pins at their cycles on the way, and
returns what happened meanwhile: bytes the USB CDC sent, pins whose output changed, edges on
watched pins, resets. write() queues bytes from the host into the USB CDC. Nothing runs while
nobody calls run(): the caller (host/pico_sim.py) decides how emulated time relates to the
wall clock. See docs/board.md.
"""
from __future__ import annotations

import json
import logging
import os
import select
import shutil
import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

ROOT = Path(__file__).resolve().parent.parent
HZ = 125_000_000                                # the RP2040's clk_sys as MicroPython sets it
RUNNER = ROOT / "pico" / "runner.js"
UF2 = ROOT / "build" / "robotworks-pico.uf2"
NODE_DIR = ROOT / "build" / "pico" / "node"     # `npm ci` of pico/package-lock.json (rp2040js)
BOOTROM = ROOT.parent / "shared" / "vendor" / "rp2040-bootrom-b1.bin"
BOOTROM_SHA256 = "90b31e108faedfa6bbcfcc33ba05dac61e645108cfbbdc385f8dafc71fde44ae"

log = logging.getLogger("robotworks.pico")


class ChipError(Exception):
    """The emulated Pico cannot start or died (one line for the user)."""


@dataclass
class Step:
    """What one run() brought: serial bytes, pin outputs that changed, edges, resets."""
    serial: bytes = b""
    pins: dict[int, dict] = field(default_factory=dict)       # gpio -> pinOutput (see runner.js)
    edges: list[tuple[int, int, int]] = field(default_factory=list)   # (cycle, gpio, level)
    resets: list[tuple[int, str]] = field(default_factory=list)      # (cycle, reason)
    waited: int = 0                              # cycles the CPU slept (WFI/WFE) or stalled


def bootrom_path() -> Path:
    env = os.environ.get("ROBOTWORKS_BOOTROM")
    return Path(env) if env else BOOTROM


def check_installed(uf2: Path = UF2) -> None:
    """Raise ChipError naming what to run when the image, rp2040js, Node or the ROM is missing."""
    if not Path(uf2).is_file():
        raise ChipError(f"{uf2} is missing: run `make firmware`")
    if not (NODE_DIR / "node_modules" / "rp2040js" / "package.json").is_file():
        raise ChipError("rp2040js is not installed under build/pico/node: run `make firmware`")
    if shutil.which("node") is None:
        raise ChipError("Node.js is missing: run `tools/toolchain.sh node` (or make firmware)")
    if not bootrom_path().is_file():
        raise ChipError(f"the RP2040 boot ROM {bootrom_path()} is missing "
                        "(../shared/vendor/rp2040-bootrom-b1.bin, or set ROBOTWORKS_BOOTROM)")


def _parent_death() -> None:  # pragma: no cover - runs in the child
    from host.vboard import PR_SET_PDEATHSIG, _libc
    if _libc is not None:
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


class PicoChip:
    """The Node child running the emulated RP2040. A context manager; close() ends it.

    flash_image: a file holding the flash's filesystem region (1408 KB), loaded when it
    exists; save_flash() writes it.
    """

    def __init__(self, uf2: str | Path = UF2, flash_image: str | Path | None = None) -> None:
        check_installed(Path(uf2))
        cmd = ["node", str(RUNNER), "--modules", str(NODE_DIR), "--bootrom", str(bootrom_path()),
               "--uf2", str(uf2)]
        if flash_image is not None:
            cmd += ["--flash-image", str(flash_image)]
        self.flash_image = Path(flash_image) if flash_image is not None else None
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, preexec_fn=_parent_death,
                                     start_new_session=True)
        self.cycle = 0
        self._buf = b""
        self._err = b""

    # ------------------------------------------------------------------ protocol
    def _send(self, line: str) -> Step:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(line.encode() + b"\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise ChipError(self._died()) from None
        return self._answer()

    def _answer(self) -> Step:
        step = Step()
        serial = bytearray()
        assert self.proc.stdout is not None and self.proc.stderr is not None
        out, err = self.proc.stdout.fileno(), self.proc.stderr.fileno()
        while True:
            nl = self._buf.find(b"\n")
            if nl < 0:
                r, _, _ = select.select([out, err], [], [])
                if err in r:
                    chunk = os.read(err, 65536)
                    self._log_stderr(chunk)
                if out in r:
                    chunk = os.read(out, 1 << 20)
                    if not chunk:
                        raise ChipError(self._died())
                    self._buf += chunk
                continue
            line, self._buf = self._buf[:nl].decode("latin1"), self._buf[nl + 1:]
            kind, _, rest = line.partition(" ")
            if kind == "D":
                cyc, waited = rest.split()
                self.cycle = int(cyc)
                step.waited = int(waited)
                step.serial = bytes(serial)
                return step
            if kind == "O":
                serial += bytes.fromhex(rest)
            elif kind == "P":
                g, desc = rest.split(" ", 1)
                step.pins[int(g)] = json.loads(desc)
            elif kind == "E":
                c, g, lv = rest.split()
                step.edges.append((int(c), int(g), int(lv)))
            elif kind == "X":
                c, why = rest.split(" ", 1)
                step.resets.append((int(c), why))
                log.info("the emulated Pico reset (%s) at %.3f s", why, int(c) / HZ)
            elif kind == "L":
                log.debug("runner: %s", rest)

    def _log_stderr(self, chunk: bytes) -> None:
        self._err = (self._err + chunk)[-4000:]
        for line in chunk.decode(errors="replace").splitlines():
            if line.strip():
                log.debug("%s", line)

    def _died(self) -> str:
        rc = self.proc.poll()
        try:
            assert self.proc.stderr is not None
            self._err += self.proc.stderr.read() or b""
        except (OSError, ValueError):
            pass
        tail = self._err.decode(errors="replace").strip().splitlines()[-3:]
        return f"the emulated Pico stopped (node exit {rc}): " + " | ".join(tail)

    # ------------------------------------------------------------------ API
    def run(self, until: int, edges: Iterable[tuple[int, int, int]] = ()) -> Step:
        """Run to cycle `until`; edges are (cycle, gpio, level), cycle >= self.cycle, sorted."""
        parts = [f"R {int(until)}"]
        parts += [f"{c}:{g}:{lv}" for c, g, lv in edges]
        return self._send(" ".join(parts))

    def write(self, data: bytes) -> Step:
        """Bytes from the host into the USB CDC, at the present cycle."""
        return self._send("U " + bytes(data).hex()) if data else Step()

    def watch(self, gpio: int, on: bool = True) -> Step:
        """Report every edge on output pin gpio in later Step.edges."""
        return self._send(f"W {gpio} {1 if on else 0}")

    def save_flash(self, path: str | Path | None = None) -> None:
        """Write the flash's filesystem region (littlefs) to path (default: flash_image)."""
        target = Path(path) if path is not None else self.flash_image
        if target is not None:
            tmp = target.with_name(target.name + ".tmp")
            self._send(f"S {tmp}")
            os.replace(tmp, target)

    def close(self) -> None:
        p = self.proc
        if p.poll() is None:
            try:
                assert p.stdin is not None
                p.stdin.write(b"Q\n")
                p.stdin.flush()
            except (BrokenPipeError, OSError, ValueError):
                pass
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in (p.stdin, p.stdout, p.stderr):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass

    def __enter__(self) -> "PicoChip":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def cycles(seconds: float) -> int:
    """Seconds of emulated time as RP2040 cycles."""
    return int(round(seconds * HZ))

