"""Protocol fuzzing and loop bounds of the firmware application on the simulated board (issue 5, section 5).

CPython only (hypothesis). The rig (tests/fw/rig.py) runs firmware/app.py on the simulated
board in simulated time; every example boots its own rig on a copy of one flash image, so the
arm starts Idle at START (away from singularities and limits) and examples cannot disturb one
another.

Properties:
  - random bytes (realtime bytes, CR, LF, 0x00-0xff, over-long lines) and random lines made of
    the real command words with random arguments, and extreme numbers in every command,
    never make an internal error (App.feed/step catch every exception, so a bug shows as
    error:61 or ALARM:14);
  - every line gets exactly one final line ("ok" / "error:N ..."), counted against the line
    terminators sent (\\n, \\r, \\r\\n once, also after an over-long or bad line; realtime
    bytes are no lines; an over-long line gets one error), but for those a soft reset voids
    (0x18 throws the partial line away and the lines not answered yet, as GRBL);
    '?' gets exactly one status report, 0x18 exactly one banner;
  - nothing moves (q_cmd, queue, motion, the plant's true servo angles and l2) unless a valid
    motion command was answered "ok";
  - a 100 mm LINE plans in slices: '?' answers at every cycle, '!' holds within 2 cycles, and
    no step() checks more than planner.PLAN_POINTS line points.

The bugs this file found have tests at its end (fixed in the firmware).
"""
from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import event as _event
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

import app as app_mod
import errors
import planner
import protocol as proto
import rig as rig_mod
import trajectory
from rig import Rig

START = (10.0, 5.0, -10.0, 15.0, 30.0, -20.0)      # user units: deg, l2 mm
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def event(what):
    """hypothesis.event inside a hypothesis test, nothing when a helper is called directly."""
    if currently_in_test_context():
        _event(what)


# ---------------------------------------------------------------------- the flash image at START
_IMAGE: dict = {}


def _image():
    """Flash files of an arm that was moved to START and went Idle (pose.json saved), with a task."""
    if not _IMAGE:
        r = Rig(unique("fz_image"))
        try:
            assert r.cmd("MOVEJ %g %g %g %g %g %g" % START) == ["ok"]
            r.wait_idle(10)
            r.cycles(5)
            assert r.cmd("TASK SAVE a") == ["ok"]
            for n in r.fs.listdir():
                with open(r.folder + "/" + n, "rb") as f:
                    _IMAGE[n] = f.read()
        finally:
            r.close()
        assert "pose.json" in _IMAGE and "tasks.json" in _IMAGE, sorted(_IMAGE)
    return _IMAGE


def unique(name):
    """A flash folder name of this process: other test runs may share the checkout."""
    return "%s_%d" % (name, os.getpid())


def boot_at_start(name):
    """A rig booted on the image: restored at START, settled, its start-up lines taken."""
    name = unique(name)
    folder = rig_mod.folder_of(name)
    rig_mod.wipe(folder)
    os.mkdir(folder)
    for n, data in _image().items():
        with open(folder + "/" + n, "wb") as f:
            f.write(data)
    r = Rig(name, keep=True, l2=START[1])
    r.cycles(40)                     # the servos' start-up jump and the l2 loop settle
    assert r.app.state == "Idle" and r.app.idle() and r.app.executor.settled(), r.app.status()
    r.take()
    return r


def snapshot(r):
    return (tuple(r.app.q_cmd), tuple(s.angle for _, s in sorted(r.plant.servos.items())), r.plant.l2)


def assert_not_moved(r, before, reset=False, why=""):
    q0, servos0, l20 = before
    app = r.app
    assert app.queue == [] and app.motion is None and app.job is None, (why, app.queue, app.motion, app.job)
    for i in range(6):
        tol = (0.01 if i == 1 else 1e-9) if reset else 0.0
        assert abs(app.q_cmd[i] - q0[i]) <= tol, ("q_cmd moved", i, app.q_cmd, q0, why)
    q, servos, l2 = snapshot(r)
    for a, b in zip(servos, servos0):
        assert abs(a - b) <= 1e-6, ("a servo moved", servos, servos0, why)
    assert abs(l2 - l20) <= 0.02, ("l2 moved", l2, l20, why)


# ---------------------------------------------------------------------- what the protocol says
def frame(data):
    """The lines of a byte stream as docs/protocol.md defines them.

    Returns [(kind, text, pos)] per line terminator (pos: its index in data): kind "line"
    (text: the line), "long" (over LINE_MAX bytes) or "bad" (a control byte in it).
    Realtime bytes belong to no line, nor do the other bytes >= 0x80 (dropped, as GRBL
    does); 0x18 throws the partial line away; \r\n ends a line once, also a long or a bad one.
    """
    out = []
    buf = bytearray()
    over = bad = after_cr = False
    for i, b in enumerate(data):
        if proto.is_realtime(b):
            if b == proto.RT_RESET:
                buf = bytearray()
                over = bad = after_cr = False
            continue
        if b >= 0x80:
            continue
        if b == 0x0A or b == 0x0D:
            if b == 0x0A and after_cr:
                after_cr = False
                continue
            kind = "long" if over else ("bad" if bad else "line")
            out.append((kind, buf.decode() if kind == "line" else None, i))
            after_cr = b == 0x0D
            buf = bytearray()
            over = bad = False
            continue
        after_cr = False
        if b == 0x09:
            b = 0x20
        if b < 0x20 or b > 0x7E:
            bad = True
        if len(buf) >= proto.LINE_MAX:
            over = True
        else:
            buf.append(b)
    return out


