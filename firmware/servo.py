# servo.py - one hobby servo per revolute joint: angle -> pulse, rate limit, release, calibration.
#
# Calibration (shared_params.json "servo_calibration", per joint): the pulse at two servo
# angles (angle_a_deg -> pulse_a_us, angle_b_deg -> pulse_b_us) fixes scale, direction and
# offset; the servo angle is the joint angle + zero_offset_deg (how the horn sits on the
# spline); [min_pulse_us, max_pulse_us] is what the servo may be sent. All of it folds into
#   pulse_ns = k * joint_deg + c
# computed once per calibration change, so a command costs one multiply-add.
#   >>> s = Servo(pwm, "q3", cal, -90, 90, 0.13)   # cal: -90 -> 500 us, +90 -> 2500 us
#   >>> s.pulse_us(45.0)
#   2000.0
# The servo is open loop: the firmware slews the pulse at the servo's rated speed
# (60 deg per speed_s_per_60deg), so the servo keeps up with it and `angle` - the estimate
# the status reports - is where the horn really is. A slew is its start plus n steps, not a
# running sum, and the settle time is integer us: single precision neither skews nor stalls
# them (docs/float32.md). Out-of-range requests raise ValueError;
# nothing is clamped.
# Dead band: a hobby servo leaves its motor off while the horn is within +-b/2 of the
# angle its pulse asks for (b: the dead band width; the MG995's data sheet says 4-5 us), so
# a horn following a ramp stops at the band's edge, b/2 behind, and a smaller change the
# other way does not move it. With deadband_us = b the pulse leads the estimate by b/2 in
# the direction of motion, which puts that edge on the estimate, moving or standing. The
# direction flips once the command has come back b/16 from its furthest point (round-off
# in a jog does not make the horn twitch), so the horn may be b/16 off meanwhile. At the
# ends of the pulse range the lead is cut. raw_pulse() sends exactly what it is given.
from compat import const

PERIOD_NS = const(20000000)    # 50 Hz frame
FREQ_HZ = const(50)
EPS = 1e-6                    # deg: float round-off at a limit is not a violation


