"""The qemu board: MicroPython's bare-metal build (boards/qemu) under QEMU, for tests and `vboard`.

The build (`make qemu`, into build/qemu/) is MicroPython's qemu port on QEMU's mps2-an385
machine, compiled for ARMv6-M (the RP2040's instruction set) with single-precision floats, a
UART whose Ctrl-C raises KeyboardInterrupt, littlefs on a 1 MB flash kept in a host file, and
sim/ (the simulated arm) frozen in. See docs/board.md.

- QemuProcess: one QEMU with its UART on pipes and a raw-REPL client (`exec`), for scripts:
  the firmware test suite, the memory tests, `make bench-board` (with -icount: ticks_us then
  counts instructions, 125 per µs).
- fill_image: writes files onto a flash image (the board reads them from the PC through
  semihosting: quicker than the UART).
- QemuBoard: the virtual board's supervisor (host/vboard.py) with QEMU behind its port.
"""
from __future__ import annotations

import hashlib
import logging
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterable, Sequence

from host.vboard import (FIRMWARE, PARAMS, SIM, VBoardError, VirtualBoard, _libc, _raw_mode,
                         PR_SET_PDEATHSIG, check_params, firmware_files)

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build"
ELF = BUILD / "qemu" / "firmware.elf"               # sim/ frozen, the firmware on the flash
FROZEN_ELF = BUILD / "qemu-frozen" / "firmware.elf"  # the firmware frozen in as well
MPY_CROSS = BUILD / "micropython-1.28.0" / "mpy-cross" / "build" / "mpy-cross"
BOARD_DIR = ROOT / "boards" / "qemu"
QEMU = "qemu-system-arm"

# The heap: an RP2040's 192 KB for the firmware, plus what the simulated arm (frozen sim/: mock
# machine module, plant, sim/vboard_boot.py) holds live in the same heap: 6.7 KB measured on
# ESP32 pins, 7.1 KB on a Pico's (tests/test_qemu_memory.py); a real board has no such share.
FIRMWARE_HEAP = 192 * 1024
SIM_SHARE = 8 * 1024
DEFAULT_HEAP = FIRMWARE_HEAP + SIM_SHARE
MAX_HEAP = 2 * 1024 * 1024                           # MICROPY_HEAP_SIZE of the build
FLASH_IMAGE = "flash.img"                            # in the flash folder
INSTRUCTIONS_PER_US = 125                            # -icount shift=3: 8 ns per instruction

RAW_BANNER = b"raw REPL; CTRL-B to exit\r\n>"

log = logging.getLogger("robotworks.vboard")


class QemuError(Exception):
    """The qemu board cannot run or did not answer (one line)."""


# ---------------------------------------------------------------------------- the build
def check_build(elf: Path = ELF) -> Path:
    """The firmware image, QemuError when it is missing or older than its sources."""
    if shutil.which(QEMU) is None:
        raise QemuError(f"{QEMU} is not installed: run tools/toolchain.sh qemu (or make qemu)")
    if not elf.is_file():
        raise QemuError(f"the qemu build {elf.relative_to(ROOT)} is missing: run `make qemu`")
    inputs = list(BOARD_DIR.glob("*")) + list(SIM.glob("*.py")) + list((ROOT / "bench").glob("board*.py")) + [ROOT / "bench" / "benchkit.py"]
    if elf == FROZEN_ELF:
        inputs += list(FIRMWARE.glob("*.py"))
    newer = [p.name for p in inputs if p.stat().st_mtime > elf.stat().st_mtime]
    if newer:
        raise QemuError(f"the qemu build is older than {', '.join(sorted(newer)[:3])}: run `make qemu`")
    return elf


def _encode(value: str) -> str:
    """A value of the -append line: '%' and ' ' escaped (boards/qemu/rwqemu.c decodes them)."""
    return str(value).replace("%", "%25").replace(" ", "%20")


def qemu_command(elf: Path, serial: str, settings: dict[str, object], icount: bool = False) -> list[str]:
    """QEMU's command line: the board, its UART on `serial` (a chardev spec), semihosting for
    the flash file and the settings (heap=, flash=, VBOARD_CHIP=, ...), -icount when asked."""
    cmd = [QEMU, "-machine", "mps2-an385", "-display", "none", "-monitor", "none",
           "-nodefaults", "-semihosting-config", "enable=on,target=native",
           "-chardev", serial, "-serial", "chardev:u0", "-kernel", str(elf)]
    words = " ".join(f"{k}={_encode(v)}" for k, v in settings.items() if v is not None)
    if words:
        cmd += ["-append", words]
    if icount:
        cmd += ["-icount", "shift=3,align=off,sleep=off"]
    return cmd


