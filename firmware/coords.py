# coords.py - the G-code commands of the work coordinates: G10 L2 / L20, G28 / G28.1, G30 / G30.1, G92 / G92.1, $#.
#
# GRBL 1.1's rules (gcode.c), on wcs.Offsets: G10 L2 Pn sets system n's offset, L20 the
# offset that makes the present position the given work coordinates (P0: the active
# system); G92 offsets the work coordinates of the active system (RAM only); G28.1 / G30.1
# store the present machine position, G28 / G30 go there (through the point the axis words
# give, then only those axes); $# lists them all. A change of G54..G59, G28 or G30 is
# written to the flash first (wcs.Offsets.save), after the queued motion has ended: the
# line waits for that, as GRBL's does, and so do the lines behind it. Imported by gcode.py
# when the first of these lines comes (senders ask $# at connect), not at boot.
import commands
import protocol as proto
import wcs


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
            for i, v in parser.axis_values(b, units_mm):
                t[48 + i] = _offset(parser.pos[i] - t[6 * sel + i] - v)
        w.t = t
        w.sent = 0
        return None
    if code == 281 or code == 301:                  # G28.1 / G30.1: store where the program is
        r = wcs.G28 if code == 281 else wcs.G30
        t = list(w.t)
        t[6 * r:6 * r + 6] = [_offset(v) for v in parser.pos]
        return _store(app, w, t)
    if code == 280 or code == 300:                  # G28 / G30: by the axis words, then there
        return _go_stored(parser, app, wcs.G28 if code == 280 else wcs.G30, b, sel, units_mm, absolute)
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
    for i, v in parser.axis_values(b, units_mm):
        t[6 * r + i] = _offset(parser.pos[i] - t[48 + i] - v if L == 20 else v)
    return _store(app, w, t)


def _offset(v):
    if not -wcs.BIG <= v <= wcs.BIG:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "an offset or stored position is at most %g" % wcs.BIG)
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
        raise proto.ProtocolError(proto.E_FLASH, "%s: %s" % (wcs.FILE, e))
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
        for i, v in parser.axis_values(b, units_mm):
            stored[i] = w_row[i]
    pl = app.planner
    pl.require_motion_ok()
    q = app.q_plan
    qm = None
    if mid is not None:
        R, p = wcs.pose(mid)
        qm = pl.solve(R, p, q)[0]
        pl.check_target(qm)
        q = qm
    R, p = wcs.pose(stored)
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
        app.write("[%s:%s]" % (wcs.NAMES[r], proto.fmt3(w.row(r))))
    app.write("[TLO:0.000]")
    app.write("[PRB:%s:0]" % proto.fmt3((0.0,) * 6))
