"""The virtual board's tests (tests/test_vboard.py, tests/test_flash.py) on the qemu board.

The same test functions run with `vboard --target qemu` behind VBoardProcess
($ROBOTWORKS_VBOARD_TARGET). Where a test looks at the unix board's insides (its flash is a
folder of files there; here the folder holds flash.img, the littlefs image), a version below
asks the board instead, for the same fact. Added: what persists on the board's flash across
resets and a new QEMU, and `mpremote mount`.

`make test` runs the smoke subset (SMOKE); `make test-board` (ROBOTWORKS_TEST_BOARD=all) all.
The board's heap here is 256 KB: the firmware as .mpy files needs more than 192 KB with a
full planner queue (tests/test_qemu_memory.py holds that figure); these tests are about the
protocol, ports and resets.
"""
from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
import test_flash
import test_vboard
from conftest import ROOT
from test_flash import run_flash, standin_firmware
from test_vboard import board  # noqa: F401  (the stand-in firmware's board, for the tests below)
from test_vboard import Term, _children, _wait_gone, boot_number, mpremote, standin_flash

from host import vboard_qemu as vq
from host.vboard import VBoardProcess, parse_size

FULL = os.environ.get("ROBOTWORKS_TEST_BOARD") == "all"
HEAP = "256K"
SMOKE = {"test_pyserial_talks_to_the_firmware", "test_ctrl_c_reaches_the_repl_and_mpremote_works",
         "test_resets_restart_main_on_the_same_port", "test_mpremote_right_after_a_reset",
         "test_flash_a_blank_virtual_board_then_use_it", "test_default_flash_holds_the_firmware",
         "test_calibration_tasks_and_pose_persist_across_resets",
         "test_mpremote_mount_lends_the_pc_folder"}
BOARD_TESTS = {
    test_vboard: ("test_port_is_the_first_line_at_once", "test_pyserial_talks_to_the_firmware",
                  "test_resets_restart_main_on_the_same_port",
                  "test_heap_option_caps_the_firmware", "test_boot_messages_wait_for_the_first_client",
                  "test_bad_params_on_the_flash_say_alarm_12_to_the_first_client",
                  "test_sigkill_of_the_supervisor_kills_micropython_and_the_next_board_sweeps"),
    test_flash: ("test_port_users_sees_a_plain_open", "test_a_firmware_that_fails_at_boot_is_reported",
                 "test_flash_the_real_firmware"),
}
for _mod, _names in BOARD_TESTS.items():
    for _name in _names:
        if FULL or _name in SMOKE:
            globals()[_name] = getattr(_mod, _name)


@pytest.fixture(autouse=True)
def qemu_target(monkeypatch):
    monkeypatch.setenv("ROBOTWORKS_VBOARD_TARGET", "qemu")
    monkeypatch.setenv("ROBOTWORKS_VBOARD_HEAP", HEAP)


