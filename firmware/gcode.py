# gcode.py - GRBL 1.1 compatibility: G-code blocks, $ system commands and $J= jogs for senders.
#
# Six axes: X Y Z = the tool point (mm, or inches under G20), A B C = roll pitch yaw (deg).
# G0 is a joint-interpolated move to the Cartesian target (closed-form IGM, the solution
# nearest to where the queue ends), G1 a straight line at feed F, G4 P a dwell in seconds.
# Modal G90/G91, G20/G21, G54-G59; comments ( ) and ;, N line numbers; M0 pause, M2/M30
# program end; M3/M4/M5, M7/M8/M9, S and T are accepted and only tracked (no spindle, no
# coolant). Work coordinates: wcs.py (the offsets, G54-G59 in targets, WCO) and coords.py
# (G10, G28, G30, G92, $#: imported on first use). Errors use protocol.py's table (GRBL's
# numbers). docs/protocol.md, "GRBL senders".
import commands
import kinematics
import motion
import protocol as proto
import rotation
import wcs as _wcs

DEG = kinematics.DEG
MM_PER_INCH = 25.4
MAX_FEED_MM_MIN = 3000.0       # $110-$112
MIN_FEED_MM_MIN = 1.0          # a smaller F plays at this, as GRBL's MINIMUM_FEED_RATE does
MAX_FEED_DEG_MIN = 5400.0      # $113-$115
BUILD = "20261213"
_AXES = "XYZABC"
_MOTION, _PLANE, _DIST, _FEEDMODE, _UNITS, _CUTTER, _TLO, _COORD, _PATH, _ARC = range(10)
_NON_MODAL = 20
_FLOW, _SPINDLE, _COOLANT = 30, 31, 32


def _feed(f):
    """The feed a G1 or a jog plays at, mm/min: F within [MIN_FEED_MM_MIN, MAX_FEED_MM_MIN]
    (F1e-45 would take 1e45 minutes a millimetre; GRBL clamps the same way)."""
    return MIN_FEED_MM_MIN if f < MIN_FEED_MM_MIN else (MAX_FEED_MM_MIN if f > MAX_FEED_MM_MIN else f)


def strip(line):
    """Remove comments ( ) and ;..., spaces and tabs; upper-case. GRBL's protocol.c does this
    before parsing. strip("g1 x10 (go) y5 ; end") -> "G1X10Y5"."""
    out = []
    depth = 0
    for c in line:
        if depth:
            if c == ")":
                depth = 0
            continue
        if c == "(":
            depth = 1
        elif c == ";":
            break
        elif c != " " and c != "\t":
            out.append(c)
    return "".join(out).upper()


def words(block):
    """[(letter, value), ...] of a stripped block; ProtocolError 1 / 2 for bad words."""
    out = []
    i = 0
    n = len(block)
    while i < n:
        c = block[i]
        if not "A" <= c <= "Z":
            raise proto.ProtocolError(proto.E_EXPECTED_LETTER, "%r is not a word letter" % c)
        j = i + 1
        while j < n and (block[j] in "0123456789.+-"):
            j += 1
        tok = block[i + 1:j]
        if not tok:
            raise proto.ProtocolError(proto.E_BAD_NUMBER, "word %s has no value" % c)
        out.append((c, proto.parse_number(tok)))
        i = j
    return out


def _int(v, what):
    if v != int(v):
        raise proto.ProtocolError(proto.E_NOT_INTEGER, "%s%g must be an integer" % (what, v))
    return int(v)


class Block:
    """One parsed G-code block (before execution)."""

    def __init__(self):
        self.groups = {}          # modal group -> the command code (x10 for G91.1 etc.)
        self.values = {}          # letter -> value
        self.axes = {}            # X..C -> value as written


