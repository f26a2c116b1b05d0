# params.py - load and validate shared_params.json, the one source of robot facts.
#
# Every firmware module and every host tool reads the robot through this module, so
# a bad file is refused in one place, with the key and the problem named:
#   >>> validate({"schema": 1})
#   ParamsError: dh: missing
# The check is table-driven: SCHEMA below says which keys each section holds and of what
# kind; _cross_checks() adds the rules that tie keys together (min < max, the DH structure
# the closed-form IGM assumes). A section a later issue adds gets a line in SCHEMA.
import json
import math


class ParamsError(ValueError):
    """A parameter file that must not be used; the message names the key and the problem."""


# Leaf kinds: "num" any finite number, "pos" > 0, "nonneg" >= 0, "int" an integer,
# "str" a string, "bool" true/false. A tuple of strings is a choice. [spec, n] is a list
# of n items (n = None: any length >= 1). A key starting with "?" is optional.
_NUM = "num"
_POS = "pos"
_NONNEG = "nonneg"
_INT = "int"
_STR = "str"
_BOOL = "bool"

_DH_ROW = {"joint": _INT, "theta_deg": _NUM, "d_mm": _NUM, "alpha_deg": _NUM, "a_mm": _NUM}
_JOINT = {"name": _STR, "type": ("revolute", "prismatic"), "min": _NUM, "max": _NUM,
          "?actuator": _STR}
_LINK = {"link": _INT, "mass_kg": _NONNEG, "com_mm": [_NUM, 3]}
_SERVO_MODEL = {"mass_kg": _POS, "stall_torque_kgfcm": _POS, "speed_s_per_60deg": _POS,
                "voltage_V": _POS, "?stall_torque_6V_kgfcm": _POS, "?speed_6V_s_per_60deg": _POS,
                "?deadband_us": _NONNEG}

# hardware sections (issue 4): servo pulse calibration, the l2 axis, the pin maps per board
_SERVO_CAL = {"angle_a_deg": _NUM, "pulse_a_us": _POS, "angle_b_deg": _NUM, "pulse_b_us": _POS,
              "zero_offset_deg": _NUM, "min_pulse_us": _POS, "max_pulse_us": _POS}
_AXIS = {"counts_per_motor_rev": _INT, "gear_ratio": _POS, "lead_mm_per_rev": _POS,
         "encoder_invert": _BOOL, "motor_invert": _BOOL,
         "max_speed_mm_s": _POS, "max_accel_mm_s2": _POS,
         "kp": _NONNEG, "ki": _NONNEG, "kd": _NONNEG, "kff": _NONNEG, "max_effort": _POS,
         "i_limit": _NONNEG, "deadband_effort": _NONNEG, "in_position_mm": _POS,
         "stall_time_ms": _INT, "stall_effort": _POS, "stall_counts": _INT,
         "home_dir": _INT, "home_speed_mm_s": _POS, "home_slow_mm_s": _POS, "home_backoff_mm": _POS,
         "endstop_mm": _NUM, "home_timeout_s": _POS, "home_travel_mm": _POS, "motor_pwm_hz": _INT}
_SWITCH = {"pin": _INT, "active_low": _BOOL, "?pull_up": _BOOL}
_BOARD = {"servo_pins": {"*": _INT},
          "motor": {"driver": ("in_in", "pwm_dir"), "?in1": _INT, "?in2": _INT,
                    "?pwm": _INT, "?dir": _INT, "?dir2": _INT},
          "encoder": {"a": _INT, "b": _INT, "?pio_sm": _INT, "?unit": _INT},
          "endstop": _SWITCH, "?estop": _SWITCH, "?pwm_slices": {"*": _STR}}

SCHEMA = {
    "schema": _INT,
    "?robot": _STR,
    "?units": _STR,
    "dh": [_DH_ROW, 6],
    "joints": [_JOINT, 6],
    "links": [_LINK, None],
    "gravity_m_s2": _POS,
    "?payload_kg": _NONNEG,
    "?ready_deg": [_NUM, 6],      # the ready pose HOME ends in (deg, l2 mm): off every singularity
    "servo_models": {"*": _SERVO_MODEL},
    "?servo_calibration": {"*": _SERVO_CAL},
    "?axis": _AXIS,
    "?boards": {"?rp2": _BOARD, "?esp32": _BOARD},
    "?control": {"?rate_hz": _POS, "?axis_rate_hz": _POS, "?watchdog_ms": _NONNEG, "?baud": _POS,
                 "?jog_accel_mm_s2": _POS, "?jog_accel_deg_s2": _POS, "?line_accel_mm_s2": _POS,
                 "?junction_deviation_mm": _POS},
}

