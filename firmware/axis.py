# axis.py - the prismatic joint l2: DC motor + lead screw, closed on the motor's encoder.
#
#   ax = from_params(board.motor, board.encoder, board.endstop, params)
#   ax.home()                 # seek the end stop, back off, seek slowly, zero, park
#   ax.move(15.0)             # mm; ValueError outside the soft limits (joints[1] min/max)
#   ax.update(0.001)          # from the control loop, every dt seconds
#   ax.position, ax.state, ax.fault
# A trapezoidal setpoint generator (max_speed_mm_s, max_accel_mm_s2) feeds a PID position
# loop with velocity feed-forward; the integrator is clamped (i_limit) and frozen while the
# output saturates against it (anti-windup). Idle, the loop keeps holding the position.
# Stall: effort >= stall_effort while the encoder moves fewer than stall_counts for
# stall_time_ms -> fault, motor off. mm = counts / (counts_per_motor_rev * gear_ratio / lead).
# update() works on floats and ints it already holds: no lists, dicts or strings per call.
from ramp import stop_speed

from compat import const

OFF = "off"          # motor coasting, nothing held
IDLE = "idle"        # holding the setpoint
MOVE = "move"        # following a trapezoid to a target
HOME = "home"        # homing
FAULT = "fault"      # stopped by a fault; clear_fault() to go on

# homing phases
_H_CLEAR = const(0)    # the switch is already closed: get off it
_H_SEEK = const(1)     # fast toward the switch
_H_BACK = const(2)     # back off after the fast hit
_H_SLOW = const(3)     # slow toward the switch: this edge is the reference
_H_PARK = const(4)     # to the park position


