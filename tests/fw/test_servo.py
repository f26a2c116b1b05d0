# test_servo.py - servo mapping, limits, rate limiting, release and calibration files (CPython + MicroPython).
import os
import sys

import board
import calibration
import machine
import persist
import plant
import servo
import tol
from fwtest import close, params, raises, rng, uniform

# the mapping's rounding (tol.py, docs/float32.md "Servo mapping"): pulses up to 2500 us at
# 2000 / 180 us per deg
US = tol.servo_us(2500.0)
ANGLE = tol.servo_deg(2500.0, 2000.0 / 180.0)


def cal(a=-90.0, pa=500.0, b=90.0, pb=2500.0, off=0.0, lo=500.0, hi=2500.0):
    return {"angle_a_deg": a, "pulse_a_us": pa, "angle_b_deg": b, "pulse_b_us": pb,
            "zero_offset_deg": off, "min_pulse_us": lo, "max_pulse_us": hi}


def make(c=None, speed=0.13, name="q3"):
    machine.sim_reset("rp2")
    return servo.Servo(board.servo_pwm(3), name, c or cal(), -90.0, 90.0, speed)


def test_two_point_fit_and_round_trip():
    s = make()
    close(s.pulse_us(-90.0), 500.0, US, "-90")
    close(s.pulse_us(0.0), 1500.0, US, "0")
    close(s.pulse_us(45.0), 2000.0, US, "45")
    close(s.pulse_us(90.0), 2500.0, US, "90")
    r = rng(4)
    for _ in range(200):
        a = uniform(r, -90.0, 90.0)
        close(s.angle_of(s.pulse_us(a)), a, ANGLE, "round trip")
    # points that are not the ends: -45 deg -> 1000 us, +60 deg -> 2200 us
    s.set_calibration(cal(-45.0, 1000.0, 60.0, 2200.0, 0.0, 600.0, 2400.0))
    k = 1200.0 / 105.0
    close(s.pulse_us(0.0), 1000.0 + 45.0 * k, US, "0 on the -45/+60 line")
    close(s.pulse_us(60.0), 2200.0, US, "+60")
    close(s.range(), ((600.0 - 1000.0) / k - 45.0, (2400.0 - 1000.0) / k - 45.0), ANGLE, "reachable")


def test_a_servo_keeps_its_attribute_table_small():
    """Five servos live on a board's heap: a Servo's attributes, enabled and moved, fit a
    table of 37 slots (38 would take 47: 80 bytes a servo)."""
    s = make()
    s.enable(0.0)
    s.move(30.0)
    for _ in range(5):
        s.update(0.02)
    s.set_calibration(cal(off=2.0))
    assert len(s.__dict__) <= 37, sorted(s.__dict__)


def test_reversed_direction():
    s = make(cal(-90.0, 2400.0, 90.0, 600.0, 0.0, 600.0, 2400.0))
    close(s.pulse_us(-90.0), 2400.0, US, "-90")
    close(s.pulse_us(90.0), 600.0, US, "+90")
    close(s.pulse_us(30.0), 1500.0 - 30.0 * 10.0, US, "+30")
    close(s.range(), (-90.0, 90.0), ANGLE, "range")
    s.enable(30.0)
    assert machine.HW.pwm_of(3).duty_ns() == 1200000


def test_zero_offset_shifts_joint_against_servo():
    # the horn sits 10 deg off: joint 0 is servo +10, so joint +80 is already the servo's +90
    s = make(cal(off=10.0))
    close(s.pulse_us(0.0), 1500.0 + 10.0 * 2000.0 / 180.0, US, "0")
    close(s.pulse_us(80.0), 2500.0, US, "80")
    close(s.range(), (-90.0, 80.0), ANGLE, "range")
    s.enable(0.0)
    s.move(80.0)
    e = raises(ValueError, s.move, 85.0)
    assert "calibrated pulse range" in str(e) and "q3" in str(e), e
    s.move(-90.0)


