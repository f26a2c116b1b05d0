# test_axis.py - l2 on the simulated board: step response, limits, stall, homing, hold (CPython + MicroPython).
import axis
import board
import plant
import ramp
import tol
from fwtest import params, raises, rng, uniform

DT = 0.001


def rig(l2=0.0, homed=True, **kw):
    """Plant + board + axis on the simulated rp2; the axis told where it is unless homed=False."""
    p = params()
    pl = plant.Plant(p, "rp2", l2=l2, **kw)
    b = board.Board(p, "rp2")
    ax = axis.from_params(b.motor, b.encoder, b.endstop, p)
    if homed:
        ax.set_position(l2)
        ax.enable()
    return pl, b, ax


def run(pl, ax, seconds, watch=None):
    n = int(seconds / DT + 0.5)
    for i in range(n):
        ax.update(DT)
        pl.advance(DT)
        if watch is not None:
            watch((i + 1) * DT)


def step(start, target):
    pl, b, ax = rig(start)
    ax.move(target)
    rec = {"over": 0.0, "settle": None}

    def watch(t):
        err = pl.l2 - target
        if (target - start) * err > 0 and abs(err) > rec["over"]:
            rec["over"] = abs(err)
        if abs(err) > 0.05:
            rec["settle"] = None
        elif rec["settle"] is None:
            rec["settle"] = t
    run(pl, ax, 1.5, watch)
    return pl, ax, rec


def test_20mm_step_settles_within_005mm_in_under_1s_with_small_overshoot():
    for start, target in ((0.0, 20.0), (0.0, -20.0), (-21.0, -1.0), (10.0, -10.0)):
        pl, ax, rec = step(start, target)
        assert rec["settle"] is not None and rec["settle"] < 1.0, (start, target, rec)
        assert rec["over"] <= 0.2, (start, target, rec)
        assert abs(pl.l2 - target) <= 0.05 and ax.state == axis.IDLE, (pl.l2, ax.state)
        # what the firmware believes is what the carriage did, to a count or two
        # (+ one rounding of each position at 25 mm: docs/float32.md, "The l2 axis")
        assert abs(ax.position - pl.l2) <= 2.0 / ax.cpm + tol.n_u(4, 25.0), (ax.position, pl.l2)
        print("step %g -> %g mm: settled (0.05 mm) at %.3f s, overshoot %.4f mm, final error %.4f mm"
              % (start, target, rec["settle"], rec["over"], pl.l2 - target))


def test_small_moves_and_speed_limit():
    for d in (0.1, 0.5, 2.0):
        pl, ax, rec = step(0.0, d)
        assert rec["settle"] is not None and rec["settle"] < 0.3 and rec["over"] <= 0.2, (d, rec)
    pl, b, ax = rig(-20.0)
    ax.move(20.0)
    top = [0.0]

    def watch(t):
        v = abs(pl.speed_mm_s())
        if v > top[0]:
            top[0] = v
        assert abs(ax.sp_vel) <= ax.vmax + tol.n_u(2, ax.vmax)
    run(pl, ax, 0.6, watch)
    assert ax.vmax * 0.9 < top[0] < ax.vmax * 1.1, top[0]


def test_soft_limits_and_homing_required():
    pl, b, ax = rig(homed=False)
    e = raises(ValueError, ax.move, 5.0)
    assert "not homed" in str(e)
    ax.set_position(0.0)
    for bad in (22.01, -22.5, 100.0):
        e = raises(ValueError, ax.move, bad)
        assert "soft limits" in str(e), e
    ax.move(22.0)
    run(pl, ax, 1.0)
    assert abs(pl.l2 - 22.0) <= 0.05


def test_position_held_while_idle():
    pl, b, ax = rig(5.0)
    ax.move(8.0)
    run(pl, ax, 0.5)
    assert ax.state == axis.IDLE
    pl.load = 0.3 * pl.acc_stall          # a push hard enough to back-drive the screw
    run(pl, ax, 0.5)
    assert abs(pl.l2 - 8.0) <= 0.05, pl.l2
    assert ax.state == axis.IDLE and b.motor.duty > 0.1 * 65535     # it is pushing back
    pl.load = 0.0
    run(pl, ax, 0.3)
    assert abs(pl.l2 - 8.0) <= 0.05, pl.l2


def test_stall_trips_a_fault_and_turns_the_motor_off():
    pl, b, ax = rig(0.0)
    ax.move(20.0)
    run(pl, ax, 0.2)
    pl.jam()
    t_jam = pl.t
    tripped = [None]

    def watch(t):
        if tripped[0] is None and ax.state == axis.FAULT:
            tripped[0] = pl.t
    run(pl, ax, 1.0, watch)
    assert ax.state == axis.FAULT and "stall" in ax.fault, (ax.state, ax.fault)
    dt = tripped[0] - t_jam
    assert ax.stall_s <= dt <= ax.stall_s + 0.05, dt
    assert pl.coast and pl.volts == 0.0           # the plant sees both bridge inputs low
    assert b.motor.duty == 0
    raises(ValueError, ax.move, 5.0)
    pl.jam(False)
    ax.clear_fault()
    assert ax.state == axis.IDLE and ax.homed
    ax.move(5.0)
    run(pl, ax, 1.0)
    assert abs(pl.l2 - 5.0) <= 0.05


