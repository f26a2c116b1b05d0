"""The jog console: batch mode end to end on a virtual board, and the interactive mode in a pty."""
from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time

from conftest import ROOT

from host.console import Status, realtime_of
from host.tui import split_keys


def test_status_parse_and_realtime_words():
    st = Status.parse("<Idle|MPos:1.000,2.000,3.000,4.000,5.000,6.000|Q:0.000,1.000,2.000,3.000,4.000,5.000|Sing:wrist>")
    assert st.state == "Idle" and st.mpos[2] == 3.0 and st.q[5] == 5.0 and st.fields["Sing"] == "wrist"
    assert Status.parse("ok") is None
    assert realtime_of("?") == b"?" and realtime_of("!") == b"!" and realtime_of("^X") == b"\x18"
    assert realtime_of("MOVEJ 1 2 3 4 5 6") is None


def test_split_keys_keeps_escape_sequences():
    assert split_keys("a\x1b[A\x1b[5~b\x1bOC") == ["a", "\x1b[A", "\x1b[5~", "b", "\x1b[C"]


def test_batch_mode_prints_status_and_answers_exit_status():
    r = subprocess.run([sys.executable, "-m", "host", "console"], input="?\nMOVEJ 5 0 0 0 0 0\n",
                       cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert any(l.startswith("<Idle|MPos:0.000,118.000,48.000") for l in lines), r.stdout
    assert "ok" in lines
    r = subprocess.run([sys.executable, "-m", "host", "console", "--wait"],
                       input="MOVEJ 5 0 0 0 0 0\nFROB\nIK 0 118 48 -90 -90 0\n",
                       cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert r.returncode == 1, r.stdout + r.stderr          # FROB was refused
    assert any(l.startswith("error:200") for l in r.stdout.splitlines())
    assert any(l.startswith("[IK:") for l in r.stdout.splitlines())
    assert "Q:5.000,0.000,0.000,0.000,0.000,0.000" in r.stdout      # --wait: the final pose


def test_batch_mode_bad_port_is_one_line_exit_2():
    r = subprocess.run([sys.executable, "-m", "host", "console", "--port", "/dev/does-not-exist"],
                       input="?\n", cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "does-not-exist" in r.stderr


def _read_until(fd: int, needle: bytes, timeout: float) -> bytes:
    buf = b""
    end = time.monotonic() + timeout
    while needle not in buf and time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], 0.1)
        if r:
            try:
                buf += os.read(fd, 65536)
            except OSError:
                break
    return buf


def test_interactive_mode_keys_in_screen_out():
    pid, fd = pty.fork()
    if pid == 0:   # the console on a terminal, with its own virtual board
        os.chdir(ROOT)
        os.execv(sys.executable, [sys.executable, "-m", "host", "console"])
    try:
        screen = _read_until(fd, b"Idle", 60)
        assert b"RobotWorks jog console" in screen and b"Idle" in screen, screen[-2000:]
        os.write(fd, b"5")                 # joint J5
        os.write(fd, b"\t\t")              # step 10
        time.sleep(0.3)
        os.write(fd, b"+")                 # J5 + 10 deg
        screen = _read_until(fd, b"10.00", 15)
        assert b"step 10" in screen and b"joint J5" in screen
        assert b"10.00" in screen, screen[-3000:]
        os.write(fd, b":")                 # the command line
        os.write(fd, b"FK 0 0 0 0 0 0\r")
        screen = _read_until(fd, b"[FK:", 10)
        assert b"[FK:0.000,118.000,48.000" in screen, screen[-3000:]
        os.write(fd, b"Q")
        _read_until(fd, b"\x1b[?25h", 10)
    finally:
        for _ in range(50):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            time.sleep(0.1)
        else:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
        os.close(fd)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0


class _FakeSerial:
    """A serial port whose board can be unplugged: read/write raise while unplugged, and
    open fails until it is plugged back; what was written is recorded."""

    plugged = True
    opened = 0
    written: list[bytes] = []
    pending = b""

    def __init__(self, port, baud, timeout=None, exclusive=None):
        import serial
        if not _FakeSerial.plugged:
            raise serial.SerialException(f"could not open port {port}")
        _FakeSerial.opened += 1
        self.gen = _FakeSerial.opened

    def _check(self):
        import serial
        if not _FakeSerial.plugged or self.gen != _FakeSerial.opened:
            raise serial.SerialException("device disconnected")

    @property
    def in_waiting(self):
        self._check()
        return len(_FakeSerial.pending)

    def read(self, n):
        self._check()
        time.sleep(0.01)
        out, _FakeSerial.pending = _FakeSerial.pending[:n], _FakeSerial.pending[n:]
        return out

    def write(self, data):
        self._check()
        _FakeSerial.written.append(data)

    def flush(self):
        pass

    def close(self):
        pass


def test_link_notices_unplug_reset_and_reconnects_without_dropping_input():
    from host.console import Link
    events: list[str] = []
    link = Link("/dev/fake", opener=_FakeSerial, on_event=events.append)
    _FakeSerial.pending = b"Grbl 1.1h ['$' for help]\r\n"
    link.open(timeout=2)
    assert link.next_line(1.0).startswith("Grbl")
    _FakeSerial.plugged = False                 # unplugged
    time.sleep(0.2)
    assert any("disconnected" in e for e in events) and not link.connected.is_set()
    import threading
    sender = threading.Thread(target=link.send_line, args=("MOVEJ 1 2 3 4 5 6",))
    sender.start()                              # typed while the board is away: it waits
    time.sleep(0.3)
    assert b"MOVEJ 1 2 3 4 5 6\n" not in _FakeSerial.written
    _FakeSerial.pending = b"Grbl 1.1h ['$' for help]\r\nok\r\n"
    _FakeSerial.plugged = True                  # back (it reset on the way)
    sender.join(5)
    assert not sender.is_alive() and b"MOVEJ 1 2 3 4 5 6\n" in _FakeSerial.written
    assert any("reconnected" in e for e in events)
    time.sleep(0.3)
    assert any("board reset" in e for e in events), events
    link.close()


class _LinesLink:
    """What Tui needs of a Link: lines in, bytes out."""

    def __init__(self, lines):
        self.lines = list(lines)
        self.sent = []
        self.on_event = None

    def next_line(self, timeout=0):
        return self.lines.pop(0) if self.lines else None

    def write(self, data, wait=None):
        self.sent.append(data)


def test_live_view_follows_the_status_and_v_toggles_it(arm, monkeypatch):
    import io

    import matplotlib
    matplotlib.use("Agg", force=True)
    from host import plot, tui
    views = []

    def factory():
        views.append(plot.LiveView(arm, deg=True, force=True))
        return views[-1]

    link = _LinesLink([])
    t = tui.Tui(link, out=io.StringIO(), fd_in=0, arm=arm, view_factory=factory)
    clock = [100.0]
    monkeypatch.setattr(tui.time, "monotonic", lambda: clock[0])
    link.lines.append("<Idle|MPos:0.000,118.000,48.000,0,0,0|Q:0.000,0.000,0.000,0.000,0.000,0.000>")
    t.pump_lines()
    t.handle_key("v", clock[0])
    assert len(views) == 1 and t.view is views[0] and views[0].q == (0.0,) * 6
    # a new pose: redrawn, but not more often than VIEW_PERIOD
    link.lines.append("<Run|MPos:1,2,3,0,0,0|Q:10.000,5.000,0.000,0.000,0.000,0.000>")
    clock[0] += 0.05
    t.pump_lines()
    assert views[0].q == (0.0,) * 6
    clock[0] += tui.VIEW_PERIOD
    link.lines.append("<Run|MPos:1,2,3,0,0,0|Q:20.000,5.000,0.000,0.000,0.000,0.000>")
    t.pump_lines()
    assert views[0].q == (20.0, 5.0, 0.0, 0.0, 0.0, 0.0)
    # what is drawn is the arm at that q: the tool point plot.tool_pose gives is on a line
    (x, y, z), _, _ = plot.tool_pose(arm, views[0].q, deg=True)
    pts = [p for ln in views[0].ax.lines for p in zip(*ln.get_data_3d())]
    assert min(abs(px - x) + abs(py - y) + abs(pz - z) for px, py, pz in pts) < 1e-6
    # v again closes it; the window closed by the user is noticed
    t.handle_key("v", clock[0])
    assert t.view is None and not views[0].open()
    t.handle_key("v", clock[0])
    assert len(views) == 2
    views[1].close()
    clock[0] += 1.0
    link.lines.append("<Idle|MPos:1,2,3,0,0,0|Q:30.000,5.000,0.000,0.000,0.000,0.000>")
    t.pump_lines()
    assert t.view is None and any("window closed" in line for line in t.log)


def test_live_view_without_a_display_says_so(arm, monkeypatch):
    import io

    from host import tui
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    t = tui.Tui(_LinesLink([]), out=io.StringIO(), fd_in=0, arm=arm)
    t.handle_key("v", 0.0)
    assert t.view is None and "no display" in t.log[-1]


def test_link_sees_the_repl_prompt_and_the_firmware_coming_back():
    """After mpremote a board sits at its REPL: the console said '(no status yet)' forever."""
    from host.console import AT_REPL, Link
    events: list[str] = []
    _FakeSerial.plugged = True
    _FakeSerial.pending = b"MicroPython v1.28.0 on 2026-01-01; linux\r\n>>> ???"
    link = Link("/dev/fake", opener=_FakeSerial, on_event=events.append)
    link.open(timeout=2)
    end = time.monotonic() + 3
    while not link.at_repl and time.monotonic() < end:
        time.sleep(0.02)
    assert link.at_repl and events == [AT_REPL]
    _FakeSerial.pending = b"\r\nGrbl 1.1h ['$' for help]\r\n"       # Ctrl-D: main.py runs
    end = time.monotonic() + 3
    while link.at_repl and time.monotonic() < end:
        time.sleep(0.02)
    assert not link.at_repl
    _FakeSerial.pending = b"<Idle|MPos:0,0,0>"                        # a report not ended yet
    time.sleep(0.2)
    assert not link.at_repl
    link.close()


def test_tui_at_the_repl_offers_ctrl_d_and_every_quit_key_quits(arm):
    from host.console import RESTART
    from host.tui import Tui
    link = _LinesLink([])
    link.at_repl = True
    tui = Tui(link, out=open(os.devnull, "w"), fd_in=0, arm=arm)
    assert "REPL" in tui.status_text()[1] and "Ctrl-D restarts" in tui.status_text()[1]
    tui.handle_key("\x04", 0.0)
    assert link.sent == [RESTART] and tui.running
    link.at_repl = False
    for key in ("q", "Q", "\x03", "\x04"):
        tui.running = True
        tui.handle_key(key, 1.0)
        assert not tui.running, repr(key)


def test_batch_console_restarts_a_board_left_at_its_repl_by_mpremote(tmp_path):
    from host.vboard import VBoardProcess
    from conftest import tool
    log = tmp_path / "vboard.log"
    with open(log, "w") as err, VBoardProcess(stderr=err, verbose=2) as vb:
        try:
            r = subprocess.run([tool("mpremote"), "connect", vb.port, "exec", "print(6 * 7)"],
                               capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired as e:
            # a fresh-clone run (load ~3 on 2 CPUs) once hung here: the bytes each side sent
            raise AssertionError(f"{e}\n--- vboard -v -v log (last 6000 chars):\n"
                                 f"{log.read_text()[-6000:]}") from e
        assert r.stdout.strip() == "42"             # the firmware is stopped now
        r = subprocess.run([sys.executable, "-m", "host", "console", "--port", vb.port],
                           input="?\n", cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "restarting the firmware" in r.stderr and "<Idle|" in r.stdout


def test_batch_json_is_one_object_per_line_sent():
    r = subprocess.run([sys.executable, "-m", "host", "console", "--json", "--wait"],
                       input="?\nMOVEJ 5 0 0 0 0 0\nFROB\n", cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    import json
    objs = [json.loads(l) for l in r.stdout.splitlines()]
    assert r.returncode == 1 and [o["sent"] for o in objs] == ["?", "MOVEJ 5 0 0 0 0 0", "FROB", None]
    assert objs[0]["status"]["state"] == "Idle" and objs[0]["status"]["mpos"][:3] == [0.0, 118.0, 48.0]
    assert objs[1]["ok"] and objs[1]["answers"] == ["ok"]
    assert not objs[2]["ok"] and objs[2]["answers"][0].startswith("error:200")
    assert objs[3]["final"]["q"] == [5.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_batch_wait_lets_each_motion_finish_before_the_next_line():
    """MOVEJ then TASK SAVE gave error:8 (not idle): --wait waits after each line."""
    r = subprocess.run([sys.executable, "-m", "host", "console", "--wait"],
                       input="MOVEJ 0 0 0 0 30 0\nTASK SAVE a\nTASK LIST\n",
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "error" not in r.stdout and "[TASK:a:0.000,0.000,0.000,0.000,30.000,0.000]" in r.stdout


def test_p_saves_its_picture_in_the_pictures_folder_not_here(arm, tmp_path, monkeypatch):
    from host.tui import Tui
    monkeypatch.chdir(tmp_path)
    link = _LinesLink(["<Idle|MPos:0,118,48,-90,-90,0|Q:0,0,0,0,30,0>"])
    link.at_repl = False
    tui = Tui(link, out=open(os.devnull, "w"), fd_in=0, arm=arm, pictures=tmp_path / "pics")
    tui.pump_lines()
    tui.handle_key("p", 0.0)
    saved = list((tmp_path / "pics").glob("pose_*.png"))
    assert len(saved) == 1 and saved[0].read_bytes().startswith(b"\x89PNG")
    assert not list(tmp_path.glob("pose_*.png"))
    (tmp_path / "afile").write_text("x")            # not a folder, even for root
    tui.pictures = tmp_path / "afile" / "sub"
    tui.handle_key("p", 1.0)
    assert "no picture: cannot write" in tui.log[-1]
