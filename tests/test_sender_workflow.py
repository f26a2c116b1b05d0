"""A pen plotter's session with a GRBL sender, end to end on a virtual board (issue 11).

What Universal G-code Sender, CNCjs, bCNC or gSender do with a GRBL 1.1 machine, byte for byte
over the serial port: connect, soft reset, ask $$ / $G / $#, jog X Y Z from the power-up pose
(the wrist singularity q = 0), go over the paper and jog the pen tip onto it, zero the work
position (G10 L20 P1 X0 Y0 Z0, the DRO's "zero" buttons), stream the drawing in work
coordinates with character counting (host/stream.py) while the feed override slider moves
(0x91 / 0x92 written UTF-8 encoded, C2 91 / C2 92, as a JavaScript sender writes them),
hold and resume in the middle, and reset at the end. Every line gets ok, nothing aborts,
and the simulated arm's TRUE pen path (VBOARD_TRACE, as tests/test_stream.py reads it) lies
on the drawing moved by the work offset, within the 0.5 mm that docs/streaming.md gives.

Waits are on conditions (answers, states, the trace), never on fixed sleeps; a board that
fell behind real time fails with the measured gaps and the load (test_stream's rule).

Stalls. When the host holds the virtual board's process up (a busy 2-core machine), the
simulated plant catches up by up to 0.1 s at once with the motor's last effort (sim/plant.py
Plant.sync), so l2 runs on while the firmware's loop is not running: a stall of 0.15 s on
the square's left edge, where l2 moves at 13 mm/s, put the true pen 0.4 mm off the path
(SIGSTOP on the board's process, measured). A real board's loop is not held up that way.
The trace shows each stall as a gap in plant time between its lines (written every 20 ms of
plant time when the firmware reads an input); the path is checked everywhere except the
STALL_RECOVERY_S after each gap over STALL_S, and at least 70 % of the drawn trace must be
checked, else the test fails naming the stalls and the load.
"""
from __future__ import annotations

import importlib.util
import math
import os
import time

import pytest

from conftest import ROOT
from host.console import Link, Status
from host.stream import Streamer, load_program
from test_stream import _dist_to_polyline, _fail_if_behind, _g1_polyline, _true_path

EXAMPLES = ROOT / "examples"
SENDER_JOG_FEED = 600                    # mm/min, a sender's jog feed
STALL_S = 0.04                           # a plant-time gap in the trace over two of its periods
STALL_RECOVERY_S = 0.6                   # the l2 loop settles within this (tests/fw/test_axis: 0.58 s)


def _stalls(true) -> list[tuple[float, float]]:
    """(plant time, length s) of each gap between trace lines longer than STALL_S."""
    return [(a[0], b[0] - a[0]) for a, b in zip(true, true[1:]) if b[0] - a[0] > STALL_S]