SCHEMA_VERSION = 1
_DEADBAND_MAX_US = 50.0


def _is_num(v):
    # bool is an int subclass in both Pythons: true/false are not numbers here
    return (isinstance(v, int) or isinstance(v, float)) and not isinstance(v, bool)


def _leaf(value, kind, path):
    if isinstance(kind, tuple):
        if value not in kind:
            raise ParamsError("%s: %r is not one of %s" % (path, value, ", ".join(kind)))
        return
    if kind == _STR:
        if not isinstance(value, str):
            raise ParamsError("%s: expected a string, got %r" % (path, value))
        return
    if kind == _BOOL:
        if not isinstance(value, bool):
            raise ParamsError("%s: expected true or false, got %r" % (path, value))
        return
    if not _is_num(value):
        raise ParamsError("%s: expected a number, got %r" % (path, value))
    if kind == _INT:
        if not isinstance(value, int):
            raise ParamsError("%s: expected an integer, got %r" % (path, value))
        return
    try:
        finite = math.isfinite(value)
    except OverflowError:   # an integer too large for a float
        finite = False
    if not finite:
        raise ParamsError("%s: %r is not a finite number" % (path, value))
    if kind == _POS and not value > 0:
        raise ParamsError("%s: must be > 0, got %r" % (path, value))
    if kind == _NONNEG and not value >= 0:
        raise ParamsError("%s: must be >= 0, got %r" % (path, value))


def check(value, spec, path):
    """Check value against a schema spec; raise ParamsError naming path on the first problem."""
    if isinstance(spec, dict):
        if not isinstance(value, dict):
            raise ParamsError("%s: expected an object" % path)
        prefix = path + "." if path else ""
        if "*" in spec:  # a map: every value has the same spec
            if not value:
                raise ParamsError("%s: must not be empty" % path)
            for k in value:
                check(value[k], spec["*"], prefix + k)
            return
        for key in spec:
            optional = key[0] == "?"
            name = key[1:] if optional else key
            if name not in value:
                if optional:
                    continue
                raise ParamsError("%s%s: missing" % (prefix, name))
            check(value[name], spec[key], prefix + name)
    elif isinstance(spec, list):
        item, count = spec
        if not isinstance(value, list):
            raise ParamsError("%s: expected a list" % path)
        if count is None:
            if not value:
                raise ParamsError("%s: must not be empty" % path)
        elif len(value) != count:
            raise ParamsError("%s: expected %d items, got %d" % (path, count, len(value)))
        for i in range(len(value)):
            check(value[i], item, "%s[%d]" % (path, i))
    else:
        _leaf(value, spec, path)


# The closed-form IGM is derived for this structure (report, DH Parameters): joint 2
# prismatic with theta = -90 fixed, the alphas below, every a = 0, d2 and d3 and d5 = 0.
_DH_ALPHA = (-90.0, -90.0, 90.0, -90.0, 90.0, 0.0)
_DH_THETA2 = -90.0
_TYPES = ("revolute", "prismatic", "revolute", "revolute", "revolute", "revolute")


