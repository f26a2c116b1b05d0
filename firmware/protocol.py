# protocol.py - the serial protocol's pieces: line framing, realtime bytes, states, the error table.
#
# GRBL conventions (docs/protocol.md): a line ends with \n, \r or \r\n and is at most
# LINE_MAX bytes of printable ASCII; every line gets zero or more "[...]" data lines and then
# exactly one "ok" or "error:N <text>". Realtime bytes are picked out of the stream at once,
# even mid-line, and never buffered; any other byte >= 0x80 is dropped before framing, as
# GRBL's serial driver does (a sender that writes 0x91 UTF-8 encoded sends C2 91: the C2
# goes, the 91 acts). This module holds no state of the arm: app.py does.
from compat import const

LINE_MAX = const(127)      # bytes of a line, not counting its terminator
RX_BUFFER = const(128)     # what a character-counting sender may have in flight (GRBL: 128)

# the machine states, as the status report names them (Hold is sent as Hold:0 / Hold:1)
IDLE = "Idle"
RUN = "Run"
JOG = "Jog"
HOLD = "Hold"
ALARM = "Alarm"
HOMING = "Home"
CHECK = "Check"

# realtime bytes
RT_STATUS = const(0x3F)    # '?'
RT_HOLD = const(0x21)      # '!'
RT_RESUME = const(0x7E)    # '~'
RT_RESET = const(0x18)     # Ctrl-X
RT_JOG_CANCEL = const(0x85)
# GRBL 1.1's other extended realtime bytes: safety door, feed/rapid/spindle overrides,
# coolant toggles. Senders send them; they never belong to a line.
RT_DOOR = const(0x84)
RT_FEED_100 = const(0x90)
RT_FEED_PLUS_10 = const(0x91)
RT_FEED_MINUS_10 = const(0x92)
RT_FEED_PLUS_1 = const(0x93)
RT_FEED_MINUS_1 = const(0x94)


def is_realtime(b):
    return (b == 0x3F or b == 0x21 or b == 0x7E or b == 0x18 or b == 0x84 or b == 0x85
            or 0x90 <= b <= 0x9D or b == 0xA0 or b == 0xA1)


# One error table for the native commands and for G-code (docs/protocol.md lists it): GRBL
# 1.1's numbers where GRBL has the error; RobotWorks' own from 200 (they were 50-61), a block
# no sender's table holds (GRBL 1-38, grblHAL 1-84 and 253-255, FluidNC up to 179), so a
# sender's lookup never shows another firmware's message for them. The codes are here, their
# words in errors.py (with the alarms'), imported by the first error: a session without one
# never holds them (2.5 KB on a board).
E_EXPECTED_LETTER = const(1)
E_BAD_NUMBER = const(2)
E_INVALID_STATEMENT = const(3)
E_NEGATIVE = const(4)
E_HOMING_DISABLED = const(5)
E_NOT_IDLE = const(8)
E_LOCKED = const(9)
E_LINE_TOO_LONG = const(11)
E_TRAVEL = const(15)
E_BAD_JOG = const(16)
E_UNSUPPORTED = const(20)
E_MODAL = const(21)
E_NO_FEED = const(22)
E_NOT_INTEGER = const(23)
E_TWO_AXIS_COMMANDS = const(24)
E_REPEATED_WORD = const(25)
E_NO_AXIS_WORDS = const(26)
E_BAD_LINE_NUMBER = const(27)
E_MISSING_VALUE = const(28)
E_COORD_SYS = const(29)
E_G53 = const(30)
E_UNUSED_AXIS = const(31)
E_BAD_TARGET = const(33)
E_UNUSED_VALUE = const(36)
E_UNKNOWN_COMMAND = const(200)
E_ARG_COUNT = const(201)
E_BAD_BYTE = const(202)
E_UNREACHABLE = const(203)
E_JOINT_LIMIT = const(204)
E_SINGULAR = const(205)
E_TORQUE = const(206)
E_NOT_FOUND = const(207)
E_FLASH = const(208)
E_BAD_VALUE = const(209)
E_BUSY = const(210)
E_INTERNAL = const(211)


# Alarms (GRBL's numbers where the meaning is the same): printed as ALARM:N, state Alarm;
# their words in errors.py.
A_HARD_LIMIT = const(1)      # end stop hit outside homing
A_SOFT_LIMIT = const(2)
A_ABORT = const(3)           # reset while moving: the position may be lost
A_HOMING_FAIL = const(9)     # the end stop was not found
A_ESTOP = const(10)
A_STALL = const(11)          # prismatic axis stalled
A_PARAMS = const(12)         # bad parameter file: outputs stay off
A_WATCHDOG = const(13)
A_INTERNAL = const(14)       # a firmware bug in one command or one cycle: the arm holds



