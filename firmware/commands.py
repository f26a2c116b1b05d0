# commands.py - the native serial commands: one dispatch table, the motion commands' handlers.
#
# A handler gets the App and the line's arguments (strings), may send "[...]" data lines
# with app.write, and returns None for "ok" or raises protocol.ProtocolError (then nothing
# has moved). A handler whose line is checked over a few cycles first (LINE, TASK LINE, a
# Cartesian JOG: planner.start_line) returns PENDING: the final line comes when the check
# ends. The seldom sent commands (queries, calibration, tasks, HELP) are in service.py,
# imported on first use. docs/protocol.md lists every command.
import jog as _jog
import kinematics
import motion
import protocol as proto
import rotation

DEG = kinematics.DEG
PENDING = "pending"
_HALF_TURN = 180.0 * kinematics.DEG - 1e-9

# JOG axes: X Y Z RX RY RZ (base frame), TX .. TRZ (tool frame), J1 .. J6 (joints)
_CART = ("X", "Y", "Z", "RX", "RY", "RZ")


def axis_spec(word):
    """The jog axis of an axis word: ("cart", frame, index) with index 0-5 into (dx, dy, dz,
    drx, dry, drz), ("joint", i), or None for no axis. axis_spec("try") -> ("cart", TOOL, 4).
    (Made per command: a table of the 18 took 0.8 KB of a board's heap.)"""
    w = word.upper()
    if len(w) == 2 and w[0] == "J" and "1" <= w[1] <= "6":
        return ("joint", ord(w[1]) - 49)
    frame = _jog.BASE
    if len(w) > 1 and w[0] == "T":
        frame = _jog.TOOL
        w = w[1:]
    return ("cart", frame, _CART.index(w)) if w in _CART else None


def _pose(args):
    x, y, z, r, pch, yw = proto.parse_numbers(args, 6)
    return rotation.rpy_to_R(r * DEG, pch * DEG, yw * DEG), (x, y, z)


def _unit_scale(spec):
    """Internal units per user unit of a jog axis: mm stay mm, degrees become rad."""
    if spec[0] == "joint":
        return 1.0 if spec[1] == 1 else DEG
    return 1.0 if spec[2] < 3 else DEG


def _need_idle(app, what):
    if not app.idle():
        raise proto.ProtocolError(proto.E_NOT_IDLE, what + " needs the arm idle")


# ---------------------------------------------------------------------- motion
def cmd_home(app, args):
    proto.parse_numbers(args, 0)
    if app.state not in (proto.IDLE, proto.ALARM) or not app.idle():
        raise proto.ProtocolError(proto.E_NOT_IDLE, "HOME needs the arm idle")
    app.home()


def cmd_movej(app, args):
    qu = proto.parse_numbers(args, 6)
    app.planner.joint_move(app.arm.to_internal(qu))


def cmd_movep(app, args):
    app.planner.require_motion_ok()
    R, p = _pose(args)
    app.planner.joint_move(app.planner.solve(R, p)[0])


def cmd_line(app, args):
    vals = proto.parse_numbers(args, 3, 6)
    if len(vals) == 6:
        R = rotation.rpy_to_R(vals[3] * DEG, vals[4] * DEG, vals[5] * DEG)
    elif len(vals) == 3:
        R = app.arm.fk(app.q_plan)[0]          # keep the orientation
    else:
        raise proto.ProtocolError(proto.E_ARG_COUNT, "LINE takes x y z or x y z roll pitch yaw")
    app.planner.start_line(R, (vals[0], vals[1], vals[2]))
    return PENDING


def _jog_spec(app, args, what):
    if len(args) != 2:
        raise proto.ProtocolError(proto.E_ARG_COUNT, "%s axis value (axis X Y Z RX RY RZ, TX..TRZ, J1..J6)" % what)
    spec = axis_spec(args[0])
    if spec is None:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "unknown jog axis %r (X Y Z RX RY RZ, TX TY TZ TRX TRY TRZ,"
                                  " J1..J6)" % args[0])
    app.planner.require_motion_ok()
    return spec, proto.parse_number(args[1])


def _linear(spec):
    return spec[0] == "joint" and spec[1] == 1 or spec[0] == "cart" and spec[2] < 3