def answered(lines, resets):
    """The lines that get a final line, in order: a soft reset voids the lines of its segment
    not answered when it came (resets: [(position of the 0x18, final lines out before it)]),
    so those answered are the first ones of each segment; after the last reset, all."""
    out = []
    start = -1
    before = 0
    for pos, count in resets:
        seg = [x for x in lines if start < x[2] < pos]
        n = count - before
        assert 0 <= n <= len(seg), ("more answers than lines before a reset", n, seg)
        out += seg[:n]
        start = pos
        before = count
    return out + [x for x in lines if x[2] > start]


STATES = ("Idle", "Run", "Jog", "Hold:0", "Hold:1", "Alarm", "Home", "Check")
MOVERS = ("HOME", "MOVEJ", "MOVEP", "LINE", "JOG", "JOGV", "RELEASE", "ENABLE")


def may_move(text):
    """True for a line that moves the arm when it is accepted (a motion command, a servo
    calibration change, release/enable, or anything G-code)."""
    if text is None:
        return False
    s = text.strip()
    if not s:
        return False
    if s[0] == "$" or app_mod._is_gcode(s):
        return True
    w = s.split()
    word = w[0].upper()
    if word in MOVERS:
        return True
    if word == "CAL" and len(w) > 1 and w[1].upper() != "SAVE":
        return True
    return word == "TASK" and len(w) > 1 and w[1].upper() in ("GO", "LINE")


def kind_of(line):
    """Every output line has one of the protocol's shapes."""
    if line == "ok":
        return "final"
    if line.startswith("error:"):
        code = int(line[6:].split(" ", 1)[0])
        assert code in errors.ERRORS, line
        assert line.startswith("error:%d %s" % (code, errors.ERRORS[code])), line
        return "final"
    if line.startswith("[") and line.endswith("]"):
        return "data"
    if line.startswith("<") and line.endswith(">"):
        rig_mod.parse_status(line)
        return "status"
    if line.startswith("ALARM:"):
        int(line[6:])
        return "alarm"
    if line.startswith("Grbl 1.1"):
        return "banner"
    raise AssertionError("not a protocol line: %r" % line)


def finals_of(out):
    return [s for s in out if kind_of(s) == "final"]


def drive(r, data, cuts, waits):
    """Feed data as a sender would: in pieces (cut at `cuts`, and before every 0x18), a few
    control cycles between pieces, then enough cycles for pending planning to finish.

    After each piece the sender polls '?' (answered at once, not part of the returned output).
    Returns (out, resets): the output, and per 0x18 (its position in data, the number of
    final lines sent before it): a reset voids the lines not answered yet, as GRBL's does."""
    bounds = sorted(set([c % (len(data) + 1) for c in cuts if 0 < c % (len(data) + 1) < len(data)] +
                        [i for i, b in enumerate(data) if b == proto.RT_RESET and i > 0]))
    starts = [0] + bounds
    pieces = [data[a:b] for a, b in zip(starts, bounds + [len(data)])]
    r.take()
    out = []
    resets = []
    for k, piece in enumerate(pieces):
        if piece and piece[0] == proto.RT_RESET:
            out += r.take()
            resets.append((starts[k], len(finals_of(out))))
        r.send(bytes(piece))
        r.cycles(waits[k % len(waits)] if waits else 0)
        # the sender polls between pieces: one status report, at once, whatever is going on
        out += r.take()
        r.send(b"?")
        polled = r.take()
        assert len(polled) == 1 and polled[0][0] == "<", polled
        assert rig_mod.parse_status(polled[0])["state"] in STATES, polled
    n = 0
    while (r.app.job is not None or r.app.receiver.held()) and n < 2000:
        r.cycles(1)
        n += 1
    job = r.app.job
    if job is not None and job[0] is None:
        # a line that waits for the motion before it to end (G10 L20 after a jog at 1 mm/min):
        # the motion must still be playing; the sender gives up waiting with a soft reset,
        # which voids that line and those held behind it
        assert r.app.motion is not None or r.app.queue, "a line waits for a motion that has ended"
        out += r.take()
        resets.append((len(data), len(finals_of(out))))
        r.send(bytes([proto.RT_RESET]))
        r.cycles(2)
        tail = r.take()
        assert [kind_of(s) for s in tail].count("banner") == 1, tail
        out += [s for s in tail if kind_of(s) != "banner"]
        job = r.app.job
    assert job is None, "a LINE still planning after %d cycles" % n
    r.cycles(2)
    out += r.take()
    return out, resets


def check_stream(r, data, cuts, waits, refused=None):
    """The protocol properties of one byte stream; returns (out, finals, lines).

    refused: for a stream of generated command lines, per line whether it is refused by
    construction (a bad number, a wrong count, an unknown axis or task...): such a line must
    get an error and never move anything, whatever came before it."""
    before = snapshot(r)
    out, resets = drive(r, data, cuts, waits)
    assert_no_internal_error(out)
    kinds = [kind_of(s) for s in out]
    fin = [s for s, k in zip(out, kinds) if k == "final"]
    # one status report per '?', one banner per 0x18, at once (never held behind a line)
    assert kinds.count("status") == data.count(bytes([proto.RT_STATUS])), out
    assert kinds.count("banner") == data.count(bytes([proto.RT_RESET])), out
    lines = frame(data)
    if refused is not None:
        assert len(lines) == len(refused) and all(x[0] == "line" for x in lines), (lines, refused)
        refused = dict((x[2], rf) for x, rf in zip(lines, refused))
    got = answered(lines, resets)
    event("final lines: every line answered" if len(got) == len(lines) else "final lines: a reset voided some")
    assert len(fin) == len(got), ("final lines", len(fin), "expected", len(got), data, out)
    movers = []
    for x, f in zip(got, fin):
        if x[0] == "long":
            assert f.startswith("error:%d " % proto.E_LINE_TOO_LONG), (x, f)
        elif x[0] == "bad":
            assert f.startswith("error:%d " % proto.E_BAD_BYTE), (x, f)
        elif refused is not None and refused[x[2]]:
            assert f.startswith("error:"), ("a line refused by construction was accepted", x[1], f, out)
        elif f == "ok" and may_move(x[1]):
            movers.append(x[1])
    if not movers:
        r.cycles(10)
        # 0x18 takes the estimate as the new command: the same pose up to float round-off
        # (servos) and the encoder's resolution (l2)
        assert_not_moved(r, before, reset=proto.RT_RESET in data, why=out)
        event("checked: nothing moved")
    else:
        event("a motion command was accepted")
    return out, fin, lines