def _cross_checks(p):
    dh = p["dh"]
    for i in range(6):
        row = dh[i]
        where = "dh[%d]" % i
        if row["joint"] != i + 1:
            raise ParamsError("%s.joint: expected %d, got %r" % (where, i + 1, row["joint"]))
        if abs(row["alpha_deg"] - _DH_ALPHA[i]) > 1e-9:
            raise ParamsError("%s.alpha_deg: the closed-form IGM assumes %g, got %r"
                              % (where, _DH_ALPHA[i], row["alpha_deg"]))
        if row["a_mm"] != 0:
            raise ParamsError("%s.a_mm: the closed-form IGM assumes 0, got %r" % (where, row["a_mm"]))
        if i in (1, 2, 4) and row["d_mm"] != 0:
            raise ParamsError("%s.d_mm: the closed-form IGM assumes 0, got %r" % (where, row["d_mm"]))
        if i != 1 and row["theta_deg"] != 0:
            raise ParamsError("%s.theta_deg: offsets on revolute joints are calibration, not DH;"
                              " expected 0, got %r" % (where, row["theta_deg"]))
    if abs(dh[1]["theta_deg"] - _DH_THETA2) > 1e-9:
        raise ParamsError("dh[1].theta_deg: the closed-form IGM assumes %g, got %r"
                          % (_DH_THETA2, dh[1]["theta_deg"]))
    for i in (0, 3, 5):
        if not dh[i]["d_mm"] > 0:
            raise ParamsError("dh[%d].d_mm: a link length must be > 0, got %r" % (i, dh[i]["d_mm"]))
    for m in p["servo_models"]:
        db = p["servo_models"][m].get("deadband_us", 0.0)
        if db > _DEADBAND_MAX_US:
            raise ParamsError("servo_models.%s.deadband_us: a hobby servo's dead band is a few us;"
                              " %r is more than %g" % (m, db, _DEADBAND_MAX_US))
    joints = p["joints"]
    names = []
    for i in range(6):
        j = joints[i]
        where = "joints[%d]" % i
        if j["type"] != _TYPES[i]:
            raise ParamsError("%s.type: joint %d of this arm is %s, got %r"
                              % (where, i + 1, _TYPES[i], j["type"]))
        if not j["min"] < j["max"]:
            raise ParamsError("%s.min: %r must be < %s.max (%r)" % (where, j["min"], where, j["max"]))
        if j["type"] == "revolute" and (j["min"] < -180 or j["max"] > 180):
            raise ParamsError("%s: revolute limits must lie in [-180, 180] deg, got [%r, %r]"
                              % (where, j["min"], j["max"]))
        if j["name"] in names:
            raise ParamsError("%s.name: %r is used twice" % (where, j["name"]))
        names.append(j["name"])
        act = j.get("actuator")
        if j["type"] == "revolute" and act is not None and act not in p["servo_models"]:
            raise ParamsError("%s.actuator: %r is not in servo_models" % (where, act))
    ready = p.get("ready_deg")
    for i in range(6 if ready is not None else 0):
        if not joints[i]["min"] <= ready[i] <= joints[i]["max"]:
            raise ParamsError("ready_deg[%d]: %r is outside %s's limits [%r, %r]"
                              % (i, ready[i], joints[i]["name"], joints[i]["min"], joints[i]["max"]))
    seen = []
    for i in range(len(p["links"])):
        n = p["links"][i]["link"]
        if not 1 <= n <= 6 or n in seen:
            raise ParamsError("links[%d].link: expected a distinct link number 1..6, got %r" % (i, n))
        seen.append(n)
    _hardware_checks(p)
    if p["schema"] != SCHEMA_VERSION:
        raise ParamsError("schema: this firmware reads version %d, got %r" % (SCHEMA_VERSION, p["schema"]))


_PULSE_RANGE = (300.0, 2700.0)   # us: beyond this no hobby servo is safe to drive
_MOTOR_PINS = ("in1", "in2", "pwm", "dir", "dir2")
# ESP32 (WROOM/WROVER) GPIOs: 6..11 drive the flash, 34..39 are inputs only
_ESP32_GPIO = tuple(i for i in range(40) if i not in (6, 7, 8, 9, 10, 11, 20, 24, 28, 29, 30, 31))
_ESP32_INPUT_ONLY = (34, 35, 36, 37, 38, 39)


def check_servo_cal(c, where):
    """Cross-check one servo_calibration entry (also used when calibration changes at run time)."""
    if c["angle_a_deg"] == c["angle_b_deg"]:
        raise ParamsError("%s: angle_a_deg and angle_b_deg must differ" % where)
    for k in ("angle_a_deg", "angle_b_deg"):
        if not -180.0 <= c[k] <= 180.0:
            raise ParamsError("%s.%s: must lie in [-180, 180], got %r" % (where, k, c[k]))
    if c["pulse_a_us"] == c["pulse_b_us"]:
        raise ParamsError("%s: pulse_a_us and pulse_b_us must differ" % where)
    if not c["min_pulse_us"] < c["max_pulse_us"]:
        raise ParamsError("%s: min_pulse_us (%r) must be < max_pulse_us (%r)"
                          % (where, c["min_pulse_us"], c["max_pulse_us"]))
    for k in ("pulse_a_us", "pulse_b_us", "min_pulse_us", "max_pulse_us"):
        if not _PULSE_RANGE[0] <= c[k] <= _PULSE_RANGE[1]:
            raise ParamsError("%s.%s: %r us is outside [%g, %g] us"
                              % (where, k, c[k], _PULSE_RANGE[0], _PULSE_RANGE[1]))
    if not -90.0 <= c["zero_offset_deg"] <= 90.0:
        raise ParamsError("%s.zero_offset_deg: must lie in [-90, 90], got %r" % (where, c["zero_offset_deg"]))


