# startup.py - main.boot's work: parameters, hardware, servos, axis, the App and its G-code parser.
#
# Imported by main.boot and forgotten after it (with params.py): a board's heap does not hold
# the code that builds the firmware once it is built.


def build(path, write, p, fs, now_ms, clock_us):
    """main.boot's work: (App, Board), or (None, None) after saying why the parameters are
    bad. clock_us: (ticks_us, ticks_diff)."""
    # every module first, then the objects: compiling a module (from .py) needs large free
    # blocks, which the objects made at boot would break up
    import board as _board
    import params as _params
    try:
        p = _params.load(path) if p is None else _params.validate(p)
        p = _params.check_firmware(p, _board.detect())
    except _params.ParamsError as e:
        write("ALARM:12")
        write("[MSG:bad parameters, outputs off: %s]" % e)
        return None, None
    import axis as _axis
    import servo as _servo
    import app as _app
    import calibration
    import tasks as _tasks
    gcode, why = import_gcode()
    b = _board.Board(p)
    cal, problem = calibration.load_calibration(p, fs=fs)
    servos = {}
    for j in p["joints"]:
        if j["type"] == "revolute":
            n = j["name"]
            servos[n] = _servo.from_params(b.servo_pwm[n], p, n, cal[n])
    ax = _axis.from_params(b.motor, b.encoder, b.endstop, p)
    a = _app.App(p, servos, ax, write, now_ms, estop=b.estop_pressed, fs=fs, cal_problem=problem,
                 clock_us=clock_us)
    # the task file checked (a half-saved one recovered, a corrupt one set aside): the App
    # loads the list itself on the first TASK command
    problem = _tasks.Tasks(fs=fs).load()
    if problem:
        a.messages.insert(0, "tasks: " + problem)
    a.q_cmd = a.q_plan = restore_pose(a)
    for w in b.warnings:
        a.messages.append(w)            # the banner's [MSG:...] lines
    if gcode is not None:
        try:
            a.gcode = gcode.Parser(a)
        except Exception as e:
            why = "%s: %s" % (type(e).__name__, e)
    if why:
        a.messages.append("G-code off: " + why)
    return a, b


def import_gcode():
    """(the gcode module, '') or (None, why not): a build without gcode.py has no G-code and
    says nothing; one whose gcode.py fails to import says why at boot."""
    try:
        import gcode
        return gcode, ""
    except Exception as e:
        if isinstance(e, ImportError) and str(e).lower() == "no module named 'gcode'":
            return None, ""
        return None, "%s: %s" % (type(e).__name__, e)


def _check_pose(obj):
    q = obj.get("q")
    if not isinstance(q, list) or len(q) != 6:
        raise ValueError("expected {\"q\": [6 numbers]}")
    for v in q:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or not -1e6 < v < 1e6:
            raise ValueError("not a joint value: %r" % (v,))


def restore_pose(app):
    """Enable the servos and the l2 axis at the saved pose (pose.json); return it (rad, mm).
    A corrupt file, a pose outside the limits or an angle a servo's calibration cannot reach
    goes to app.messages (the banner's [MSG:] lines), and q = 0 (or the nearest angle the
    servo can take) is used instead."""
    import persist
    import pose
    arm = app.arm
    say = app.messages.append
    obj, problem = persist.load_json(pose.POSE_FILE, _check_pose, app.fs)
    q = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if problem:
        say("pose: " + problem)
    elif obj is not None:
        cand = arm.to_internal(obj["q"])
        if arm.within_limits(cand, 1e-6):
            q = cand
        else:
            say("pose: saved pose outside the limits, using q = 0")
    qu = list(arm.to_user(q))
    for i, s in app.joint_servos:
        try:
            s.enable(qu[i])
        except ValueError as e:
            lo, hi = s.range()
            qu[i] = min(max(qu[i], lo), hi) if lo <= hi else qu[i]
            say("pose: %s; %s starts at %.2f deg" % (e, arm.names[i], qu[i]))
            try:
                s.enable(qu[i])
            except ValueError as e2:
                say("pose: %s stays off: %s" % (arm.names[i], e2))
    q = arm.to_internal(qu)
    if app.axis is not None:
        app.axis.set_position(q[1])
        app.axis.enable()
    return q