# ---------------------------------------------------------------------- strategies
REALTIME = [b"?", b"!", b"~", b"\x85", b"\x90", b"\x91", b"\x92", b"\x84", b"\xa0"]
ATOMS = [b"\n", b"\r", b"\r\n", b"\n\r", b"\r\r\n", b" ", b"\t", b"\x00", b"\x03", b"\x1b", b"\x7f",
         b"\x80", b"\xff", b"\xc3\xa9", b"FK", b"IK", b"JAC", b"HELP", b"TASK LIST", b"SERVO", b"CAL",
         b"0", b"-1.5", b"nan", b"inf", b"1e999", b"FK 0 0 0 0 0 0", b"TORQUE", b"$", b"G", b"(",
         b"\x18"] + REALTIME
LINES = [b"FK 0 0 0 0 0 0\n", b"fk 10 5 -10 15 30 -20\r\n", b"HELP\n", b"SERVO\r", b"JAC\n", b"TASK LIST\r\n",
         b"IK 0 118 48 -90 -90 0\n", b"TORQUE 1 2 3\n", b"CAL\n", b"PAYLOAD\n", b"MOVEJ 1 2 3\n", b"\n"]

raw_streams = st.lists(
    st.one_of(st.binary(min_size=1, max_size=6),
              st.sampled_from(ATOMS),
              st.sampled_from(LINES),
              st.integers(120, 200).map(lambda n: b"Z" * n)),       # over-long lines
    max_size=40).map(lambda parts: b"".join(parts)[:480])

cuts = st.lists(st.integers(0, 480), max_size=6)
waits = st.lists(st.integers(0, 3), max_size=4)

WORDS = ["HOME", "MOVEJ", "MOVEP", "LINE", "JOG", "JOGV", "IK", "FK", "JAC", "TORQUE", "SPEED", "PAYLOAD",
         "SERVO", "RELEASE", "ENABLE", "UNLOCK", "CAL", "TASK", "HELP", "NOPE", "MOVE", "JOGX", "H"]
GOOD_NUMS = ["0.", ".5", "-0", "+7", "1e200", "-1e200", "1e-400", "0"]
BAD_NUMS = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e999", "-1e999", "0x10", "1_0", "--1", "1e",
            "e5", ".", "-", "+", "1,2", "1.2.3", "x", "5mm", "1/2"]
TOKENS = ["X", "y", "Z", "RX", "ry", "TRZ", "tx", "J1", "j2", "J6", "J7", "W", "SAVE", "save", "LIST", "GO",
          "LINE", "line", "DEL", "a", "b", "zz", "q3", "Q1", "q2", "q6"]
good_num = st.one_of(st.floats(-300, 300, allow_nan=False).map(lambda v: "%.3f" % v),
                     st.integers(-200, 200).map(str), st.sampled_from(GOOD_NUMS))
bad_num = st.sampled_from(BAD_NUMS)
args = st.one_of(good_num, bad_num, st.sampled_from(TOKENS),
                 st.text(alphabet="abcxyzXYZ019.-+_#;:=*,", min_size=1, max_size=6))

# the argument counts each numeric command takes (commands.py)
ARITY = {"HOME": [0], "MOVEJ": [6], "MOVEP": [6], "LINE": [3, 6], "IK": [6], "FK": [6], "JAC": [0, 6],
         "TORQUE": [0, 3, 6], "SPEED": [1], "PAYLOAD": [0, 1], "SERVO": [0], "RELEASE": [0],
         "ENABLE": [0], "UNLOCK": [0], "HELP": [0]}
JOG_AXES = ["X", "Y", "Z", "RX", "RY", "RZ", "TX", "TY", "TZ", "TRX", "TRY", "TRZ", "J1", "J2", "J3", "J4", "J5", "J6"]
BAD_AXES = ["W", "J0", "J7", "XY", "T", "R", "1", "Q1"]
TASK_NAMES = ["a", "b", "p1", "zz"]            # "a" is on the flash image
NO_TASK = "no/such"                            # not a valid name: it can never exist


@st.composite
def case(draw, word):
    mode = draw(st.sampled_from(["upper", "lower", "title", "mixed"]))
    if mode == "upper":
        return word.upper()
    if mode == "lower":
        return word.lower()
    if mode == "title":
        return word.title()
    flips = draw(st.lists(st.booleans(), min_size=len(word), max_size=len(word)))
    return "".join(c.lower() if f else c for c, f in zip(word, flips))


