# test_sim.py - the host fakes refuse what the chips refuse; the plant does what the hardware does.
import board
import board_irq
import board_pio
import machine
import plant
import rp2
import tol
from fwtest import close, params, raises


def test_pwm_ranges_are_enforced():
    machine.sim_reset("rp2")
    pwm = machine.PWM(machine.Pin(2))
    raises(ValueError, pwm.duty_ns, 0)            # no frequency yet: no period to check against
    pwm.freq(50)
    pwm.duty_u16(65535)
    raises(ValueError, pwm.duty_u16, 65536)
    raises(ValueError, pwm.duty_u16, -1)
    raises(TypeError, pwm.duty_u16, 100.0)
    pwm.duty_ns(20000000)
    raises(ValueError, pwm.duty_ns, 20000001)     # longer than the 20 ms period
    raises(TypeError, pwm.duty_ns, 1500000.0)
    raises(ValueError, pwm.freq, 0)
    raises(ValueError, pwm.freq, 7)               # rp2: below what the divider reaches
    raises(ValueError, pwm.freq, 100000000)
    pwm.deinit()
    raises(ValueError, pwm.duty_ns, 1500000)      # a deinit'd PWM is not silently revived
    machine.sim_reset("esp32")
    raises(ValueError, machine.PWM, machine.Pin(34))        # input-only
    raises(ValueError, machine.PWM(machine.Pin(13)).freq, 50000000)


def test_rp2_slice_cannot_hold_two_frequencies():
    machine.sim_reset("rp2")
    a = machine.PWM(machine.Pin(8))
    a.freq(20000)
    b = machine.PWM(machine.Pin(9))
    b.freq(20000)                                 # same slice (4), same frequency: fine
    s = machine.PWM(machine.Pin(2))
    s.freq(50)
    e = raises(ValueError, machine.PWM(machine.Pin(3)).freq, 20000)   # GP3 shares slice 1 with GP2
    assert "slice 1" in str(e), e
    # the board's own pin map keeps the motor off the servo slices
    p = params()
    p["boards"]["rp2"]["motor"]["in1"] = 7       # slice 3, like servo q6 on GP6
    import params as P
    e = raises(P.ParamsError, P.validate, p)
    assert "boards.rp2.motor.in1" in str(e) and "slice 3" in str(e), e


def test_pins_that_do_not_exist_or_cannot_do_it():
    machine.sim_reset("rp2")
    raises(ValueError, machine.Pin, 30)
    raises(ValueError, machine.Pin, -1)
    raises(ValueError, machine.Pin, "GP2")
    machine.sim_reset("esp32")
    raises(ValueError, machine.Pin, 6)            # flash
    raises(ValueError, machine.Pin, 24)
    raises(ValueError, machine.Pin, 35, machine.Pin.OUT)
    raises(ValueError, machine.Pin, 35, machine.Pin.IN, machine.Pin.PULL_UP)   # no pulls there
    p = machine.Pin(18, machine.Pin.IN)
    raises(RuntimeError, p.value)                 # floating: nothing drives it
    p.init(pull=machine.Pin.PULL_UP)
    assert p.value() == 1
    machine.HW.drive(18, 0)
    assert p.value() == 0


def test_pio_assembler_and_loader_limits():
    machine.sim_reset("rp2")

    def too_long():
        for _ in range(33):
            nop()
    raises(ValueError, rp2.asm_pio(), too_long)

    def tiny():
        wrap_target()
        mov(isr, x)
        push(noblock)
        wrap()
    prog = rp2.asm_pio()(tiny)
    sm = rp2.StateMachine(0, prog, freq=1000000)
    assert sm.offset == 30                        # loaded at the top, like the SDK
    raises(RuntimeError, sm.get)                  # empty, and not running: would block forever
    raises(ValueError, rp2.StateMachine, 1, prog, freq=1000)   # below sysclk / 65536
    raises(ValueError, rp2.StateMachine, 8)
    # the encoder program fills PIO0 completely: it cannot go where a program already sits
    machine.Pin(10, machine.Pin.IN, machine.Pin.PULL_UP)
    machine.Pin(11, machine.Pin.IN, machine.Pin.PULL_UP)
    e = raises(OSError, board_pio.QuadPIO, 1, 10, 11)
    assert "ENOMEM" in str(e), e
    rp2.PIO(0).remove_program()
    rp2.PIO(1).remove_program()


