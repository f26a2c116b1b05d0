# test_board.py - board.py builds the hardware from the pin maps; params refuse bad pin maps.
import board
import board_pio
import board_pwmdir
import machine
import params as P
import plant
from fwtest import params, raises


def test_rp2_board_builds_every_output_as_the_pin_map_says():
    p = params()
    plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    pins = p["boards"]["rp2"]["servo_pins"]
    assert sorted(b.servo_pwm) == ["q1", "q3", "q4", "q5", "q6"]
    for n in pins:
        pwm = machine.HW.pwm_of(pins[n])
        assert pwm is b.servo_pwm[n] and pwm.freq() == 50 and pwm.duty_ns() == 0, n
    for g in (8, 9):
        assert machine.HW.pwm_of(g).freq() == p["axis"]["motor_pwm_hz"]
        assert machine.HW.pwm_of(g).duty_u16() == 0          # coasting at start
    assert isinstance(b.encoder, board_pio.QuadPIO) and b.encoder.sm.id == 4 and b.encoder.sm.offset == 0
    assert b.encoder.count() == 0
    assert not b.endstop.closed() and not b.estop_pressed()
    assert b.warnings == []
    board.rp2.PIO(1).remove_program()


def test_motor_driver_duties():
    machine.sim_reset("rp2")
    m = board.HBridge(8, 9, 20000)
    a = machine.HW.pwm_of(8)
    c = machine.HW.pwm_of(9)
    m.drive(0.5)
    assert a.duty_u16() == 32768 and c.duty_u16() == 0
    m.drive(-1.0)
    assert a.duty_u16() == 0 and c.duty_u16() == 65535
    m.brake()
    assert a.duty_u16() == 65535 and c.duty_u16() == 65535
    m.coast()
    assert a.duty_u16() == 0 and c.duty_u16() == 0
    raises(ValueError, m.drive, 1.01)
    inv = board.HBridge(10, 11, 20000, invert=True)
    inv.drive(0.25)
    assert machine.HW.pwm_of(10).duty_u16() == 0 and machine.HW.pwm_of(11).duty_u16() == 16384
    d = board_pwmdir.PwmDir(12, 14, 20000, dir2=15)
    d.drive(-0.5)
    assert machine.HW.out[14] == 0 and machine.HW.out[15] == 1 and machine.HW.pwm_of(12).duty_u16() == 32768
    d.drive(0.5)
    assert machine.HW.out[14] == 1 and machine.HW.out[15] == 0


def test_motor_driver_integer_duties():
    # drive_u16 is drive in integers (what the position loop sends): the same pins, and
    # `duty` says what was sent; the input that does not drive is written only when it stops
    machine.sim_reset("rp2")
    m = board.HBridge(8, 9, 20000)
    a = machine.HW.pwm_of(8)
    c = machine.HW.pwm_of(9)
    m.drive_u16(32768)
    assert a.duty_u16() == 32768 and c.duty_u16() == 0 and m.duty == 32768
    c.duty_u16(7)                                  # (a write behind the driver's back)
    m.drive_u16(1000)
    assert a.duty_u16() == 1000 and c.duty_u16() == 7, "the idle input was written again"
    m.drive_u16(-65535)
    assert a.duty_u16() == 0 and c.duty_u16() == 65535 and m.duty == -65535
    m.drive(0.25)
    assert a.duty_u16() == 16384 and c.duty_u16() == 0 and m.duty == 16384
    m.brake()
    assert a.duty_u16() == 65535 and c.duty_u16() == 65535 and m.duty == 0
    m.drive_u16(100)                               # from braking: the other channel is let go
    assert a.duty_u16() == 100 and c.duty_u16() == 0
    m.coast()
    assert a.duty_u16() == 0 and c.duty_u16() == 0 and m.duty == 0
    for bad in (65536, -65536):
        raises(ValueError, m.drive_u16, bad)
    assert a.duty_u16() == 0 and c.duty_u16() == 0 and m.duty == 0
    inv = board.HBridge(10, 11, 20000, invert=True)
    inv.drive_u16(16384)
    assert machine.HW.pwm_of(10).duty_u16() == 0 and machine.HW.pwm_of(11).duty_u16() == 16384
    d = board_pwmdir.PwmDir(12, 14, 20000, dir2=15)
    d.drive_u16(-32768)
    assert machine.HW.out[14] == 0 and machine.HW.out[15] == 1 and machine.HW.pwm_of(12).duty_u16() == 32768
    d.drive_u16(100)
    assert machine.HW.out[14] == 1 and machine.HW.out[15] == 0 and machine.HW.pwm_of(12).duty_u16() == 100
    assert d.duty == 100
    raises(ValueError, d.drive_u16, 70000)
    d.coast()
    assert machine.HW.pwm_of(12).duty_u16() == 0 and d.duty == 0