@st.composite
def near_start(draw):
    """A motion command that is often valid: small moves around START."""
    word = draw(st.sampled_from(["MOVEJ", "JOG", "JOGV", "LINE"]))
    if word == "MOVEJ":
        q = [v + draw(st.floats(-5, 5)) for v in START]
        return "MOVEJ " + " ".join("%.2f" % v for v in q)
    if word == "JOG":
        return "JOG %s %.2f" % (draw(st.sampled_from(["X", "Y", "Z", "RZ", "TZ", "J1", "J2", "J5"])),
                                draw(st.floats(-3, 3)))
    if word == "LINE":       # START's tool point is near (-13.7, 118.0, 54.5)
        return "LINE %.2f %.2f %.2f" % (-13.7 + draw(st.floats(-8, 8)), 118.0 + draw(st.floats(-8, 8)),
                                        54.5 + draw(st.floats(-8, 8)))
    return "JOGV %s %.2f" % (draw(st.sampled_from(["X", "Z", "J3"])), draw(st.floats(-5, 5)))


def _nums(draw, n):
    return [draw(good_num) for _ in range(n)]


@st.composite
def shaped_line(draw):
    """A real command with the right shape, or with one thing wrong: (words, refused)."""
    word = draw(st.sampled_from(sorted(ARITY) + ["JOG", "JOGV", "CAL", "TASK"]))
    wrong = draw(st.sampled_from(["none", "number", "count", "other"]))
    W = draw(case(word))
    if word in ARITY:
        n = draw(st.sampled_from(ARITY[word]))
        a = _nums(draw, n)
        if wrong == "number" and n:
            a[draw(st.integers(0, n - 1))] = draw(bad_num)
            return [W] + a, True
        if wrong in ("count", "other"):
            m = draw(st.integers(0, 8).filter(lambda k: k not in ARITY[word]))
            return [W] + _nums(draw, m), True
        return [W] + a, False
    if word in ("JOG", "JOGV"):
        axis = draw(case(draw(st.sampled_from(JOG_AXES))))
        if wrong == "number":
            return [W, axis, draw(bad_num)], True
        if wrong == "count":
            return [W] + draw(st.sampled_from([[], [axis], [axis, "1", "2"]])), True
        if wrong == "other":
            return [W, draw(st.sampled_from(BAD_AXES)), draw(good_num)], True
        return [W, axis, draw(good_num)], False
    if word == "CAL":
        joint = draw(case(draw(st.sampled_from(["q1", "q3", "q4", "q5", "q6"]))))
        if wrong == "number":
            a = _nums(draw, draw(st.sampled_from([4, 5])))
            a[draw(st.integers(0, len(a) - 1))] = draw(bad_num)
            return [W, joint] + a, True
        if wrong == "count":
            return [W, joint] + _nums(draw, draw(st.sampled_from([0, 1, 2, 3, 6, 7]))), True
        if wrong == "other":
            return draw(st.sampled_from([[W, "q2", "-90", "600", "90", "2400"], [W, case_sv(draw), "1"],
                                         [W, "nope", "1", "2", "3", "4"]])), True
        return draw(st.sampled_from([[W], [W, case_sv(draw)],
                                     [W, joint, "-90", "%.0f" % draw(st.floats(500, 700)), "90", "2400"]])), False
    # TASK
    sub = draw(case(draw(st.sampled_from(["SAVE", "LIST", "GO", "LINE", "DEL"]))))
    name = draw(st.sampled_from(TASK_NAMES))
    if wrong == "none":
        form = {"SAVE": [name], "LIST": [], "GO": [name], "DEL": [name],
                "LINE": [name, draw(st.sampled_from(TASK_NAMES))]}[sub.upper()]
        return [W, sub] + form, False
    return draw(st.sampled_from([[W], [W, sub, NO_TASK, NO_TASK, NO_TASK], [W, "LIST", name], [W, "SAVE"],
                                 [W, "GO", NO_TASK], [W, "LINE", name], [W, "LINE", NO_TASK, name],
                                 [W, "FOO", name], [W, "GO", name, name], [W, "DEL"], [W, "SAVE", NO_TASK]])), True


def case_sv(draw):
    return draw(case("SAVE"))


@st.composite
def command_line(draw):
    """(text, refused): a line of command words and arguments."""
    kind = draw(st.integers(0, 19))
    if kind < 3:
        words, refused = draw(near_start()).split(), False
    elif kind < 11:
        words, refused = draw(shaped_line())
    else:
        word = draw(case(draw(st.sampled_from(WORDS))))
        words, refused = [word] + draw(st.lists(args, max_size=8)), False
    sep = draw(st.sampled_from([" ", "  ", "\t", " \t "]))
    text = sep.join(words)
    if draw(st.booleans()):
        text = draw(st.sampled_from([" ", "\t", "  "])) + text + draw(st.sampled_from(["", " ", "\t"]))
    return text.encode(), refused


@st.composite
def command_stream(draw, motion=True):
    """(bytes, refused per line): up to 12 lines, realtime bytes mid-line, CR / LF / CR LF,
    now and then a soft reset between two lines. motion=False: only lines that cannot move
    the arm (queries, and motion commands refused by construction)."""
    lines = draw(st.lists(command_line(), min_size=1, max_size=12))   # < QUEUE_MAX moves
    if not motion:
        lines = [(t, rf) for t, rf in lines if rf or not may_move(t.decode())] or [(b"HELP", False)]
    parts = []
    for ln, _ in lines:
        ln = bytearray(ln)
        for _ in range(draw(st.integers(0, 2))):          # realtime bytes mid-line
            ln.insert(draw(st.integers(0, len(ln))), draw(st.sampled_from(REALTIME))[0])
        parts.append(bytes(ln) + draw(st.sampled_from([b"\n", b"\r", b"\r\n"])))
        if draw(st.integers(0, 29)) == 0:                   # a soft reset between lines, now and then
            parts.append(b"\x18")
    return b"".join(parts), [rf for _, rf in lines]