def _pdeathsig() -> None:  # pragma: no cover - runs in the child between fork and exec
    if _libc is not None:
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)   # never outlive the process that made it


# ---------------------------------------------------------------------------- scripts
class QemuProcess:
    """A qemu board with its UART on pipes: raw_repl(), exec(code) -> its output.

    heap: bytes of GC heap; flash: a flash image file (None: the board's RAM only); icount:
    time counts instructions (125 per µs), the same on any host at any load.
    """

    def __init__(self, elf: Path = ELF, heap: int = DEFAULT_HEAP, flash: str | Path | None = None,
                 icount: bool = False, settings: dict[str, object] | None = None,
                 cwd: str | Path | None = None) -> None:
        self.elf = check_build(elf)
        s = {"heap": int(heap), "flash": Path(flash).resolve() if flash else None}
        s.update(settings or {})
        cmd = qemu_command(self.elf, "stdio,id=u0,signal=off", s, icount)
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, cwd=cwd or ROOT, preexec_fn=_pdeathsig)
        self.out = b""
        self._fd = self.proc.stdout.fileno()

    def write(self, data: bytes) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def read_until(self, marker: bytes, timeout: float, watch: Callable[[], None] | None = None) -> bytes:
        """Output up to and including marker (QemuError on timeout or exit, with the tail);
        watch() is called about every second meanwhile (it may raise to give up)."""
        end = time.monotonic() + timeout
        while marker not in self.out:
            if watch is not None:
                watch()
            left = end - time.monotonic()
            if left <= 0:
                raise QemuError(f"no {marker!r} from the qemu board in {timeout:g} s; "
                                f"last output {self.out[-300:]!r}")
            r, _, _ = select.select([self._fd], [], [], min(left, 1.0))
            if r:
                chunk = os.read(self._fd, 65536)
                if not chunk:
                    raise QemuError(f"QEMU exited (status {self.proc.wait()}): {self._stderr()}; "
                                    f"last output {self.out[-300:]!r}")
                self.out += chunk
        i = self.out.index(marker) + len(marker)
        got, self.out = self.out[:i], self.out[i:]
        return got

    def _stderr(self) -> str:
        if self.proc.stderr is None or self.proc.poll() is None:
            return ""
        lines = [ln for ln in self.proc.stderr.read().decode(errors="replace").splitlines()
                 if "has no peer" not in ln]             # QEMU's note on the unused network
        return " | ".join(lines)[-300:]

    def raw_repl(self, timeout: float = 20.0) -> None:
        """Stop whatever runs (Ctrl-C) and enter the raw REPL (asked again every 2 s)."""
        end = time.monotonic() + timeout
        while True:
            self.write(b"\r\x03\x03\x01")
            try:
                self.read_until(RAW_BANNER, min(2.0, max(0.1, end - time.monotonic())))
                return
            except QemuError:
                if self.proc.poll() is not None:
                    raise QemuError(f"QEMU exited (status {self.proc.returncode}): "
                                    f"{self._stderr()}; last output {self.out[-300:]!r}") from None
                if time.monotonic() >= end:
                    raise

    def exec(self, code: str, timeout: float = 600.0, watch: Callable[[], None] | None = None) -> str:
        """Run code in the raw REPL; its stdout. QemuError carrying the output and the
        traceback when it raises. watch: as for read_until, while the code runs."""
        self.write(code.encode() + b"\x04")
        self.read_until(b"OK", 30.0)
        out = self.read_until(b"\x04", timeout, watch)[:-1]
        err = self.read_until(b"\x04", 30.0)[:-1]
        self.read_until(b">", 30.0)
        text = out.decode(errors="replace").replace("\r\n", "\n")
        if err:
            raise QemuError(f"{text}{err.decode(errors='replace')}".strip())
        return text

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            if f is not None:
                f.close()

    def __enter__(self) -> "QemuProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------- the flash
FILL = """\
import os, rwqemu
def _put(src, dst):
    p = ''
    for d in dst.split('/')[:-1]:
        p = p + '/' + d if p else d
        try:
            os.mkdir(p)
        except OSError:
            pass
    with open(dst, 'wb') as f:
        f.write(rwqemu.host_read(src))
"""


