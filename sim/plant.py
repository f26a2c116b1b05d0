# plant.py (sim) - the arm's actuators behind sim/machine.py: servos, DC motor + lead screw, switches.
#
# Plant(params, "rp2") wires itself to the pins of params["boards"]["rp2"] on machine.HW and
# then, each advance(dt) (simulated time) or sync() (wall clock, for a virtual board):
#   - each servo reads the pulse on its pin and turns toward the angle that pulse means on
#     the servo's own scale, at its rated speed, while the error is outside its dead band
#     (+-b/2 around that angle, b = deadband_us) and stops at the band's edge, as the error
#     amplifier of a hobby servo does: a change of the pulse smaller than b the other way
#     does not move it;
#     no pulse (PWM off, duty 0, a frame rate a servo does not take) leaves it limp;
#   - the motor reads the H-bridge inputs (averaged PWM) and turns as a first-order DC motor
#     (no-load speed, time constant, Coulomb friction, a constant load) through the gearbox
#     and lead screw that move l2; hard stops bound the carriage; jam() blocks it;
#   - the motor's quadrature encoder drives the A/B pins at the exact (interpolated) time of
#     every edge, so a PIO program, machine.Encoder or a pin IRQ sees what real edges would be;
#   - the end-stop switch closes past endstop_mm; the e-stop is a button tests press.
# The true state (l2, counts, servo angles, ...) is plain attributes for tests to compare
# with what the firmware believes. Plain floats: it runs under MicroPython too, in single
# precision as well: time is integer us (t_us) and the motor's position whole encoder counts
# plus a fraction in [0, 1), so no sum grows where float rounding could stall or skew it.
import math

import machine

TWO_PI = 2.0 * math.pi
_GRAY_A = (0, 1, 1, 0)     # quadrature phase A for count mod 4
_GRAY_B = (0, 0, 1, 1)

try:
    import time as _time
    _ticks_us = _time.ticks_us
    _ticks_diff = _time.ticks_diff
except AttributeError:     # CPython
    import time as _time

    def _ticks_us():
        return int(_time.perf_counter() * 1000000)

    def _ticks_diff(a, b):
        return a - b


def _us(seconds):
    """Seconds -> whole microseconds (an int), rounded."""
    return int(seconds * 1e6 + 0.5)


class ServoPlant:
    """A hobby servo: true pulse at -90/+90 on its own scale, horn offset, speed, deadband."""

    def __init__(self, name, pin, speed_s_per_60deg, us_at_m90=500.0, us_at_p90=2500.0,
                 horn_offset_deg=0.0, deadband_us=4.0, angle=0.0):
        self.name = name
        self.pin = pin
        self.rate = 60.0 / speed_s_per_60deg       # deg/s
        self.us_m90 = us_at_m90
        self.us_p90 = us_at_p90
        self.horn = horn_offset_deg
        self.deadband_us = deadband_us
        self.servo_deg = angle + horn_offset_deg  # on the servo's own scale
        self.stop_deg = 95.0                      # its mechanical end stops
        self.pulse_us = 0.0                       # last pulse seen (0: none)
        self.driven = False
        self.strained = False                     # ever asked beyond its end stops
        self._slew = 0                            # direction of the slew under way: -1, 0, +1
        self._from = 0.0                          # where it started (servo deg)
        self._us = 0                              # how long ago (us)
        self._at = None                           # where the last step left the horn

    @property
    def angle(self):
        """The joint angle, deg (what the arm really does)."""
        return self.servo_deg - self.horn

    def target_deg(self, us):
        return -90.0 + (us - self.us_m90) * 180.0 / (self.us_p90 - self.us_m90)

    def read(self):
        pwm = machine.HW.pwm_of(self.pin)
        self.driven = False
        if pwm is None or pwm._freq is None or not 40 <= pwm._freq <= 400:
            return
        us = pwm.high_ns() / 1000.0
        if not 400.0 <= us <= 2700.0:
            return
        self.pulse_us = us
        self.driven = True

    def step(self, dt_us):
        """Turn for dt_us (int) microseconds. A slew is its start plus rate times the time
        since, not a running sum of steps, so single precision neither skews nor stalls it."""
        if not self.driven:
            self._slew = 0
            return
        tgt = self.target_deg(self.pulse_us)
        if tgt > self.stop_deg or tgt < -self.stop_deg:
            self.strained = True
            tgt = self.stop_deg if tgt > 0 else -self.stop_deg
        e = tgt - self.servo_deg
        half = abs(0.5 * self.deadband_us * 180.0 / (self.us_p90 - self.us_m90))
        if -half <= e <= half:
            self._slew = 0
            return
        d = 1 if e > 0.0 else -1
        if d != self._slew or self.servo_deg != self._at:   # a new slew, or the horn was set
            self._slew = d
            self._from = self.servo_deg
            self._us = 0
        self._us += dt_us
        x = self._from + d * self.rate * self._us / 1e6
        if (tgt - x) * d > half:
            self.servo_deg = x
        else:                                     # the edge of the dead band: it stops there
            self.servo_deg = tgt - d * half
            self._slew = 0
        self._at = self.servo_deg