def _board_checks(name, b, p):
    where = "boards." + name
    used = {}

    def claim(pin, what):
        if pin in used:
            raise ParamsError("%s.%s: GPIO %d is also %s" % (where, what, pin, used[pin]))
        if name == "rp2" and not 0 <= pin <= 29:
            raise ParamsError("%s.%s: GPIO %d does not exist on the RP2040 (0..29)" % (where, what, pin))
        if name == "esp32":
            if pin not in _ESP32_GPIO:
                raise ParamsError("%s.%s: GPIO %d is not usable on the ESP32" % (where, what, pin))
        used[pin] = what

    revolute = [j["name"] for j in p["joints"] if j["type"] == "revolute"]
    for n in revolute:
        if n not in b["servo_pins"]:
            raise ParamsError("%s.servo_pins.%s: missing" % (where, n))
    for n in b["servo_pins"]:
        if n not in revolute:
            raise ParamsError("%s.servo_pins.%s: not a revolute joint" % (where, n))
        claim(b["servo_pins"][n], "servo_pins." + n)
    m = b["motor"]
    need = ("in1", "in2") if m["driver"] == "in_in" else ("pwm", "dir")
    for k in need:
        if k not in m:
            raise ParamsError("%s.motor.%s: missing (driver %s)" % (where, k, m["driver"]))
    for k in _MOTOR_PINS:
        if k in m:
            claim(m[k], "motor." + k)
    e = b["encoder"]
    claim(e["a"], "encoder.a")
    claim(e["b"], "encoder.b")
    claim(b["endstop"]["pin"], "endstop.pin")
    if "estop" in b:
        claim(b["estop"]["pin"], "estop.pin")
    outputs = [b["servo_pins"][n] for n in b["servo_pins"]] + [m[k] for k in _MOTOR_PINS if k in m]
    if name == "esp32":
        for pin in outputs:
            if pin in _ESP32_INPUT_ONLY:
                raise ParamsError("%s: GPIO %d is input-only, it cannot drive a servo or the motor"
                                  % (where, pin))
    if name == "rp2":
        if e["b"] != e["a"] + 1:
            raise ParamsError("%s.encoder: the PIO reads A and B as consecutive pins, b must be a + 1"
                              " (got a=%d, b=%d)" % (where, e["a"], e["b"]))
        if "pio_sm" in e and not 0 <= e["pio_sm"] <= 7:
            raise ParamsError("%s.encoder.pio_sm: expected 0..7, got %r" % (where, e["pio_sm"]))
        servo_slices = [(b["servo_pins"][n] >> 1) & 7 for n in b["servo_pins"]]
        for k in ("in1", "in2", "pwm"):
            if k in m and (m[k] >> 1) & 7 in servo_slices:
                raise ParamsError("%s.motor.%s: GPIO %d is on PWM slice %d, shared with a 50 Hz servo;"
                                  " both channels of a slice run at one frequency"
                                  % (where, k, m[k], (m[k] >> 1) & 7))
        labels = b.get("pwm_slices", {})
        for n in labels:
            pin = b["servo_pins"].get(n, m.get(n))
            if pin is None:
                raise ParamsError("%s.pwm_slices.%s: no such PWM output" % (where, n))
            want = "%d%s" % ((pin >> 1) & 7, "AB"[pin & 1])
            if labels[n] != want:
                raise ParamsError("%s.pwm_slices.%s: GPIO %d is slice %s, not %r" % (where, n, pin, want, labels[n]))


