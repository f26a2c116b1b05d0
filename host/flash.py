"""Put the firmware onto a board, real or virtual: mpy-cross, mpremote, reset, status check.

flash(port) checks the port (missing, busy, permissions), asks the board for its MicroPython
(.mpy version, native architecture) and free flash, compiles the modules with mpy-cross for
that .mpy version (-march only for modules with native/viper/asm code), copies the .mpy files,
main.py (source: the board runs main.py, not main.mpy), shared_params.json and calibration
files with mpremote, resets the board and waits until the firmware answers `?` with a line
starting with `<`. Order on the board: the old main.py goes first and the new one is written
last, so an interrupted flash leaves a board at its REPL instead of running half-updated code;
a stale kinematics.py next to a new kinematics.mpy (MicroPython imports .py first) is removed;
other files (tasks, calibration the board saved) are left alone. Errors: FlashError, one line.
"""
from __future__ import annotations

import ast
import errno
import fcntl
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "firmware"
PARAMS = ROOT / "shared_params.json"
CAL_FILES = ("servo_cal.json",)      # calibration kept at the repository root, copied if there
SOURCE_ONLY = ("main.py", "boot.py")  # the board runs these by name: never compiled

# sys.implementation._mpy: bits 0-7 version, 8-9 sub-version, 10-13 native architecture
ARCHS = (None, "x86", "x64", "armv6", "armv6m", "armv7m", "armv7em", "armv7emsp", "armv7emdp",
         "xtensa", "xtensawin", "rv32imc", "rv64imc")
NATIVE = re.compile(r"^\s*@micropython\.(native|viper|asm_\w+)\b", re.M)
RESERVE_BLOCKS = 2                   # littlefs wants a little room of its own

Progress = Optional[Callable[[str], None]]

BOARD_INFO = """\
def _rw_info():
    import sys, os
    files = []
    for e in os.ilistdir():
        st = os.stat(e[0])
        if not st[0] & 0x4000:
            files.append((e[0], st[6]))
    return (getattr(sys.implementation, '_mpy', 0), tuple(sys.implementation.version[:3]),
            sys.platform, tuple(os.statvfs(os.getcwd())), files)
print(repr(_rw_info()))
del _rw_info
"""


class FlashError(Exception):
    """Flashing cannot go on: one line for the user."""


@dataclass
class Board:
    mpy: int                  # sys.implementation._mpy (0: too old to say)
    version: tuple            # sys.implementation.version[:3]
    platform: str
    statvfs: tuple
    files: dict               # name -> size of the files in the flash's root folder

    @property
    def mpy_version(self) -> tuple[int, int]:
        return self.mpy & 0xFF, (self.mpy >> 8) & 3

    @property
    def arch(self) -> str | None:
        i = (self.mpy >> 10) & 0xF
        return ARCHS[i] if i < len(ARCHS) else None

    @property
    def block(self) -> int:
        return int(self.statvfs[1] or self.statvfs[0] or 4096)

    @property
    def free_blocks(self) -> int:
        return int(self.statvfs[4])

    def describe(self) -> str:
        major, sub = self.mpy_version
        v = ".".join(str(x) for x in self.version)
        mpy = f"mpy v{major}.{sub}" if self.mpy else "no .mpy version"
        free = self.free_blocks * self.block / 1024
        free_text = f"{free:.0f} KB" if free < 10240 else f"{free / 1024:.0f} MB"
        return (f"MicroPython {v} on {self.platform} ({mpy}, native code: {self.arch or 'none'}), "
                f"{free_text} free")


@dataclass
class Item:
    src: Path                 # file on the host (compiled output for .mpy)
    name: str                 # name on the board
    kind: str                 # "module", "source", "data"


# ---------------------------------------------------------------------------- tools
def tool(name: str) -> str:
    """A command of this Python's venv (mpy-cross), else from PATH."""
    for d in (Path(sys.executable).parent, Path(sys.prefix) / "bin"):
        if (d / name).exists():
            return str(d / name)
    found = shutil.which(name)
    if not found:
        raise FlashError(f"{name} is not installed: run `make test` (it installs requirements.txt)")
    return found


