# wcs.py - GRBL's work coordinates on six axes: G54-G59, G92, the G28/G30 positions, on flash (wcs.json).
#
# As GRBL 1.1 has them (docs/protocol.md, "Work coordinates"): work position = machine
# position - WCO, WCO = the active G54..G59 offset + the G92 offset, axis by axis (X Y Z
# mm, A B C degrees: RPY angles are coordinates here, offsets add to them). One flat list
# holds nine rows of six: G54..G59 (rows 0-5), the G28 and G30 machine positions (6, 7;
# the ready pose until G28.1 / G30.1 store one) and G92 (8). Rows 0-7 are written
# atomically to wcs.json (persist.py) before a change takes effect; G92 lives in RAM and a
# reset clears it, as in GRBL. The G-code commands that set or use them are here too:
# G10 L2 / L20, G28 / G28.1, G30 / G30.1, G92 / G92.1 and $#. Nothing here runs per cycle.
import commands
import persist
import protocol as proto
import rotation
from kinematics import DEG

FILE = "wcs.json"
NAMES = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92")
G28 = 6
G30 = 7
G92 = 8
BIG = 1e6                  # |offset| at most (mm, deg): what the file holds in any precision


def _check(obj):
    # persist.load_json's check of wcs.json: {"G54": [6 numbers], ...}, rows 0-7 only
    for k in obj:
        if k not in NAMES[:G92]:
            raise ValueError("unknown row %r" % (k,))
        row = obj[k]
        if not isinstance(row, list) or len(row) != 6:
            raise ValueError("%s: expected 6 numbers" % k)
        for v in row:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not -BIG <= v <= BIG:
                raise ValueError("%s: not an offset: %r" % (k, v))


class Offsets:
    """The nine rows, the active system (0..5 = G54..G59) and the WCO report countdown.

    home: the G28/G30 position (6 machine coordinates) until one is stored."""

    def __init__(self, home):
        self.home = list(home)
        self.t = [0.0] * 54
        self.t[36:48] = self.home + self.home
        self.active = 0
        self.sent = 0              # status reports until WCO: goes out again (0: the next)
        self.snap = None           # the rows before check mode ($C), restored when it ends

    def row(self, r):
        return self.t[6 * r:6 * r + 6]

    def wco(self):
        """The work coordinate offset: the active system's row + G92 (6 values)."""
        t = self.t
        a = 6 * self.active
        return [t[a + i] + t[48 + i] for i in range(6)]

    def load(self, fs):
        """Rows 0-7 from wcs.json; the problem (a corrupt file, set aside) or ''."""
        obj, problem = persist.load_json(FILE, _check, fs)
        if obj is not None:
            for r in range(G92):
                v = obj.get(NAMES[r])
                if v is not None:
                    self.t[6 * r:6 * r + 6] = [float(x) for x in v]
        return problem or ""

    def save(self, t, fs):
        """Write rows 0-7 of t (those that differ from their default) atomically; OSError."""
        obj = {}
        for r in range(G92):
            row = t[6 * r:6 * r + 6]
            if row != (self.home if r >= G28 else [0.0] * 6):
                obj[NAMES[r]] = row
        persist.save_json(FILE, obj, fs)

    def reset(self):
        """A soft reset (GRBL's gc_init): G54, no G92; what check mode changed is undone."""
        if self.snap is not None:
            self.t = self.snap
            self.snap = None
        self.t[48:54] = [0.0] * 6
        self.active = 0
        self.sent = 0


# ---------------------------------------------------------------------- the G-code commands
def pose(t):
    """(R, p) of machine coordinates t = X Y Z (mm) A B C (roll pitch yaw, deg)."""
    return rotation.rpy_to_R(t[3] * DEG, t[4] * DEG, t[5] * DEG), (t[0], t[1], t[2])