def _hardware_checks(p):
    if "servo_calibration" in p:
        cal = p["servo_calibration"]
        for j in p["joints"]:
            if j["type"] == "revolute" and j["name"] not in cal:
                raise ParamsError("servo_calibration.%s: missing" % j["name"])
        for n in cal:
            check_servo_cal(cal[n], "servo_calibration." + n)
    if "axis" in p:
        a = p["axis"]
        if a["counts_per_motor_rev"] <= 0:
            raise ParamsError("axis.counts_per_motor_rev: must be > 0, got %r" % a["counts_per_motor_rev"])
        if a["stall_time_ms"] <= 0:
            raise ParamsError("axis.stall_time_ms: must be > 0, got %r" % a["stall_time_ms"])
        if a["stall_counts"] < 1:
            raise ParamsError("axis.stall_counts: must be >= 1, got %r" % a["stall_counts"])
        if a["home_dir"] not in (-1, 1):
            raise ParamsError("axis.home_dir: expected -1 or 1, got %r" % a["home_dir"])
        if a["max_effort"] > 1.0 or a["stall_effort"] > a["max_effort"]:
            raise ParamsError("axis: need stall_effort <= max_effort <= 1, got %r, %r"
                              % (a["stall_effort"], a["max_effort"]))
        j = p["joints"][1]
        side = j["min"] if a["home_dir"] < 0 else j["max"]
        if (a["endstop_mm"] - side) * a["home_dir"] < 0:
            raise ParamsError("axis.endstop_mm: the end stop (%r) must lie at or beyond the soft limit %r"
                              " on the homing side" % (a["endstop_mm"], side))
        if not 0 < a["motor_pwm_hz"] <= 100000:
            raise ParamsError("axis.motor_pwm_hz: expected 1..100000, got %r" % a["motor_pwm_hz"])
    if "boards" in p:
        known = [k[1:] if k[0] == "?" else k for k in SCHEMA["?boards"]]
        for name in p["boards"]:
            if name not in known:   # check() skipped it: a typo must not pass as a board
                raise ParamsError("boards.%s: unknown board, expected one of %s" % (name, ", ".join(known)))
            _board_checks(name, p["boards"][name], p)


def check_firmware(p, board=None):
    """Raise ParamsError unless the validated params p have what the firmware needs to drive
    the arm on board ('rp2', 'esp32'; None: some board): the kinematics alone (all a host tool
    needs) leave the servo calibration, the l2 axis and the boards' pin maps optional."""
    for k in ("servo_calibration", "axis", "boards"):
        if k not in p:
            raise ParamsError("%s: missing (the firmware needs it to drive the arm)" % k)
    if board is None and not p["boards"]:
        raise ParamsError("boards: no pin map for any board")
    if board is not None and board not in p["boards"]:
        raise ParamsError("boards.%s: missing: no pin map for this board (the file has %s)"
                          % (board, ", ".join(sorted(p["boards"])) or "none"))
    return p


def validate(p):
    """Raise ParamsError for the first problem in the decoded parameter dict p; return p."""
    if not isinstance(p, dict):
        raise ParamsError("top level: expected a JSON object")
    check(p, SCHEMA, "")
    _cross_checks(p)
    return p


def loads(text, source="params"):
    """Decode and validate JSON text; errors name the source."""
    try:
        p = json.loads(text)
    except (ValueError, RuntimeError, MemoryError) as e:   # deep nesting: RecursionError / MemoryError
        raise ParamsError("%s: not valid JSON (%s)" % (source, e))
    try:
        return validate(p)
    except ParamsError as e:
        raise ParamsError("%s: %s" % (source, e))


def load(path="shared_params.json"):
    """Read, decode and validate a parameter file. Raises ParamsError; never returns bad params.

    A firmware image can carry its default (module params_default, frozen into the Pico's
    .uf2 from shared_params.json): it is used only when the flash has no shared_params.json.
    A file that is there but bad is refused, never replaced by the default."""
    try:
        with open(path) as f:
            text = f.read()
    except (OSError, ValueError) as e:   # ValueError: CPython's UnicodeDecodeError
        text = frozen_default(path, e)
        if text is None:
            raise ParamsError("%s: cannot read (%s)" % (path, e))
        path += " (frozen default)"
    return loads(text, path)


def frozen_default(path, error):
    """The image's frozen shared_params.json text when `path` is that file and is missing."""
    if path != "shared_params.json" or not isinstance(error, OSError) or error.args[0] != 2:
        return None                      # only ENOENT: no file there at all
    try:
        import params_default
    except ImportError:
        return None
    return params_default.TEXT
