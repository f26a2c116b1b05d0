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
    gcode, why = import_gcode()
    b = _board.Board(p)
    cal, problem = _servo.load_calibration(p, fs=fs)
    servos = {}
    for j in p["joints"]:
        if j["type"] == "revolute":
            n = j["name"]
            servos[n] = _servo.from_params(b.servo_pwm[n], p, n, cal[n])
    ax = _axis.from_params(b.motor, b.encoder, b.endstop, p)
    a = _app.App(p, servos, ax, write, now_ms, estop=b.estop_pressed, fs=fs, cal_problem=problem,
                 clock_us=clock_us)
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