def test_pio_program_runs_in_the_emulator():
    machine.sim_reset("rp2")
    rp2.PIO(0).remove_program()

    def counter():
        label("top")
        jmp(x_dec, "next")
        label("next")
        mov(isr, x)
        push(noblock)
        jmp("top")
    sm = rp2.StateMachine(0, rp2.asm_pio()(counter), freq=1000000)
    sm.put(1000)
    sm.exec("pull()")
    sm.exec("mov(x, osr)")
    sm.active(1)
    machine.HW.run_to(8)                          # 8 us at 1 MHz: two rounds of 4 cycles
    assert sm.rx_fifo() == 2
    assert sm.get() == 999 and sm.get() == 998
    rp2.PIO(0).remove_program()


def _encoder_follows(p, chip, seconds, **kw):
    pl = plant.Plant(p, chip, friction=0.0, load=0.0, **kw)
    b = board.Board(p, chip)
    worst = 0
    for effort in (1.0, -1.0, 0.3, -1.0, 1.0):
        b.motor.drive(effort)
        for _ in range(int(seconds * 1000)):
            pl.advance(0.001)
            d = b.encoder.count() - pl.counts
            worst = d if d > worst else (-d if -d > worst else worst)
    return pl, b, worst


def test_pio_encoder_never_loses_counts_at_top_speed():
    p = params()
    pl, b, worst = _encoder_follows(p, "rp2", 0.15)
    assert worst == 0, worst
    top = pl.top_speed_mm_s()
    assert top >= 49.0, top                       # no load: 15000 rpm through 10:1 and 2 mm/rev
    rate = top / pl.mm_per_rad / 6.283185307179586 * pl.cpr
    print("PIO encoder: no count lost at %.1f mm/s = %d edges/s" % (top, int(rate)))
    # and the check has teeth: the same program clocked so slowly that a round (8..11
    # cycles) outlasts an edge (~140 us) does lose counts
    machine.sim_reset("rp2")
    rp2.PIO(1).remove_program()
    pl = plant.Plant(p, "rp2", friction=0.0, load=0.0, reset=False)
    slow = board_pio.QuadPIO(5, 10, 11)
    slow.sm.freq = 40000                          # 40 kHz: a round takes 200..275 us
    slow.sm.cyc = slow.sm._cycle_at(machine.HW.now_us)
    m = board.HBridge(8, 9, 20000)
    m.drive(1.0)
    for _ in range(100):
        pl.advance(0.001)
    assert abs(slow.count() - pl.counts) > 50, (slow.count(), pl.counts)
    rp2.PIO(1).remove_program()


def test_pcnt_encoder_on_esp32_and_the_irq_fallback():
    p = params()
    pl, b, worst = _encoder_follows(p, "esp32", 0.1)
    assert isinstance(b.encoder, board.QuadPCNT) and worst == 0, worst
    # without machine.Encoder (MicroPython < 1.26) the board decodes in pin IRQs and says so
    saved = machine.Encoder
    machine.Encoder = None
    try:
        pl = plant.Plant(p, "esp32", friction=0.0, load=0.0)
        b = board.Board(p, "esp32")
        assert isinstance(b.encoder, board_irq.QuadIRQ) and b.warnings, b.warnings
        machine.HW.irq_latency_us = 20            # quick IRQs keep up at a gentle speed
        b.motor.drive(0.2)
        for _ in range(100):
            pl.advance(0.001)
        assert b.encoder.count() == pl.counts, (b.encoder.count(), pl.counts)
        machine.HW.irq_latency_us = 300           # a busy interpreter at full speed: it loses steps
        b.motor.drive(1.0)
        for _ in range(200):
            pl.advance(0.001)
        assert b.encoder.errors > 0 and b.encoder.count() != pl.counts
    finally:
        machine.Encoder = saved