# G codes (times 10: G91.1 is 911) -> their modal group, or why they are refused. The
# group holds the code itself (G54 -> 54, G91.1 -> 91.1), the non-modal group its x10 code
# (G4 -> 40, G53 -> 530, G28.1 -> 281)
_NO_ARCS = "%s: no arcs or probing on this arm"
_NOT_HERE = "%s is not supported"
_G = {0: _MOTION, 10: _MOTION, 800: _MOTION, 170: _PLANE, 180: _PLANE, 190: _PLANE, 900: _DIST, 910: _DIST,
      911: _ARC, 940: _FEEDMODE, 200: _UNITS, 210: _UNITS, 400: _CUTTER, 490: _TLO, 610: _PATH,
      540: _COORD, 550: _COORD, 560: _COORD, 570: _COORD, 580: _COORD, 590: _COORD,
      40: _NON_MODAL, 530: _NON_MODAL, 100: _NON_MODAL, 280: _NON_MODAL, 281: _NON_MODAL, 300: _NON_MODAL,
      301: _NON_MODAL, 920: _NON_MODAL, 921: _NON_MODAL,
      20: _NO_ARCS, 30: _NO_ARCS, 380: _NO_ARCS, 50: _NO_ARCS, 930: "%s inverse time feed is not supported",
      591: "%s: G54-G59 only", 592: "%s: G54-G59 only", 593: "%s: G54-G59 only",
      430: _NOT_HERE, 431: "%s", 382: "%s", 383: "%s", 384: "%s", 385: "%s"}
_COORD_CMDS = (100, 280, 300, 920)   # the non-modal commands that take the axis words
# M codes -> their modal group
_M = {0: _FLOW, 1: _FLOW, 2: _FLOW, 30: _FLOW, 3: _SPINDLE, 4: _SPINDLE, 5: _SPINDLE,
      7: _COOLANT, 8: _COOLANT, 9: _COOLANT}


def _word_g(b, letter, v):
    code = int(round(v * 10)) if -10000.0 < v < 10000.0 else -10   # -10: no such code
    grp = _G.get(code)
    if grp is None:
        raise proto.ProtocolError(proto.E_NOT_INTEGER if code % 10 else proto.E_UNSUPPORTED, "G%g" % v)
    if not isinstance(grp, int):
        raise proto.ProtocolError(proto.E_COORD_SYS if 591 <= code <= 593 else proto.E_UNSUPPORTED,
                                  grp % ("G%g" % v))
    if grp in b.groups:
        raise proto.ProtocolError(proto.E_MODAL, "G%g with G%g" % (v, b.groups[grp] / (10 if grp == _NON_MODAL else 1)))
    b.groups[grp] = code if grp == _NON_MODAL else code // 10 if code != 911 else 91.1


def _word_m(b, letter, v):
    m = _int(v, "M")
    grp = _M.get(m)
    if grp is None:
        raise proto.ProtocolError(proto.E_UNSUPPORTED, "M%d is not supported" % m)
    if grp in b.groups:
        raise proto.ProtocolError(proto.E_MODAL, "M%d with M%d" % (m, b.groups[grp]))
    b.groups[grp] = m


def _word_axis(b, letter, v):
    if letter in b.axes:
        raise proto.ProtocolError(proto.E_REPEATED_WORD, letter)
    b.axes[letter] = v


def _word_value(b, letter, v):
    if letter in b.values:
        raise proto.ProtocolError(proto.E_REPEATED_WORD, letter)
    if v < 0:
        raise proto.ProtocolError(proto.E_NEGATIVE, "%s%g" % (letter, v))
    if letter == "N" and v > 10000000:
        raise proto.ProtocolError(proto.E_BAD_LINE_NUMBER, "N%g" % v)
    if letter == "T" and v > 255:
        raise proto.ProtocolError(proto.E_UNSUPPORTED, "T%g" % v)
    b.values[letter] = v


# word letter -> what it does to the block; any other letter (I J K R Q D H ...: arcs,
# canned cycles, tool offsets) is refused
_WORDS = {"G": _word_g, "M": _word_m, "X": _word_axis, "Y": _word_axis, "Z": _word_axis, "A": _word_axis,
          "B": _word_axis, "C": _word_axis, "F": _word_value, "N": _word_value, "P": _word_value,
          "S": _word_value, "T": _word_value, "L": _word_value}


