"""The G-code streamer (host/stream.py, `python -m host stream`): cleaning, character counting
against a fake GRBL controller (hypothesis), and end to end on a virtual board: a 500-line
program, the check pass ($C) on a program with an unreachable point, the example drawing."""
from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
import time
from collections import deque

import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from conftest import ROOT

from host.console import Status
from host.stream import (LINE_MAX, RX_BUFFER, CharCounter, Item, ProgramError, Progress,
                         Streamer, clean_line, load_program, parse_program)

EXAMPLES = ROOT / "examples"
PEN = "A180 B0 C90"           # the drawing's pen-down orientation (examples/make_drawing.py)


# ---------------------------------------------------------------------------- cleaning
def test_clean_line_strips_comments_and_spaces_like_a_grbl_sender():
    assert clean_line("G1 X10 (move)") == "G1X10"
    assert clean_line("  G1 X10 Y-2.5\tZ3 ; a comment (with parens)") == "G1X10Y-2.5Z3"
    assert clean_line("N10 G0 X1 (a) Y2 (b)") == "N10G0X1Y2"
    assert clean_line("g1 x.5 f600") == "g1x.5f600"               # case is the firmware's business
    assert clean_line("(only a comment)") == "" and clean_line("; note") == "" and clean_line("") == ""
    assert clean_line("G1 X1 (unclosed comment Y2") == "G1X1"
    assert clean_line("%") == ""                                   # program start/end marker
    assert clean_line("$J=G91 X5 F600") == "$J=G91X5F600"
    assert clean_line("$$") == "$$"
    # native commands keep one space between words
    assert clean_line("MOVEJ  5 0\t0 0 0 0 (home-ish)") == "MOVEJ 5 0 0 0 0 0"


def test_parse_program_keeps_file_line_numbers_and_skips_empty_lines():
    items = parse_program("(header)\n\nG21 G90\n  \nG1 X1 ; c\r\nM2\n")
    assert [(i.lineno, i.data) for i in items] == [(3, "G21G90"), (5, "G1X1"), (6, "M2")]
    assert items[1].nbytes == len("G1X1") + 1


def test_long_lines_and_bad_bytes_are_refused_before_anything_is_sent(tmp_path):
    ok = "G1" + "X1" * 62 + "Y"                       # 127 bytes after cleaning: fine
    long = "G1 " + "X1 " * 63                         # 128 bytes after cleaning
    comment = "G1 X1 (" + "c" * 300 + ")"             # long only because of its comment: fine
    assert len(clean_line(ok)) == LINE_MAX and len(clean_line(long)) == LINE_MAX + 1
    text = "\n".join([ok, comment, long, "G1 X1 ? Y2", "G1 X1 (caf\u00e9)", "G1 X\u00e9", long])
    with pytest.raises(ProgramError) as e:
        parse_program(text)
    assert [n for n, _ in e.value.problems] == [3, 4, 6, 7]
    assert "128 bytes" in e.value.problems[0][1] and "realtime" in e.value.problems[1][1]
    assert "line 3" in str(e.value) and "nothing was sent" in str(e.value)
    assert [i.lineno for i in parse_program("\n".join([ok, comment, "G1 X1 (caf\u00e9)"]))] == [1, 2, 3]
    with pytest.raises(ProgramError, match="no such file"):
        load_program(tmp_path / "missing.gcode")
    with pytest.raises(ProgramError, match="is a directory"):
        load_program(tmp_path)


# ---------------------------------------------------------------------------- counting
def test_char_counter_never_goes_over_capacity():
    c = CharCounter(128)
    assert c.fits(128) and not c.fits(129)
    c.push(100)
    assert not c.fits(29) and c.fits(28)
    with pytest.raises(AssertionError):
        c.push(29)
    c.push(28)
    assert c.in_flight == 128 and c.max_seen == 128 and len(c) == 2
    assert c.pop() == 100 and c.in_flight == 28
    with pytest.raises(ValueError):
        CharCounter(128).push(129)


