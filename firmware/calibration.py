# calibration.py - the servos' calibration file and checks: used at boot and by CAL, not held after boot.
#
# servo_cal.json on the flash holds the calibrations the user saved (CAL SAVE), one
# servo_calibration entry per joint; at boot they overlay shared_params.json's. main.boot
# forgets this module after boot (a board's heap), as it forgets params.py; Servo and the CAL
# command import it again when a calibration changes.
import sys

CAL_FILE = "servo_cal.json"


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