def parse_block(text, jog=False):
    """Parse a stripped block into a Block, checking words as GRBL's parser step 2 does."""
    b = Block()
    for letter, v in words(text):
        h = _WORDS.get(letter)
        if h is None:
            raise proto.ProtocolError(proto.E_UNSUPPORTED, "word %s is not supported" % letter)
        h(b, letter, v)
    if jog:
        for grp in b.groups:
            if grp not in (_DIST, _UNITS) and not (grp == _NON_MODAL and b.groups[grp] == 530):
                raise proto.ProtocolError(proto.E_BAD_JOG, "only axis words, F, G20/G21, G90/G91 and G53 in a jog")
        for k in b.values:
            if k not in "FN":
                raise proto.ProtocolError(proto.E_BAD_JOG, "word %s in a jog" % k)
    return b


class Parser:
    """The G-code modal state of one App (work coordinates in wcs.Offsets), and the $ commands."""

    def __init__(self, app):
        self.app = app
        self._last = None        # (A, B, C, R) of the last pose(): see pose()
        R, p = app.arm.fk(app.ready_q)
        rpy = rotation.R_to_rpy(R)
        self.wcs = _wcs.Offsets((p[0], p[1], p[2], rpy[0] / DEG, rpy[1] / DEG, rpy[2] / DEG))
        problem = self.wcs.load(app.fs)
        if problem:
            app.messages.append("wcs: " + problem)
        self.reset(app)

    def reset(self, app):
        """Power-up / soft reset modes (G54, no G92); the position from the arm's present pose."""
        self.wcs.reset()
        self.motion = 0
        self.absolute = True
        self.mm = True
        self.feed = 0.0          # mm/min; 0 = undefined
        self.spindle = 5
        self.coolant = 9
        self.speed = 0.0
        self.tool = 0
        self.sync(app.q_plan)

    def sync(self, q):
        """Take the parser position (X Y Z A B C) from a joint configuration."""
        self.q_seen = q
        R, p = self.app.arm.fk(q)
        rpy = rotation.R_to_rpy(R)
        self.pos = [p[0], p[1], p[2], rpy[0] / DEG, rpy[1] / DEG, rpy[2] / DEG]

    # ------------------------------------------------------------------ entry
    def line(self, app, s):
        if app.q_plan is not self.q_seen:
            # a native command moved the arm (or a line ended): the program position follows
            self.sync(app.q_plan)
        if s[0] == "$":
            return self.system(app, s)
        block = strip(s)
        if not block or block == "%":
            return None
        if block[0] == "/":          # block delete: GRBL skips such a block
            return None
        return self.execute(app, parse_block(block))

    # ------------------------------------------------------------------ G-code
    def axis_values(self, b, units_mm):
        """[(axis 0..5, value in mm / deg)] of the block's axis words (X Y Z inches under G20)."""
        out = []
        for k in b.axes:
            i = _AXES.index(k)
            v = b.axes[k]
            out.append((i, v * MM_PER_INCH if i < 3 and not units_mm else v))
        return out

    def pose(self, t):
        """wcs.pose(t), its rotation shared with the last block's while A B C are the same
        values (a G1 program's queued blocks then hold one R between them)."""
        last = self._last
        if last is not None and last[0] is t[3] and last[1] is t[4] and last[2] is t[5]:
            return last[3], (t[0], t[1], t[2])
        R, p = _wcs.pose(t)
        self._last = (t[3], t[4], t[5], R)
        return R, p

    def target(self, b, absolute, units_mm, g53, sel):
        """The machine coordinates the block's axis words ask for: incremental from where the
        program is, absolute in the coordinate system sel (0..5, plus G92), or in machine
        coordinates with G53."""
        t = list(self.pos)
        w = self.wcs.t
        for i, v in self.axis_values(b, units_mm):
            if not absolute:
                v += t[i]
            elif not g53:
                v += w[6 * sel + i] + w[48 + i]
            t[i] = v
        return t

    def execute(self, app, b):
        g = b.groups
        nm = g.get(_NON_MODAL, 0)
        g53 = nm == 530
        if g53 and g.get(_MOTION, self.motion) not in (0, 1):
            raise proto.ProtocolError(proto.E_G53)
        motion_mode = g.get(_MOTION, self.motion)
        units_mm = g.get(_UNITS, 21 if self.mm else 20) == 21
        absolute = g.get(_DIST, 90 if self.absolute else 91) == 90 or g53
        w = self.wcs
        sel = g.get(_COORD, 54 + w.active) - 54
        coord = nm if nm in _COORD_CMDS else 0      # G10, G28, G30, G92 take the axis words
        feed = self.feed
        if "F" in b.values:
            f = b.values["F"] * (1.0 if units_mm else MM_PER_INCH)
            feed = f
        dwell = nm == 40
        if dwell and "P" not in b.values:
            raise proto.ProtocolError(proto.E_MISSING_VALUE, "G4 needs P (seconds)")
        if "P" in b.values and not dwell and nm != 100:
            raise proto.ProtocolError(proto.E_UNUSED_VALUE, "P without G4 or G10")
        if "L" in b.values and nm != 100:
            raise proto.ProtocolError(proto.E_UNUSED_VALUE, "L without G10")
        if b.axes and (nm == 281 or nm == 301 or nm == 921):
            raise proto.ProtocolError(proto.E_UNUSED_AXIS, "axis words with G%g" % (nm / 10))
        if b.axes and coord and _MOTION in g:
            raise proto.ProtocolError(proto.E_TWO_AXIS_COMMANDS, "G%g and G%d with axis words" % (nm / 10, g[_MOTION]))
        if b.axes and motion_mode == 80 and not coord:
            raise proto.ProtocolError(proto.E_UNUSED_AXIS, "axis words after G80")
        if b.axes and dwell:
            raise proto.ProtocolError(proto.E_TWO_AXIS_COMMANDS, "G4 with axis words")
        target = None
        result = None
        if nm == 281 or nm == 301 or nm == 921 or coord:
            import coords           # on first use: most sessions never set an offset
            result = coords.command(self, app, nm, b, sel, units_mm, absolute)
        elif b.axes:
            if motion_mode == 1 and feed <= 0.0:
                raise proto.ProtocolError(proto.E_NO_FEED, "G1 needs F")
            target = self.target(b, absolute, units_mm, g53, sel)
            pose = self.pose(target)
            if motion_mode == 0:
                app.planner.joint_move(app.planner.solve(pose[0], pose[1])[0])
            else:
                app.planner.start_line(pose[0], pose[1], _feed(feed))
        # the block is good: its modes become the state (GRBL updates modes after checks)
        self.motion = motion_mode
        self.mm = units_mm
        if _DIST in g:
            self.absolute = g[_DIST] == 90
        if sel != w.active:
            w.active = sel
            w.sent = 0
        self.feed = feed
        if "F" in b.values:
            app.feed_mm_min = _feed(feed)
        if "S" in b.values:
            self.speed = b.values["S"]
        if "T" in b.values:
            self.tool = int(b.values["T"])
        if _SPINDLE in g:
            self.spindle = g[_SPINDLE]
        if _COOLANT in g:
            self.coolant = g[_COOLANT]
        if target is not None:
            self.pos = target
            self.q_seen = app.q_plan if motion_mode == 0 else None
        if dwell:
            app.planner.require_motion_ok()
            app.planner.enqueue(motion.Dwell(b.values["P"]), None)
        flow = g.get(_FLOW)
        if flow == 0:
            app.planner.enqueue(motion.Pause(app.hold), None)
        elif flow in (2, 30):
            # program end, as GRBL: G1, G17, G90, G94, G54, M5, M9
            self.motion = 1
            self.absolute = True
            self.spindle = 5
            self.coolant = 9
            if w.active:
                w.active = 0
                w.sent = 0
        if target is not None and motion_mode == 1:
            return commands.PENDING
        return result

    # ------------------------------------------------------------------ $ commands
    def system(self, app, s):
        """A $ line: the system commands (_SYSTEM), a $J= jog, or error 3."""
        t = s.replace(" ", "").upper()
        h = _SYSTEM.get(t)
        if h is not None:
            return h(self, app)
        if t in _SETTINGS:
            import settings
            return settings.SYSTEM[t](self, app)
        if t.startswith("$J="):
            return self.jog(app, t[3:])
        if t[:2] == "$N" or (len(t) > 1 and "0" <= t[1] <= "9" and "=" in t):
            raise proto.ProtocolError(proto.E_INVALID_STATEMENT,
                                      "settings come from shared_params.json and are read-only here")
        raise proto.ProtocolError(proto.E_INVALID_STATEMENT, s)

    def jog(self, app, text):
        if app.state not in (proto.IDLE, proto.JOG) or (app.motion is not None and app.motion.kind != "jog"):
            raise proto.ProtocolError(proto.E_NOT_IDLE, "a jog is accepted in Idle or Jog only")
        b = parse_block(text, jog=True)
        if "F" not in b.values:
            raise proto.ProtocolError(proto.E_NO_FEED, "a jog needs F")
        if not b.axes:
            raise proto.ProtocolError(proto.E_NO_AXIS_WORDS, "a jog needs axis words")
        g = b.groups
        units_mm = g.get(_UNITS, 21 if self.mm else 20) == 21
        g53 = g.get(_NON_MODAL) == 530
        absolute = g.get(_DIST, 90 if self.absolute else 91) == 90 or g53
        feed = b.values["F"] * (1.0 if units_mm else MM_PER_INCH)
        if feed <= 0.0:
            raise proto.ProtocolError(proto.E_BAD_JOG, "F must be > 0")
        # a jog starts from where the queued motion ends; absolute targets are in the
        # active work coordinates unless G53
        self.sync(app.q_plan)
        target = self.target(b, absolute, units_mm, g53, self.wcs.active)
        pose = _wcs.pose(target)
        app.planner.start_line(pose[0], pose[1], _feed(feed), jog=True)
        self.pos = target         # where the jog ends; a cancelled jog re-syncs (executor)
        return commands.PENDING

    def modes(self):
        return "G%d G%d G17 %s %s G94 M%d M%d T%d F%s S%s" % (
            self.motion, 54 + self.wcs.active, "G21" if self.mm else "G20", "G90" if self.absolute else "G91",
            self.spindle, self.coolant, self.tool, _g(self.feed if self.mm else self.feed / MM_PER_INCH),
            _g(self.speed))


def _g(v):
    s = "%.3f" % v
    s = s.rstrip("0").rstrip(".")
    return s or "0"


# ---------------------------------------------------------------------- $ commands
def _sys_offsets(parser, app):
    import coords
    coords.report(app, parser.wcs)


def _sys_modes(parser, app):
    app.write("[GC:%s]" % parser.modes())


def _sys_unlock(parser, app):
    if app.state == proto.ALARM:
        app.unlock()


def _sys_home(parser, app):
    if not app.idle() or app.state not in (proto.IDLE, proto.ALARM):
        raise proto.ProtocolError(proto.E_NOT_IDLE, "$H needs the arm idle")
    app.home()


# $ command (spaces removed, upper case) -> handler(parser, app); $J= and $N=... aside; the
# ones a sender sends once or never ($ $$ $I $N $C) are in settings.py, imported on first use
_SYSTEM = {"$#": _sys_offsets, "$G": _sys_modes, "$X": _sys_unlock, "$H": _sys_home}
_SETTINGS = ("$", "$$", "$I", "$N", "$C")
