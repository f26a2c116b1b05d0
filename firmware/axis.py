# axis.py - the prismatic joint l2: DC motor + lead screw, closed on the motor's encoder.
#
#   ax = from_params(board.motor, board.encoder, board.endstop, params)
#   ax.home()                 # seek the end stop, back off, seek slowly, zero, park
#   ax.move(15.0)             # mm; ValueError outside the soft limits (joints[1] min/max)
#   ax.update_us(2000)        # from the control loop, every 2000 us (update(dt): in s)
#   ax.position, ax.setpoint, ax.sp_vel, ax.state, ax.fault; ax.motor.duty (65535 = full)
# A trapezoidal setpoint generator (max_speed_mm_s, max_accel_mm_s2) feeds a PID position
# loop with velocity feed-forward; the integrator is clamped (i_limit) and frozen while the
# output saturates against it (anti-windup). Idle, the loop keeps holding the position.
# Stall: effort >= stall_effort while the encoder moves fewer than stall_counts for
# stall_time_ms -> fault, motor off. mm = counts / (counts_per_motor_rev * gear_ratio / lead).
#
# update() runs 500 times a second on a board without an FPU, where each float operation is a
# heap allocation (~1000 cycles on an RP2040): it works in integers (small ints allocate
# nothing), the gains and limits turned into fixed point once, at construction (axis_config.py):
#   position    encoder counts (p), and the setpoint and target in 2^-16 count (FINE)
#   speeds      the setpoint's in 2^-10 fine unit per us (VEL), the measured one in
#               counts * 2^-20 per us (MEAS); time in whole us
#   effort      the signed H-bridge duty, 65535 = full supply (motor.drive_u16)
#   x * gain    (x * G) >> s with G / 2^s the gain (axis_config.py): products stay below 2^30, a
#               small int on a 32-bit port, for errors up to ~1 mm and speeds up to vmax
#   braking     ramp.stop_speed's ramp in integers, in update() (a call costs ~4000 cycles)
# The mm and mm/s attributes are refreshed only when their integer changes; at rest an
# update allocates nothing.
from math import sqrt

from compat import const

OFF = "off"          # motor coasting, nothing held
IDLE = "idle"        # holding the setpoint
MOVE = "move"        # following a trapezoid to a target
HOME = "home"        # homing
FAULT = "fault"      # stopped by a fault; clear_fault() to go on

FINE = const(16)      # setpoint, target: counts * 2^16
VEL = const(10)       # setpoint speed: fine units * 2^-10 per us; a step is (v * us) >> VEL
MEAS = const(20)      # measured speed: counts * 2^-20 per us (= setpoint speed >> 6)
ERR = const(8)        # position error for the loop: counts * 2^-8 (= fine >> 8)
ACC = const(12)       # acceleration: speed units per us * 2^12
INT = const(12)       # integrator: duty * 2^12
IDT = const(10)       # the integrator's input: (error * us) >> IDT
DUTY = 65535.0        # duty of effort 1.0


def _steps(D):
    """The largest m with m (m + 1) / 2 <= D (integers): update()'s braking steps, far off."""
    m = (int(sqrt(8 * D + 1)) - 1) >> 1                 # to its rounding
    while (m + 1) * (m + 2) >> 1 <= D:
        m += 1
    while m * (m + 1) >> 1 > D:
        m -= 1
    return m


class _ByEffort:
    """drive_u16() and duty for a motor that has only drive(effort) and coast()."""

    def __init__(self, motor):
        self.m = motor
        self.duty = 0

    def drive_u16(self, d):
        self.duty = d
        self.m.drive(d / DUTY)

    def coast(self):
        self.duty = 0
        self.m.coast()