def _make_drawing():
    spec = importlib.util.spec_from_file_location("make_drawing", EXAMPLES / "make_drawing.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def vboard(tmp_path, monkeypatch):
    """A fresh virtual board (empty flash: it powers up at q = 0), its arm's TRUE tool point
    traced to tmp_path/'trace.txt'."""
    from host.vboard import VBoardProcess
    monkeypatch.setenv("VBOARD_TRACE", str(tmp_path / "trace.txt"))
    vb = VBoardProcess()
    try:
        yield vb.port
    finally:
        vb.stop()


class Sender:
    """The sender's side of the serial line: lines with their answers, realtime bytes."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.s = Streamer(link)
        self.seen: list[str] = []

    def line(self, text: str, timeout: float = 30.0) -> list[str]:
        """Send a line; its data lines and its final line (status reports left out)."""
        self.link.write(text.encode("ascii") + b"\n")
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            got = self.link.next_line(0.05)
            if got is None or Status.parse(got) is not None:
                continue
            self.seen.append(got)
            out.append(got)
            if got == "ok" or got.startswith("error:"):
                return out
        raise AssertionError(f"no answer to {text!r} within {timeout} s: {out}")

    def ok(self, text: str) -> list[str]:
        out = self.line(text)
        assert out[-1] == "ok", (text, out)
        return out[:-1]

    def reset(self) -> list[str]:
        """0x18, then the banner and what follows it at once."""
        self.link.write(b"\x18")
        end = time.monotonic() + 15.0
        while time.monotonic() < end:
            got = self.link.next_line(0.1)
            if got is not None and got.startswith("Grbl 1.1"):
                break
        else:
            raise AssertionError("no banner after the soft reset")
        out = [got]
        while True:
            got = self.link.next_line(0.5)
            if got is None:
                return out
            out.append(got)

    def status(self) -> Status:
        return self.s.query()

    def idle(self) -> Status:
        return self.s.wait_idle(hz=10)

    def offsets(self) -> dict[str, list[float]]:
        rows = {}
        for s in self.ok("$#"):
            name, vals = s[1:-1].split(":", 1)
            rows[name] = [float(v) for v in vals.split(":")[0].split(",")]
        return rows

    def jog(self, axis: str, step: float, feed: int = SENDER_JOG_FEED) -> list[str]:
        """A jog button: $J=G91 <axis><step> F<feed>; waits until the arm is Idle again and
        returns what the jog said besides 'ok'."""
        before = self.idle().mpos
        said = self.ok(f"$J=G91 {axis}{step:g} F{feed}")
        after = self.idle().mpos
        k = "XYZ".index(axis)
        moved = [after[i] - before[i] for i in range(3)]
        want = [step if i == k else 0.0 for i in range(3)]
        # the firmware's estimate: servo angles slewed at their rated speed, l2 measured by
        # its encoder to within its in-position band (0.02 mm)
        assert all(abs(moved[i] - want[i]) < 0.05 for i in range(3)), (axis, step, moved, said)
        return said


class Slider:
    """What the user does while the drawing runs, driven by the status reports: the feed
    override up (+10 % twice) and down (-10 % three times) as UTF-8 bytes, then a hold, and
    a resume once the hold has stopped the arm."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.t0 = time.monotonic()
        self.step = 0
        self.held_at = 0.0
        self.log: list[tuple[float, str, str]] = []      # (t, state, Ov) of every report
        self.statuses: list[tuple[float, Status]] = []

    def __call__(self, t: float, st: Status) -> None:
        now = time.monotonic() - self.t0
        self.statuses.append((time.monotonic(), st))
        self.log.append((now, st.state, st.fields.get("Ov", "")))
        if self.step == 0 and now > 3.0 and st.state == "Run":
            self.link.write(b"\xc2\x91\xc2\x91")               # +10 %, +10 %
            self.step = 1
        elif self.step == 1 and now > 5.0 and st.fields.get("Ov", "").startswith("120,"):
            self.link.write(b"\xc2\x92" * 3)                     # -10 % three times
            self.step = 2
        elif self.step == 2 and now > 7.0 and st.state == "Run" and st.fields.get("Ov", "").startswith("90,"):
            self.link.write(b"!")                                # feed hold
            self.step = 3
        elif self.step == 3 and st.state == "Hold:0":
            self.held_at = now
            self.step = 4
        elif self.step == 4 and now > self.held_at + 1.0:
            self.link.write(b"~")                                # cycle start
            self.step = 5


def test_a_pen_plotter_session_with_a_grbl_sender(vboard, tmp_path):
    md = _make_drawing()
    program = tmp_path / "drawing_work.gcode"
    assert md.main(["--work", "-o", str(program)]) == 0
    assert program.read_text() == (EXAMPLES / "drawing_work.gcode").read_text(), \
        "run examples/make_drawing.py --work"
    items = load_program(program)
    link = Link(vboard)
    link.open(timeout=10.0)
    try:
        snd = Sender(link)
        # ---- connect, soft reset, what a sender asks first
        assert link.wait_banner(15.0)
        banner = snd.reset()
        assert banner[0] == "Grbl 1.1h ['$' for help]" and "RobotWorks" in banner[1], banner
        assert not [s for s in banner if s.startswith("ALARM")], banner
        settings = snd.ok("$$")
        assert "$20=1" in settings and "$13=0" in settings, settings
        assert snd.ok("$G") == ["[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"]
        rows = snd.offsets()
        assert rows["G54"] == [0.0] * 6 and rows["G92"] == [0.0] * 6 and len(rows) == 11, rows
        st = snd.status()
        assert st.state == "Idle" and st.q == [0.0] * 6, st.raw      # power-up: q = 0 ...
        assert st.fields.get("Sing") == "wrist", st.raw                # ... the wrist singularity
        # ---- jog X Y Z from there: each moves by the step
        said = []
        for axis, step in (("X", 2), ("Y", -2), ("Z", -2), ("X", -2)):
            said += snd.jog(axis, step)
        assert [s for s in said if s.startswith("[MSG:jog from the wrist singularity")], said
        # ---- over the paper (the sender's command line, machine coordinates), then jog the
        # pen tip onto the work origin and zero X Y Z there
        ox, oy, oz = md.WORK_ORIGIN
        snd.ok(f"G53 G0 X{ox + 2:g} Y{oy - 2:g} Z{oz + 5:g} A180 B0 C90")
        snd.idle()
        for axis, step in (("X", -2), ("Y", 2), ("Z", -5)):
            assert snd.jog(axis, step) == []                 # regular pose: plain straight lines
        snd.ok("G10 L20 P1 X0 Y0 Z0")
        g54 = snd.offsets()["G54"]
        assert all(abs(a - b) < 0.01 for a, b in zip(g54, (ox, oy, oz, 0, 0, 0))), g54
        st = snd.status()
        wco = [float(v) for v in st.fields["WCO"].split(",")]     # sent after the change
        assert all(abs(a - b) < 1e-3 for a, b in zip(wco, g54)), st.raw
        # ---- stream the drawing in work coordinates, with the slider and a hold on the way
        slider = Slider(link)
        s = Streamer(link, status_hz=10, on_status=slider)
        res = s.stream(items)
        final = s.wait_idle(hz=10, timeout=60.0)
        assert res.ok and res.acked == res.sent == len(items) and not res.errors, (res.errors[:1], res.aborted)
        assert final.state == "Idle", final.raw
        assert slider.step == 5, ("the slider did not get through", slider.step, slider.log[-5:])
        states = [x[1] for x in slider.log]
        assert "Hold:0" in states and states.index("Hold:0") < len(states) - 1 - states[::-1].index("Run"), \
            "held, then running again"
        ovs = [x[2] for x in slider.log]
        assert "120,100,100" in ovs and ovs.index("120,100,100") < ovs.index("90,100,100"), sorted(set(ovs))
        assert final.fields["Ov"] == "90,100,100", final.raw
        # ---- reset at the end: no alarm, the work offset kept
        banner = snd.reset()
        assert not [x for x in banner if x.startswith("ALARM") or "Reset during motion" in x], banner
        assert snd.status().state == "Idle"
        assert snd.offsets()["G54"] == g54
        assert not [x for x in snd.seen + s.messages if x.startswith("error:") or x.startswith("ALARM")], \
            [x for x in snd.seen + s.messages if x.startswith("error:") or x.startswith("ALARM")]
    finally:
        link.close()
    # ---- where the pen really went: the drawing moved by the work offset
    _, work_path = _g1_polyline(program.read_text())
    path = [(x + g54[0], y + g54[1], z + g54[2]) for x, y, z in work_path]
    assert all(math.dist(a, b) < 0.02 for a, b in zip(path, md.polyline())), "the origin chosen: (0, 55, -30)"
    # the trace is flushed every second of plant time: the first flush after the arm came to
    # rest holds the whole drawing
    trace = tmp_path / "trace.txt"
    deadline = time.monotonic() + 15.0
    true = _true_path(trace)
    t_rest = true[-1][0] if true else 0.0
    while (not true or true[-1][0] < t_rest + 1.0) and time.monotonic() < deadline:
        time.sleep(0.1)
        true = _true_path(trace)
    near = [math.dist(p, path[0]) < 0.5 for t, *p in true]
    enter = next((i for i, n in enumerate(near) if n), None)
    if enter is None:
        _fail_if_behind(slider.statuses, "the pen never reached the drawing's start")
        raise AssertionError(("the true pen never reached the drawing's start",
                              min(math.dist(p, path[0]) for t, *p in true)))
    leave = next((i for i in range(enter, len(true)) if not near[i]), len(true))
    first = min(range(enter, leave), key=lambda i: math.dist(true[i][1:], path[0]))
    drawn = [p for (t, *p) in true[first:]]
    stalls = _stalls(true[first:])
    checked = [p for (t, *p) in true[first:]
               if not any(t0 < t <= t0 + gap + STALL_RECOVERY_S for t0, gap in stalls)]
    errs = [_dist_to_polyline(p, path) for p in checked]
    worst = max(errs)
    end_err = math.dist(drawn[-1], path[-1])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\nsession: {len(items)} lines streamed in {res.elapsed_s:.1f} s, at most {res.max_in_flight} "
          f"bytes in flight; the true pen: {len(drawn)} points, {len(checked)} checked "
          f"({len(stalls)} stalls of the board's process, longest {max([g for _, g in stalls] or [0]):.3f} s), "
          f"worst {worst:.3f} mm from the drawing, ends {end_err:.3f} mm from it; G54 "
          f"{[round(v, 3) for v in g54[:3]]}; load {load:.1f}")
    if worst >= 0.5 or end_err >= 0.5:
        _fail_if_behind(slider.statuses, f"true path {worst:.2f} mm off, end {end_err:.2f} mm off")
    assert len(checked) >= 0.7 * len(drawn), (
        f"the virtual board's process was held up {len(stalls)} times ({stalls[:5]}, load {load:.1f} on "
        f"{os.cpu_count()} CPUs): only {len(checked)} of {len(drawn)} trace points could be checked")
    assert len(drawn) > 200 and worst < 0.5, (worst, checked[errs.index(worst)], stalls)
    assert end_err < 0.5, (drawn[-1], path[-1])
    # the pen went round: near every corner of the square and all around the circle
    for cx, cy in md.square_points()[:4]:
        assert min(math.dist(p, (cx, cy, md.Z_DOWN)) for p in drawn) < 1.0, (cx, cy)
    cx, cy, rad = md.CIRCLE
    on_circle = [p for p in drawn if abs(math.hypot(p[0] - cx, p[1] - cy) - rad) < 0.5 and abs(p[2] - md.Z_DOWN) < 0.3]
    assert len({int(math.degrees(math.atan2(p[1] - cy, p[0] - cx)) // 45) for p in on_circle}) == 8
