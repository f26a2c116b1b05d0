# commands.py - the native serial commands: one dispatch table, one handler each.
#
# A handler gets the App and the line's arguments (strings), may send "[...]" data lines
# with app.write, and returns None for "ok" or raises protocol.ProtocolError (then nothing
# has moved). A handler whose line is checked over a few cycles first (LINE, TASK LINE, a
# Cartesian JOG: planner.start_line) returns PENDING: the final line comes when the check
# ends. docs/protocol.md lists every command.
import jog as _jog
import kinematics
import motion
import protocol as proto
import rotation
import servo as _servo
import statics

DEG = kinematics.DEG
PENDING = "pending"
_HALF_TURN = 180.0 * kinematics.DEG - 1e-9
_WRENCH_MAX = (1000.0, 100.0)   # TORQUE's force (N) and moment (N.m) on the tool, at most

# JOG axes: (kind, frame, index); kind "cart" indexes (dx, dy, dz, drx, dry, drz)
_AXES = {
    "X": ("cart", _jog.BASE, 0), "Y": ("cart", _jog.BASE, 1), "Z": ("cart", _jog.BASE, 2),
    "RX": ("cart", _jog.BASE, 3), "RY": ("cart", _jog.BASE, 4), "RZ": ("cart", _jog.BASE, 5),
    "TX": ("cart", _jog.TOOL, 0), "TY": ("cart", _jog.TOOL, 1), "TZ": ("cart", _jog.TOOL, 2),
    "TRX": ("cart", _jog.TOOL, 3), "TRY": ("cart", _jog.TOOL, 4), "TRZ": ("cart", _jog.TOOL, 5),
    "J1": ("joint", 0), "J2": ("joint", 1), "J3": ("joint", 2), "J4": ("joint", 3),
    "J5": ("joint", 4), "J6": ("joint", 5),
}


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
    spec = _AXES.get(args[0].upper())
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


# ---------------------------------------------------------------------- queries
def cmd_ik(app, args):
    R, p = _pose(args)
    for q in app.planner.solve(R, p):
        app.write("[IK:%s]" % proto.fmt3(app.arm.to_user(q)))


def cmd_fk(app, args):
    q = app.arm.to_internal(proto.parse_numbers(args, 6))
    R, p = app.arm.fk(q)
    rpy = rotation.R_to_rpy(R)
    app.write("[FK:%s]" % proto.fmt3((p[0], p[1], p[2], rpy[0] / DEG, rpy[1] / DEG, rpy[2] / DEG)))


def cmd_jac(app, args):
    if args:
        q = app.arm.to_internal(proto.parse_numbers(args, 6))
    else:
        q = app.estimate()
    J = app.arm.jacobian(q)
    for row in J:
        app.write("[JAC:%s]" % proto.fmt3(row))
    app.write("[DET:%s]" % proto.fmt3((kinematics.det6(J), app.arm.det_closed(q))))
    app.write("[SING:%s]" % (",".join(app.arm.singularities(q)) or "none"))


def cmd_torque(app, args):
    f = proto.parse_numbers(args, 0, 6)
    if len(f) not in (0, 3, 6):
        raise proto.ProtocolError(proto.E_ARG_COUNT, "TORQUE takes no numbers, fx fy fz, or fx fy fz mx my mz")
    for i in range(len(f)):
        if not -_WRENCH_MAX[i // 3] <= f[i] <= _WRENCH_MAX[i // 3]:
            raise proto.ProtocolError(proto.E_BAD_VALUE, "TORQUE takes forces up to %g N and moments up to %g N.m"
                                      % _WRENCH_MAX)
    q = app.estimate()
    wrench = None
    if f:
        wrench = tuple(f) + (0.0,) * (6 - len(f))
    tau = app.statics.torques(q, app.payload_kg, wrench)
    app.write("[TORQUE:%s]" % proto.fmt3(statics.to_kgfcm(tau)))
    app.write("[TORQUE_NM:%s]" % proto.fmt3(tau))
    m = app.statics.margins(tau)
    app.write("[MARGIN:%s]" % ",".join("-" if v is None else ("%.3f" % v) for v in m))


def cmd_speed(app, args):
    (v,) = proto.parse_numbers(args, 1)
    if not 1.0 <= v <= 100.0:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "SPEED is a percentage from 1 to 100")
    app.speed_pct = v


def cmd_payload(app, args):
    if not args:
        app.write("[PAYLOAD:%.4f]" % app.payload_kg)
        return
    (v,) = proto.parse_numbers(args, 1)
    if not 0.0 <= v <= 2.0:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "PAYLOAD is a mass from 0 to 2 kg")
    app.payload_kg = v