class Axis:
    """Closed-loop l2. motor: drive_u16(duty -65535..65535) (or drive(effort -1..1)) and
    coast(); encoder: count(); endstop: closed()."""

    def __init__(self, motor, encoder, endstop, cfg, lo, hi):
        if not hasattr(motor, "drive_u16"):
            motor = _ByEffort(motor)
        self.motor = motor
        self.encoder = encoder
        self.endstop = endstop
        self._count = encoder.count           # bound once: no lookup per update
        self.lo = float(lo)
        self.hi = float(hi)
        import axis_config        # the settings in fixed point: boot-only code (docs/board.md)
        axis_config.configure(self, cfg)
        self.c0 = encoder.count()      # count at 0 mm (a guess until homed)
        self.homed = False
        self.state = OFF
        self.fault = None
        self.position = 0.0            # mm, measured
        self.setpoint = 0.0            # mm, where the generator is now
        self.sp_vel = 0.0              # mm/s of the setpoint
        self.target = 0.0              # mm, where the generator is going
        self._c = self.c0              # last count
        self._p = 0                    # counts from 0 mm
        self._sp = 0                   # setpoint, fine units
        self._tg = 0                   # target, fine units
        self._v = 0                    # setpoint speed
        self._vel = 0                  # measured speed (filtered)
        self._i = 0                    # integrator, duty * 2^INT
        self._jog = 0                  # velocity mode speed (homing), 0 = position mode
        self._stall_t = 0              # us pushing hard without moving
        self._still = None             # the duty held while nothing changes (update())
        self._stall_c = 0
        self._seek_step = None         # homing.seek_step (its state: _phase, _ht, _hstart)
        self._m = 0                    # the braking steps' count the last update found
        self._read()
        self.motor.coast()

    # ------------------------------------------------------------------ commands
    def check(self, mm):
        if not self.lo <= mm <= self.hi:
            raise ValueError("l2: %.6g mm is outside the soft limits [%.6g, %.6g] mm" % (mm, self.lo, self.hi))

    def move(self, mm):
        """Go to mm along a trapezoid. Needs homing (or set_position) and no fault."""
        if self.state == FAULT:
            raise ValueError("l2: fault (%s); clear_fault() first" % self.fault)
        if self.state == HOME:
            raise ValueError("l2: homing")
        if not self.homed:
            raise ValueError("l2: not homed")
        if not self.lo <= mm <= self.hi:
            self.check(mm)
        if self.state == OFF:
            self._hold_here()
        self._aim(mm)
        self._jog = 0
        self.state = MOVE

    def stop(self):
        """Decelerate at max_accel to a stop and hold there (a feed hold)."""
        if self.state in (MOVE, HOME):
            v = self.sp_vel
            d = v * v / (2.0 * self.amax)
            t = self.setpoint + (d if v > 0 else -d)
            if self.homed:
                t = min(self.hi, max(self.lo, t))
            self._aim(t)
            self._jog = 0
            self.state = MOVE

    def home(self):
        """Start homing (homing.seek: the end stop's seek); update() carries it out. state
        goes HOME -> IDLE (or FAULT)."""
        import homing          # on first use: loaded only by a session that homes
        self._seek_step = homing.seek_step
        homing.seek(self)

    def set_position(self, mm):
        """Declare the present position to be mm (no end stop involved) and count as homed."""
        self._rezero(int(round(mm * self.cpm)))
        self.homed = True
        if self.state != OFF and self.state != FAULT:
            self._hold_here()
            self.state = IDLE

    def enable(self):
        """From OFF: hold the present position."""
        if self.state == OFF:
            self._hold_here()
            self.state = IDLE

    def off(self):
        """Motor off (coasting). The lead screw keeps the carriage; nothing holds it actively."""
        self._coast()
        if self.state != FAULT:
            self.state = OFF

    def clear_fault(self):
        """Leave FAULT: hold the position where it is now (homing survives a stall)."""
        if self.state == FAULT:
            self.fault = None
            self._hold_here()
            self.state = IDLE

    def busy(self):
        return self.state == MOVE or self.state == HOME

    # ------------------------------------------------------------------ internals
    def _read(self):
        c = self._count()
        self._c = c
        self._p = c - self.c0
        self.position = self._p / self.cpm

    def _rezero(self, at):
        """Make the present count read `at` counts (the setpoint moves with the scale)."""
        self._read()
        c0 = self._c - at
        self._sp -= (c0 - self.c0) << FINE
        self.c0 = c0
        self._read()
        self.setpoint = self._sp / self._fpm
        self._still = None

    def _aim(self, mm):
        self.target = float(mm)
        self._tg = round(mm * self._fpm)
        self._still = None

    def _hold_here(self):
        self._sp = self._p << FINE
        self._tg = self._sp
        self.setpoint = self.position
        self.target = self.position
        self._v = 0
        self.sp_vel = 0.0
        self._i = 0
        self._jog = 0
        self._stall_t = 0
        self._stall_c = self._c
        self._still = None

    def _coast(self):
        self.motor.coast()
        self._still = None

    def _trip(self, why):
        self._coast()
        self.fault = why
        self.state = FAULT
        self._v = 0
        self.sp_vel = 0.0
        self._jog = 0

    def update(self, dt):
        """One control period of dt seconds (update_us)."""
        self.update_us(round(dt * 1000000.0) or 1)

    def update_us(self, us):
        """One control period of us whole microseconds (> 0): read, generate, control, check,
        drive. main.run passes its integer tick difference: no float on the way."""
        c = self._count()
        p = c - self.c0
        held = self._still
        if held is not None and p == self._p and self.motor.duty == held:
            return                  # holding still: the same inputs would give the same duty
        dp = p - self._p
        if dp:
            self._c = c
            self._p = p
            self.position = p / self.cpm
        vel = self._vel
        x = ((dp << MEAS) // us - vel) * 3             # filtered: 0.3 of the news, rounded
        vel += (x + 9) // 10 if x > 0 else x // 10      # away from 0 so that it gets there
        self._vel = vel
        st = self.state
        if st != IDLE and st != MOVE:
            if st != HOME:          # off or fault
                self._still = None
                return
            self._seek_step(self, us)
            if self.state == FAULT:
                return
            p = self._p             # (it may have re-zeroed)
        sp = self._sp
        v = self._v
        if st != IDLE:              # (idle: the setpoint stands on the target)
            # -- the setpoint: trapezoid to the target, or the constant jog speed (inline:
            # a method call costs about as much as this whole step on an RP2040)
            sp0 = sp
            v0 = v
            jog = self._jog
            tg = self._tg
            adt = (self._acc * us) >> ACC or 1         # speed change allowed this step
            want = jog
            if not jog:
                d = tg - sp
                if not d and not v:
                    want = None
                else:
                    ad = d if d > 0 else -d
                    q = (adt * us + (1 << VEL) - 1) >> VEL    # what a step at adt covers
                    if ad <= q and -adt <= v <= adt:
                        sp = tg                         # lands
                        v = 0
                        want = None
                    else:
                        # the fastest speed from which steps slowing by adt cover at most
                        # ad: ramp.stop_speed's ramp in integers, q rounded up and the speed
                        # down, the steps toward 0 (below), so it never passes the target.
                        # The speeds (m + f) adt, ..., f adt cover T q + (m + 1) f adt us,
                        # T = m (m + 1) / 2; m the largest with T q <= ad
                        vm = self._vm
                        D = ad // q
                        m = vm // adt + 1               # braking from vm takes < m steps
                        if D >= m * (m + 1) >> 1:
                            vs = vm
                        else:
                            # from the last update's m (it moves a step or so per update)
                            m = self._m
                            t = m * (m + 1) >> 1                # T, kept as m moves
                            k = 4
                            while t > D and k:
                                t -= m
                                m -= 1
                                k -= 1
                            while t + m + 1 <= D and k:
                                m += 1
                                t += m
                                k -= 1
                            if not k:                           # far off: the square root
                                m = _steps(D)
                                t = m * (m + 1) >> 1
                            self._m = m
                            vs = m * adt + ((ad - q * t) << VEL) // ((m + 1) * us)
                            if vs > vm:
                                vs = vm
                        want = vs if d > 0 else -vs
            if want is not None:
                dv = want - v
                if dv > adt:
                    dv = adt
                elif dv < -adt:
                    dv = -adt
                v += dv
                if v >= 0:                              # steps rounded toward 0: never past
                    sp += (v * us) >> VEL
                else:
                    sp -= (-v * us) >> VEL
                if not jog and -adt <= v <= adt and (sp >= tg if v > 0 else sp <= tg):
                    sp = tg                             # the last step: land, never pass
            if sp != sp0:
                self._sp = sp
                self.setpoint = self.target if sp == tg else sp / self._fpm
            if v != v0:
                self._v = v
                self.sp_vel = v / self._vpm
            if sp == tg and not v and self.state == MOVE:
                self.setpoint = self.target             # (a move shorter than a fine unit)
                self.state = IDLE
        # ---- the loop
        if (p < self._plo or p > self._phi) and self.homed and st != HOME:
            self._trip("l2 at %.3g mm, beyond the soft limits" % self.position)
            return
        e = (sp - (p << FINE)) >> (FINE - ERR)
        ae = e if e > 0 else -e
        u = ((e * self._kp) >> self._kp_s) + (self._i >> INT) - ((vel * self._kd) >> self._kd_s)
        if v:
            u += ((v >> (FINE + VEL - MEAS)) * self._kw) >> self._kw_s    # kff + kd
        band = self._band
        u0 = self._u0
        if u0 and (v or ae > band):
            if (v if v else e) > 0:
                u += u0
            else:
                u -= u0
        um = self._um
        sat = True
        if u > um:
            u = um
        elif u < -um:
            u = -um
        else:
            sat = False
        # integrate unless it would push further into saturation; hold still inside the band
        frozen = ae <= band and self.state == IDLE
        if not frozen and (not sat or (u > 0) != (e > 0)):
            i = self._i + ((((e * us) >> IDT) * self._ki) >> self._ki_s)
            lim = self._ilim
            if i > lim:
                i = lim
            elif i < -lim:
                i = -lim
            self._i = i
        # stall: pushing hard with the encoder standing still
        dc = c - self._stall_c
        n = self._stall_n
        weak = (u if u > 0 else -u) < self._stall_u
        if weak or dc >= n or dc <= -n:
            self._stall_t = 0
            self._stall_c = c
        else:
            self._stall_t += us
            if self._stall_t >= self._stall_us:
                self._trip("stall: effort %.2g for %d ms and the encoder did not move"
                           % (u / DUTY, self._stall_us // 1000))
                return
        m = self.motor
        if u != m.duty:             # (an unchanged duty is on the wire already)
            m.drive_u16(u)
        # nothing moved, nothing integrates, nothing counts: the next update would do the same
        self._still = u if frozen and weak and not dp and not vel else None


def from_params(motor, encoder, endstop, p):
    """An Axis for joint 2 (l2) from validated params."""
    j = p["joints"][1]
    return Axis(motor, encoder, endstop, p["axis"], j["min"], j["max"])
