# service.py - the native commands a session seldom sends: queries, servo power and calibration, tasks, HELP.
#
# commands.dispatch imports this module the first time one of its words comes (the words in
# commands.SERVICE; a board's RAM holds only the commands in use). Handlers as commands.py's:
# the App and the line's arguments, "[...]" data lines by app.write, None for "ok", or
# protocol.ProtocolError. docs/protocol.md lists every command.
import commands
import kinematics
import protocol as proto
import rotation

DEG = kinematics.DEG
PENDING = commands.PENDING
_pose = commands._pose
_need_idle = commands._need_idle
_WRENCH_MAX = (1000.0, 100.0)   # TORQUE's force (N) and moment (N.m) on the tool, at most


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
    tau = app.statics().torques(q, app.payload_kg, wrench)
    import statics
    app.write("[TORQUE:%s]" % proto.fmt3(statics.to_kgfcm(tau)))
    app.write("[TORQUE_NM:%s]" % proto.fmt3(tau))
    m = app.statics().margins(tau)
    app.write("[MARGIN:%s]" % ",".join("-" if v is None else ("%.3f" % v) for v in m))


def cmd_payload(app, args):
    if not args:
        app.write("[PAYLOAD:%.4f]" % app.payload_kg)
        return
    app.payload_kg = proto.parse_value(args, 0.0, 2.0, "PAYLOAD is a mass from 0 to 2 kg")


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


# ---------------------------------------------------------------------- calibration
def cmd_cal(app, args):
    import calibration          # forgotten after boot; held from the first CAL on
    if not args:
        for name in sorted(app.servos):
            c = app.servos[name].cal
            app.write("[CAL:%s:%s]" % (name, proto.fmt3([c[k] for k in calibration.CAL_KEYS])))
        return
    sub = args[0].upper()
    if sub == "SAVE":
        proto.parse_numbers(args[1:], 0)
        try:
            calibration.save_calibration(app.servos, fs=app.fs)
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
        app.task_store().save(name, q)
    except ValueError as e:
        raise proto.ProtocolError(proto.E_BAD_VALUE, str(e))
    except OSError as e:
        raise proto.ProtocolError(proto.E_FLASH, str(e))


def _task_q(app, name):
    q = app.task_store().get(name)
    if q is None:
        raise proto.ProtocolError(proto.E_NOT_FOUND, "no task %r" % name)
    return app.arm.to_internal(q)


def _task_list(app, rest):
    t = app.task_store()
    for n in t.names():
        app.write("[TASK:%s:%s]" % (n, proto.fmt3(t.get(n))))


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
        found = app.task_store().delete(rest[0])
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
    for word in sorted(USAGE):
        app.write("[HELP:%s %s]" % (word, USAGE[word]))
    app.write("[HELP:realtime ? status, ! hold, ~ resume, 0x85 jog cancel, 0x18 reset]")


# every native word (commands.COMMANDS and commands.SERVICE) -> its usage, for HELP
USAGE = {
    "HOME": "- home l2 on its end stop, then the ready pose (ready_deg)",
    "MOVEJ": "q1 l2 q3 q4 q5 q6 - joint move (deg, mm)",
    "MOVEP": "x y z roll pitch yaw - IGM, nearest solution, joint move",
    "LINE": "x y z [roll pitch yaw] - straight line of the tool",
    "JOG": "axis delta - one increment (queued after moves); axis X Y Z RX RY RZ, TX..TRZ (tool), J1..J6",
    "JOGV": "axis velocity - continuous jog (mm/s, deg/s); stops 0.5 s after the last",
    "IK": "x y z roll pitch yaw - every valid solution, no motion",
    "FK": "q1 l2 q3 q4 q5 q6 - tool pose",
    "JAC": "[q1 .. q6] - Jacobian rows, det, singularity",
    "TORQUE": "[fx fy fz [mx my mz]] - static torques now (kgf.cm), servo margins",
    "SPEED": "percent - speed of moves and jogs",
    "PAYLOAD": "[kg] - payload at the tool for torque checks",
    "SERVO": "- pulse widths, encoder counts, axis error",
    "RELEASE": "- servos limp, motor off",
    "ENABLE": "- servos and motor on again at the last pose",
    "UNLOCK": "- leave an alarm (as $X)",
    "PULSE": "joint us - calibration: a raw pulse to one servo (ENABLE maps again)",
    "CAL": "[SAVE | joint angle_a pulse_a angle_b pulse_b [zero]] - servo calibration",
    "TASK": "SAVE name | SET name q1..q6 | LIST | GO name | LINE a b | DEL name - recorded poses",
    "HELP": "- this list",
}