def test_out_of_range_raises_never_clamps():
    s = make(cal(hi=2300.0))
    s.enable(0.0)
    e = raises(ValueError, s.move, 90.5)
    assert "joint limits" in str(e), e
    raises(ValueError, s.move, -91.0)
    e = raises(ValueError, s.move, 75.0)       # 2333 us > 2300 us
    assert "2300" in str(e), e
    s.move(70.0)
    assert s.target == 70.0
    raises(ValueError, s.raw_pulse, 3000.0)
    raises(ValueError, s.enable, 100.0)
    # the target of a refused move is not taken
    raises(ValueError, s.move, 120.0)
    assert s.target == 70.0


def test_bad_calibration_is_refused_and_the_old_one_kept():
    s = make()
    for bad in (cal(pb=500.0), cal(b=-90.0), cal(lo=2500.0, hi=500.0), cal(pa=100.0),
                cal(off=120.0)):
        raises(ValueError, s.set_calibration, bad)
        close(s.pulse_us(0.0), 1500.0, US, "old calibration kept")
    c = cal()
    del c["zero_offset_deg"]
    e = raises(ValueError, s.set_calibration, c)
    assert "zero_offset_deg" in str(e), e


def test_calibration_change_at_run_time_is_used_at_once():
    s = make()
    s.enable(10.0)
    s.update(0.02)
    assert machine.HW.pwm_of(3).duty_ns() == 1611111
    s.set_calibration(cal(pa=600.0, pb=2400.0, lo=600.0, hi=2400.0))
    s.update(0.02)
    assert machine.HW.pwm_of(3).duty_ns() == 1600000
    # a calibration that cannot reach the present target is refused while enabled
    s.move(85.0)
    raises(ValueError, s.set_calibration, cal(off=20.0))


def test_rate_limit_is_the_rated_speed():
    s = make(speed=0.13)                # MG92B: 60 deg in 0.13 s
    rate = 60.0 / 0.13
    s.enable(0.0)
    for _ in range(400):                # the first enable: wait out the unknown jump
        s.update(0.001)
    assert s.known and not s.moving()
    s.move(90.0)
    for _ in range(100):
        s.update(0.001)
    # a slew is its start plus n steps of rate dt (docs/float32.md, "Servo mapping"):
    # a few roundings at 90 deg, not one per step
    close(s.angle, rate * 0.1, tol.n_u(8, 90.0), "after 0.1 s")
    assert s.moving()
    for _ in range(200):
        s.update(0.001)
    assert s.angle == 90.0 and not s.moving()
    assert machine.HW.pwm_of(3).duty_ns() == 2500000
    s995 = servo.Servo(board.servo_pwm(2), "q1", cal(), -90.0, 90.0, 0.2)   # MG995
    s995.enable(-90.0)
    s995.move(90.0)
    for _ in range(300):
        s995.update(0.001)
    close(s995.angle, -90.0 + 300.0 * 0.3, tol.n_u(8, 90.0), "MG995 at 300 deg/s")


def test_release_and_enable():
    s = make()
    raises(ValueError, s.move, 10.0)   # starts released
    s.enable(0.0)
    assert not s.known and s.settle_us == int(180.0 * 1e6 / s.rate + 0.999)   # where was it? assume the worst
    for _ in range(400):
        s.update(0.001)
    assert s.known
    s.release()
    assert machine.HW.pwm_of(3).duty_ns() == 0
    assert not s.enabled and not s.known
    raises(ValueError, s.move, 10.0)
    s.update(0.01)
    assert machine.HW.pwm_of(3).duty_ns() == 0
    s.enable(20.0)
    assert machine.HW.pwm_of(3).duty_ns() == 1722222