# ---------------------------------------------------------------------- the fuzz tests
def test_strategy_numbers_are_what_they_say():
    for t in BAD_NUMS:
        with pytest.raises(proto.ProtocolError):
            proto.parse_number(t)
    for t in GOOD_NUMS:
        proto.parse_number(t)
    import commands
    assert all(commands.axis_spec(t) is None for t in BAD_AXES + [t.lower() for t in BAD_AXES])
    specs = [commands.axis_spec(t) for t in JOG_AXES]
    assert len(set(specs)) == len(JOG_AXES) and specs == [commands.axis_spec(t.lower()) for t in JOG_AXES]
    assert specs[4] == ("cart", 0, 4) and specs[10] == ("cart", 1, 4) and specs[13] == ("joint", 1)


@FUZZ
@given(raw_streams, cuts, waits)
def test_random_bytes_never_raise_never_move_one_final_per_line(data, cut, wait):
    r = boot_at_start("fz_raw")
    try:
        check_stream(r, data, cut, wait)
    finally:
        r.close()


@FUZZ
@given(command_stream(motion=False), cuts, waits)
def test_refused_and_query_lines_never_move(stream, cut, wait):
    data, refused = stream
    r = boot_at_start("fz_query")
    try:
        out, fin, lines = check_stream(r, data, cut, wait, refused)
        event("%d of %d lines refused by construction" % (sum(refused), len(refused)))
    finally:
        r.close()


@FUZZ
@given(command_stream(), cuts, waits)
def test_command_lines_one_final_each_and_move_only_when_accepted(stream, cut, wait):
    data, refused = stream
    r = boot_at_start("fz_lines")
    try:
        out, fin, lines = check_stream(r, data, cut, wait, refused)
        event("%d of %d lines ok" % (fin.count("ok"), len(fin)))
        # the loop keeps going: a query right after everything is still answered
        r.send(b"\x85~")
        assert r.cmd("FK 0 0 0 0 0 0", wait=30)[-1] == "ok"
    finally:
        r.close()


def test_line_too_long_at_every_length_one_error():
    r = boot_at_start("fz_long")
    try:
        for n in (proto.LINE_MAX - 1, proto.LINE_MAX, proto.LINE_MAX + 1, 200, 1000):
            for term in (b"\n", b"\r"):
                r.take()
                before = snapshot(r)
                data = b"MOVEJ 0 0 0 0 0 0" + b" " * (n - 17) + term
                for k in range(0, len(data), 64):       # as main.py reads: a few bytes per call
                    r.send(data[k:k + 64])
                r.cycles(3)
                out = r.take()
                fin = finals_of(out)
                assert len(fin) == 1, (n, out)
                if n <= proto.LINE_MAX:
                    assert fin == ["ok"], (n, out)     # the spaces are no harm: the move is valid
                    r.wait_idle(10)
                    r.cmd("MOVEJ %g %g %g %g %g %g" % START)
                    r.wait_idle(10)
                else:
                    assert fin[0].startswith("error:%d " % proto.E_LINE_TOO_LONG), (n, out)
                    assert_not_moved(r, before, why=n)
    finally:
        r.close()


# ---------------------------------------------------------------------- a long LINE plans in slices
QA = (-1.5, -1.9, -5.9, 5.5, 5.2, -26.4)        # a 102 mm straight line from QA to the pose at QB
QB = (46.7, 15.9, 8.5, 19.5, 32.2, -25.9)


def _line_to(r, q_user):
    import rotation
    R, p = r.app.arm.fk(r.app.arm.to_internal(q_user))
    rpy = rotation.R_to_rpy(R)
    d = trajectory.DEG
    return "LINE %.4f %.4f %.4f %.4f %.4f %.4f" % (p[0], p[1], p[2], rpy[0] / d, rpy[1] / d, rpy[2] / d)


class PlanCounter:
    """Counts the line points checked (Line._next inside Line.plan) and solved while playing."""

    def __init__(self, monkeypatch):
        self.in_plan = False
        self.planned = 0
        self.played = 0
        self.lines = []
        counter = self
        orig_next = trajectory.Line._next
        orig_plan = trajectory.Line.plan
        orig_init = trajectory.Line.__init__

        def _next(self, *a):
            if counter.in_plan:
                counter.planned += 1
            else:
                counter.played += 1
            return orig_next(self, *a)

        def plan(self, budget):
            counter.in_plan = True
            try:
                return orig_plan(self, budget)
            finally:
                counter.in_plan = False

        def init(self, *a, **k):
            counter.lines.append(self)
            orig_init(self, *a, **k)

        monkeypatch.setattr(trajectory.Line, "_next", _next)
        monkeypatch.setattr(trajectory.Line, "plan", plan)
        monkeypatch.setattr(trajectory.Line, "__init__", init)

    def reset(self):
        self.planned = 0
        self.played = 0


def _at_qa(name):
    r = boot_at_start(name)
    assert r.cmd("MOVEJ %g %g %g %g %g %g" % QA) == ["ok"]
    r.wait_idle(10)
    r.cycles(5)
    r.take()
    return r