def test_servo_follows_its_pulse_at_rated_speed_with_a_deadband():
    p = params()
    pl = plant.Plant(p, "rp2")
    s = pl.servos["q1"]                           # MG995: 300 deg/s
    pwm = board.servo_pwm(2)
    pl.advance(0.05)
    assert s.angle == 0.0 and not s.driven        # duty 0: limp
    pwm.duty_ns(2500000)                          # +90
    pl.advance(0.1)
    # a slew is start + rate * time, a few roundings at 30 deg (docs/float32.md, "Servo mapping")
    close(s.angle, 30.0, tol.n_u(4, 30.0), "0.1 s at 300 deg/s")
    pl.advance(0.3)
    band = 4.0 * 180.0 / 2000.0
    close(s.angle, 90.0, band, "arrived, to within its deadband")
    a = s.angle
    pwm.duty_ns(2500000 - 3000)                   # 3 us: inside the 4 us deadband
    pl.advance(0.1)
    assert s.angle == a
    pwm.duty_ns(2400000)
    pl.advance(0.1)
    close(s.angle, 81.0, band, "100 us = 9 deg")
    pwm.freq(1000)                                # not a servo frame rate: it stops driving
    pl.advance(0.1)
    assert not s.driven


def test_end_stop_closes_at_the_end_of_travel_and_jam_blocks():
    p = params()
    pl = plant.Plant(p, "rp2", l2=-20.0)
    b = board.Board(p, "rp2")
    assert not b.endstop.closed()
    b.motor.drive(-0.5)
    t = 0.0
    while not b.endstop.closed() and t < 2.0:
        pl.advance(0.001)
        t += 0.001
    assert b.endstop.closed() and abs(pl.l2 - p["axis"]["endstop_mm"]) < 0.05, pl.l2
    pl.advance(1.0)
    assert pl.at_hard_stop and abs(pl.l2 - pl.hard[0]) < 0.01 and pl.omega == 0.0
    b.motor.drive(0.5)
    pl.advance(0.2)
    assert not b.endstop.closed() and pl.l2 > -22.0
    pl.jam()
    c = pl.counts
    pl.advance(0.2)
    assert pl.counts == c
    pl.jam(False)
    pl.advance(0.05)
    assert pl.counts > c
    assert not b.estop_pressed()
    pl.press_estop()
    assert b.estop_pressed()


def test_motor_direction_and_screw_numbers():
    p = params()
    pl = plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    b.motor.drive(0.5)
    pl.advance(0.3)
    assert pl.l2 > 0 and b.encoder.count() > 0
    cpm = 28 * 10.0 / 2.0
    close(b.encoder.count() / cpm, pl.l2, 1.0 / cpm, "counts -> mm")
    b.motor.coast()
    pl.advance(0.3)
    l2 = pl.l2
    pl.advance(0.3)
    assert pl.l2 == l2                            # coasting, friction holds it (screw not backdriven)
    # a motor wired the other way round, told so in params
    p["axis"]["motor_invert"] = True
    p["axis"]["encoder_invert"] = True
    pl = plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    b.motor.drive(0.5)
    pl.advance(0.3)
    assert pl.l2 > 0 and b.encoder.count() > 0, (pl.l2, b.encoder.count())


def test_timer_and_irq_run_on_simulated_time():
    machine.sim_reset("rp2")
    hits = []
    t = machine.Timer(period=10, callback=lambda tm: hits.append(machine.HW.now_us))
    pin = machine.Pin(12, machine.Pin.IN, machine.Pin.PULL_UP)
    seen = []
    pin.irq(lambda p: seen.append((machine.HW.now_us, p.value())), machine.Pin.IRQ_FALLING)
    machine.HW.drive(12, 1)
    machine.HW.run_to(25000)
    assert hits == [10000, 20000], hits
    machine.HW.drive(12, 0)
    machine.HW.run_to(26000)
    assert seen == [(25000 + machine.HW.irq_latency_us, 0)], seen
    t.deinit()
    machine.HW.run_to(50000)
    assert len(hits) == 2


def test_real_time_mode_follows_the_wall_clock():
    import time
    p = params()
    pl = plant.Plant(p, "rp2")
    b = board.Board(p, "rp2")
    pl.realtime()
    b.motor.drive(1.0)
    sleep_ms = getattr(time, "sleep_ms", None)
    t_end = 0.08
    while pl.t < t_end:
        b.encoder.count()                # each read brings the plant up to now
        if sleep_ms:
            sleep_ms(2)
        else:
            time.sleep(0.002)
    assert pl.counts > 0 and b.encoder.count() == pl.counts
    pl.realtime(False)
    t = pl.t
    b.encoder.count()
    assert pl.t == t