def test_estimate_matches_the_servo_in_the_plant():
    p = params()
    pl = plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    s = servo.from_params(b.servo_pwm["q4"], p, "q4")
    truth = pl.servos["q4"]
    s.enable(0.0)
    for _ in range(400):
        s.update(0.001)
        pl.advance(0.001)
    assert s.known
    band = truth.deadband_us * 180.0 / 2000.0
    worst = 0.0
    for tgt in (90.0, -90.0, 33.0, -12.5):
        s.move(tgt)
        for _ in range(450):
            s.update(0.001)
            pl.advance(0.001)
            d = abs(s.angle - truth.angle)
            worst = d if d > worst else worst
        assert abs(truth.angle - tgt) <= band + tol.n_u(8, 90.0), (tgt, truth.angle)
    # the servo lags the slewed command by at most its deadband and one control period
    assert worst <= band + s.rate * 0.001 + tol.n_u(16, 90.0), worst
    assert not truth.strained


def _ramp_worst(s, pl, truth, moves):
    """Worst |estimate - true horn| (deg) over slow moves (target deg, seconds) of s in the plant."""
    worst = 0.0
    for tgt, secs in moves:
        a0 = s.angle
        n = int(secs * 1000)
        for i in range(n):
            s.move(a0 + (tgt - a0) * (i + 1) / n)
            s.update(0.001)
            pl.advance(0.001)
            d = abs(s.angle - truth.angle)
            worst = d if d > worst else worst
        for _ in range(100):            # standing still at the end of each move
            s.update(0.001)
            pl.advance(0.001)
            d = abs(s.angle - truth.angle)
            worst = d if d > worst else worst
    return worst


def test_dead_band_lead_cancels_the_servo_error():
    # on a slow ramp (2 deg/s, as when drawing) a plain command leaves the horn at the edge of
    # its dead band, b/2 behind, and where it stops depends on the side it came from; with
    # the lead the band's edge is the estimate: the horn is off by no more than the b/16 a
    # ramp may come back before the lead turns round
    moves = ((4.0, 2.0), (1.0, 1.5), (1.3, 0.5), (-3.0, 2.0), (-2.9, 0.2), (2.0, 2.5))
    p = params()
    assert p["servo_models"]["MG92B"]["deadband_us"] == 4.0
    out = {}
    for lead in (False, True):
        pl = plant.Plant(p, "rp2")
        b = board.Board(p, "rp2")
        truth = pl.servos["q4"]
        if lead:
            s = servo.from_params(b.servo_pwm["q4"], p, "q4")
        else:
            s = servo.Servo(b.servo_pwm["q4"], "q4", p["servo_calibration"]["q4"], -90.0, 90.0, 0.13)
        s.enable(0.0)
        for _ in range(400):
            s.update(0.001)
            pl.advance(0.001)
        out[lead] = _ramp_worst(s, pl, truth, moves)
    band = 4.0 * 180.0 / 2000.0       # deg (0.36)
    assert out[False] > 0.45 * band, out                 # the effect is real: b/2
    assert out[True] <= band / 16.0 + 0.003, out          # and the lead cancels it
    print("dead band 4 us: worst horn error %.3f deg plain, %.3f deg with the lead" % (out[False], out[True]))


def test_dead_band_lead_when_the_servo_differs_from_its_data_sheet():
    # the lead is set for 4 us; a servo with no dead band is then off by the lead (2 us), one
    # with 6 us by 6/2 - 2 = 1 us: never worse than |b/2 - lead| + the turn (0.25 us) and
    # the lead itself, and better than a plain command (b/2) once b/2 is more than the lead
    moves = ((4.0, 2.0), (1.0, 1.5), (-3.0, 2.0), (2.0, 2.5))
    p = params()
    us = 180.0 / 2000.0               # deg per us
    for true_band in (0.0, 2.0, 6.0):
        worst = {}
        for lead in (False, True):
            pl = plant.Plant(p, "rp2")
            b = board.Board(p, "rp2")
            truth = pl.servos["q4"]
            truth.deadband_us = true_band
            db = 4.0 if lead else 0.0
            s = servo.Servo(b.servo_pwm["q4"], "q4", p["servo_calibration"]["q4"], -90.0, 90.0,
                            0.13, deadband_us=db)
            s.enable(0.0)
            for _ in range(400):
                s.update(0.001)
                pl.advance(0.001)
            worst[lead] = _ramp_worst(s, pl, truth, moves)
        bound = (max(abs(0.5 * true_band - 2.0), 0.0 if true_band else 2.0) + 0.25) * us + 0.003
        assert worst[True] <= bound, (true_band, worst, bound)
        if true_band > 4.0:
            assert worst[True] < worst[False] - 1.0 * us, (true_band, worst)