class Servo:
    """A servo on `pwm` (machine.PWM-like, with duty_ns) for joint `name`.

    cal: a servo_calibration entry; lo, hi: joint limits in deg; speed: s per 60 deg.
    Starts released (no pulses) with the angle unknown: call enable(angle) first.
    """

    def __init__(self, pwm, name, cal, lo, hi, speed_s_per_60deg, speed_scale=1.0, deadband_us=0.0):
        self.pwm = pwm
        self.name = name
        self.lo = float(lo)
        self.hi = float(hi)
        self.rate = 60.0 / speed_s_per_60deg * speed_scale   # deg/s the command may slew
        self.cal = None
        self.angle = 0.0          # deg, the firmware's estimate of the horn (valid if `known`)
        self.target = 0.0         # deg, where it is going
        self.enabled = False
        self.known = False        # False after release: someone may have moved the horn
        self.settle_us = 0        # us left until an enable() jump has surely finished
        self._last_ns = -1
        self._dt = -1.0
        self._dt_us = 0
        self._rate = -1.0
        self._step = 0.0
        self._nstep = 0.0
        self._slew = 0            # the slew under way: -1, 0 (none), +1
        self._from = 0.0          # deg where it started
        self._n = 0               # steps since
        self._at = 0.0            # deg where the last step left the estimate
        if not deadband_us >= 0.0:
            raise ValueError("%s: deadband_us must be >= 0, got %r" % (name, deadband_us))
        self._lead = int(deadband_us * 500.0 + 0.5)   # ns: half the dead band
        self._turn = (self._lead + 4) // 8           # ns the command must come back to turn
        self._dir = 0             # the pulse's direction of motion: -1, 0 (not yet), +1
        self._peak = 0            # ns: the furthest pulse (before the lead) that way
        self.set_calibration(cal)

    # ------------------------------------------------------------------ calibration
    def set_calibration(self, cal):
        """Install a new calibration (validated; ValueError leaves the old one in place):
        calibration.install, whose module is loaded at boot and by CAL only."""
        import calibration
        calibration.install(self, cal)

    def pulse_us(self, angle):
        """The pulse (us) for a joint angle (deg) under this calibration, without range checks."""
        return (self._k * angle + self._c) / 1000.0

    def sent_us(self):
        """The pulse (us) on the wire now: the mapped estimate plus the dead band lead; 0 when
        released."""
        if self._last_ns >= 0:
            return self._last_ns / 1000.0
        return self.pulse_us(self.angle) if self.enabled else 0.0

    def angle_of(self, pulse_us):
        """The joint angle (deg) that a pulse (us) means: the inverse of pulse_us."""
        return (pulse_us * 1000.0 - self._c) / self._k

    def range(self):
        """(lo, hi) deg that move() accepts: the joint limits within the calibrated pulses."""
        return (max(self.lo, self._plo), min(self.hi, self._phi))

    def check(self, angle):
        """Raise ValueError unless the joint may be commanded to angle (deg)."""
        if not self.lo - EPS <= angle <= self.hi + EPS:
            raise ValueError("%s: %.6g deg is outside the joint limits [%.6g, %.6g] deg"
                             % (self.name, angle, self.lo, self.hi))
        if not self._plo - EPS <= angle <= self._phi + EPS:
            raise ValueError("%s: %.6g deg needs %.6g us, outside the calibrated pulse range [%.6g, %.6g] us"
                             % (self.name, angle, self.pulse_us(angle), self._pmin / 1000.0, self._pmax / 1000.0))

    # ------------------------------------------------------------------ commands
    def move(self, angle):
        """Head for angle (deg) at the rated speed; update() does the slewing."""
        if not self.enabled:
            raise ValueError("%s: released; enable() it first" % self.name)
        if not self._ok_lo <= angle <= self._ok_hi:
            self.check(angle)     # (raises, naming the limit)
        self.target = float(angle)

    def enable(self, angle=None):
        """Start the pulses at angle (deg; default the last estimate).

        After a release the horn may be anywhere, so the servo jumps at its own speed;
        `settle` counts down the worst-case time of that jump and `known` waits for it.
        """
        if angle is None:
            angle = self.angle
        self.check(angle)
        jump = abs(angle - self.angle) if self.known else (self.hi - self.lo)
        self.settle_us = int(jump * 1000000.0 / self.rate + 0.999)   # rounded up
        self.known = self.settle_us <= 0
        self.angle = float(angle)
        self.target = float(angle)
        self.enabled = True
        self._dir = 0             # where the horn came from is unknown: no lead yet
        self._peak = int(self._k * self.angle + self._c + 0.5)
        self._write()

    def release(self):
        """Stop the pulses: the servo goes limp and the estimate is no longer trusted."""
        self.pwm.duty_ns(0)
        self._last_ns = 0
        self.enabled = False
        self.known = False

    def moving(self):
        return self.enabled and (self.angle != self.target or self.settle_us > 0)

    def update(self, dt):
        """Advance the slewed command by dt seconds and write the pulse if it changed."""
        if not self.enabled:
            return
        if dt != self._dt or self.rate != self._rate:   # rarely: keep the step per period
            self._dt = dt
            self._dt_us = int(dt * 1000000.0 + 0.5)
            self._rate = self.rate
            self._step = self.rate * dt
            self._nstep = -self._step
            self._slew = 0
        if self.settle_us > 0:
            self.settle_us -= self._dt_us
            if self.settle_us <= 0:
                self.settle_us = 0
                self.known = True
        angle = self.angle
        e = self.target - angle
        if e == 0.0:
            if self._last_ns < 0:     # a new calibration: the same angle, another pulse
                self._write()
            return
        step = self._step
        if e > step or e < self._nstep:
            d = 1 if e > 0.0 else -1
            if d != self._slew or angle != self._at:   # a new slew (or angle was set)
                self._slew = d
                self._from = angle
                self._n = 0
            n = self._n + 1
            self._n = n
            angle = self._from + (d * n) * step
            self.angle = angle
            self._at = angle
        else:
            self.angle = self.target
            self._slew = 0
        self._write()

    def _write(self):
        ns = int(self._k * self.angle + self._c5)
        h = self._lead
        if h:                     # the dead band lead, in integer ns (no float allocations)
            y = self._turn
            d = self._dir
            pk = self._peak
            if d > 0:
                if ns > pk:
                    self._peak = ns
                elif ns < pk - y:
                    self._dir = -1
                    self._peak = ns
            elif d < 0:
                if ns < pk:
                    self._peak = ns
                elif ns > pk + y:
                    self._dir = 1
                    self._peak = ns
            elif ns > pk + y:
                self._dir = 1
                self._peak = ns
            elif ns < pk - y:
                self._dir = -1
                self._peak = ns
            ns += self._dir * h
        if ns < self._nmin:       # round-off or the dead band lead: check() bounds the angle
            ns = self._nmin
        elif ns > self._nmax:
            ns = self._nmax
        if ns != self._last_ns:
            self.pwm.duty_ns(ns)
            self._last_ns = ns

    def raw_pulse(self, pulse_us):
        """Calibration aid: send pulse_us (within the absolute safe range) with no mapping.

        The estimate follows the present calibration's reading of that pulse.
        """
        import calibration
        lo, hi = calibration.params()._PULSE_RANGE
        if not lo <= pulse_us <= hi:
            raise ValueError("%s: %.6g us is outside the safe pulse range [%g, %g] us"
                             % (self.name, pulse_us, lo, hi))
        ns = int(pulse_us * 1000.0 + 0.5)
        self.pwm.duty_ns(ns)
        self._last_ns = ns
        self.enabled = False      # update() must not overwrite it; enable() resumes mapping
        self.known = False
        self.angle = self.angle_of(pulse_us)


def from_params(pwm, p, name, cal=None):
    """A Servo for joint `name` from validated params; cal overrides servo_calibration[name]."""
    for j in p["joints"]:
        if j["name"] == name:
            break
    else:
        raise ValueError("no joint named %r" % name)
    if j["type"] != "revolute":
        raise ValueError("%s is not a revolute joint" % name)
    model = p["servo_models"][j["actuator"]]
    return Servo(pwm, name, cal or p["servo_calibration"][name], j["min"], j["max"],
                 model["speed_s_per_60deg"], deadband_us=model.get("deadband_us", 0.0))