def cmd_servo(app, args):
    proto.parse_numbers(args, 0)
    names = app.arm.names
    parts = []
    for i, s in app.joint_servos:
        parts.append("%s=%.1f%s" % (names[i], s.sent_us() if s.enabled else 0.0, "" if s.enabled else "(off)"))
    app.write("[SERVO:%s]" % ",".join(parts))
    ax = app.axis
    if ax is not None:
        app.write("[ENC:%d]" % ax.encoder.count())
        app.write("[AXIS:%s,%s]" % (proto.fmt3((ax.position, ax.setpoint, ax.position - ax.setpoint)), ax.state))


def cmd_release(app, args):
    proto.parse_numbers(args, 0)
    _need_idle(app, "RELEASE")
    for s in app.servos.values():
        s.release()
    if app.axis is not None:
        app.axis.off()


def cmd_enable(app, args):
    proto.parse_numbers(args, 0)
    _need_idle(app, "ENABLE")
    qu = app.arm.to_user(app.q_cmd)
    for i, s in app.joint_servos:
        if not s.enabled:
            s.enable(qu[i])
    if app.axis is not None:
        app.axis.enable()


def cmd_unlock(app, args):
    proto.parse_numbers(args, 0)
    app.unlock()


# ---------------------------------------------------------------------- calibration
def cmd_cal(app, args):
    if not args:
        for name in sorted(app.servos):
            c = app.servos[name].cal
            app.write("[CAL:%s:%s]" % (name, proto.fmt3([c[k] for k in _servo._CAL_KEYS])))
        return
    sub = args[0].upper()
    if sub == "SAVE":
        proto.parse_numbers(args[1:], 0)
        try:
            _servo.save_calibration(app.servos, fs=app.fs)
        except OSError as e:
            raise proto.ProtocolError(proto.E_FLASH, str(e))
        return
    name = args[0].lower()
    s = app.servos.get(name)
    if s is None:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "CAL SAVE, or CAL joint angle_a pulse_a angle_b pulse_b [zero]"
                                  " (joint q1 q3..q6)")
    v = proto.parse_numbers(args[1:], 4, 5)
    _need_idle(app, "CAL")
    cal = dict(s.cal)
    cal["angle_a_deg"], cal["pulse_a_us"], cal["angle_b_deg"], cal["pulse_b_us"] = v[0], v[1], v[2], v[3]
    if len(v) == 5:
        cal["zero_offset_deg"] = v[4]
    try:
        s.set_calibration(cal)
    except ValueError as e:
        raise proto.ProtocolError(proto.E_BAD_VALUE, str(e))


def cmd_pulse(app, args):
    """Calibration aid: a raw pulse (us) to one servo, no mapping; ENABLE resumes mapping."""
    if len(args) != 2:
        raise proto.ProtocolError(proto.E_ARG_COUNT, "PULSE joint microseconds (joint q1 q3..q6)")
    s = app.servos.get(args[0].lower())
    if s is None:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "no servo joint %r (q1 q3 q4 q5 q6)" % args[0])
    us = proto.parse_number(args[1])
    _need_idle(app, "PULSE")
    try:
        s.raw_pulse(us)
    except ValueError as e:
        raise proto.ProtocolError(proto.E_BAD_VALUE, str(e))
    app.write("[PULSE:%s=%.1f,reads %.2f deg]" % (args[0].lower(), us, s.angle))


# ---------------------------------------------------------------------- tasks
def _task_store(app, name, q):
    # save a task (user units) on flash: a bad name or a full list is 59, a flash error 58
    try:
        app.tasks.save(name, q)
    except ValueError as e:
        raise proto.ProtocolError(proto.E_BAD_VALUE, str(e))
    except OSError as e:
        raise proto.ProtocolError(proto.E_FLASH, str(e))


def _task_q(app, name):
    q = app.tasks.get(name)
    if q is None:
        raise proto.ProtocolError(proto.E_NOT_FOUND, "no task %r" % name)
    return app.arm.to_internal(q)


def _task_list(app, rest):
    for n in app.tasks.names():
        app.write("[TASK:%s:%s]" % (n, proto.fmt3(app.tasks.get(n))))


def _task_set(app, rest):
    # a task typed or imported (host `tasks import`): checked as a target, nothing moves
    vals = proto.parse_numbers(rest[1:], 6)
    app.planner.check_target(app.arm.to_internal(vals))
    _task_store(app, rest[0], tuple(vals))


def _task_save(app, rest):
    _need_idle(app, "TASK SAVE")
    _task_store(app, rest[0], app.arm.to_user(app.estimate()))


