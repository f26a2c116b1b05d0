# test_axis.py - l2 on the simulated board: step response, limits, stall, homing, hold (CPython + MicroPython).
import axis
import board
import plant
import ramp
import tol
from fwtest import params, raises, rng, uniform

DT = 0.001


def in_position(ax):
    """Idle and within in_position_mm of the target."""
    return ax.state == axis.IDLE and abs(ax.position - ax.target) <= ax.band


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
        assert in_position(ax), (start, ax.position, ax.target)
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
    assert in_position(ax) and b.motor.duty != 0, b.motor.duty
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


class _Follow:
    """An encoder where the setpoint is (a perfect loop): the generator alone."""
    n = 0

    def count(self):
        return self.n


class _Motor:
    duty = 0

    def drive_u16(self, d):
        self.duty = d

    def coast(self):
        self.duty = 0


class _Open:
    def closed(self):
        return False


def _float_trapezoid_steps(start, target, vmax, amax, dt):
    """Steps the trapezoid takes to land in floats (the generator before it was made integer,
    on ramp.stop_speed): the reference for how fast the integer one lands."""
    sp, v, adt, n = start, 0.0, amax * dt, 0
    while True:
        d = target - sp
        if d == 0.0 and v == 0.0:
            return n
        ad = abs(d)
        if ad <= adt * dt and abs(v) <= adt:
            return n + 1
        vs = min(vmax, ramp.stop_speed(ad, adt, dt))
        dv = max(-adt, min(adt, (vs if d > 0 else -vs) - v))
        v += dv
        sp += v * dt
        n += 1
        if -adt <= v <= adt and (sp - target) * (1.0 if v > 0 else -1.0) >= 0.0:
            return n


def test_the_trapezoid_lands_exactly_without_passing_and_as_fast_as_in_floats():
    # the setpoint alone (the encoder follows it): within vmax and amax dt a step, never past
    # the target, on it exactly at rest, and at most a few steps later than the float ramp
    r = rng(3)
    p = params()
    for k in range(80):
        vmax = uniform(r, 5.0, 60.0)
        amax = uniform(r, 50.0, 2000.0)
        dt = (0.0005, 0.001, 0.002, 0.0037)[k % 4]
        start = uniform(r, -22.0, 22.0)
        target = uniform(r, -22.0, 22.0) if k % 5 else max(-22.0, min(22.0, start + uniform(r, -0.05, 0.05)))
        cfg = dict(p["axis"])
        cfg["max_speed_mm_s"] = vmax
        cfg["max_accel_mm_s2"] = amax
        enc = _Follow()
        ax = axis.Axis(_Motor(), enc, _Open(), cfg, -22.0, 22.0)
        ax.set_position(start)
        ax.enable()
        sign = 1.0 if target >= ax.setpoint else -1.0
        start = ax.setpoint                            # (a whole count)
        ax.move(target)
        ref = _float_trapezoid_steps(start, target, vmax, amax, dt)
        n = 0
        v0 = 0.0
        while ax.state == axis.MOVE:
            ax.update(dt)
            enc.n = int(round(ax.setpoint * ax.cpm)) + ax.c0
            v = ax.sp_vel
            assert abs(v) <= vmax + tol.n_u(2, vmax), (k, v, vmax)
            assert abs(v - v0) <= amax * dt + tol.n_u(4, vmax), (k, v - v0, amax * dt)
            assert (ax.setpoint - target) * sign <= tol.n_u(2, 22.0), (k, ax.setpoint, target)
            v0 = v
            n += 1
            assert n <= ref + 3, (k, n, ref)
        assert ax.state == axis.IDLE and ax.setpoint == target and ax.sp_vel == 0.0, (k, ax.state)