class Plant:
    """The simulated arm on board `board` ("rp2" or "esp32") of validated params p."""

    def __init__(self, p, board="rp2", l2=0.0, h=0.0001, supply_V=6.0, nl_rpm=15000.0, rated_V=6.0,
                 tau_s=0.02, friction=0.06, load=0.02, reset=True):
        if reset:
            machine.sim_reset(board)
        self.hw = machine.HW
        b = p["boards"][board]
        ax = p["axis"]
        self.wiring = b
        self.t_us = 0                             # simulated time, integer us
        self.h_us = _us(h)                        # motor integration step
        self.h = self.h_us / 1e6
        # ---- servos, true to the params' calibration unless a test says otherwise
        self.servos = {}
        for j in p["joints"]:
            if j["type"] != "revolute":
                continue
            n = j["name"]
            cal = p["servo_calibration"][n]
            k = (cal["pulse_b_us"] - cal["pulse_a_us"]) / (cal["angle_b_deg"] - cal["angle_a_deg"])
            m90 = cal["pulse_a_us"] + (-90.0 - cal["angle_a_deg"]) * k
            p90 = cal["pulse_a_us"] + (90.0 - cal["angle_a_deg"]) * k
            model = p["servo_models"][j["actuator"]]
            self.servos[n] = ServoPlant(n, b["servo_pins"][n], model["speed_s_per_60deg"], m90, p90,
                                        cal["zero_offset_deg"])
        # ---- motor, gearbox, lead screw, encoder
        m = b["motor"]
        self.driver = m["driver"]
        self.motor_pins = m
        self.vs = supply_V
        self.v_rated = rated_V
        self.w_nl = nl_rpm * TWO_PI / 60.0        # rad/s at rated_V
        self.tau = tau_s
        self.acc_stall = self.w_nl / tau_s       # rad/s^2 at full voltage, standing still
        self.fric = friction * self.acc_stall    # Coulomb friction, as a deceleration
        self.load = load * self.acc_stall        # a constant load pushing toward -l2
        self.cpr = ax["counts_per_motor_rev"]
        self.mm_per_rad = ax["lead_mm_per_rev"] / ax["gear_ratio"] / TWO_PI
        self.mdir = -1.0 if ax["motor_invert"] else 1.0    # motor leads swapped: it turns the other way
        self.edir = -1 if ax["encoder_invert"] else 1
        self.omega = 0.0                          # motor shaft, rad/s
        self.frac = 0.0                           # shaft position past `counts`, in counts [0, 1]
        self.l2_at_0 = l2                         # l2 at count 0 (unknown to the firmware)
        self.hard = (-24.5, 24.5)                 # mm, the carriage's mechanical stops
        self.jammed = False
        self.volts = 0.0
        self.coast = True
        self.at_hard_stop = False
        e = b["encoder"]
        self.pa = e["a"]
        self.pb = e["b"]
        self.counts = 0                           # true count (before encoder_invert)
        self.k = self.cpr / TWO_PI                # counts per shaft rad
        self.mm_per_count = self.mm_per_rad / self.k
        self._drive_encoder()
        # ---- switches
        es = b["endstop"]
        self.endstop_pin = es["pin"]
        self.endstop_low = es["active_low"]
        self.endstop_mm = ax["endstop_mm"]
        self.home_dir = ax["home_dir"]
        self.estop_pin = b["estop"]["pin"] if "estop" in b else None
        self.estop_low = b["estop"]["active_low"] if "estop" in b else True
        self.estop = False
        self._sw = None
        self._switches()
        self._rt = None

    # ------------------------------------------------------------------ true state
    @property
    def t(self):
        """Simulated time, s."""
        return self.t_us / 1e6

    @property
    def theta(self):
        """The motor shaft, rad."""
        return (self.counts + self.frac) / self.k

    @property
    def l2(self):
        return self.l2_at_0 + (self.counts + self.frac) * self.mm_per_count

    def speed_mm_s(self):
        return self.omega * self.mm_per_rad

    def top_speed_mm_s(self):
        """No-load speed of the carriage at full drive from supply_V, mm/s."""
        return self.w_nl * self.vs / self.v_rated * self.mm_per_rad

    def endstop_closed(self):
        return (self.l2 - self.endstop_mm) * self.home_dir >= 0.0

    def jam(self, on=True):
        """Block the carriage where it is (a stall: something in the way)."""
        self.jammed = bool(on)
        if on:
            self.omega = 0.0

    def press_estop(self, on=True):
        self.estop = bool(on)
        self._switches()

    # ------------------------------------------------------------------ wiring
    def _level(self, name):
        pin = self.motor_pins[name]
        pwm = self.hw.pwm_of(pin)
        if pwm is not None:
            return pwm.fraction()
        return float(self.hw.out.get(pin, 0))

    def _read_driver(self):
        if self.driver == "in_in":
            a = self._level("in1")
            b = self._level("in2")
            self.coast = a == 0.0 and b == 0.0
            u = a - b
        else:
            f = self._level("pwm")
            d = self.hw.out.get(self.motor_pins["dir"], 0)
            self.coast = False
            u = f if d else -f
        self.volts = u * self.vs * self.mdir

    def _drive_encoder(self):
        c = self.counts * self.edir
        self.hw.drive(self.pa, _GRAY_A[c & 3])
        self.hw.drive(self.pb, _GRAY_B[c & 3])

    def _switches(self):
        closed = self.endstop_closed()
        key = (closed, self.estop)
        if key == self._sw:
            return
        self._sw = key
        self.hw.drive(self.endstop_pin, (0 if closed else 1) if self.endstop_low else (1 if closed else 0))
        if self.estop_pin is not None:
            pressed = self.estop
            self.hw.drive(self.estop_pin, (0 if pressed else 1) if self.estop_low else (1 if pressed else 0))

    # ------------------------------------------------------------------ time
    def _motor(self, h, h_us):
        # one integration step of h s (= h_us, an int): speed, hard stops, encoder edges
        w = self.omega
        if self.jammed:
            self.omega = 0.0
            return
        if self.coast:
            drive = -w / (10.0 * self.tau)
        else:
            drive = self.acc_stall * self.volts / self.v_rated - w / self.tau
        net = drive - self.load
        if w == 0.0:
            if -self.fric <= net <= self.fric:
                return                            # stiction holds it
            acc = net - self.fric if net > 0 else net + self.fric
        else:
            acc = net - self.fric if w > 0 else net + self.fric
        w2 = w + acc * h
        if w != 0.0 and (w2 > 0) != (w > 0) and -self.fric <= net <= self.fric:
            w2 = 0.0                              # friction stops it, never reverses it
        # the carriage's hard stops
        l2 = self.l2
        if (l2 <= self.hard[0] and w2 < 0) or (l2 >= self.hard[1] and w2 > 0):
            w2 = 0.0
            self.at_hard_stop = True
        else:
            self.at_hard_stop = False
        self.omega = w2
        if w2 == 0.0 and w == 0.0:
            return
        # the step in counts, relative to the whole count: small numbers, full precision
        x0 = self.frac
        span = 0.5 * (w + w2) * h * self.k
        x1 = x0 + span
        if 0.0 <= x1 < 1.0:
            self.frac = x1
            return
        n = int(math.floor(x1))                   # whole counts crossed (signed)
        c0 = self.counts
        t0 = self.t_us
        for i in range(n if n > 0 else -n):       # one edge at a time, at its own instant
            edge = i + 1 if n > 0 else -i         # the edge's position, counts past c0
            self.hw.run_to(t0 + int(h_us * (edge - x0) / span))
            self.counts = c0 + i + 1 if n > 0 else c0 - i - 1
            self._drive_encoder()
        self.frac = x1 - n                        # 1.0 when x1 is a hair below a whole count

    def advance(self, dt):
        """Run the plant (and the simulated chip) for dt seconds of simulated time (rounded
        to the us)."""
        self.advance_us(_us(dt))

    def advance_us(self, dt_us):
        """Run the plant (and the simulated chip) for dt_us (int) microseconds: servos every
        ms at most, the motor every h_us."""
        end = self.t_us + dt_us
        while self.t_us < end:
            chunk = end - self.t_us
            if chunk > 1000:
                chunk = 1000
            for n in self.servos:
                s = self.servos[n]
                s.read()
                s.step(chunk)
            self._read_driver()
            stop = self.t_us + chunk
            while self.t_us < stop:
                h = stop - self.t_us
                if h >= self.h_us:
                    h = self.h_us
                    self._motor(self.h, h)
                else:                              # the end of an advance() not a whole number of steps
                    self._motor(h / 1e6, h)
                self.t_us += h
                self.hw.run_to(self.t_us)
                self._switches()

    def realtime(self, on=True):
        """Real-time mode for a virtual board: every input the firmware reads first brings the
        plant up to the wall clock (machine.HW.poll), so the firmware needs no change."""
        self._rt = None
        self.hw.hook = self.sync if on else None

    def sync(self, max_dt=0.1):
        """Real-time mode: advance by the wall-clock time since the last sync (at most max_dt)."""
        now = _ticks_us()
        if self._rt is None:
            self._rt = now
            return 0.0
        dt = _ticks_diff(now, self._rt)
        if dt < self.h_us:
            return 0.0             # less than one plant step since the last sync: nothing to do
        self._rt = now
        top = _us(max_dt)
        if dt > top:
            dt = top
        if dt > 0:
            self.advance_us(dt)
        return dt / 1e6
