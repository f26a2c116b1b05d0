# calibration.py - the servos' calibration: its checks, its mapping onto a Servo, its file; used at boot and by CAL.
#
# servo_cal.json on the flash holds the calibrations the user saved (CAL SAVE), one
# servo_calibration entry per joint; at boot they overlay shared_params.json's. main.boot
# forgets this module after boot (a board's heap), as it forgets params.py; Servo and the CAL
# command import it again when a calibration changes.
import sys

from servo import EPS

CAL_FILE = "servo_cal.json"
CAL_KEYS = ("angle_a_deg", "pulse_a_us", "angle_b_deg", "pulse_b_us", "zero_offset_deg",
            "min_pulse_us", "max_pulse_us")


def params():
    """params.py, for a calibration check: main.boot forgets it after boot, so it is imported
    when needed and forgotten again unless it was loaded before."""
    had = "params" in sys.modules
    import params as p
    if not had:
        del sys.modules["params"]
    return p


def check_cal(cal, where="calibration"):
    """Raise ValueError (a ParamsError) naming the key if cal is not a usable calibration."""
    p = params()
    p.check(cal, p._SERVO_CAL, where)
    p.check_servo_cal(cal, where)


def install(s, cal):
    """Install a new calibration on the servo.Servo s (Servo.set_calibration): checked, the
    mapping folded into the few numbers its hot path uses (servo.py's module comment);
    ValueError leaves the old one in place."""
    check_cal(cal, "servo_calibration." + s.name)
    a = float(cal["angle_a_deg"])
    k = (float(cal["pulse_b_us"]) - float(cal["pulse_a_us"])) * 1000.0 / (float(cal["angle_b_deg"]) - a)
    c = float(cal["pulse_a_us"]) * 1000.0 + (float(cal["zero_offset_deg"]) - a) * k
    pmin = float(cal["min_pulse_us"]) * 1000.0
    pmax = float(cal["max_pulse_us"]) * 1000.0
    t0 = (pmin - c) / k
    t1 = (pmax - c) / k
    if t0 > t1:
        t0, t1 = t1, t0
    if s.enabled and not (t0 - EPS <= s.target <= t1 + EPS):
        raise ValueError("%s: the new calibration cannot reach the present target %.3g deg"
                         % (s.name, s.target))
    s._k = k
    s._c = c
    s._c5 = c + 0.5           # rounding folded in: the hot path is one multiply-add
    s._pmin = pmin
    s._pmax = pmax
    s._nmin = int(pmin) if pmin == int(pmin) else int(pmin) + 1    # whole ns inside
    s._nmax = int(pmax)
    s._plo = t0               # joint angles at the ends of the pulse range
    s._phi = t1
    # both ranges at once, with the round-off allowance: move()'s test (check() says
    # which range a refused angle is outside; 36 attributes fit a board's table of 37)
    s._ok_lo = max(s.lo, t0) - EPS
    s._ok_hi = min(s.hi, t1) + EPS
    s.cal = dict((key, float(cal[key])) for key in CAL_KEYS)
    s._last_ns = -1           # rewrite the output on the next update
    s._dir = 0                # the dead band lead starts again on the new scale
    s._peak = int(k * s.angle + c + 0.5)


def _check_file(obj):
    for n in obj:
        check_cal(obj[n], CAL_FILE + "." + n)


def load_calibration(p, path=CAL_FILE, fs=None):
    """(cal, problem): params' servo_calibration overlaid with the saved file's entries.

    A corrupt file is set aside (path + '.bad'), the defaults are used and problem says why.
    """
    import persist
    cal = {}
    for n in p["servo_calibration"]:
        cal[n] = dict(p["servo_calibration"][n])
    saved, problem = persist.load_json(path, _check_file, fs)
    if saved:
        for n in saved:
            if n in cal:
                cal[n] = saved[n]
    return cal, problem


def save_calibration(servos, path=CAL_FILE, fs=None):
    """Save the calibration of every servo (a dict name -> servo.Servo, or name -> cal)
    atomically (temp file + rename)."""
    import persist
    out = {}
    for n in servos:
        s = servos[n]
        out[n] = s if isinstance(s, dict) else s.cal
    persist.save_json(path, out, fs)