class Axis:
    """Closed-loop l2. motor: drive(effort -1..1)/coast(); encoder: count(); endstop: closed()."""

    def __init__(self, motor, encoder, endstop, cfg, lo, hi):
        self.motor = motor
        self.encoder = encoder
        self.endstop = endstop
        self.lo = float(lo)
        self.hi = float(hi)
        self.cpm = cfg["counts_per_motor_rev"] * cfg["gear_ratio"] / cfg["lead_mm_per_rev"]
        self.vmax = float(cfg["max_speed_mm_s"])
        self.amax = float(cfg["max_accel_mm_s2"])
        self.kp = float(cfg["kp"])
        self.ki = float(cfg["ki"])
        self.kd = float(cfg["kd"])
        self.kff = float(cfg["kff"])
        self.umax = float(cfg["max_effort"])
        self.ilim = float(cfg["i_limit"])
        self.u0 = float(cfg["deadband_effort"])
        self.band = float(cfg["in_position_mm"])
        self.stall_s = cfg["stall_time_ms"] / 1000.0
        self.stall_u = float(cfg["stall_effort"])
        self.stall_n = int(cfg["stall_counts"])
        self.hdir = 1.0 if cfg["home_dir"] > 0 else -1.0
        self.hfast = float(cfg["home_speed_mm_s"])
        self.hslow = float(cfg["home_slow_mm_s"])
        self.hback = float(cfg["home_backoff_mm"])
        self.hpos = float(cfg["endstop_mm"])
        self.htime = float(cfg["home_timeout_s"])
        self._htime_us = int(self.htime * 1000000.0 + 0.5)
        self.htravel = float(cfg["home_travel_mm"])
        # beyond these the carriage is where no command sent it: an overrun fault
        self._lo_x = min(self.lo, self.hpos) - 1.0
        self._hi_x = max(self.hi, self.hpos) + 1.0
        self.c0 = encoder.count()      # count at 0 mm (a guess until homed)
        self.homed = False
        self.state = OFF
        self.fault = None
        self.position = 0.0            # mm, measured
        self.velocity = 0.0            # mm/s, measured (filtered)
        self.setpoint = 0.0            # mm, where the generator is now
        self.sp_vel = 0.0              # mm/s of the setpoint
        self.target = 0.0              # mm, where the generator is going
        self.effort = 0.0
        self.integ = 0.0               # integrator, in effort units
        self._jog = 0.0                # velocity mode speed (homing), 0 = position mode
        # s pushing hard without moving: a float sum, but reset whenever the encoder moves and
        # never past stall_s (0.25 s), where its step is thousands of ulps (docs/float32.md)
        self._stall_t = 0.0
        self._stall_c = 0
        self._count = self.c0
        self._phase = 0
        self._ht = 0              # us since homing started
        self._hstart = 0.0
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
        self.check(mm)
        if self.state == OFF:
            self._hold_here()
        self.target = float(mm)
        self._jog = 0.0
        self.state = MOVE

    def stop(self):
        """Decelerate at max_accel to a stop and hold there (a feed hold)."""
        if self.state in (MOVE, HOME):
            v = self.sp_vel
            d = v * v / (2.0 * self.amax)
            self.target = self.setpoint + (d if v > 0 else -d)
            if self.homed:
                self.target = min(self.hi, max(self.lo, self.target))
            self._jog = 0.0
            self.state = MOVE

    def home(self):
        """Start homing; update() carries it out. state goes HOME -> IDLE (or FAULT)."""
        if self.state == FAULT:
            raise ValueError("l2: fault (%s); clear_fault() first" % self.fault)
        self._hold_here()
        self.homed = False
        self._ht = 0
        self._hstart = self.position
        self.state = HOME
        if self.endstop.closed():
            self._phase = _H_CLEAR
            self._jog = -self.hdir * self.hslow
        else:
            self._phase = _H_SEEK
            self._jog = self.hdir * self.hfast

    def set_position(self, mm):
        """Declare the present position to be mm (no end stop involved) and count as homed."""
        self.c0 = self._count - int(round(mm * self.cpm))
        self._read()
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
        self.motor.coast()
        self.effort = 0.0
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

    def in_position(self):
        return self.state == IDLE and abs(self.position - self.target) <= self.band

    # ------------------------------------------------------------------ internals
    def _read(self):
        c = self.encoder.count()
        self._count = c
        self.position = (c - self.c0) / self.cpm
        return c

    def _hold_here(self):
        self.setpoint = self.position
        self.target = self.position
        self.sp_vel = 0.0
        self.integ = 0.0
        self._jog = 0.0
        self._stall_t = 0.0
        self._stall_c = self._count

    def _trip(self, why):
        self.motor.coast()
        self.effort = 0.0
        self.fault = why
        self.state = FAULT
        self.sp_vel = 0.0
        self._jog = 0.0

    def _generate(self, dt):
        """Advance the setpoint one step: trapezoid to target, or constant jog speed."""
        a = self.amax
        v = self.sp_vel
        adt = a * dt
        if self._jog != 0.0:
            want = self._jog
        else:
            d = self.target - self.setpoint
            if d == 0.0 and v == 0.0:
                return
            ad = d if d > 0 else -d
            vs = stop_speed(ad, adt, dt)    # the fastest speed that still lands on target
            if vs > self.vmax:
                vs = self.vmax
            want = vs if d > 0 else -vs
            if ad <= adt * dt and (v if v > 0 else -v) <= adt:
                self.setpoint = self.target
                self.sp_vel = 0.0
                return
        dv = want - v
        if dv > adt:
            dv = adt
        elif dv < -adt:
            dv = -adt
        v += dv
        self.sp_vel = v
        sp = self.setpoint + v * dt
        if self._jog == 0.0 and -adt <= v <= adt and (sp - self.target) * (1.0 if v > 0 else -1.0) >= 0.0:
            sp = self.target          # round-off on the last step: land, never pass
        self.setpoint = sp

    def _home_step(self, dt):
        self._ht += int(dt * 1000000.0 + 0.5)
        if self._ht > self._htime_us:
            self._trip("homing timed out after %g s" % self.htime)
            return
        closed = self.endstop.closed()
        ph = self._phase
        if ph == _H_CLEAR:
            if not closed and abs(self.position - self._hstart) >= self.hback:
                self._phase = _H_SLOW
                self._jog = self.hdir * self.hslow
        elif ph == _H_SEEK:
            if closed:
                self._phase = _H_BACK
                self._jog = 0.0
                self.target = self.position - self.hdir * self.hback
                self._hstart = self.position
            elif abs(self.position - self._hstart) > self.htravel:
                self._trip("homing: no end stop within %g mm" % self.htravel)
        elif ph == _H_BACK:
            if self.sp_vel == 0.0 and self.setpoint == self.target and not closed:
                self._phase = _H_SLOW
                self._jog = self.hdir * self.hslow
        elif ph == _H_SLOW:
            if closed:
                # this count is the end stop: re-zero so that it reads endstop_mm
                self.c0 = self._count - int(round(self.hpos * self.cpm))
                shift = self.position
                self._read()
                shift = self.position - shift
                self.setpoint += shift
                self.homed = True
                self._jog = 0.0
                park = self.hpos - self.hdir * self.hback
                self.target = min(self.hi, max(self.lo, park))
                self._phase = _H_PARK
            elif abs(self.position - self._hstart) > self.htravel:
                self._trip("homing: no end stop within %g mm" % self.htravel)
        elif ph == _H_PARK:
            if self.sp_vel == 0.0 and self.setpoint == self.target:
                self.state = MOVE       # settles in update() like any move

    def update(self, dt):
        """One control period of dt seconds: read, generate, control, check, drive."""
        last = self.position
        c = self._read()
        v = (self.position - last) / dt
        self.velocity += 0.3 * (v - self.velocity)
        st = self.state
        if st == OFF or st == FAULT:
            return
        if st == HOME:
            self._home_step(dt)
            if self.state == FAULT:
                return
        self._generate(dt)
        if self.state == MOVE and self.setpoint == self.target and self.sp_vel == 0.0:
            self.state = IDLE
        e = self.setpoint - self.position
        if self.homed and st != HOME and (self.position < self._lo_x or self.position > self._hi_x):
            self._trip("l2 at %.3g mm, beyond the soft limits" % self.position)
            return
        u = self.kff * self.sp_vel + self.kp * e + self.integ + self.kd * (self.sp_vel - self.velocity)
        moving = self.sp_vel != 0.0
        if self.u0 > 0.0 and (moving or (e if e > 0 else -e) > self.band):
            ref = self.sp_vel if moving else e
            u += self.u0 if ref > 0 else -self.u0
        umax = self.umax
        sat = u > umax or u < -umax
        if u > umax:
            u = umax
        elif u < -umax:
            u = -umax
        # integrate unless it would push further into saturation; hold still inside the band
        if not (self.state == IDLE and (e if e > 0 else -e) <= self.band):
            if not sat or (u > 0) != (e > 0):
                self.integ += self.ki * e * dt
                if self.integ > self.ilim:
                    self.integ = self.ilim
                elif self.integ < -self.ilim:
                    self.integ = -self.ilim
        self.effort = u
        # stall: pushing hard with the encoder standing still
        au = u if u > 0 else -u
        dc = c - self._stall_c
        if dc >= self.stall_n or dc <= -self.stall_n or au < self.stall_u:
            self._stall_t = 0.0
            self._stall_c = c
        else:
            self._stall_t += dt
            if self._stall_t >= self.stall_s:
                self._trip("stall: effort %.2g for %d ms and the encoder did not move"
                           % (u, int(self.stall_s * 1000)))
                return
        self.motor.drive(u)


def from_params(motor, encoder, endstop, p):
    """An Axis for joint 2 (l2) from validated params."""
    j = p["joints"][1]
    return Axis(motor, encoder, endstop, p["axis"], j["min"], j["max"])