def test_long_line_plans_in_slices_status_every_cycle(monkeypatch):
    r = _at_qa("fz_plan")
    try:
        c = PlanCounter(monkeypatch)
        line = _line_to(r, QB)
        r.send(line + "\n")                       # feed: the line is made, no point checked yet
        assert c.planned == 0 and c.played == 0 and r.app.job is not None
        assert r.take() == []
        ln = c.lines[-1]
        assert ln.length_mm > 100.0 and ln.n > 100, (ln.length_mm, ln.n)
        per_step = []
        statuses = 0
        finals = []
        while r.app.job is not None:
            c.reset()
            r.cycles(1)
            per_step.append(c.planned)
            assert c.played == 0 or r.app.job is None
            r.send(b"?")
            out = r.take()
            assert len(out) >= 1 and out[-1].startswith("<"), out        # '?' answered now
            rig_mod.parse_status(out[-1])
            finals += finals_of(out)
            statuses += 1
            assert len(per_step) < 100
        assert finals == ["ok"], finals
        assert max(per_step) <= planner.PLAN_POINTS, per_step
        assert sum(per_step) >= ln.n - 1
        need = -(-(ln.n - 1) // planner.PLAN_POINTS)
        assert len(per_step) >= need, (len(per_step), need)
        assert statuses == len(per_step)
        # the ok came when the verdict was in; then it runs, a point per cycle or so
        assert r.app.state == "Run"
        worst_play = 0
        for _ in range(400):
            c.reset()
            r.cycles(1)
            assert c.planned == 0
            worst_play = max(worst_play, c.played)
            if r.app.state == "Idle":
                break
        assert worst_play <= 2, worst_play
        r.wait_idle(10)
        st_ = r.status()
        for a, b in zip(st_["Q"], QB):
            assert abs(a - b) < 0.1, (st_["Q"], QB)
    finally:
        r.close()


def test_hold_while_a_long_line_plans_holds_it_after_planning(monkeypatch):
    r = _at_qa("fz_hold_plan")
    try:
        c = PlanCounter(monkeypatch)
        r.send(_line_to(r, QB) + "\n")
        r.cycles(3)
        assert r.app.job is not None
        r.send(b"!")
        r.cycles(2)
        q_held = r.app.q_cmd
        out = []
        for _ in range(60):
            c.reset()
            r.cycles(1)
            assert c.planned <= planner.PLAN_POINTS
            out += r.take()
            assert r.app.q_cmd == q_held
        assert out == ["ok"], out                          # planned and queued, not moving
        assert r.status()["state"].startswith("Hold")
        r.send(b"~")
        r.wait_idle(15)
        for a, b in zip(r.status()["Q"], QB):
            assert abs(a - b) < 0.1
    finally:
        r.close()


def test_hold_while_a_long_line_runs_stops_within_two_cycles(monkeypatch):
    r = _at_qa("fz_hold_run")
    try:
        c = PlanCounter(monkeypatch)
        r.send(_line_to(r, QB) + "\n")
        for _ in range(100):
            r.cycles(1)
            if r.app.job is None:
                break
        assert r.take() == ["ok"]
        for when in (5, 30, 60):
            r.cycles(when if when == 5 else 25)
            assert r.app.state == "Run", r.app.status()
            q_before = r.app.q_cmd
            r.send(b"!")
            r.cycles(2)
            q_held = r.app.q_cmd
            assert q_held != q_before                      # it was moving
            for _ in range(20):
                c.reset()
                r.cycles(1)
                assert c.played == 0                       # no point solved while held
                assert r.app.q_cmd == q_held
            plant_a = snapshot(r)[1:]
            r.cycles(10)
            assert snapshot(r)[1:] == plant_a              # the servos and l2 came to rest too
            r.send(b"~")
        r.wait_idle(15)
        for a, b in zip(r.status()["Q"], QB):
            assert abs(a - b) < 0.1
    finally:
        r.close()


def test_a_line_queued_behind_a_running_line_keeps_the_bound(monkeypatch):
    """TASK LINE: a joint move to a, then a 100 mm line to b planned while the joint move runs;
    then a second LINE back, planned while the first line plays, at 200 % feed."""
    r = _at_qa("fz_two")
    try:
        assert r.cmd("TASK SAVE qa") == ["ok"]
        assert r.cmd("MOVEJ %g %g %g %g %g %g" % QB) == ["ok"]
        r.wait_idle(10)
        assert r.cmd("TASK SAVE qb") == ["ok"]
        assert r.cmd("MOVEJ %g %g %g %g %g %g" % START) == ["ok"]
        c = PlanCounter(monkeypatch)
        r.send(b"\x91" * 10)                              # feed override 200 %
        r.send("TASK LINE qa qb\n" + _line_to(r, QA) + "\n")
        finals = []
        for _ in range(1500):
            c.reset()
            r.cycles(1)
            assert c.planned <= planner.PLAN_POINTS, c.planned
            assert c.played <= 3, c.played
            r.send(b"?")
            out = r.take()
            assert out[-1].startswith("<"), out
            finals += finals_of(out)
            if len(finals) == 2 and r.app.state == "Idle":
                break
        assert finals == ["ok", "ok"], finals
        r.wait_idle(10)
        for a, b in zip(r.status()["Q"], QA):
            assert abs(a - b) < 0.1
    finally:
        r.close()


# ---------------------------------------------------------------------- bugs this file found (fixed)
def test_crlf_after_a_long_or_bad_line_is_one_line():
    r = boot_at_start("fz_crlf")
    try:
        r.send(b"FK " + b"1 " * 80 + b"\r\n")
        r.send(b"FK 0 0 0 0 0 0\x01\r\n")
        out = r.take()
        assert len(finals_of(out)) == 2, out
    finally:
        r.close()


def test_line_held_behind_a_full_queue_is_answered_when_it_drains():
    r = boot_at_start("fz_qfull")
    try:
        r.send("".join("MOVEJ %g 5 -10 15 30 -20\n" % (10 + (i % 2)) for i in range(app_mod.QUEUE_MAX + 1)))
        assert len(finals_of(r.take())) == app_mod.QUEUE_MAX
        r.run(30)
        assert r.app.state == "Idle"
        assert finals_of(r.take()) == ["ok"]
    finally:
        r.close()


def test_soft_reset_drops_lines_held_while_a_line_planned():
    r = _at_qa("fz_reset_held")
    try:
        r.send(_line_to(r, QB) + "\nMOVEJ 40 0 0 0 30 0\n")
        r.cycles(1)
        assert r.app.job is not None and r.app.receiver.held()
        q0 = r.app.q_cmd
        r.send(b"\x18")
        r.send(b"?")
        r.cycles(100)
        out = r.take()
        assert finals_of(out) == [], out
        assert r.app.queue == [] and r.app.motion is None
        qu, qu0 = r.app.arm.to_user(r.app.q_cmd), r.app.arm.to_user(q0)
        assert all(abs(a - b) < (0.02 if i == 1 else 1e-3) for i, (a, b) in enumerate(zip(qu, qu0))), (qu, qu0)
    finally:
        r.close()


def test_line_to_a_huge_finite_target_is_refused_not_an_internal_error():
    r = boot_at_start("fz_huge")
    try:
        for line in ("LINE 1e200 0 0", "LINE 0 1e200 48", "LINE 0 118 -1e300"):
            out = r.cmd(line)
            assert len(finals_of(out)) == 1 and out[-1].startswith("error:"), (line, out)
            assert not out[-1].startswith("error:%d " % proto.E_INTERNAL), (line, out)
    finally:
        r.close()


def test_one_feed_call_with_many_lines_answers_all_when_idle():
    r = boot_at_start("fz_bigfeed")
    try:
        r.send(b"FK 0 0 0 0 0 0\n" * 40)
        assert len(finals_of(r.take())) == 40
    finally:
        r.close()


def test_help_with_arguments_is_an_argument_count_error():
    r = boot_at_start("fz_help")
    try:
        out = r.cmd("HELP 1 2 3")
        assert out[-1].startswith("error:%d " % proto.E_ARG_COUNT), out[-3:]
    finally:
        r.close()


def test_a_move_beyond_a_servos_calibrated_range_never_raises_out_of_the_loop():
    for line in ("MOVEJ 0 0 0 20 0 0", "JOG J4 20"):
        r = Rig(unique("fz_calrange"))
        try:
            assert r.cmd("CAL q4 -10 500 10 2500") == ["ok"]
            r.cmd(line)
            for _ in range(150):
                r.cycles(1)
                assert abs(r.app.servos["q4"].target) <= 10.0 + 1e-6
        finally:
            r.close()


# ---------------------------------------------------------------------- extreme numbers (issue 12 item 2)
# Native commands read numbers as float() does; G-code words have no exponent (GRBL's), so
# their extremes are spelled out in digits (a line keeps its 127 bytes: 1e308 cannot be sent).
EXTREME = ["1e38", "-1e38", "3.4028235e38", "-3.4028235e38", "3.4028236e38", "1e39", "1e300", "-1e300",
           "1e308", "-1e308", "1.7976931348623157e308", "-1.7976931348623157e308", "4.9e-324", "-4.9e-324",
           "2.2250738585072014e-308", "1e-310", "1.4e-45", "-1.17549435e-38", "-0", "-0.0", "+0", "0e0",
           "-0e-0", "1e-7"]
NOT_FINITE = ["inf", "-inf", "+inf", "Infinity", "-Infinity", "INF", "nan", "NaN", "-nan", "+nan", "1e309",
              "-1e309", "1e999", "-2e308"]
DIGITS = ["1" + "0" * 38, "-1" + "0" * 38, "340282350000000000000000000000000000000",
          "-340282360000000000000000000000000000000", "1" + "0" * 60, "-1" + "0" * 60, "0." + "0" * 44 + "14",
          "-0." + "0" * 60 + "1", "-0", "-.0", "0.", "+0", "99999999", "-99999999"]
ANY_AXIS = ["X", "Y", "Z", "RX", "RY", "RZ", "TX", "TY", "TZ", "TRX", "TRY", "TRZ", "J1", "J2", "J3", "J4", "J5", "J6"]
TOOL = (-13.715, 118.023, 54.450, 12.472, -70.543, -101.068)     # the tool pose at START


def _q(i):
    return "%g" % START[i]


# each template: the command with its usual numbers; one or more of them become extreme
NATIVE = [("HOME", []), ("MOVEJ", [_q(i) for i in range(6)]), ("MOVEP", ["%g" % v for v in TOOL]),
          ("LINE", ["%g" % v for v in TOOL[:3]]), ("LINE", ["%g" % v for v in TOOL]),
          ("JOG {axis}", ["0.5"]), ("JOGV {axis}", ["1"]), ("IK", ["%g" % v for v in TOOL]),
          ("FK", [_q(i) for i in range(6)]), ("JAC", [_q(i) for i in range(6)]), ("TORQUE", ["1", "2", "3"]),
          ("TORQUE", ["1", "2", "3", "0.1", "0.2", "0.3"]), ("SPEED", ["50"]), ("PAYLOAD", ["0.1"]),
          ("PULSE q3", ["1500"]), ("CAL q3", ["-90", "600", "90", "2400"]),
          ("CAL q4", ["-90", "500", "90", "2500", "1"]), ("TASK SET x", [_q(i) for i in range(6)])]
GCODE = [("G0 X{} Y{} Z{} A{} B{} C{}", ["%.3f" % v for v in TOOL]),
         ("G1 X{} Y{} Z{} F{}", ["%.3f" % v for v in TOOL[:3]] + ["600"]),
         ("G91 G0 Z{}", ["1"]), ("G20 G0 X{}", ["-0.54"]), ("G4 P{}", ["0.1"]), ("G{}", ["90"]), ("M{}", ["5"]),
         ("N{} G4 P0", ["10"]), ("S{}", ["100"]), ("T{}", ["1"]), ("G1 F{}", ["100"]),
         ("$J=G91 X{} F100", ["1"]), ("$J=G91 Y1 F{}", ["100"]),
         ("$J=G90 X{} Y{} Z{} F200", ["%.3f" % v for v in TOOL[:3]]),
         ("G10 L20 P{} X{} Y{} Z{}", ["1", "0", "0", "0"]), ("G10 L2 P{} X{} C{}", ["2", "1", "-2"]),
         ("G92 X{} Y{}", ["1", "-2"]), ("G92.1 G55 G0 X{}", ["%.3f" % TOOL[0]]), ("G28.1 G4 P{}", ["0"]),
         ("G91 G28 Z{}", ["0"]), ("G30 X{}", ["%.3f" % TOOL[0]])]


@st.composite
def extreme_line(draw):
    """(text, refused): a command or G-code block with some of its numbers extreme. A number
    that is not finite makes the line refused by construction."""
    if draw(st.booleans()):
        word, nums = draw(st.sampled_from(NATIVE))
        word = word.replace("{axis}", draw(st.sampled_from(ANY_AXIS)))
        pool = EXTREME + NOT_FINITE
    else:
        word, nums = draw(st.sampled_from(GCODE))
        pool = DIGITS + NOT_FINITE
    nums = list(nums)
    refused = False
    if nums:
        for i in draw(st.lists(st.integers(0, len(nums) - 1), min_size=1, max_size=len(nums), unique=True)):
            nums[i] = draw(st.sampled_from(pool))
            refused = refused or nums[i] in NOT_FINITE
    if "{}" in word:
        return word.format(*nums), refused
    return " ".join([word] + nums), refused


def assert_no_internal_error(out):
    bad = [s for s in out if s.startswith("error:%d " % proto.E_INTERNAL) or s == "ALARM:%d" % proto.A_INTERNAL]
    assert not bad, out


@FUZZ
@given(st.lists(extreme_line(), min_size=1, max_size=4), cuts, waits)
# a jog at F1.4e-45 never ended, and the G10 behind it (it waits for the queue) with it:
# feeds below 1 mm/min now play at 1 mm/min, as GRBL's; the G10 still waits, for 60 s
@example([("$J=G91 Y1 F0." + "0" * 44 + "14", False), ("G10 L20 P-0 X0 Y0 Z0", False)], [], [])
def test_extreme_numbers_in_every_command_keep_the_loop_alive(lines, cut, wait):
    r = boot_at_start("fz_extreme")
    try:
        data = b"".join(t.encode() + b"\n" for t, _ in lines)
        fits = all(len(t) <= proto.LINE_MAX for t, _ in lines)      # else error:11, no refused list
        out, fin, _ = check_stream(r, data, cut, wait, [rf for _, rf in lines] if fits else None)
        r.send(b"\x85~")
        r.cycles(200)
        out = r.cmd("FK 0 0 0 0 0 0", wait=30)
        assert out[-1] == "ok", out
        r.send(b"?")
        assert r.take()[-1].startswith("<")
    finally:
        r.close()


def test_every_extreme_number_in_every_position_answers_once():
    """Each template with each extreme number in each position, one line at a time: one final
    line each, never an internal error."""
    r = boot_at_start("fz_extreme_all")
    try:
        for word, nums in NATIVE + GCODE:
            pool = (DIGITS if "{}" in word else EXTREME) + NOT_FINITE
            for i in range(len(nums)):
                for v in pool:
                    a = list(nums)
                    a[i] = v
                    w = word.replace("{axis}", "X")
                    line = w.format(*a) if "{}" in w else " ".join([w] + a)
                    out = r.cmd(line, wait=30)
                    assert len(finals_of(out)) == 1, (line, out)
                    assert_no_internal_error(out)
                    if v in NOT_FINITE:
                        assert out[-1].startswith("error:"), (line, out)
                    r.send(b"\x18")
                    r.cycles(3)
                    r.take()
    finally:
        r.close()


def test_a_jog_beyond_the_travel_is_refused_and_nothing_moves():
    r = boot_at_start("fz_jog_travel")
    try:
        for line in ("JOG X 1e308", "JOG J1 1e308", "JOG X 1e300", "JOG J2 1e300", "JOG Z -1e38", "JOG RZ 1e308",
                     "JOG TX 3.4028235e38", "JOG J2 30", "JOG Z 100", "$J=G91 X1000000 F100"):
            before = snapshot(r)
            out = r.cmd(line)
            assert out == [x for x in out if x.startswith("error:%d " % proto.E_TRAVEL)] and len(out) == 1, (line, out)
            r.cycles(20)
            assert_not_moved(r, before, why=line)
            assert r.status()["state"] == "Idle"
    finally:
        r.close()