class _Fifo:
    """A state machine's RX FIFO as count() sees it: the words pushed so far (4 at most,
    oldest first); the program pushes the live count whenever a slot is free."""

    def __init__(self, words, live):
        self.rx = list(words)
        self.live = live
        self.reads = 0

    def rx_fifo(self):
        return len(self.rx)

    def get(self, buf=None, shift=0):
        self.reads += 1
        out = []
        for _ in range(1 if buf is None else len(buf)):
            assert self.rx, "get() would wait for the state machine"
            out.append(self.rx.pop(0))
            self.rx.append(self.live)          # a slot is free: the program pushes at once
        if buf is None:
            return out[0]
        for k in range(len(buf)):
            buf[k] = out[k]
        return buf


def test_pio_count_at_every_fifo_level():
    # count() reads whatever the FIFO holds in one get(): one to three words (the newest is
    # the count) or a full FIFO, which held stale words: then five, the fifth pushed after
    # the first left
    machine.sim_reset("rp2")
    board.rp2.PIO(1).remove_program()
    enc = board_pio.QuadPIO(5, 10, 11)
    o = board_pio.OFFSET
    for n in (1, 2, 3, 4):
        enc.sm = _Fifo([o + 10 + k for k in range(n)], o + 50)
        want = 50 if n == 4 else 10 + n - 1
        assert enc.count() == want and enc.sm.reads == 1, (n, enc.count())
    enc.sm = _Fifo([], o + 60)
    assert enc.count() == 50 and enc.sm.reads == 0        # nothing new: the last count
    enc.sm = _Fifo([o - 7], o - 7)
    enc.zero(5)
    enc.sm = _Fifo([o - 3], o - 3)
    assert enc.count() == 9
    board.rp2.PIO(1).remove_program()


def test_pwm_dir_driver_moves_the_plant():
    p = params()
    m = p["boards"]["rp2"]["motor"]
    del m["in1"]
    del m["in2"]
    m["driver"] = "pwm_dir"
    m["pwm"] = 8
    m["dir"] = 9
    sl = p["boards"]["rp2"]["pwm_slices"]
    del sl["in1"]
    del sl["in2"]
    sl["pwm"] = "4A"
    P.validate(p)
    pl = plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    b.motor.drive(-0.6)
    pl.advance(0.2)
    assert pl.l2 < -1.0 and b.encoder.count() == pl.counts
    board.rp2.PIO(1).remove_program()


def test_esp32_board():
    p = params()
    plant.Plant(p, "esp32")
    b = board.Board(p, "esp32")
    assert isinstance(b.encoder, board.QuadPCNT) and b.warnings == []
    assert machine.HW.pwm_of(13).freq() == 50
    b.off()
    raises(ValueError, board.Board, {"boards": {}, "axis": p["axis"]}, "esp32")


def _bad(mutate, want):
    p = params()
    mutate(p)
    e = raises(P.ParamsError, P.validate, p)
    assert want in str(e), (want, str(e))


def test_params_refuse_bad_pin_maps():
    def dup(p):
        p["boards"]["rp2"]["endstop"]["pin"] = 2

    def enc(p):
        p["boards"]["rp2"]["encoder"]["b"] = 14

    def label(p):
        p["boards"]["rp2"]["pwm_slices"]["q4"] = "1A"

    def noservo(p):
        del p["boards"]["esp32"]["servo_pins"]["q5"]

    def inonly(p):
        p["boards"]["esp32"]["servo_pins"]["q5"] = 36

    def nopin(p):
        p["boards"]["rp2"]["estop"]["pin"] = 31

    def driver(p):
        del p["boards"]["rp2"]["motor"]["in2"]
    _bad(dup, "boards.rp2.endstop.pin: GPIO 2 is also servo_pins.q1")
    _bad(enc, "boards.rp2.encoder: the PIO reads A and B as consecutive pins")
    _bad(label, "boards.rp2.pwm_slices.q4: GPIO 4 is slice 2A")
    _bad(noservo, "boards.esp32.servo_pins.q5: missing")
    _bad(inonly, "boards.esp32: GPIO 36 is input-only")
    _bad(nopin, "boards.rp2.estop.pin: GPIO 31 does not exist")
    _bad(driver, "boards.rp2.motor.in2: missing")


def test_params_refuse_bad_axis_and_calibration():
    def home(p):
        p["axis"]["endstop_mm"] = -10.0

    def dirn(p):
        p["axis"]["home_dir"] = 0

    def cpr(p):
        p["axis"]["counts_per_motor_rev"] = 28.5

    def miss(p):
        del p["servo_calibration"]["q6"]

    def same(p):
        p["servo_calibration"]["q3"]["pulse_b_us"] = 500.0

    def wide(p):
        p["servo_calibration"]["q4"]["max_pulse_us"] = 3000.0
    _bad(home, "axis.endstop_mm: the end stop (-10.0) must lie at or beyond the soft limit -22.0")
    _bad(dirn, "axis.home_dir: expected -1 or 1")
    _bad(cpr, "axis.counts_per_motor_rev: expected an integer")
    _bad(miss, "servo_calibration.q6: missing")
    _bad(same, "servo_calibration.q3: pulse_a_us and pulse_b_us must differ")
    _bad(wide, "servo_calibration.q4.max_pulse_us: 3000.0 us is outside [300, 2700] us")