def mpy_cross_emits(mpy_cross: str) -> tuple[int, int]:
    """The .mpy version mpy-cross writes, from `mpy-cross --version` ("... emitting mpy v6.3")."""
    out = subprocess.run([mpy_cross, "--version"], capture_output=True, text=True, timeout=30)
    m = re.search(r"mpy v(\d+)(?:\.(\d+))?", out.stdout + out.stderr)
    if not m:
        raise FlashError(f"cannot tell the .mpy version of {mpy_cross}: {out.stdout.strip()!r}")
    return int(m.group(1)), int(m.group(2) or 0)


def uses_native(source: str) -> bool:
    """True when a module has @micropython.native/viper/asm_* code (needs -march)."""
    return bool(NATIVE.search(source))


def check_compat(board: Board, emits: tuple[int, int], native: Sequence[str]) -> str | None:
    """FlashError when the board cannot load what mpy-cross writes; the -march to use (or None).

    Bytecode .mpy files load when the major version matches (v6: MicroPython 1.19 and newer);
    native code also needs the same sub-version and the board's architecture.
    """
    major, sub = board.mpy_version
    v = ".".join(str(x) for x in board.version)
    hint = "update MicroPython on the board, or flash sources with --no-mpy"
    if not board.mpy or major < emits[0]:
        have = f"mpy v{major}" if board.mpy else "no .mpy version"
        raise FlashError(f"MicroPython {v} on the board is too old for .mpy v{emits[0]}.{emits[1]} "
                         f"files ({have}; MicroPython 1.19 or newer needed): {hint}")
    if major > emits[0]:
        raise FlashError(f"MicroPython {v} on the board reads .mpy v{major}, newer than mpy-cross "
                         f"writes (v{emits[0]}.{emits[1]}): update mpy-cross, or use --no-mpy")
    if not native:
        return None
    if board.arch is None:
        raise FlashError(f"{', '.join(native)}: native code, but MicroPython on the board has no "
                         "native emitter: use --no-mpy")
    if sub != emits[1]:
        raise FlashError(f"{', '.join(native)}: native code needs .mpy v{emits[0]}.{emits[1]} and "
                         f"the board has v{major}.{sub} (MicroPython {v}): {hint}")
    return board.arch