def _jog_speed(app, spec):
    s = (app.jog_mm_s if _linear(spec) else app.jog_deg_s * DEG) * app.speed_pct / 100.0
    return max(s, 1e-3)


def _jog_accel(app, spec):
    return app.jog_accel_mm_s2 if _linear(spec) else app.jog_accel_deg_s2 * DEG


def cmd_jog(app, args):
    """One increment, checked as a $J= jog is: beyond the travel (a joint limit, out of
    reach, a singularity on the way) it is refused with error 15 and nothing moves."""
    spec, d = _jog_spec(app, args, "JOG")
    amount = d * _unit_scale(spec)
    m = motion.JogMotion(app.jogger, spec, amount, _jog_speed(app, spec), _jog_accel(app, spec))
    q = app.q_plan                      # a jog starts where the queued motion ends
    if spec[0] == "joint":
        qe = list(q)
        qe[spec[1]] += amount
        qe = tuple(qe)
        try:
            app.planner.check_target(qe)
        except proto.ProtocolError as e:
            raise proto.ProtocolError(proto.E_TRAVEL, e.text)
        app.planner.enqueue(m, qe)
        return None
    i = spec[2]
    R, p = app.arm.fk(q)
    if i < 3:
        v = [0.0, 0.0, 0.0]
        v[i] = amount
        if spec[1] == _jog.TOOL:
            v = rotation.apply(R, v)
        p = (p[0] + v[0], p[1] + v[1], p[2] + v[2])
    else:
        if not -_HALF_TURN < amount < _HALF_TURN:
            raise proto.ProtocolError(proto.E_TRAVEL, "a rotation jog turns less than 180 deg")
        w = [0.0, 0.0, 0.0]
        w[i - 3] = amount
        W = rotation.exp(w)
        R = rotation.mul(R, W) if spec[1] == _jog.TOOL else rotation.mul(W, R)
    app.planner.start_line(R, p, jog=True, then=m)
    return PENDING


def cmd_jogv(app, args):
    spec, v = _jog_spec(app, args, "JOGV")
    if app.motion is not None and app.motion.kind != "jog" or any(m.kind != "jog" for m in app.queue):
        raise proto.ProtocolError(proto.E_NOT_IDLE, "a move is running; continuous jogs start when it ends")
    vi = v * _unit_scale(spec)
    cap = _jog_speed(app, spec) * 100.0 / max(app.speed_pct, 1.0) * 3.0
    if abs(vi) > cap:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "jog velocity %.4g is over the limit %.4g"
                                  % (v, cap / _unit_scale(spec)))
    m = app.motion
    if m is not None and m.kind == "jog" and m.amount is None and m.axis == spec and not m.stopping:
        m.set_velocity(vi)
    else:
        if m is not None and m.kind == "jog":
            m.stop(soft=True)      # another axis: this one ramps down, then the new one up
        app.planner.enqueue(motion.JogMotion(app.jogger, spec, None, vi, _jog_accel(app, spec)), None)
    app.deadman_at = app.now_ms() + motion.DEADMAN_MS


def cmd_speed(app, args):
    app.speed_pct = proto.parse_value(args, 1.0, 100.0, "SPEED is a percentage from 1 to 100")


def cmd_unlock(app, args):
    proto.parse_numbers(args, 0)
    app.unlock()


# word -> handler; the other words (service.USAGE) are in service.py, imported when first sent
COMMANDS = {
    "HOME": cmd_home, "MOVEJ": cmd_movej, "MOVEP": cmd_movep, "LINE": cmd_line, "JOG": cmd_jog,
    "JOGV": cmd_jogv, "SPEED": cmd_speed, "UNLOCK": cmd_unlock,
}
SERVICE = ("IK", "FK", "JAC", "TORQUE", "PAYLOAD", "SERVO", "RELEASE", "ENABLE", "PULSE", "CAL",
           "TASK", "HELP")


def dispatch(app, words):
    """Run one native command line (already split into words); None/PENDING or raise."""
    w = words[0].upper()
    h = COMMANDS.get(w)
    if h is None:
        if w not in SERVICE:
            raise proto.ProtocolError(proto.E_UNKNOWN_COMMAND, "%r (HELP lists the commands)" % words[0])
        import service
        h = getattr(service, "cmd_" + w.lower())
    return h(app, words[1:])