def command(parser, app, code, b, sel, units_mm, absolute):
    """G10 (code 100), G28 / G28.1 / G30 / G30.1 (280, 281, 300, 301), G92 / G92.1 (920,
    921) of block b; sel: the block's coordinate system (0..5), units_mm and absolute its
    modes. Returns None ('ok') or commands.PENDING; ProtocolError when refused (then
    nothing has changed)."""
    w = parser.wcs
    if code == 920 or code == 921:                  # G92: RAM only, as GRBL
        t = list(w.t)
        if code == 921:
            t[48:54] = [0.0] * 6
        else:
            if not b.axes:
                raise proto.ProtocolError(proto.E_NO_AXIS_WORDS, "G92 needs axis words")
            for i, v in _axis_values(b, units_mm):
                t[48 + i] = _offset(parser.pos[i] - t[6 * sel + i] - v)
        w.t = t
        w.sent = 0
        return None
    if code == 281 or code == 301:                  # G28.1 / G30.1: store where the program is
        r = G28 if code == 281 else G30
        t = list(w.t)
        t[6 * r:6 * r + 6] = [_offset(v) for v in parser.pos]
        return _store(app, w, t)
    if code == 280 or code == 300:                  # G28 / G30: by the axis words, then there
        return _go_stored(parser, app, G28 if code == 280 else G30, b, sel, units_mm, absolute)
    # G10 L2 Pn (the offset itself) or L20 Pn (the offset that makes here these work coordinates)
    L = b.values.get("L")
    P = b.values.get("P")
    if L is None or P is None:
        raise proto.ProtocolError(proto.E_MISSING_VALUE, "G10 needs L and P")
    if L != 2 and L != 20:
        raise proto.ProtocolError(proto.E_UNSUPPORTED, "G10 L%g: only L2 and L20" % L)
    if P != int(P) or P > 6:
        raise proto.ProtocolError(proto.E_COORD_SYS, "G10 P%g: P0 (the active system) or P1-P6 (G54-G59)" % P)
    if not b.axes:
        raise proto.ProtocolError(proto.E_NO_AXIS_WORDS, "G10 needs axis words")
    r = sel if P == 0 else int(P) - 1
    t = list(w.t)
    for i, v in _axis_values(b, units_mm):
        t[6 * r + i] = _offset(parser.pos[i] - t[48 + i] - v if L == 20 else v)
    return _store(app, w, t)


def _axis_values(b, units_mm):
    # (axis index, value in mm / deg) of the block's axis words
    out = []
    for k in b.axes:
        i = "XYZABC".index(k)
        v = b.axes[k]
        if i < 3 and not units_mm:
            v *= 25.4
        out.append((i, v))
    return out


def _offset(v):
    if not -BIG <= v <= BIG:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "an offset or stored position is at most %g" % BIG)
    return v


def _store(app, w, t):
    # rows 0-7 changed: on flash first (GRBL finishes the queued motion before it writes, and
    # so does this: the line waits, and so do the lines after it), then in effect
    if app.check_mode:
        w.t = t                                     # checked, not kept: $C off restores
        w.sent = 0
        return None
    if app.motion is None and not app.queue:
        _commit(app, w, t)
        return None
    app.job = (None, lambda: _commit_reply(app, w, t), False, None)   # planner.plan_step
    return commands.PENDING


def _commit(app, w, t):
    try:
        w.save(t, app.fs)
    except OSError as e:
        raise proto.ProtocolError(proto.E_FLASH, "%s: %s" % (FILE, e))
    w.t = t
    w.sent = 0


def _commit_reply(app, w, t):
    # the deferred store of a line that waited for the queue to drain: its answer
    try:
        _commit(app, w, t)
    except proto.ProtocolError as e:
        app.bad_lines += 1
        app.write(proto.error_line(e.code, e.text))
        return
    app.write("ok")


def _go_stored(parser, app, r, b, sel, units_mm, absolute):
    # G28 / G30: a rapid to the axis words' point (work coordinates, G90/G91), then a rapid
    # to the stored position (only the axes named, when some are); both checked first
    stored = w_row = parser.wcs.row(r)
    mid = None
    if b.axes:
        mid = parser.target(b, absolute, units_mm, False, sel)
        stored = list(mid)
        for k in b.axes:
            i = "XYZABC".index(k)
            stored[i] = w_row[i]
    pl = app.planner
    pl.require_motion_ok()
    q = app.q_plan
    qm = None
    if mid is not None:
        R, p = pose(mid)
        qm = pl.solve(R, p, q)[0]
        pl.check_target(qm)
        q = qm
    R, p = pose(stored)
    qe = pl.solve(R, p, q)[0]
    pl.check_target(qe)
    if qm is not None:
        pl.joint_move(qm)
    pl.joint_move(qe)
    parser.pos = stored
    parser.q_seen = app.q_plan
    return None


def report(app, w):
    """$#: [G54:...] .. [G59:...], [G28:...], [G30:...], [G92:...], [TLO:0.000], [PRB:...:0]."""
    for r in range(9):
        app.write("[%s:%s]" % (NAMES[r], proto.fmt3(w.row(r))))
    app.write("[TLO:0.000]")
    app.write("[PRB:%s:0]" % proto.fmt3((0.0,) * 6))