class FakeGrbl:
    """The serial side of a GRBL controller: a 128-byte receive buffer, one answer per line
    after a delay of a few polls (from `delays`), '?' answered at once, '!' noted.

    It checks the sender: the buffer never overflows, and the sender never waits while the
    next line of the program would still fit (it keeps the buffer as full as it may)."""

    def __init__(self, lines: list[str], delays: list[int], refuse: set[int], chatty: bool):
        self.lines = lines                    # the program, to check the sender's liveness
        self.delays = delays or [0]
        self.refuse = refuse
        self.chatty = chatty
        self.rx = bytearray()
        self.max_rx = 0
        self.received: list[str] = []
        self.out: deque[tuple[str, int]] = deque()     # (line, bytes it acknowledges)
        self.wait: int | None = None
        self.sent_bytes = 0                   # line bytes the sender wrote
        self.acked_bytes = 0                  # of the answers the sender has been given
        self.holds = 0
        self.error_given = False
        self.wrote_after_error = False
        self.lazy = []                        # (line index) where the sender idled with room left

    def write(self, data: bytes) -> None:
        for b in data:
            if b == ord("?"):
                self.out.append(("<Run|MPos:0.000,0.000,0.000,0.000,0.000,0.000|Bf:16,128>", 0))
            elif b == ord("!"):
                self.holds += 1
            else:
                self.rx.append(b)
                self.sent_bytes += 1
                if self.error_given:
                    self.wrote_after_error = True
        self.max_rx = max(self.max_rx, len(self.rx))
        assert len(self.rx) <= RX_BUFFER, f"receive buffer overflow: {len(self.rx)} bytes"

    def next_line(self, timeout: float) -> str | None:
        # the sender waits: had it room for the next line of the program?
        k = len(self.received) + self.rx.count(b"\n")          # lines written so far
        if k < len(self.lines) and not self.error_given:
            if self.sent_bytes - self.acked_bytes + len(self.lines[k]) + 1 <= RX_BUFFER:
                self.lazy.append(k)
        if b"\n" in self.rx:
            if self.wait is None:
                self.wait = self.delays[len(self.received) % len(self.delays)]
            if self.wait > 0:
                self.wait -= 1
            else:
                self.wait = None
                i = self.rx.index(b"\n")
                line = bytes(self.rx[:i]).decode()
                del self.rx[:i + 1]
                n = len(self.received)
                self.received.append(line)
                if self.chatty and n % 3 == 0:
                    self.out.append(("[MSG:a push message]", 0))
                if n in self.refuse:
                    self.out.append(("error:53 unreachable pose: line %d" % n, i + 1))
                else:
                    self.out.append(("ok", i + 1))
        if not self.out:
            return None
        line, n = self.out.popleft()
        self.acked_bytes += n
        if line.startswith("error:"):
            self.error_given = True
        return line


line_text = hs.text(alphabet="GXYZF0123456789.-", min_size=1, max_size=LINE_MAX)


@settings(max_examples=150, deadline=None)
@given(lines=hs.lists(line_text, min_size=1, max_size=40),
       delays=hs.lists(hs.integers(0, 6), min_size=1, max_size=12),
       refuse=hs.sets(hs.integers(0, 39), max_size=4),
       chatty=hs.booleans())
def test_character_counting_against_a_fake_controller(lines, delays, refuse, chatty):
    items = [Item(10 + 2 * k, t + " (c)", t) for k, t in enumerate(lines)]
    refuse = {r for r in refuse if r < len(lines)}

    # check-mode style: every line sent, every refusal collected with its file line
    board = FakeGrbl(lines, delays, refuse, chatty)
    res = Streamer(board, status_hz=200).stream(items, stop_on_error=False, poll=True)
    assert board.received == lines                        # all of them, in order, unchanged
    assert board.max_rx <= RX_BUFFER and res.max_in_flight <= RX_BUFFER
    assert res.max_in_flight == max(board.max_rx, res.max_in_flight)
    assert not board.lazy, "the sender waited although the next line fit"
    assert res.acked == len(lines) and not res.aborted
    assert [e.lineno for e in res.errors] == [10 + 2 * r for r in sorted(refuse)]
    assert all(e.error.startswith("error:53") for e in res.errors)

    # streaming: the first refusal stops it, '!' is sent, nothing more is written
    board = FakeGrbl(lines, delays, refuse, chatty)
    res = Streamer(board, status_hz=0).stream(items, stop_on_error=True)
    assert board.max_rx <= RX_BUFFER and res.max_in_flight <= RX_BUFFER
    assert not board.lazy
    if refuse:
        first = min(refuse)
        assert res.aborted and [e.lineno for e in res.errors][:1] == [10 + 2 * first]
        assert board.holds == 1 and not board.wrote_after_error
        assert board.received[:first + 1] == lines[:first + 1]
    else:
        assert not res.aborted and not res.errors and board.received == lines and board.holds == 0