def test_dead_band_lead_direction_and_hysteresis():
    machine.sim_reset("rp2")
    s = servo.Servo(board.servo_pwm(3), "q3", cal(), -90.0, 90.0, 0.13, deadband_us=4.0)
    pwm = machine.HW.pwm_of(3)
    s.enable(0.0)
    assert pwm.duty_ns() == 1500000                 # no lead before any motion
    for _ in range(400):
        s.update(0.001)
    step = 0.05                                     # deg per cycle: 0.556 us of pulse
    a = 0.0
    for _ in range(10):
        a += step
        s.move(a)
        s.update(0.001)
    assert pwm.duty_ns() == int(1500000 + a * 2000000 / 180.0 + 2000 + 0.5)   # leads by 2 us
    # round-off (less than b/16 back) does not flip the lead
    flips = 0
    last = pwm.duty_ns()
    for i in range(50):
        s.move(a - (0.02 if i % 2 else 0.0))         # 0.22 us back and forth
        s.update(0.001)
        d = pwm.duty_ns()
        assert d >= int(1500000 + (a - 0.02) * 2000000 / 180.0 + 2000), d
        flips += abs(d - last) > 1500
        last = d
    assert flips == 0
    # coming back by more than that: the lead turns round
    s.move(a - 0.03)
    s.update(0.001)
    assert pwm.duty_ns() == int(1500000 + (a - 0.03) * 2000000 / 180.0 - 2000 + 0.5)
    # at the end of the pulse range the lead is cut, never beyond max_pulse_us
    s.move(90.0)
    for _ in range(400):
        s.update(0.001)
    assert pwm.duty_ns() == 2500000
    # re-enabling forgets the direction; a raw pulse is sent as it is
    s.release()
    s.enable(10.0)
    assert pwm.duty_ns() == int(1500000 + 10.0 * 2000000 / 180.0 + 0.5)
    s.raw_pulse(1234.0)
    assert pwm.duty_ns() == 1234000
    raises(ValueError, servo.Servo, board.servo_pwm(3), "q3", cal(), -90.0, 90.0, 0.13, 1.0, -1.0)


# ---------------------------------------------------------------- calibration files
_DIR = "/tmp/robotworks_fwtest_%s_%d" % (sys.implementation.name, os.getpid() if hasattr(os, "getpid") else 0)


def _fresh_dir():
    try:
        os.mkdir(_DIR)
    except OSError:
        pass
    for n in os.listdir(_DIR):
        os.remove(_DIR + "/" + n)
    return _DIR + "/servo_cal.json"


class Crash(Exception):
    pass