@pytest.fixture(scope="module", autouse=True)
def qemu_build():
    import subprocess
    r = subprocess.run(["make", "-s", "qemu"], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, "make qemu failed:\n" + (r.stdout + r.stderr)[-3000:]


def flash_names(port: str) -> set[str]:
    return set(re.findall(r"^\s*\d+\s+(\S+)$", mpremote(port, "fs", "ls"), re.M))


def smoke(fn):
    """Defined here for the qemu board; in `make test` only when in SMOKE."""
    return fn if FULL or fn.__name__ in SMOKE else None


# ---------------------------------------------------------------------------- test_vboard's, asking the board
@smoke
def test_ctrl_c_reaches_the_repl_and_mpremote_works(board, tmp_path):
    with Term(board.port) as t:
        t.ask()
        t.send(b"\x03")
        t.expect(rb"KeyboardInterrupt")
        t.expect(rb">>> ")
        t.send(b"6*7\r")
        t.expect(rb"42\r\n>>> ")
    assert {"main.py", "boots.txt"} <= flash_names(board.port)
    assert mpremote(board.port, "exec", "import machine; print(hasattr(machine, 'HW'), 6 * 7)").split() == ["True", "42"]
    src = tmp_path / "hello.py"
    src.write_text("print('hello from flash')\n")
    mpremote(board.port, "fs", "cp", str(src), ":hello.py")
    # on the board's flash: littlefs keeps a small file's bytes in the image as they are
    assert b"print('hello from flash')" in (tmp_path / "flash" / vq.FLASH_IMAGE).read_bytes()
    assert "hello from flash" in mpremote(board.port, "exec", "import hello")


@smoke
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
        cap = parse_size(HEAP)
        assert bits == 32 and 0.95 * cap <= total <= cap
        out = mpremote(vb.port, "exec", "try:\n b = bytearray(%d)\nexcept MemoryError:\n print('MemoryError')" % cap)
        assert "MemoryError" in out


@smoke
def test_mpremote_right_after_a_reset(tmp_path):
    """Its Ctrl-C comes while the board resets (or just before): it must interrupt the old
    firmware or the new one, and the exec run (on the qemu board the reset is the board's own,
    SYSRESETREQ, and its UART takes every byte)."""
    log = tmp_path / "vboard.log"
    with open(log, "w") as err, VBoardProcess(flash=standin_flash(tmp_path / "flash"),
                                              stderr=err, verbose=True) as vb:
        for _ in range(10):
            mpremote(vb.port, "reset")
            assert mpremote(vb.port, "exec", "print(6 * 7)", timeout=15).strip() == "42"
    assert log.read_text().count("QEMU started") == 1, log.read_text()   # no QEMU restart


@smoke
def test_default_flash_holds_the_firmware():
    with VBoardProcess() as vb:
        with Term(vb.port) as t:          # the firmware's own report, not the stand-in's
            t.ask(pattern=rb"<Idle\|MPos:0\.000,118\.000,48\.000,[^>\r\n]*\|Q:0\.000,[^>\r\n]*>",
                  timeout=20)
        names = flash_names(vb.port)
    for f in ROOT.joinpath("firmware").glob("*.py"):     # as `flash` leaves a board: .mpy
        assert (f.name if f.name in ("main.py", "boot.py") else f.stem + ".mpy") in names
    assert "shared_params.json" in names


@smoke
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_stop_leaves_no_process_and_no_temp_folder(sig):
    import json
    vb = VBoardProcess(extra=["--json"])
    info = json.loads(vb.port)
    flash = Path(info["flash"])
    assert (flash / vq.FLASH_IMAGE).is_file() and info["heap"] == parse_size(HEAP)
    end = time.monotonic() + 5
    while not _children(vb.pid) and time.monotonic() < end:
        time.sleep(0.05)
    kids = _children(vb.pid)
    assert kids, "QEMU is not running"
    vb.proc.send_signal(sig)
    assert vb.proc.wait(10) == 0
    vb.stop()
    for k in kids:
        assert _wait_gone(k), f"QEMU (pid {k}) outlived the board"
    assert not flash.parent.exists(), "temporary folder left behind"


# ---------------------------------------------------------------------------- test_flash's, asking the board
@smoke
def test_busy_port_is_refused(tmp_path):
    fw = standin_firmware(tmp_path)
    with VBoardProcess(flash=tmp_path / "flash", blank=True) as vb:
        with Term(vb.port):
            r = run_flash("--port", vb.port, "--firmware", str(fw))
            assert r.returncode == 1
            assert re.fullmatch(rf"robotworks flash: error: port {vb.port} is busy, used by {os.getpid()} .*\n",
                                r.stderr)
        assert mpremote(vb.port, "fs", "ls").strip() == "ls :"      # nothing was touched


@smoke
def test_flash_a_blank_virtual_board_then_use_it(tmp_path):
    fw = standin_firmware(tmp_path)
    modules = sorted(p.stem for p in fw.glob("*.py") if p.name != "main.py")
    with VBoardProcess(flash=tmp_path / "flash", blank=True) as vb:
        r = run_flash("--port", vb.port, "--firmware", str(fw))
        assert r.returncode == 0, r.stderr
        out = r.stdout
        assert "mpy v6.3" in out and "armv6m" in out and f"[1/{len(modules) + 2}]" in out
        assert f"[{len(modules) + 2}/{len(modules) + 2}] main.py" in out      # main.py last
        assert re.search(r"the firmware answers: <Idle\|.*Boot:1.*Kin:kinematics.mpy", out)
        with Term(vb.port) as t:                 # the flashed firmware runs from the board
            status = t.ask()
            assert "Arm:1" in status and "Sim:1" in status and "Kin:kinematics.mpy" in status
        names = flash_names(vb.port)
        assert {m + ".mpy" for m in modules} <= names
        assert {"main.py", "shared_params.json"} <= names and not names & {m + ".py" for m in modules}


# ---------------------------------------------------------------------------- the qemu board's flash
def _answers(t: Term, line: str) -> str:
    t.send(line.encode() + b"\n")
    return t.expect(rb"(ok|error:\d+[^\r\n]*)\r").group(1).decode()


def _idle_q(t: Term, timeout: float = 30.0) -> list[float]:
    """The pose once the arm is Idle and settled: two Idle reports 0.3 s apart that agree (the
    l2 axis may still be settling when the move is done; more so on a busy PC)."""
    end = time.monotonic() + timeout
    last = None
    while True:
        st = t.ask(pattern=rb"<Idle\|[^>\r\n]*>", timeout=timeout)
        q = [float(x) for x in re.search(r"Q:([^|>]*)", st).group(1).split(",")]
        if q == last:
            return q
        if time.monotonic() > end:
            raise AssertionError(f"the arm did not settle: {last} then {q}")
        last = q
        time.sleep(0.3)


@smoke
def test_calibration_tasks_and_pose_persist_across_resets(tmp_path):
    """CAL + CAL SAVE, TASK SET and the last Idle pose are on the board's flash after a soft
    reset, a hard reset and a new QEMU on the same --flash folder. (The pose keeps l2 where it
    is: the l2 position loop needs the board in real time, which a busy PC may not give the
    qemu board; the servos follow their pulses whatever the pace.)"""
    flash = tmp_path / "flash"
    pose = [12.0, 0.0, -20.0, 10.0, 40.0, -15.0]
    with VBoardProcess(flash=flash) as vb:
        with Term(vb.port) as t:
            t.ask(timeout=30)
            assert _answers(t, "CAL q3 -90 510 90 2490 1.5") == "ok"
            assert _answers(t, "CAL SAVE") == "ok"
            assert _answers(t, "TASK SET keep 5 2 10 0 30 0") == "ok"
            assert _answers(t, "MOVEJ " + " ".join("%g" % v for v in pose)) == "ok"
            time.sleep(0.5)
            got = _idle_q(t)                  # (l2 settles within its axis tolerance)
            assert max(abs(a - b) for a, b in zip(got, pose)) < 0.2, got
            pose = got
            t.send(b"\x03")                   # MicroPython's soft reset: Ctrl-C, Ctrl-D
            t.expect(rb">>> ")
            t.send(b"\x04")
            t.expect(rb"MPY: soft reboot")
            _check_kept(t, pose)
        mpremote(vb.port, "reset")            # hard reset
        with Term(vb.port) as t:
            _check_kept(t, pose)
    with VBoardProcess(flash=flash) as vb:    # a new QEMU, the same flash.img
        with Term(vb.port) as t:
            _check_kept(t, pose)


def _check_kept(t: Term, pose: list[float]) -> None:
    got = _idle_q(t)
    assert max(abs(a - b) for a, b in zip(got, pose)) <= 0.001, (got, pose)
    t.send(b"CAL\n")
    cal = t.expect(rb"\[CAL:q3:([^\]]*)\]").group(1).decode().split(",")
    assert [float(x) for x in cal[:4]] == [-90.0, 510.0, 90.0, 2490.0], cal
    t.send(b"TASK LIST\n")
    t.expect(rb"keep")
    t.expect(rb"ok\r")


@smoke
def test_mpremote_mount_lends_the_pc_folder(tmp_path):
    (tmp_path / "pc.py").write_text("print('from the pc', 6 * 7)\n")
    with VBoardProcess(blank=True) as vb:
        out = mpremote(vb.port, "mount", str(tmp_path), "exec", "import pc", timeout=60)
    assert "from the pc 42" in out


for _name in [n for n, v in list(globals().items()) if n.startswith("test_") and v is None]:
    del globals()[_name]