# ---------------------------------------------------------------------------- virtual board
def _link(port: str):
    from host.console import Link
    link = Link(port)
    link.open(timeout=10.0)
    return link


@pytest.fixture
def board(tmp_path, monkeypatch):
    """A fresh virtual board (the default parameters) with its first move, which runs at a
    quarter of the speed after power-up, done: the port. Its simulated arm writes its TRUE
    tool point to tmp_path/'trace.txt' (sim/vboard_boot.py, VBOARD_TRACE)."""
    from host.vboard import VBoardProcess
    monkeypatch.setenv("VBOARD_TRACE", str(tmp_path / "trace.txt"))
    vb = VBoardProcess()
    try:
        link = _link(vb.port)
        try:
            assert link.wait_banner(15.0)
            time.sleep(0.3)
            link.drain()
            assert link.command("MOVEJ 0 0 0 0 0 0")[-1] == "ok"
            Streamer(link).wait_idle()
        finally:
            link.close()
        yield vb.port
    finally:
        vb.stop()


def _lag(statuses) -> float:
    """The longest gap between two status reports while '?' was sent at 10-20 Hz: a board
    that keeps real time answers within a control cycle (20 ms)."""
    ts = [t for t, _ in statuses]
    return max((b - a for a, b in zip(ts, ts[1:])), default=0.0)


def _fail_if_behind(statuses, what: str) -> None:
    """A board that fell behind real time is a failure, not a skip: the check it spoils
    would otherwise pass unseen (the virtual board's simulated arm keeps real time on
    ESP32 pins, see host/vboard.py)."""
    lag = _lag(statuses)
    if lag > 0.25:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        pytest.fail(f"{what}: the virtual board fell behind real time (status reports up to "
                    f"{lag:.2f} s apart; load average {load:.1f} on {os.cpu_count()} CPUs)")


def _query(port: str):
    link = _link(port)
    try:
        return Streamer(link).query()
    finally:
        link.close()


def wave_program(n: int = 500) -> tuple[list[str], list[tuple[float, float, float]]]:
    """n lines: a G0 to the start, then G1 segments of a sine wave in the drawing plane
    (x from -40 to 40 mm, monotonic, so the progress along it is x), in varied spellings."""
    lines = ["G21 G90 (500-line streaming test)", f"G0 X-40 Y55 Z-30 {PEN}"]
    pts = [(-40.0, 55.0, -30.0)]
    m = n - 3
    for k in range(m):
        x = -40.0 + 80.0 * (k + 1) / m
        y = 55.0 + 6.0 * math.sin(2.0 * math.pi * x / 40.0)
        pts.append((round(x, 3), round(y, 3), -30.0))
        X, Y = "%.3f" % x, "%.3f" % y
        form = k % 4
        if k == 0:
            lines.append(f"G1 X{X} Y{Y} Z-30 F1200 (first segment)")
        elif form == 0:
            lines.append(f"G1 X{X} Y{Y} Z-30")
        elif form == 1:
            lines.append(f"g1 x{X} y{Y} ; lower case")
        elif form == 2:
            lines.append(f"N{k} G1 X{X} (numbered) Y{Y}")
        else:
            lines.append(f"G1X{X}Y{Y}")
    lines.append("M2 (end)")
    assert len(lines) == n
    return lines, pts


