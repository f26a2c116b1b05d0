"""Property tests (CPython, hypothesis) for the servo mapping and the l2 setpoint generator."""
from __future__ import annotations

import math

import axis
import board
import calibration
import machine
import params as P
import pytest
import servo
from hypothesis import assume, given, settings
from hypothesis import strategies as st

pulses = st.floats(400.0, 2600.0, allow_nan=False)
angles = st.floats(-120.0, 120.0, allow_nan=False)


@st.composite
def calibrations(draw):
    a = draw(angles)
    b = draw(angles)
    assume(abs(a - b) > 5.0)
    pa = draw(pulses)
    pb = draw(pulses)
    assume(abs(pa - pb) > 50.0)
    lo = draw(st.floats(300.0, 2600.0))
    hi = draw(st.floats(300.0, 2700.0))
    assume(hi - lo > 50.0)
    off = draw(st.floats(-45.0, 45.0))
    return {"angle_a_deg": a, "pulse_a_us": pa, "angle_b_deg": b, "pulse_b_us": pb,
            "zero_offset_deg": off, "min_pulse_us": lo, "max_pulse_us": hi}


def _servo(cal):
    machine.sim_reset("rp2")
    return servo.Servo(board.servo_pwm(3), "q3", cal, -90.0, 90.0, 0.13)


@settings(max_examples=300, deadline=None)
@given(calibrations(), st.floats(0.0, 1.0))
def test_mapping_is_the_two_point_line_and_the_range_is_exact(cal, f):
    s = _servo(cal)
    k = (cal["pulse_b_us"] - cal["pulse_a_us"]) / (cal["angle_b_deg"] - cal["angle_a_deg"])
    # the line goes through both calibration points (joint angle = servo angle - offset)
    for ang, pulse in ((cal["angle_a_deg"], cal["pulse_a_us"]), (cal["angle_b_deg"], cal["pulse_b_us"])):
        assert math.isclose(s.pulse_us(ang - cal["zero_offset_deg"]), pulse, abs_tol=1e-6)
    assert math.isclose(s.pulse_us(1.0) - s.pulse_us(0.0), k, rel_tol=1e-9, abs_tol=1e-9)
    lo, hi = s.range()
    if lo > hi:            # calibration reaches no joint angle at all: every command refused
        for a in (-90.0, 0.0, 90.0):
            with pytest.raises(ValueError):
                s.check(a)
        return
    a = lo + f * (hi - lo)
    s.check(a)
    assert cal["min_pulse_us"] - 1e-6 <= s.pulse_us(a) <= cal["max_pulse_us"] + 1e-6
    assert math.isclose(s.angle_of(s.pulse_us(a)), a, abs_tol=1e-9)
    for out in (lo - 0.01, hi + 0.01):
        with pytest.raises(ValueError):
            s.check(out)


@settings(max_examples=200, deadline=None)
@given(calibrations())
def test_validation_agrees_with_the_servo(cal):
    # whatever params accepts, Servo accepts, and the other way round
    try:
        calibration.check_cal(cal)
        ok = True
    except P.ParamsError:
        ok = False
    try:
        _servo(cal)
        ok2 = True
    except ValueError:
        ok2 = False
    assert ok == ok2


class _Motor:
    def __init__(self):
        self.effort = 0.0

    def drive(self, u):
        assert -1.0 <= u <= 1.0
        self.effort = u

    def coast(self):
        self.effort = 0.0


class _Encoder:
    """Follows the setpoint exactly: isolates the generator from the loop."""

    def __init__(self):
        self.n = 0

    def count(self):
        return self.n


class _Switch:
    def closed(self):
        return False


@settings(max_examples=150, deadline=None)
@given(st.floats(-22.0, 22.0), st.floats(-22.0, 22.0), st.floats(5.0, 60.0), st.floats(50.0, 2000.0),
       st.sampled_from([0.0005, 0.001, 0.002]))
def test_trapezoid_respects_speed_and_acceleration_and_lands_exactly(start, target, vmax, amax, dt):
    p = P.load("shared_params.json")
    cfg = dict(p["axis"], max_speed_mm_s=vmax, max_accel_mm_s2=amax)
    enc = _Encoder()
    ax = axis.Axis(_Motor(), enc, _Switch(), cfg, -22.0, 22.0)
    ax.set_position(start)
    ax.enable()
    sign = 1.0 if target >= ax.setpoint else -1.0     # set_position quantizes to a count
    ax.move(target)
    v_prev = 0.0
    t_max = 2.0 * (abs(target - start) / vmax + vmax / amax) + 0.1
    t = 0.0
    while ax.state == axis.MOVE:
        ax.update(dt)
        enc.n = int(round(ax.setpoint * ax.cpm)) + ax.c0   # a perfect servo loop
        v = ax.sp_vel
        assert abs(v) <= vmax + 1e-9
        assert abs(v - v_prev) <= amax * dt * (1 + 1e-9) + 1e-12
        # the setpoint never passes the target
        assert (ax.setpoint - target) * sign <= 1e-9
        v_prev = v
        t += dt
        assert t <= t_max, (t, t_max)
        assert ax.state != axis.FAULT, ax.fault
    assert ax.setpoint == target and ax.sp_vel == 0.0