def _task_del(app, rest):
    try:
        found = app.tasks.delete(rest[0])
    except OSError as e:
        raise proto.ProtocolError(proto.E_FLASH, str(e))
    if not found:
        raise proto.ProtocolError(proto.E_NOT_FOUND, "no task %r" % rest[0])


def _task_go(app, rest):
    app.planner.joint_move(_task_q(app, rest[0]))


def _task_line(app, rest):
    # to the first task by a joint move, then the straight line to the second
    qa = _task_q(app, rest[0])
    qb = _task_q(app, rest[1])
    app.planner.require_motion_ok()
    app.planner.check_target(qb)
    app.planner.joint_move(qa)
    R, p = app.arm.fk(qb)
    app.planner.start_line(R, p)
    return PENDING


# TASK sub-command -> (handler, the words after it, usage)
_TASK = {"LIST": (_task_list, 0, "TASK LIST takes no arguments"),
         "SET": (_task_set, 7, "TASK SET name q1 l2 q3 q4 q5 q6"),
         "SAVE": (_task_save, 1, "TASK SAVE name"), "GO": (_task_go, 1, "TASK GO name"),
         "DEL": (_task_del, 1, "TASK DEL name"), "LINE": (_task_line, 2, "TASK LINE from to")}


def cmd_task(app, args):
    if not args:
        raise proto.ProtocolError(proto.E_ARG_COUNT, "TASK SAVE|SET|LIST|GO|LINE|DEL ...")
    entry = _TASK.get(args[0].upper())
    if entry is None:
        raise proto.ProtocolError(proto.E_BAD_VALUE, "TASK SAVE|SET|LIST|GO|LINE|DEL, not %r" % args[0])
    handler, n, usage = entry
    if len(args) - 1 != n:
        raise proto.ProtocolError(proto.E_ARG_COUNT, usage)
    return handler(app, args[1:])


def cmd_help(app, args):
    proto.parse_numbers(args, 0)
    for word in sorted(COMMANDS):
        app.write("[HELP:%s %s]" % (word, COMMANDS[word][1]))
    app.write("[HELP:realtime ? status, ! hold, ~ resume, 0x85 jog cancel, 0x18 reset]")


# word -> (handler, usage)
COMMANDS = {
    "HOME": (cmd_home, "- home l2 on its end stop, then the ready pose (ready_deg)"),
    "MOVEJ": (cmd_movej, "q1 l2 q3 q4 q5 q6 - joint move (deg, mm)"),
    "MOVEP": (cmd_movep, "x y z roll pitch yaw - IGM, nearest solution, joint move"),
    "LINE": (cmd_line, "x y z [roll pitch yaw] - straight line of the tool"),
    "JOG": (cmd_jog, "axis delta - one increment (queued after moves); axis X Y Z RX RY RZ, TX..TRZ (tool), J1..J6"),
    "JOGV": (cmd_jogv, "axis velocity - continuous jog (mm/s, deg/s); stops 0.5 s after the last"),
    "IK": (cmd_ik, "x y z roll pitch yaw - every valid solution, no motion"),
    "FK": (cmd_fk, "q1 l2 q3 q4 q5 q6 - tool pose"),
    "JAC": (cmd_jac, "[q1 .. q6] - Jacobian rows, det, singularity"),
    "TORQUE": (cmd_torque, "[fx fy fz [mx my mz]] - static torques now (kgf.cm), servo margins"),
    "SPEED": (cmd_speed, "percent - speed of moves and jogs"),
    "PAYLOAD": (cmd_payload, "[kg] - payload at the tool for torque checks"),
    "SERVO": (cmd_servo, "- pulse widths, encoder counts, axis error"),
    "RELEASE": (cmd_release, "- servos limp, motor off"),
    "ENABLE": (cmd_enable, "- servos and motor on again at the last pose"),
    "UNLOCK": (cmd_unlock, "- leave an alarm (as $X)"),
    "PULSE": (cmd_pulse, "joint us - calibration: a raw pulse to one servo (ENABLE maps again)"),
    "CAL": (cmd_cal, "[SAVE | joint angle_a pulse_a angle_b pulse_b [zero]] - servo calibration"),
    "TASK": (cmd_task, "SAVE name | SET name q1..q6 | LIST | GO name | LINE a b | DEL name - recorded poses"),
    "HELP": (cmd_help, "- this list"),
}


def dispatch(app, words):
    """Run one native command line (already split into words); None/PENDING or raise."""
    entry = COMMANDS.get(words[0].upper())
    if entry is None:
        raise proto.ProtocolError(proto.E_UNKNOWN_COMMAND, "%r (HELP lists the commands)" % words[0])
    return entry[0](app, words[1:])