class _File:
    def __init__(self, fs, f):
        self.fs = fs
        self.f = f

    def write(self, text):
        if self.fs.tick():
            self.f.write(text[:len(text) // 2])    # half of it reaches the flash
            self.f.close()
            raise Crash("write")
        self.f.write(text)

    def read(self):
        return self.f.read()

    def flush(self):
        if self.fs.tick():
            self.f.close()
            raise Crash("flush")
        self.f.flush()

    def close(self):
        if self.fs.tick():
            self.f.close()
            raise Crash("close")
        self.f.close()


class CrashFS(persist._OS):
    """Real files, but the power fails at step `at`; fat: no rename over an existing file."""

    def __init__(self, at, fat=False):
        self.at = at
        self.n = 0
        self.fat = fat

    def tick(self):
        self.n += 1
        return self.n == self.at

    def open(self, path, mode):
        if self.tick():
            raise Crash("open")
        return _File(self, open(path, mode))

    def rename(self, a, b):
        if self.tick():
            raise Crash("rename")
        if self.fat and self.exists(b):
            raise OSError(17, "EEXIST")
        os.rename(a, b)

    def remove(self, path):
        if self.tick():
            raise Crash("remove")
        os.remove(path)

    def sync(self):
        if self.tick():
            raise Crash("sync")


def test_atomic_save_survives_a_crash_at_every_step():
    p = params()
    old, _ = calibration.load_calibration(p)
    new = {}
    for n in old:
        new[n] = dict(old[n])
    new["q3"]["zero_offset_deg"] = 7.5
    for fat in (False, True):
        finished = False
        at = 1
        while not finished:
            path = _fresh_dir()
            calibration.save_calibration(old, path)
            fs = CrashFS(at, fat)
            try:
                calibration.save_calibration(new, path, fs)
                finished = True
            except Crash:
                pass
            got, problem = calibration.load_calibration(p, path)
            assert problem is None, (fat, at, problem)
            z = got["q3"]["zero_offset_deg"]
            assert z == 0.0 or z == 7.5, (fat, at, z)
            if finished:
                assert z == 7.5
            # and the next save after the reboot works
            calibration.save_calibration(new, path)
            assert calibration.load_calibration(p, path)[0]["q3"]["zero_offset_deg"] == 7.5
            at += 1
        assert at > 5, at     # there really were steps to crash at


def test_first_save_interrupted_leaves_defaults():
    p = params()
    cal_, _ = calibration.load_calibration(p)
    at = 1
    while True:
        path = _fresh_dir()
        try:
            calibration.save_calibration(cal_, path, CrashFS(at))
            break
        except Crash:
            got, problem = calibration.load_calibration(p, path)
            assert problem is None and got["q1"] == p["servo_calibration"]["q1"], (at, problem)
        at += 1


def test_corrupt_calibration_file_is_set_aside_and_defaults_used():
    p = params()
    for junk in ('{"q3": {"angle_a_deg": -90', '[1, 2]', '{"q3": {"pulse_a_us": 1}}',
                 '{"q1": {"angle_a_deg": -90.0, "pulse_a_us": 9000.0, "angle_b_deg": 90.0, '
                 '"pulse_b_us": 2500.0, "zero_offset_deg": 0.0, "min_pulse_us": 500.0, "max_pulse_us": 2500.0}}'):
        path = _fresh_dir()
        f = open(path, "w")
        f.write(junk)
        f.close()
        got, problem = calibration.load_calibration(p, path)
        assert problem is not None and "servo_cal.json" in problem and ".bad" in problem, problem
        assert got["q3"] == p["servo_calibration"]["q3"] and got["q1"] == p["servo_calibration"]["q1"]
        names = os.listdir(_DIR)
        assert "servo_cal.json.bad" in names and "servo_cal.json" not in names, names
        f = open(path + ".bad")
        assert f.read() == junk          # kept for a look
        f.close()
        got, problem = calibration.load_calibration(p, path)
        assert problem is None           # reported once, then simply absent


def test_saved_calibration_overrides_the_params():
    p = params()
    path = _fresh_dir()
    c = cal(pa=550.0, pb=2450.0, lo=550.0, hi=2450.0, off=-4.0)
    calibration.save_calibration({"q5": c}, path)
    got, problem = calibration.load_calibration(p, path)
    assert problem is None and got["q5"] == c and got["q6"] == p["servo_calibration"]["q6"]
    machine.sim_reset("rp2")
    s = servo.from_params(board.servo_pwm(5), p, "q5", got["q5"])
    close(s.pulse_us(4.0), 1500.0, US, "offset -4: joint +4 is the servo's centre")