def test_stream_500_lines_in_order_no_overflow_final_pose(board, tmp_path):
    lines, pts = wave_program(500)
    path = tmp_path / "wave.gcode"
    path.write_text("\n".join(lines) + "\n")
    items = load_program(path)
    assert len(items) == 500
    link = _link(board)
    try:
        seen = []                    # every report, the stream's and wait_idle's
        s = Streamer(link, status_hz=10, on_status=lambda t, st: seen.append((time.monotonic(), st)))
        res = s.stream(items)
        assert not res.errors and not res.aborted, (res.errors[:1], res.aborted)
        assert res.acked == res.sent == 500
        assert res.max_in_flight <= RX_BUFFER
        assert res.max_in_flight > RX_BUFFER - 30          # the buffer was kept nearly full
        final = s.wait_idle(hz=10)
    finally:
        link.close()
    print(f"\n500 lines: {res.elapsed_s:.1f} s, at most {res.max_in_flight} bytes in flight, "
          f"final {final.mpos[:3]}, status gaps up to {_lag(seen):.2f} s")
    assert final.state == "Idle"
    # in order: once on the wave (the G0 before it is a joint move), the tool only goes
    # forward along it (x grows) and stays on it
    start = next((i for i, (_, st) in enumerate(seen)
                  if st.mpos and _dist_to_polyline(st.mpos[:3], pts) < 0.05), None)
    samples = [st.mpos[:3] for _, st in seen[start or 0:] if st.mpos]
    back = [(a[0], b[0]) for a, b in zip(samples, samples[1:]) if b[0] < a[0] - 0.05]
    off = [p for p in samples
           if abs(p[1] - (55.0 + 6.0 * math.sin(2.0 * math.pi * p[0] / 40.0))) >= 0.5
           or abs(p[2] + 30.0) >= 0.5]
    miss = math.dist(final.mpos[:3], pts[-1])
    if start is None or back or off or miss >= 0.1:
        _fail_if_behind(seen, f"final pose {miss:.2f} mm off, {len(back)} steps back, "
                              f"{len(off)} samples off the wave")
    assert miss < 0.1, final.mpos
    assert start is not None, "no status sample on the wave"
    assert len(samples) > 30
    assert not back, back[:5]
    assert not off, off[:5]


def _same_q(a, b) -> bool:
    return all(abs(x - y) <= (0.02 if i == 1 else 1e-3) for i, (x, y) in enumerate(zip(a, b)))


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host", "stream", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_check_pass_reports_the_unreachable_line_and_nothing_moves(board, tmp_path):
    prog = ["(a square that leaves the reach at one corner)",
            "G21 G90",
            f"G0 X0 Y50 Z-30 {PEN}",
            "G1 X10 Y50 Z-30 F1200",
            "G1 X10 Y200 Z-30 (out of reach)",
            "G1 X0 Y60 Z-30",
            "G1 X0 Y50 Z-30"]
    path = tmp_path / "bad.gcode"
    path.write_text("\n".join(prog) + "\n")
    before = _query(board)
    r = _cli(str(path), "--port", board, "--json")
    assert r.returncode == 1, r.stdout + r.stderr
    out = json.loads(r.stdout)
    errs = out["check"]["errors"]
    assert [e["line"] for e in errs] == [5], errs
    assert errs[0]["text"] == "G1 X10 Y200 Z-30 (out of reach)"
    assert re.match(r"error:20[345] ", errs[0]["error"]), errs[0]
    assert out["streamed"] == 0 and out["check"]["lines"] == 6
    assert "line 5: G1 X10 Y200 Z-30 (out of reach): error:20" in r.stderr
    after = _query(board)
    assert after.state == "Idle"
    # nothing moved: the servos' angles are the same, l2 (measured by its encoder) within
    # the axis loop's in-position band
    for q in (out["check"]["q_before"], out["check"]["q_after"], after.q):
        assert _same_q(q, before.q), (before.q, q)


def test_cli_streams_a_program_then_stops_at_the_first_refused_line(board, tmp_path):
    good = tmp_path / "good.gcode"
    good.write_text("%\n(a short program)\nG21 G90\n"
                    f"G0 X0 Y50 Z-30 {PEN} ; start\n"
                    "G1 X5 Y50 Z-30 F1200\nG1 X5 Y55 Z-30\nG1 X0 Y55 Z-30 (last)\n%\n")
    r = _cli(str(good), "--port", board, "--json", "--progress")
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["lines"] == out["streamed"] == 5 and out["errors"] == [] and out["exit"] == 0
    assert out["check"]["ok"] and out["check"]["acked"] == 5
    assert 0 < out["max_in_flight"] <= RX_BUFFER
    final = Status.parse(out["final"])
    assert final.state == "Idle" and math.dist(final.mpos[:3], (0, 55, -30)) < 0.1, out["final"]
    assert "stream [" in r.stderr and "5/5 lines" in r.stderr          # the progress bar

    # no check pass: the refused line stops the stream, a feed hold holds the running move
    bad = tmp_path / "bad.gcode"
    bad.write_text("G1 X-10 Y55 Z-30 F300 (6 s at 5 mm/s)\nG1 X0 Y200 Z-30 (refused)\n"
                   "G1 X10 Y55 Z-30\n")
    r = _cli(str(bad), "--port", board, "--no-check")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "line 2: G1 X0 Y200 Z-30 (refused): error:20" in r.stderr
    assert "feed hold" in r.stderr
    st = _query(board)
    assert st.state.startswith("Hold"), st
    assert st.mpos[0] > -10 + 0.5                          # stopped on the way, not at its end