def blocks(size: int, block: int) -> int:
    """Flash blocks a file takes on littlefs: its data and one more for its metadata."""
    return -(-size // block) + 1


def space_needed(new: dict[str, int], removed: dict[str, int], block: int) -> int:
    """Blocks the flash must have free: what is written minus what it replaces or removes."""
    return sum(blocks(s, block) for s in new.values()) - sum(blocks(s, block) for s in removed.values())


def check_space(board: Board, new: dict[str, int], removed: dict[str, int]) -> None:
    need = space_needed(new, removed, board.block)
    free = board.free_blocks - RESERVE_BLOCKS
    if need > free:
        kb = board.block / 1024
        raise FlashError(f"the board's flash is full: the firmware needs {need * kb:.0f} KB more "
                         f"and {max(free, 0) * kb:.0f} KB are free; remove files "
                         "(mpremote connect PORT fs ls / fs rm FILE) and flash again")


# ---------------------------------------------------------------------------- the port
def port_users(port: str) -> list[str]:
    """'pid (command)' of every other process that has the device open (like fuser)."""
    try:
        target = os.stat(port)
    except OSError:
        return []
    if not stat.S_ISCHR(target.st_mode):
        return []
    me = os.getpid()
    users = []
    for pid_dir in Path("/proc").glob("[0-9]*"):
        pid = int(pid_dir.name)
        if pid == me:
            continue
        try:
            fds = list((pid_dir / "fd").iterdir())
        except OSError:
            continue
        for fd in fds:
            try:
                st = os.stat(fd)
            except OSError:
                continue
            if stat.S_ISCHR(st.st_mode) and st.st_rdev == target.st_rdev:
                try:
                    cmd = (pid_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
                except OSError:
                    cmd = "?"
                users.append(f"{pid} ({cmd[:60]})")
                break
    return users


def _known_ports() -> str:
    try:
        from serial.tools import list_ports
        ports = sorted(p.device for p in list_ports.comports())
    except Exception:  # pragma: no cover
        ports = []
    return ", ".join(ports) if ports else "none"


def check_port(port: str) -> None:
    """FlashError when the port is missing, busy (another program has it) or not allowed."""
    if not os.path.exists(port):
        raise FlashError(f"port {port} not found (serial ports here: {_known_ports()}; "
                         "is the board plugged in? a virtual one: python -m host vboard)")
    users = port_users(port)
    if users:
        raise FlashError(f"port {port} is busy, used by {'; '.join(users)}: close that program "
                         "(e.g. the console) first")
    try:
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except PermissionError:
        raise FlashError(f"no permission to open {port}: add yourself to the dialout group "
                         "(sudo usermod -aG dialout $USER, then log in again)") from None
    except OSError as e:
        if e.errno == errno.EBUSY:
            raise FlashError(f"port {port} is busy (opened exclusively by another program)") from None
        raise FlashError(f"cannot open {port}: {e.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)   # what pyserial's exclusive=True takes
    except BlockingIOError:
        raise FlashError(f"port {port} is busy (locked by another program, e.g. the console or "
                         "mpremote)") from None
    except OSError:
        pass
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------- the plan
def plan(firmware: Path, params: Path, cal: Iterable[str | Path] = (),
         root: Path = ROOT) -> tuple[list[Path], list[Item]]:
    """(modules to compile, other items): firmware/*.py but main.py/boot.py are modules."""
    firmware = Path(firmware)
    if not firmware.is_dir():
        raise FlashError(f"firmware folder {firmware} not found")
    sources = sorted(firmware.glob("*.py"))
    if not any(p.name == "main.py" for p in sources):
        raise FlashError(f"{firmware / 'main.py'} does not exist: there is no firmware to run yet")
    modules = [p for p in sources if p.name not in SOURCE_ONLY]
    load_params(Path(params))
    items = [Item(Path(params), "shared_params.json", "data")]
    cal_paths = [Path(c) for c in cal] + [root / n for n in CAL_FILES if (root / n).is_file()]
    seen = set()
    for c in cal_paths:
        if not c.is_file():
            raise FlashError(f"calibration file {c} not found")
        if c.name not in seen:
            seen.add(c.name)
            items.append(Item(c, c.name, "data"))
    boot = [p for p in sources if p.name == "boot.py"]
    main = [p for p in sources if p.name == "main.py"]
    items += [Item(p, p.name, "source") for p in boot + main]   # main.py last
    return modules, items


def load_params(path: Path, board: str | None = None) -> dict:
    """The parameter file, checked as the firmware will check it on `board` (None: any)."""
    from host.cliutil import fw_params
    if not path.is_file():
        raise FlashError(f"parameter file {path} not found")
    try:
        return fw_params.check_firmware(fw_params.load(str(path)), board)
    except fw_params.ParamsError as e:
        raise FlashError(f"bad parameters, nothing copied: {e}") from None


# -O3: no line-number tables in the bytecode, which a board loads into RAM (7 % of the
# firmware's .mpy); the firmware has no assert, and its fault reports name the exception only
MPY_OPT = "-O3"


def compile_modules(modules: Sequence[Path], out: Path, mpy_cross: str,
                    march: str | None, native: Sequence[str]) -> list[Item]:
    items = []
    for src in modules:
        dest = out / (src.stem + ".mpy")
        cmd = [mpy_cross, MPY_OPT, "-o", str(dest), "-s", src.name]
        if march and src.name in native:
            cmd.append(f"-march={march}")
        r = subprocess.run(cmd + [str(src)], capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            msg = (r.stderr or r.stdout).strip().splitlines()
            raise FlashError(f"mpy-cross failed on {src.name}: {msg[-1] if msg else r.returncode}")
        items.append(Item(dest, dest.name, "module"))
    return items


# ---------------------------------------------------------------------------- the board
def _open(port: str):
    from mpremote.transport import TransportError
    from mpremote.transport_serial import SerialTransport
    try:
        t = SerialTransport(port, baudrate=115200)
    except TransportError as e:
        raise FlashError(f"cannot open {port}: {e} (is another program using it?)") from None
    try:
        t.enter_raw_repl(soft_reset=True)    # stops the firmware: main.py does not run in raw REPL
    except Exception as e:
        _close(t)
        raise FlashError(f"no MicroPython REPL answers on {port} ({e}): is MicroPython installed, "
                         "and does the firmware let Ctrl-C through?") from None
    return t


def _close(t) -> None:
    try:
        t.close()
    except Exception:
        pass


def board_info(t) -> Board:
    from mpremote.transport import TransportError
    try:
        out = t.exec(BOARD_INFO)
        mpy, version, platform, sv, files = ast.literal_eval(out.decode().strip())
    except (TransportError, ValueError, SyntaxError) as e:
        raise FlashError(f"cannot read the board's MicroPython version and flash: {_one_line(e)}") from None
    return Board(mpy, tuple(version), platform, tuple(sv), dict(files))


def stale_files(items: Sequence[Item], board_files: dict) -> list[str]:
    """Files on the board to remove before copying: the old main.py (it is written last) and
    the .py/.mpy twin of each module (MicroPython imports x.py before x.mpy)."""
    names = {it.name for it in items}
    stale = ["main.py"] if "main.py" in board_files else []
    for it in items:
        if it.kind == "module":
            twin = it.name[:-len(".mpy")] + ".py"
        elif it.kind == "source" and it.name not in SOURCE_ONLY:
            twin = it.name[:-len(".py")] + ".mpy"
        else:
            continue
        if twin in board_files and twin not in names:
            stale.append(twin)
    return stale


def _transfer(t, items: Sequence[Item], stale: Sequence[str], progress: Progress) -> list[str]:
    """Remove the stale files, then copy the items in order (main.py last)."""
    from mpremote.transport import TransportError
    removed = []
    try:
        for name in stale:
            t.fs_rmfile(name)
            removed.append(name)
            if name != "main.py":
                _say(progress, f"removed the stale {name}")
        for i, it in enumerate(items, 1):
            data = it.src.read_bytes()
            _say(progress, f"[{i}/{len(items)}] {it.name} ({len(data) / 1024:.1f} KB)")
            t.fs_writefile(it.name, data)
    except TransportError as e:
        text = str(getattr(e, "error_output", "") or e)
        if re.search(r"ENOSPC|OSError: (\[Errno )?28\b", text):
            raise FlashError("the board's flash is full (no space left while copying): remove "
                             "files with mpremote fs rm and flash again") from None
        raise FlashError(f"copying to the board failed: {_one_line(e)}") from None
    except OSError as e:
        raise FlashError(f"the board went away while copying: {e}") from None
    return removed


def reset(t) -> None:
    try:
        t.exec_raw_no_follow("import time, machine\ntime.sleep_ms(100)\nmachine.reset()")
    except Exception:
        pass
    _close(t)


def wait_status(port: str, timeout: float = 20.0, progress: Progress = None) -> str:
    """Send `?` every 0.5 s until a line starting with `<` comes back (the port may vanish and
    come back while a USB board resets). FlashError with the last output when none does."""
    import serial
    end = time.monotonic() + timeout
    seen = b""
    while time.monotonic() < end:
        try:
            s = serial.Serial(port, 115200, timeout=0.1, exclusive=True)
        except (serial.SerialException, OSError, ValueError):
            time.sleep(0.2)
            continue
        try:
            buf = b""
            ask = 0.0
            while time.monotonic() < end:
                now = time.monotonic()
                if now >= ask:
                    s.write(b"?")
                    ask = now + 0.5
                chunk = s.read(512)
                if not chunk:
                    continue
                buf += chunk
                seen = (seen + chunk)[-2000:]
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    text = line.strip(b"\r ").decode(errors="replace")
                    if text.startswith("<"):
                        return text
                # at the REPL: its prompt, then the echo of the `?`s sent since
                if re.search(rb">>> \?*$", buf) and b"Traceback" in seen:
                    raise FlashError("the firmware stopped with an error: " + _last_error(seen))
        except (serial.SerialException, OSError):
            time.sleep(0.2)     # the port went away (USB reset): open it again
        finally:
            s.close()
    tail = seen.decode(errors="replace").strip().splitlines()[-3:]
    raise FlashError(f"the firmware did not answer `?` within {timeout:g} s"
                     + (f" (last output: {' | '.join(tail)[-200:]})" if tail else " (no output)"))


def _last_error(out: bytes) -> str:
    lines = [ln.strip() for ln in out.decode(errors="replace").splitlines() if ln.strip()]
    for ln in reversed(lines):
        if re.match(r"^[A-Za-z_]\w*(Error|Exception|Interrupt|Exit)\b", ln):
            return ln[:200]
    return lines[-2][:200] if len(lines) > 1 else "?"


def _one_line(e: BaseException) -> str:
    """The last line of an error (a board's traceback ends with the exception)."""
    text = str(getattr(e, "error_output", "") or e).strip()
    return text.splitlines()[-1] if text else type(e).__name__


def _say(progress: Progress, msg: str) -> None:
    if progress:
        progress(msg)


def print_progress(msg: str) -> None:
    sys.stdout.write(f"flash: {msg}\n")
    sys.stdout.flush()


# ---------------------------------------------------------------------------- all of it
def flash(port: str, mpy: bool = True, params: str | Path = PARAMS,
          firmware: str | Path | None = None, cal: Iterable[str | Path] = (),
          check: bool = True, timeout: float = 20.0, progress: Progress = print_progress) -> dict:
    """Flash the firmware onto the board at port; a summary dict. FlashError on failure."""
    firmware = Path(firmware) if firmware else FIRMWARE
    check_port(port)
    modules, items = plan(firmware, Path(params), cal)
    native = [p.name for p in modules if uses_native(p.read_text())]
    emits = mpy_cross_emits(tool("mpy-cross")) if mpy else None
    _say(progress, f"connecting to {port}")
    t = _open(port)
    out_dir = Path(tempfile.mkdtemp(prefix="robotworks-flash-"))
    try:
        board = board_info(t)
        _say(progress, "board: " + board.describe())
        if board.platform in ("rp2", "esp32"):
            load_params(Path(params), board.platform)   # its pin map is in the file
        if mpy:
            assert emits is not None
            march = check_compat(board, emits, native)
            _say(progress, f"compiling {len(modules)} modules with mpy-cross (mpy v{emits[0]}.{emits[1]}"
                           + (f", -march={march} for {', '.join(native)}" if march else "") + ")")
            items = compile_modules(modules, out_dir, tool("mpy-cross"), march, native) + items
        else:
            items = [Item(p, p.name, "source") for p in modules] + items
        new = {it.name: it.src.stat().st_size for it in items}
        stale = stale_files(items, board.files)
        gone = {n: board.files[n] for n in set(stale) | (set(new) & set(board.files))}
        check_space(board, new, gone)
        removed = _transfer(t, items, stale, progress)
        _say(progress, "resetting the board")
        reset(t)
    except BaseException:
        _close(t)
        raise
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    status = ""
    if check:
        _say(progress, "waiting for the firmware to answer `?`")
        status = wait_status(port, timeout, progress)
        _say(progress, f"the firmware answers: {status}")
    major, sub = board.mpy_version
    return {"port": port, "board": {"version": ".".join(str(x) for x in board.version),
                                    "platform": board.platform, "mpy": f"{major}.{sub}",
                                    "arch": board.arch},
            "files": [{"name": it.name, "size": new[it.name]} for it in items],
            "removed": removed, "status": status}