def test_no_stall_while_moving_or_holding():
    pl, b, ax = rig(-20.0)
    for tgt in (20.0, -20.0, 0.0):
        ax.move(tgt)
        run(pl, ax, 1.3)
        assert ax.state == axis.IDLE, (tgt, ax.fault)


def test_homing_finds_the_end_stop_and_zeroes():
    p = params()
    for start in (7.3, -22.9, -23.4, 21.0):       # -23.4: already on the switch
        pl, b, ax = rig(start, homed=False)
        assert not ax.homed
        ax.home()
        t = 0.0
        lo = hi = pl.l2
        while ax.state == axis.HOME and t < 15.0:
            ax.update(DT)
            pl.advance(DT)
            t += DT
            lo = min(lo, pl.l2)
            hi = max(hi, pl.l2)
        assert ax.state == axis.IDLE and ax.homed, (start, ax.state, ax.fault)
        run(pl, ax, 0.3)                # parked setpoint reached: let the carriage settle
        assert ax.in_position(), (start, ax.position, ax.target)
        # re-zeroing moved the setpoint with the scale: the carriage went straight to the
        # switch and back to the park position, nowhere else
        assert lo >= p["axis"]["endstop_mm"] - 0.5 and hi <= max(start, -22.0) + 0.1, (start, lo, hi)
        # zeroed: the firmware's l2 is the true l2
        assert abs(ax.position - pl.l2) <= 0.02, (start, ax.position, pl.l2)
        park = p["axis"]["endstop_mm"] - p["axis"]["home_dir"] * p["axis"]["home_backoff_mm"]
        assert abs(pl.l2 - park) <= 0.05, (start, pl.l2)
        ax.move(10.0)
        run(pl, ax, 1.2)
        assert abs(pl.l2 - 10.0) <= 0.05, (start, pl.l2)
        print("homed from %g mm in %.2f s, error %.4f mm" % (start, t, ax.position - pl.l2))


def test_homing_without_an_end_stop_faults():
    pl, b, ax = rig(0.0, homed=False)
    pl.endstop_mm = -40.0            # a broken switch: it never closes; the hard stop is at -24.5
    ax.home()
    run(pl, ax, 10.0)
    assert ax.state == axis.FAULT and not ax.homed, (ax.state, ax.fault)
    assert pl.coast


def test_stop_decelerates_and_holds():
    pl, b, ax = rig(-20.0)
    ax.move(20.0)
    run(pl, ax, 0.3)
    ax.stop()
    v = ax.sp_vel
    run(pl, ax, 0.5)
    assert ax.state == axis.IDLE
    stop_d = v * v / (2.0 * ax.amax)
    assert ax.target == ax.setpoint and stop_d > 1.0         # the generator lands exactly
    assert abs(pl.speed_mm_s()) < 0.5


def test_holding_still_keeps_its_duty_and_wakes_on_any_change():
    pl, b, ax = rig(3.0)
    pl.load = 0.2 * pl.acc_stall           # a push the loop holds inside its band
    run(pl, ax, 0.8)
    assert ax.state == axis.IDLE and ax.in_position() and b.motor.duty != 0, b.motor.duty
    held = b.motor.duty
    b.motor.coast()                         # someone else let the motor go: the loop drives again
    run(pl, ax, 0.002)
    assert b.motor.duty == held, (b.motor.duty, held)
    pl.load = 0.3 * pl.acc_stall            # a harder push while holding still: it pushes back
    run(pl, ax, 0.5)
    assert ax.state == axis.IDLE and abs(pl.l2 - 3.0) <= 0.05 and b.motor.duty > held, (pl.l2, b.motor.duty)
    pl.load = 0.0
    ax.move(4.0)                            # a command wakes it
    run(pl, ax, 0.5)
    assert abs(pl.l2 - 4.0) <= 0.05 and ax.state == axis.IDLE
    pl.jam()                                # pushing hard against a jam still trips the stall
    ax.move(6.0)
    run(pl, ax, 0.6)
    assert ax.state == axis.FAULT and "stall" in ax.fault, (ax.state, ax.fault)


def test_integer_braking_speed_never_passes_and_is_the_float_ramps():
    # ramp.stop_speed_int, the position loop's braking speed: braking from it one step of adt
    # at a time (each step rounded toward 0) covers at most dist, and it is stop_speed's
    # speed for dist, short at most by rounding q up (the speed for dist * q_exact / q) and a unit
    r = rng(7)
    for k in range(400):
        us = int(uniform(r, 200, 20000))
        adt = int(uniform(r, 1, 5000))
        q = (adt * us + 1023) >> 10
        dist = int(uniform(r, 0, 3e7)) if k % 4 else int(uniform(r, 0, 3 * q))
        v = ramp.stop_speed_int(dist, adt, q, us, 10)
        w = v
        covered = 0
        while w > 0:
            covered += (w * us) >> 10
            w -= adt
        assert covered <= dist, (dist, adt, q, us, v)
        qe = adt * us / 1024.0
        hi = ramp.stop_speed(dist, adt / 1024.0, us) * 1024.0
        lo = ramp.stop_speed(dist * qe / q, adt / 1024.0, us) * 1024.0 - 1.0
        assert lo - tol.n_u(40, hi) <= v <= hi + tol.n_u(40, hi), (dist, adt, q, us, v, lo, hi)
    assert ramp.stop_speed_int(0, 5, 3, 100, 10) == 0