def test_progress_bar_text():
    import io
    buf = io.StringIO()
    bar = Progress(200, "stream", out=buf, width=10)
    bar.update(50, "Run", force=True)
    bar.update(200, "Idle", force=True)
    bar.close()
    text = buf.getvalue()
    assert "\rstream [##........] 50/200 lines  Run" in text
    assert "\rstream [##########] 200/200 lines  Idle" in text and text.endswith("\n")


def test_cli_long_line_and_missing_file_exit_2_before_connecting(tmp_path):
    path = tmp_path / "long.gcode"
    path.write_text("G21\nG1 X1 (fine)\nG1 " + "X1 " * 70 + "\n")
    r = _cli(str(path), "--port", "/dev/does-not-exist")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "line 3" in r.stderr and "127" in r.stderr and "does-not-exist" not in r.stderr
    r = _cli(str(tmp_path / "missing.gcode"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no such file" in r.stderr
    path.write_text("(nothing but comments)\n\n")
    r = _cli(str(path), "--port", "/dev/does-not-exist")
    assert r.returncode == 2 and "no G-code lines" in r.stderr


# ---------------------------------------------------------------------------- the drawing
def _make_drawing():
    spec = importlib.util.spec_from_file_location("make_drawing", EXAMPLES / "make_drawing.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _g1_polyline(text: str) -> tuple[tuple[float, float, float], list[tuple[float, float, float]]]:
    """(the G0 target, the G1 polyline from it) of an absolute-mm program, parsed here."""
    pos = [0.0, 0.0, 0.0]
    g0 = None
    path = []
    for raw in text.splitlines():
        s = clean_line(raw).upper()
        words = dict((m.group(1), float(m.group(2)))
                     for m in re.finditer(r"([A-Z])([-+]?\d*\.?\d+)", s))
        if "G" not in words or not any(k in words for k in "XYZ"):
            continue
        for i, k in enumerate("XYZ"):
            if k in words:
                pos[i] = words[k]
        if words["G"] == 0:
            g0 = tuple(pos)
            path = [g0]
        else:
            path.append(tuple(pos))
    assert g0 is not None
    return g0, path


def _dist_to_polyline(p, path) -> float:
    best = math.inf
    for a, b in zip(path, path[1:]):
        ab = [b[i] - a[i] for i in range(3)]
        ap = [p[i] - a[i] for i in range(3)]
        L2 = sum(v * v for v in ab)
        t = 0.0 if L2 == 0 else max(0.0, min(1.0, sum(ab[i] * ap[i] for i in range(3)) / L2))
        best = min(best, math.dist(p, [a[i] + t * ab[i] for i in range(3)]))
    return best


def test_example_drawing_is_generated_and_reachable(tmp_path):
    md = _make_drawing()
    assert md.check() == []                       # firmware kinematics: every move is fine
    out = tmp_path / "drawing.gcode"
    assert md.main(["-o", str(out)]) == 0
    assert out.read_text() == (EXAMPLES / "drawing.gcode").read_text(), "run examples/make_drawing.py"
    g0, path = _g1_polyline(out.read_text())
    assert len(md.polyline()) == len(path)
    assert all(math.dist(a, b) < 1e-3 for a, b in zip(md.polyline(), path))


def _true_path(trace) -> list[tuple[float, float, float, float]]:
    """(t, x, y, z) of the plant's true tool point, as sim/vboard_boot.py wrote it."""
    out = []
    for line in trace.read_text().splitlines():
        parts = line.split()
        if len(parts) == 4:
            out.append(tuple(float(v) for v in parts))
    return out


def test_stream_the_drawing_path_within_half_a_mm(board, tmp_path):
    text = (EXAMPLES / "drawing.gcode").read_text()
    g0, path = _g1_polyline(text)
    items = load_program(EXAMPLES / "drawing.gcode")
    link = _link(board)
    try:
        seen = []                    # every report, the stream's and wait_idle's
        s = Streamer(link, status_hz=20, on_status=lambda t, st: seen.append((time.monotonic(), st)))
        check = s.check(items)
        assert check.ok and check.acked == len(items), (check.errors[:1], check.aborted)
        seen.clear()
        res = s.stream(items)
        assert res.ok and res.acked == len(items), (res.errors[:1], res.aborted)
        final = s.wait_idle(hz=20)
        time.sleep(1.3)      # the trace is flushed every second of plant time
    finally:
        link.close()
    assert final.state == "Idle" and math.dist(final.mpos[:3], path[-1]) < 0.1
    # what the simulated arm really did (its servos at their rated speed with a 4 us dead band,
    # l2 through the motor, lead screw and encoder), not what the firmware believes
    true = _true_path(tmp_path / "trace.txt")
    assert len(true) > 500 and true[-1][0] - true[0][0] > 15.0, (len(true), true[-1:])
    true_end = true[-1][1:]          # standing still at the end
    assert math.dist(true_end, path[-1]) < 0.5, (true_end, path[-1], final.q)
    samples = [st.mpos[:3] for _, st in seen if st.mpos]
    # the G0 (a joint move, not on the drawing) ends where the first G1 starts: the check
    # begins with the first sample on the drawing's polyline
    start = next((i for i, p in enumerate(samples) if _dist_to_polyline(p, path) < 0.05), None)
    if start is None:
        _fail_if_behind(seen, "no sample on the drawing")
        raise AssertionError("no status sample on the drawing")
    drawn = samples[start:]
    assert len(drawn) > 100
    errs = [_dist_to_polyline(p, path) for p in drawn]
    worst = max(errs)
    print(f"\ndrawing: {len(drawn)} samples, worst distance to the polyline {worst:.3f} mm, "
          f"{res.elapsed_s:.1f} s streaming + {len(seen) and seen[-1][0] - seen[0][0] - res.elapsed_s:.1f} s "
          f"to Idle, at most {res.max_in_flight} bytes in flight, status gaps up to {_lag(seen):.2f} s; "
          f"the plant's true end point {math.dist(true_end, path[-1]):.3f} mm from the drawing's")
    if worst >= 0.5:
        _fail_if_behind(seen, f"path error {worst:.2f} mm not checked")
    assert worst < 0.5, (worst, drawn[errs.index(worst)])
    # the true pen reaches the drawing's first point at the end of the G0 (within the servos'
    # dead band of it): its closest approach there, before it leaves for the first segment,
    # is where the drawing starts; from there on it must stay on the drawing
    near = [math.dist(p, path[0]) < 0.5 for t, *p in true]
    enter = next((i for i, n in enumerate(near) if n), None)
    assert enter is not None, ("the true tool point never reached the drawing's start",
                               min(math.dist(p, path[0]) for t, *p in true))
    leave = next((i for i in range(enter, len(true)) if not near[i]), len(true))
    first = min(range(enter, leave), key=lambda i: math.dist(true[i][1:], path[0]))
    true_drawn = [p for (t, *p) in true[first:]]
    true_errs = [_dist_to_polyline(p, path) for p in true_drawn]
    iw = true_errs.index(max(true_errs))
    if os.environ.get("DRAWING_DEBUG"):        # DRAWING_DEBUG=1 pytest -s: where the worst are
        order = sorted(range(len(true_errs)), key=lambda i: -true_errs[i])[:12]
        for i in sorted(order):
            print("  t=%.2f err=%.3f p=%s" % (true[first + i][0] - true[first][0], true_errs[i],
                                             [round(v, 2) for v in true_drawn[i]]))
    print(f"the plant's true path: {len(true_drawn)} points at 50 Hz, worst {max(true_errs):.3f} mm "
          f"at point {iw}, {true[first + iw][0] - true[first][0]:.2f} s after the drawing's start")
    assert len(true_drawn) > 200 and max(true_errs) < 0.5, (max(true_errs), true_drawn[true_errs.index(max(true_errs))])
    # the pen really went round: samples near every corner of the square and around the circle
    md = _make_drawing()
    for cx, cy in md.square_points()[:4]:
        assert min(math.dist(p, (cx, cy, md.Z_DOWN)) for p in drawn) < 1.0
    cx, cy, rad = md.CIRCLE
    on_circle = [p for p in drawn if abs(math.hypot(p[0] - cx, p[1] - cy) - rad) < 0.5
                 and abs(p[2] - md.Z_DOWN) < 0.2]
    angles = {int(math.degrees(math.atan2(p[1] - cy, p[0] - cx)) // 45) for p in on_circle}
    assert len(angles) == 8, (sorted(angles), [(round(p[0], 2), round(p[1], 2), round(p[2], 2))
                                               for p in drawn if math.hypot(p[0] - cx, p[1] - cy) < 12])
