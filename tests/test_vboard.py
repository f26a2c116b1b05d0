"""The virtual board end to end: real processes on pseudo-terminals, pyserial and mpremote.

A stand-in main.py (STANDIN_MAIN, written into each test's flash folder) plays the firmware:
`?` is answered with a GRBL-style `<Idle|...>` line, every other line with `ok HEX` (the hex of
the bytes received), `RESET` calls machine.reset(); boots are counted in boots.txt on the flash.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial
from conftest import ROOT, tool

from host import vboard
from host.vboard import DEFAULT_HEAP, VBoardProcess, VirtualBoard, parse_size

STANDIN_MAIN = r'''
# stand-in firmware for the host tests: `?` -> <Idle|...>, a line -> ok HEX, RESET -> reset
import sys, select, gc
import machine
try:
    import params, kinematics
    ARM = 1 if kinematics.Arm(params.load("shared_params.json")) else 0
    KIN = kinematics.__file__.split("/")[-1]
except ImportError:
    ARM = 0
    KIN = "none"
BOOT = 0
try:
    with open("boots.txt") as f:
        BOOT = int(f.read())
except (OSError, ValueError):
    pass
BOOT += 1
with open("boots.txt", "w") as f:
    f.write(str(BOOT))
print("standin boot %d" % BOOT)
poll = select.poll()
poll.register(sys.stdin, select.POLLIN)
line = b""
while True:
    if not poll.poll(50):
        continue
    c = sys.stdin.buffer.read(1)
    if c == b"?":
        sys.stdout.write("<Idle|MPos:0.000,0.000,0.000|Boot:%d|Heap:%d|Sim:%d|Arm:%d|Kin:%s>\n"
                         % (BOOT, gc.mem_free() + gc.mem_alloc(), hasattr(machine, "HW"), ARM, KIN))
    elif c == b"\n":
        cmd = line.strip()
        line = b""
        if cmd == b"RESET":
            machine.reset()
        print("ok " + "".join("%02x" % b for b in cmd))
    else:
        line += c
'''


def standin_flash(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "main.py").write_text(STANDIN_MAIN)
    return folder


class Term:
    """A pyserial connection with expect()."""

    def __init__(self, port: str) -> None:
        self.s = serial.Serial(port, 115200, timeout=0.05, exclusive=True)
        self.seen = b""

    def send(self, data: bytes) -> None:
        self.s.write(data)

    def expect(self, pattern: bytes, timeout: float = 10.0) -> re.Match:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while True:
            m = rx.search(self.seen)
            if m:
                self.seen = self.seen[m.end():]
                return m
            if time.monotonic() > end:
                raise AssertionError(f"no {pattern!r} in {timeout} s; got {self.seen[-400:]!r}")
            self.seen += self.s.read(4096)

    def ask(self, query: bytes = b"?", pattern: bytes = rb"<Idle\|[^>\r\n]*>", timeout: float = 10.0,
            every: float = 0.5) -> str:
        """Send query every `every` s until pattern comes back (the board may be booting)."""
        end = time.monotonic() + timeout
        while True:
            self.send(query)
            try:
                return self.expect(pattern, every).group(0).decode()
            except AssertionError:
                if time.monotonic() > end:
                    raise

    def close(self) -> None:
        self.s.close()

    def __enter__(self) -> "Term":
        return self

    def __exit__(self, *a: object) -> None:
        self.close()


def mpremote(port: str, *args: str, timeout: float = 30.0) -> str:
    r = subprocess.run([tool("mpremote"), "connect", port, *args], capture_output=True,
                       text=True, timeout=timeout)
    assert r.returncode == 0, f"mpremote {args}: {r.returncode} {r.stdout} {r.stderr}"
    return r.stdout


def boot_number(status: str) -> int:
    return int(re.search(r"Boot:(\d+)", status).group(1))


@pytest.fixture()
def board(tmp_path):
    """A virtual board running the stand-in firmware from tmp_path/flash."""
    with VBoardProcess(flash=standin_flash(tmp_path / "flash")) as vb:
        yield vb


# ---------------------------------------------------------------------------- units
def test_parse_size():
    assert parse_size("192K") == 196608 and parse_size("224K") == DEFAULT_HEAP
    assert parse_size("1M") == 1 << 20
    assert parse_size("200000") == 200000
    assert parse_size("64kb") == 65536
    for bad in ("", "12Q", "-5K", "1K", "1G", "lots"):
        with pytest.raises(ValueError):
            parse_size(bad)


def test_lone_lf_becomes_crlf_across_chunks():
    vb = VirtualBoard(micropython="micropython-not-needed")
    assert vb._crlf(b"a\nb\r\nc") == b"a\r\nb\r\nc"
    assert vb._crlf(b"x\r") == b"x\r"
    assert vb._crlf(b"\ny\n") == b"\ny\r\n"          # the \r came in the previous chunk
    assert vb._crlf(b"\n") == b"\r\n"


def test_cli_errors(tmp_path):
    r = subprocess.run([sys.executable, "-m", "host", "vboard", "--heap", "12Q"], cwd=ROOT,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "not a size" in r.stderr and not r.stdout
    (tmp_path / "junk.txt").write_text("x")
    r = subprocess.run([sys.executable, "-m", "host", "vboard", "--blank", "--flash", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and "not empty" in r.stderr and len(r.stderr.splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "host", "vboard", "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=30)
    assert f"default: {DEFAULT_HEAP // 1024}K" in " ".join(r.stdout.split())   # it said 192K


def _params_without(tmp_path: Path, key: str) -> Path:
    p = json.loads((ROOT / "shared_params.json").read_text())
    del p[key]
    out = tmp_path / f"no_{key}.json"
    out.write_text(json.dumps(p))
    return out


@pytest.mark.parametrize("key", ["boards", "axis", "servo_calibration"])
def test_bad_params_are_refused_up_front(tmp_path, key):
    """A file the kinematics accept but the firmware or the simulated arm cannot drive: it
    started anyway, and its ALARM:12 went to a port nobody read yet."""
    r = subprocess.run([sys.executable, "-m", "host", "vboard", "--params", str(_params_without(tmp_path, key))],
                       cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 1 and not r.stdout and len(r.stderr.splitlines()) == 1
    assert f"bad parameters: {key}: missing" in r.stderr


# ---------------------------------------------------------------------------- the board
def test_port_is_the_first_line_at_once(tmp_path):
    t0 = time.monotonic()
    p = subprocess.Popen([sys.executable, "-m", "host", "vboard", "--flash",
                          str(standin_flash(tmp_path / "flash"))],
                         cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()           # returns only if flushed at once
        assert time.monotonic() - t0 < 10
        port = line.strip()
        assert re.fullmatch(r"/dev/pts/\d+", port), line
        assert os.path.exists(port)
        with Term(port) as t:
            assert "Boot:1" in t.ask()
    finally:
        p.send_signal(signal.SIGINT)
        assert p.wait(10) == 0
        p.stdout.close()


def test_pyserial_talks_to_the_firmware(board):
    with Term(board.port) as t:
        status = t.ask()
        assert status.startswith("<Idle|MPos:")
        assert "Sim:1" in status                  # sim/machine.py shadows the built-in machine
        assert "Kin:none" in status               # only main.py on this flash
        t.send(b"J\x18\x85\x13\x11\x1a\x1c\x7f\xff\r\n")   # no tty mangling, bytes arrive as sent
        t.expect(rb"ok 4a188513111a1c7fff\r\n")
        t.send(b"?")
        t.expect(rb"<Idle\|[^\r\n]*>\r\n")       # a board's "\r\n" line ends


def test_ctrl_c_reaches_the_repl_and_mpremote_works(board, tmp_path):
    with Term(board.port) as t:
        t.ask()
        t.send(b"\x03")
        t.expect(rb"KeyboardInterrupt")
        t.expect(rb">>> ")
        t.send(b"6*7\r")
        t.expect(rb"42\r\n>>> ")
    out = mpremote(board.port, "fs", "ls")
    assert "main.py" in out and "boots.txt" in out
    assert mpremote(board.port, "exec", "import machine; print(hasattr(machine, 'HW'), 6 * 7)").split() == ["True", "42"]
    src = tmp_path / "hello.py"
    src.write_text("print('hello from flash')\n")
    mpremote(board.port, "fs", "cp", str(src), ":hello.py")
    assert (tmp_path / "flash" / "hello.py").read_text() == src.read_text()   # the flash folder
    assert "hello from flash" in mpremote(board.port, "exec", "import hello")


def test_resets_restart_main_on_the_same_port(board):
    port = board.port
    with Term(port) as t:
        assert boot_number(t.ask()) == 1
        t.send(b"\x03")                       # soft reset from the REPL: Ctrl-C, Ctrl-D
        t.expect(rb">>> ")
        t.send(b"\x04")
        t.expect(rb"MPY: soft reboot\r\n")
        t.expect(rb"standin boot 2")
        assert boot_number(t.ask()) == 2
        t.send(b"RESET\n")                    # machine.reset() from the firmware
        t.expect(rb"standin boot 3")
        assert boot_number(t.ask()) == 3
        t.send(b"\x03")                       # machine.reset() typed at the REPL
        t.expect(rb">>> ")
        t.send(b"import machine; machine.reset()\r")
        t.expect(rb"standin boot 4")
    # mpremote: its soft reset happens in the raw REPL, so main.py does not run; reset runs it
    mpremote(port, "soft-reset")
    assert mpremote(port, "fs", "cat", ":boots.txt").strip() == "4"      # (the qemu board's too)
    mpremote(port, "reset")
    with Term(port) as t:
        assert boot_number(t.ask()) == 5
    assert board.proc.poll() is None and os.path.exists(port)


def _wrote_boots(flash: Path) -> bool:
    """The stand-in wrote boots.txt: a file in the flash folder (the unix board), or a name in
    its littlefs image (the qemu board's flash.img)."""
    img = flash / "flash.img"
    return (flash / "boots.txt").exists() or (img.exists() and b"boots.txt" in img.read_bytes())


def test_boot_messages_wait_for_the_first_client(tmp_path):
    """A board keeps what it says at boot until somebody reads it (it was dropped)."""
    flash = standin_flash(tmp_path / "flash")
    with VBoardProcess(flash=flash) as vb:
        end = time.monotonic() + 20
        while not _wrote_boots(flash):                 # written just before its boot line
            assert time.monotonic() < end, "the stand-in never booted"
            time.sleep(0.05)
        time.sleep(0.5)
        with Term(vb.port) as t:
            t.expect(rb"standin boot 1\r\n")             # nothing sent: it was kept


def test_bad_params_on_the_flash_say_alarm_12_to_the_first_client(tmp_path):
    flash = tmp_path / "flash"
    flash.mkdir()
    vboard.fill_flash(flash, params=_params_without(tmp_path, "boards"))
    with VBoardProcess(flash=flash) as vb, Term(vb.port) as t:
        t.expect(rb"ALARM:12\r\n\[MSG:bad parameters, outputs off: boards: missing", timeout=20)


def test_mpremote_right_after_a_reset(tmp_path):
    """Its Ctrl-C comes while the board resets (or just before): it must interrupt the old
    firmware or the new one, never kill MicroPython in a moment its SIGINT handler is off
    ("exited (status -2)"), which sent the input behind it to the dying process (it failed
    12 times in 15; host/ttygate.py)."""
    log = tmp_path / "vboard.log"
    with open(log, "w") as err, VBoardProcess(flash=standin_flash(tmp_path / "flash"),
                                              stderr=err, verbose=True) as vb:
        for k in range(10):
            try:
                mpremote(vb.port, "reset")
                assert mpremote(vb.port, "exec", "print(6 * 7)", timeout=15).strip() == "42"
            except (subprocess.TimeoutExpired, AssertionError) as e:
                # what the board saw says which side lost the bytes (a run at load 7.5 on 2
                # CPUs once timed out in `reset`): the supervisor's log with the failure
                err.flush()
                raise AssertionError(f"round {k}: {e}\n--- vboard -v log (last 4000 chars):\n"
                                     f"{log.read_text()[-4000:]}") from e
    text = log.read_text()
    assert text.count("hard reset") >= 1 and "status -2" not in text, text


def board_flash(vb: VBoardProcess) -> str:
    for i, a in enumerate(vb.proc.args):
        if a == "--flash":
            return vb.proc.args[i + 1]
    raise AssertionError("no --flash")


def test_blank_board_has_an_empty_flash_and_a_repl():
    with VBoardProcess(blank=True) as vb:
        with Term(vb.port) as t:
            t.send(b"\r")
            t.expect(rb">>> ")
            t.send(b"?\r")                      # no firmware: the REPL answers, not `<Idle|`
            t.expect(rb"SyntaxError")
        assert mpremote(vb.port, "fs", "ls").strip() == "ls :"
        total, bits = map(int, mpremote(vb.port, "exec", "import gc, sys; "
                                        "print(gc.mem_free() + gc.mem_alloc(), 64 if sys.maxsize > 1 << 32 else 32)").split())
        cap = DEFAULT_HEAP * bits // 32        # a 32-bit board's heap, scaled to the word size
        assert 0.95 * cap <= total <= cap
        out = mpremote(vb.port, "exec", "try:\n b = bytearray(%d)\nexcept MemoryError:\n print('MemoryError')" % cap)
        assert "MemoryError" in out            # what fits on a PC does not fit on an RP2040


def test_heap_option_caps_the_firmware(tmp_path):
    with VBoardProcess(flash=standin_flash(tmp_path / "flash"), heap="96K") as vb:
        with Term(vb.port) as t:
            heap = int(re.search(r"Heap:(\d+)", t.ask()).group(1))
        bits = int(mpremote(vb.port, "exec", "import sys; print(64 if sys.maxsize > 1 << 32 else 32)"))
    cap = 96 * 1024 * bits // 32
    assert 0.95 * cap <= heap <= cap


def test_default_flash_holds_the_firmware():
    with VBoardProcess() as vb:
        with Term(vb.port) as t:          # the firmware's own report, not the stand-in's
            t.ask(pattern=rb"<Idle\|MPos:0\.000,118\.000,48\.000,[^>\r\n]*\|Q:0\.000,[^>\r\n]*>",
                  timeout=20)
        with Term(vb.port) as t:          # break into the REPL for mpremote
            t.send(b"\x03")
            t.expect(rb">>> ")
        names = mpremote(vb.port, "fs", "ls").split()
    for f in ROOT.joinpath("firmware").glob("*.py"):     # as `flash` leaves a board: .mpy
        assert (f.name if f.name in ("main.py", "boot.py") else f.stem + ".mpy") in names
    assert "shared_params.json" in names


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    st = Path(f"/proc/{pid}/stat")
    return not (st.exists() and st.read_text().split(")")[-1].split()[0] == "Z")


def _wait_gone(pid: int, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_stop_leaves_no_process_and_no_temp_folder(sig):
    vb = VBoardProcess(extra=["--json"])
    info = json.loads(vb.port)
    port, flash = info["port"], Path(info["flash"])
    assert flash.is_dir() and (flash / "params.mpy").exists() and (flash / "main.py").exists()
    end = time.monotonic() + 5
    while not _children(vb.pid) and time.monotonic() < end:
        time.sleep(0.05)
    kids = _children(vb.pid)
    assert kids, "MicroPython is not running"
    vb.proc.send_signal(sig)
    assert vb.proc.wait(10) == 0
    vb.stop()
    for k in kids:
        assert _wait_gone(k), f"MicroPython (pid {k}) outlived the board"
    assert not flash.parent.exists(), "temporary folder left behind"
    # (the pty number may already serve someone else: other tests run at the same time)


def test_sigkill_of_the_supervisor_kills_micropython_and_the_next_board_sweeps(tmp_path):
    vb = VBoardProcess(extra=["--json"])
    info = json.loads(vb.port)
    end = time.monotonic() + 5
    while not _children(vb.pid) and time.monotonic() < end:
        time.sleep(0.05)
    kids = _children(vb.pid)
    vb.proc.kill()
    vb.proc.wait(5)
    for k in kids:
        assert _wait_gone(k), "MicroPython outlived a killed supervisor"
    tmp = Path(info["flash"]).parent        # nobody could clean up (unless a board another test
    vboard.sweep_stale()                    # started swept it) until the next board starts
    assert not tmp.exists()
    vb.stop()
