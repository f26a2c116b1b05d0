# test_protocol.py - line framing, realtime bytes, number parsing, error lines (both interpreters).
import protocol as proto
from fwtest import raises


def feed(fr, data):
    out = []
    for b in data:
        if proto.is_realtime(b):
            out.append(("rt", b))
            continue
        r = fr.push(b)
        if r == proto.LINE:
            out.append(("line", fr.line()))
        elif r != proto.NOTHING:
            out.append(("err", r))
    return out


def test_terminators_each_end_a_line_once():
    fr = proto.Framer()
    assert feed(fr, b"A\nB\rC\r\nD\n") == [("line", "A"), ("line", "B"), ("line", "C"), ("line", "D")]
    assert feed(fr, b"\r\n\r\n") == [("line", ""), ("line", "")]


def test_realtime_bytes_picked_out_mid_line():
    fr = proto.Framer()
    got = feed(fr, b"MOV?EJ 1!\x85 2~\x18\n")
    assert got == [("rt", 0x3F), ("rt", 0x21), ("rt", 0x85), ("rt", 0x7E), ("rt", 0x18),
                   ("line", "MOVEJ 1 2")]


def test_line_of_127_bytes_passes_128_is_dropped_once():
    fr = proto.Framer()
    ok = b"A" * 127
    assert feed(fr, ok + b"\n") == [("line", "A" * 127)]
    assert feed(fr, b"B" * 128 + b"C" * 300 + b"\n") == [("err", proto.TOO_LONG)]
    assert feed(fr, b"FK\n") == [("line", "FK")]


def test_control_and_non_ascii_bytes_flag_the_line():
    fr = proto.Framer()
    assert feed(fr, b"FK \x01 1\n") == [("err", proto.BAD_BYTE)]
    assert fr.last_bad == 1
    assert feed(fr, b"FK \xc3\xa9\n") == [("err", proto.BAD_BYTE)]
    assert feed(fr, b"FK\t1\n") == [("line", "FK 1")]
    assert feed(fr, b"\x7f\n") == [("err", proto.BAD_BYTE)]


def test_parse_number():
    assert proto.parse_number("-.5") == -0.5
    assert proto.parse_number("5.") == 5.0
    assert proto.parse_number("+1e2") == 100.0
    for bad in ("", "nan", "inf", "-inf", "infinity", "1e999", "1_0", "0x10", "1e", "--1", "1.2.3", "abc"):
        e = raises(proto.ProtocolError, proto.parse_number, bad)
        assert e.code == proto.E_BAD_NUMBER, bad


def test_parse_numbers_counts():
    assert proto.parse_numbers(["1", "2"], 2) == [1.0, 2.0]
    e = raises(proto.ProtocolError, proto.parse_numbers, ["1"], 2)
    assert e.code == proto.E_ARG_COUNT and "expected 2 numbers, got 1" in e.text
    e = raises(proto.ProtocolError, proto.parse_numbers, ["1"] * 7, 3, 6)
    assert e.code == proto.E_ARG_COUNT


def test_error_lines_and_tables():
    assert proto.error_line(proto.E_UNKNOWN_COMMAND, "'FOO'") == "error:200 unknown command: 'FOO'"
    assert proto.error_line(proto.E_LINE_TOO_LONG) == "error:11 line too long"
    # GRBL 1.1's numbers where GRBL has the error; RobotWorks' own from 200 (they were 50-61,
    # which grblHAL's table and bCNC's show as other firmware's errors: 50 as
    # "Emergency stop", 60 as an SD card error): outside GRBL's 1-38, grblHAL's 1-84 and
    # 253-255 and FluidNC's 1-179
    import errors
    for code in errors.ERRORS:
        assert 0 < code <= 38 or 200 <= code < 253, code
    assert proto.E_TRAVEL == 15 and proto.E_BAD_JOG == 16 and proto.E_UNSUPPORTED == 20   # GRBL's numbers
    assert proto.E_COORD_SYS == 29 and proto.E_LINE_TOO_LONG == 11 and proto.E_NOT_IDLE == 8
    ours = (proto.E_UNKNOWN_COMMAND, proto.E_ARG_COUNT, proto.E_BAD_BYTE, proto.E_UNREACHABLE,
            proto.E_JOINT_LIMIT, proto.E_SINGULAR, proto.E_TORQUE, proto.E_NOT_FOUND, proto.E_FLASH,
            proto.E_BAD_VALUE, proto.E_BUSY, proto.E_INTERNAL)
    assert list(ours) == list(range(200, 212)), ours              # the old 50..61, + 150, in order


def test_fmt3():
    assert proto.fmt3((1.0, -0.0001, 2.5)) == "1.000,0.000,2.500"