def fill_image(image: Path, files: Iterable[tuple[Path, str]], elf: Path = ELF) -> None:
    """Write files ((path on the PC, path on the flash), folders made as needed) onto the flash
    in image (created, formatted on first use), through one qemu board."""
    lines = [FILL] + [f"_put({str(Path(src).resolve())!r}, {name!r})" for src, name in files]
    with QemuProcess(elf, heap=MAX_HEAP // 2, flash=image) as q:
        q.raw_repl()
        q.exec("\n".join(lines), timeout=120)


def compile_mpy(sources: Iterable[Path], out: Path, opt: str | None = None) -> list[tuple[Path, str]]:
    """Each source compiled by the build's mpy-cross (-march=armv6m, flash.MPY_OPT as `python -m
    host flash` does, or opt) into out: (mpy, name). Tests take opt="-O0": -O1 and up drop
    every assert statement, and a test's asserts are what it checks."""
    from host.flash import MPY_OPT
    out.mkdir(parents=True, exist_ok=True)
    items = []
    for src in sources:
        dest = out / (src.stem + ".mpy")
        r = subprocess.run([str(MPY_CROSS), MPY_OPT if opt is None else opt, "-march=armv6m", "-s", src.name,
                            "-o", str(dest), str(src)],
                           capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            raise QemuError(f"mpy-cross failed on {src.name}: {(r.stderr or r.stdout).strip()[-200:]}")
        items.append((dest, dest.name))
    return items


def firmware_items(firmware: Path, params: Path, out: Path) -> list[tuple[Path, str]]:
    """What `python -m host flash` puts on a board: the modules as .mpy, main.py (and boot.py)
    as sources, the parameters."""
    src = [p for p, _ in firmware_files(firmware, params) if p.suffix == ".py"]
    modules = [p for p in src if p.name not in ("main.py", "boot.py")]
    items = compile_mpy(modules, out)
    items += [(p, p.name) for p in src if p.name in ("boot.py", "main.py")]
    items.append((Path(params), "shared_params.json"))
    return items


def _digest(paths: Iterable[Path]) -> str:
    from host.flash import MPY_OPT
    h = hashlib.sha256(MPY_OPT.encode())      # how the .mpy files are compiled, too
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cached_image(name: str, items_for: Callable[[Path], list[tuple[Path, str]]], inputs: Sequence[Path], elf: Path = ELF) -> Path:
    """A flash image of build/qemu/images/, made once per content of `inputs` (and build):
    items_for(tmpdir) gives the files to write. The caller copies it."""
    import fcntl
    cache = BUILD / "qemu" / "images"
    cache.mkdir(parents=True, exist_ok=True)
    key = _digest(list(inputs) + [elf])
    path = cache / f"{name}-{key}.img"
    # one maker at a time (threads and processes): two suite runs building the same image
    # at once unlinked each other's and ran mpy-cross side by side
    with open(cache / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.is_file():
            return path
        with tempfile.TemporaryDirectory(prefix="robotworks-img-") as tmp:
            part = Path(tmp) / "flash.img"
            fill_image(part, items_for(Path(tmp)), elf)
            for old in cache.glob(f"{name}-*.img"):
                old.unlink()
            os.replace(part, path)
    return path


def firmware_image(firmware: Path = FIRMWARE, params: Path = PARAMS, elf: Path = ELF) -> Path:
    """A flash image holding the firmware as `python -m host flash` leaves it (cached). For the
    frozen build: main.py and the parameters only (the modules are in the build)."""
    firmware, params = Path(firmware), Path(params)
    inputs = sorted(firmware.glob("*.py")) + [params]
    if elf == FROZEN_ELF:
        items = [(firmware / "main.py", "main.py"), (params, "shared_params.json")]
        return cached_image("frozen", lambda tmp: items, inputs, elf)
    return cached_image("firmware", lambda tmp: firmware_items(firmware, params, tmp), inputs, elf)


def run_script(source: str, image: Path | None = None, extra: Sequence[Path] = (),
               elf: Path = ELF, heap: int = DEFAULT_HEAP, icount: bool = False,
               settings: dict[str, object] | None = None, timeout: float = 1800.0) -> str:
    """Run source on a fresh qemu board through its raw REPL; its output. The flash: a copy of
    image (default: the firmware, firmware_image), plus the extra modules as .mpy files."""
    with tempfile.TemporaryDirectory(prefix="robotworks-run-") as tmp:
        flash = Path(tmp) / FLASH_IMAGE
        shutil.copyfile(image or firmware_image(elf=elf), flash)
        if extra:
            fill_image(flash, compile_mpy(extra, Path(tmp) / "mpy", opt="-O0"), elf)   # their asserts kept
        with QemuProcess(elf, heap=heap, flash=flash, icount=icount, settings=settings) as q:
            q.raw_repl()
            return q.exec(source, timeout=timeout)


# ---------------------------------------------------------------------------- the board
class _Wire:
    """What VirtualBoard's relay asks of its input gate (host/ttygate.py), for a board that
    takes every byte as it comes: the UART (Ctrl-C included) and QEMU's flow control."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def take(self, pending: bytes | bytearray, now: float) -> int:
        return len(pending)

    def write(self, data: bytes, now: float | None = None) -> int:
        return os.write(self.fd, data)

    def output(self, data: bytes) -> None:
        pass

    def hold_until_running(self, now: float, limit: float = 5.0) -> None:
        pass


class QemuBoard(VirtualBoard):
    """The virtual board's supervisor with the qemu board behind the port.

    The flash folder holds flash.img, the littlefs image the board reads and writes. A folder
    without one gets a new image holding the folder's files (e.g. a main.py put there), or
    the firmware (.mpy, as `flash` leaves it) when it is empty, unless blank. Resets happen
    inside QEMU (soft reset, and machine.reset() as SYSRESETREQ); QEMU itself ending (the
    port's own machine.reset(), a fault) is a hard reset: QEMU starts again.
    """

    def __init__(self, *args: object, elf: Path = ELF, **kw: object) -> None:
        kw.setdefault("heap", DEFAULT_HEAP)
        kw["micropython"] = QEMU
        super().__init__(*args, **kw)
        if self.heap > MAX_HEAP:
            raise VBoardError(f"heap {self.heap} bytes: the qemu board has at most {MAX_HEAP // 1048576}M")
        try:
            self.elf = check_build(elf)
        except QemuError as e:
            raise VBoardError(str(e)) from None
        self._log: Path | None = None

    @property
    def image(self) -> Path:
        assert self.flash is not None
        return self.flash / FLASH_IMAGE

    def _prepare_flash(self) -> None:
        """A new flash.img: empty (blank), the folder's files, or the firmware."""
        if self.image.exists():
            return
        files = sorted(p for p in self.flash.rglob("*") if p.is_file())
        try:
            if files:
                fill_image(self.image, [(p, p.relative_to(self.flash).as_posix()) for p in files], self.elf)
            elif not self.blank:
                check_params(self.params, self.chip)
                shutil.copyfile(firmware_image(self.firmware, self.params, self.elf), self.image)
        except QemuError as e:
            raise VBoardError(f"cannot make the flash: {e}") from None

    def _settings(self) -> dict[str, object]:
        s: dict[str, object] = {"heap": self.heap, "flash": self.image, "VBOARD_CHIP": self.chip}
        if os.environ.get("VBOARD_TRACE"):
            s["VBOARD_TRACE"] = os.environ["VBOARD_TRACE"]
        return s

    def _spawn(self, run_main: bool) -> None:
        """Start QEMU with its UART on a pty of our own (the relay's other side). The board
        runs main.py by itself after a reset, so nothing is typed at its REPL."""
        assert self.flash is not None and self.tmp is not None
        master, slave = os.openpty()
        try:
            _raw_mode(slave, isig=False)         # Ctrl-C is a byte: the board's UART acts on it
            cmd = qemu_command(self.elf, f"serial,id=u0,path={os.ttyname(slave)}", self._settings())
            self._log = self.tmp / "qemu.log"
            with open(self._log, "ab") as logf:
                # the slave as stdin keeps the pty open from the fork until QEMU ends
                self.child = subprocess.Popen(cmd, stdin=slave, stdout=logf, stderr=logf,
                                              cwd=self.tmp, start_new_session=True,
                                              preexec_fn=_pdeathsig, close_fds=True)
        except BaseException:
            os.close(master)
            raise
        finally:
            os.close(slave)
        os.set_blocking(master, False)
        self.child_fd = master
        self._gate = _Wire(master)
        self._started = time.monotonic()
        self._fed = False
        self._raw = False
        self._boot = None
        self._boot_echo = False
        self._boot_buf = b""
        self._tail = b""
        log.info("QEMU started (pid %d)", self.child.pid)

    def _soft_exit(self, rc: int | None) -> bool:
        """QEMU ends only for a hard reset (its soft resets stay inside)."""
        if self._log is not None and self._log.exists():
            text = self._log.read_text(errors="replace").strip()
            if text:
                log.info("QEMU said: %s", text.splitlines()[-1])
        return False

    def _crlf(self, data: bytes) -> bytes:
        """The board sends what a board sends (its own "\\r\\n"): passed as it is."""
        return data