class ProtocolError(Exception):
    """A refused line: code from errors.ERRORS, text says what exactly. Nothing has moved."""

    def __init__(self, code, text=""):
        super().__init__(code, text)
        self.code = code
        self.text = text


def error_line(code, text=""):
    """'error:203 unreachable pose: out of reach ...' (the table's words, then the detail)."""
    import errors
    base = errors.ERRORS.get(code, "error")
    if text:
        return "error:%d %s: %s" % (code, base, text)
    return "error:%d %s" % (code, base)


def alarm_text(code):
    """The words of ALARM:code (errors.ALARMS): alarm_text(A_STALL) -> 'axis stall'."""
    import errors
    return errors.ALARMS.get(code, "alarm")


# framer results
NOTHING = const(0)
LINE = const(1)
TOO_LONG = const(2)
BAD_BYTE = const(3)


class Framer:
    """Assemble lines from non-realtime bytes; bounded memory, no allocation per byte.

    push(b) returns NOTHING, LINE (line() gives the bytes), TOO_LONG (the line was longer
    than LINE_MAX: answer error once, the whole line is dropped) or BAD_BYTE (a control or
    non-ASCII byte was in it: last_bad holds the first; receiver.py drops bytes >= 0x80
    before they get here, as GRBL does). \\n, \\r and \\r\\n each end a line once; a tab
    counts as a space.
    """

    def __init__(self, maxlen=LINE_MAX):
        self.buf = bytearray(maxlen)
        self.maxlen = maxlen
        self.n = 0
        self.over = False
        self.bad_byte = -1
        self.last_bad = -1
        self.after_cr = False

    def reset(self):
        self.n = 0
        self.over = False
        self.bad_byte = -1
        self.after_cr = False

    def pending(self):
        """Bytes of the line being received (for the Bf: field)."""
        return self.n

    def push(self, b):
        if b == 0x0A or b == 0x0D:
            if b == 0x0A and self.after_cr:
                self.after_cr = False
                return NOTHING
            cr = b == 0x0D
            if self.over:
                self.reset()
                self.after_cr = cr      # the \n of this line's \r\n is not a new line
                return TOO_LONG
            if self.bad_byte >= 0:
                self.last_bad = self.bad_byte
                self.reset()
                self.after_cr = cr
                return BAD_BYTE
            self.after_cr = cr
            return LINE
        self.after_cr = False
        if b == 0x09:
            b = 0x20
        if b < 0x20 or b > 0x7E:
            if self.bad_byte < 0:
                self.bad_byte = b
        if self.n >= self.maxlen:
            self.over = True
            return NOTHING
        self.buf[self.n] = b
        self.n += 1
        return NOTHING

    def line(self):
        """The completed line as a str (ASCII), and get ready for the next one."""
        s = bytes(self.buf[:self.n]).decode()
        self.n = 0
        self.bad_byte = -1
        return s


def parse_number(tok):
    """A finite float from a token, or raise ProtocolError(E_BAD_NUMBER).

    parse_number("-.5") -> -0.5; "nan", "inf", "1e999", "1_0", "" are refused.
    """
    if not tok or "_" in tok:
        raise ProtocolError(E_BAD_NUMBER, "%r is not a number" % tok)
    c = tok[-1]
    if not ("0" <= c <= "9" or c == "."):   # refuses nan, inf, infinity
        raise ProtocolError(E_BAD_NUMBER, "%r is not a number" % tok)
    try:
        v = float(tok)
    except ValueError:
        raise ProtocolError(E_BAD_NUMBER, "%r is not a number" % tok)
    if v != v or v in (float("inf"), float("-inf")):
        raise ProtocolError(E_BAD_NUMBER, "%r is not a finite number" % tok)
    return v


def parse_numbers(args, lo, hi=None):
    """Check the argument count (lo..hi) and convert every argument with parse_number."""
    if hi is None:
        hi = lo
    n = len(args)
    if n < lo or n > hi:
        if lo == hi:
            want = "%d" % lo
        else:
            want = "%d to %d" % (lo, hi)
        raise ProtocolError(E_ARG_COUNT, "expected %s numbers, got %d" % (want, n))
    return [parse_number(a) for a in args]


def parse_value(args, lo, hi, what):
    """The one number of args, lo <= v <= hi, else error 209 saying what it is: `what` e.g.
    'SPEED is a percentage from 1 to 100'."""
    (v,) = parse_numbers(args, 1)
    if not lo <= v <= hi:
        raise ProtocolError(E_BAD_VALUE, what)
    return v


def fmt3(values):
    """'1.000,-2.500,0.000': three decimals, -0.000 printed as 0.000."""
    out = []
    for v in values:
        s = "%.3f" % v
        if s == "-0.000":
            s = "0.000"
        out.append(s)
    return ",".join(out)
