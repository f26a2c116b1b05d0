# board.py - the board layer, the only firmware that touches hardware: servo PWMs, H-bridge, encoder, switches.
#
#   b = Board(params)                 # pin map from params["boards"][detect()]
#   b.servo_pwm["q3"]                 # machine.PWM at 50 Hz for servo.Servo
#   b.motor.drive(-0.4)               # signed effort -1..1 to the H-bridge
#   b.motor.drive_u16(-26214)         # the same as a signed duty (65535 = full supply)
#   b.encoder.count()                 # signed quadrature count (x4), never loses an edge
#   b.endstop.closed(), b.estop_pressed()
# Everything else receives these objects and never imports machine. rp2: the encoder is a
# PIO state machine (QuadPIO); esp32: machine.Encoder (PCNT) where the MicroPython has it,
# else pin IRQs (QuadIRQ, with a warning: soft IRQs drop edges at speed). The drivers a
# board may not need are modules of this layer of their own, imported by Board for the
# hardware the parameters name: board_pio.py (QuadPIO), board_irq.py (QuadIRQ),
# board_pwmdir.py (PwmDir); HBridge, QuadPCNT and Switch are here, and the wiring from the
# pin map, which runs once, in board_pins.py (forgotten after boot).
# Under CPython or the unix port, sim/ on the path supplies machine and rp2 (sim/machine.py).
import machine

try:
    import rp2
except ImportError:
    rp2 = None

from compat import const

SERVO_HZ = const(50)
ENC_FILTER_NS = const(1000)  # PCNT glitch filter; a top-speed edge comes every ~140 us


def detect():
    """The board kind: 'rp2' or 'esp32' (the simulated chip's when sim/machine.py is in use)."""
    hw = getattr(machine, "HW", None)
    if hw is not None:
        return hw.chip.name
    import sys
    return sys.platform


def servo_pwm(gpio):
    """A 50 Hz PWM on gpio with no pulses yet (duty 0: the servo stays limp)."""
    pwm = machine.PWM(machine.Pin(gpio))
    pwm.freq(SERVO_HZ)
    pwm.duty_ns(0)
    return pwm


# ---------------------------------------------------------------------------- motor
def effort_duty(effort):
    """A motor effort in [-1, 1] as a signed duty in [-65535, 65535]: effort_duty(-0.5) -> -32768."""
    if not -1.0 <= effort <= 1.0:
        raise ValueError("motor effort %r is outside [-1, 1]" % effort)
    d = int(abs(effort) * 65535.0 + 0.5)
    return d if effort >= 0 else -d


class HBridge:
    """Two-input H-bridge (DRV8833, L9110S): IN1 = PWM forward, IN2 = PWM reverse (fast decay).

    drive(effort): effort in [-1, 1], the signed fraction of supply voltage; drive_u16(duty):
    the same in integers, duty in [-65535, 65535] (what the position loop sends: no floats).
    `duty` is the signed duty sent last. invert swaps the direction for a motor wired the
    other way round. Only the input that drives is written, and the other one when it
    stops driving.
    """

    def __init__(self, in1, in2, freq, invert=False):
        self.a = machine.PWM(machine.Pin(in1))
        self.b = machine.PWM(machine.Pin(in2))
        self.a.freq(freq)
        self.b.freq(freq)
        self.sign = -1 if invert else 1
        # the inputs by direction of the duty: forward, reverse
        self._f, self._r = (self.b, self.a) if invert else (self.a, self.b)
        self.coast()

    def drive(self, effort):
        self.drive_u16(effort_duty(effort))

    def drive_u16(self, duty):
        if duty >= 0:
            if duty > 65535:
                raise ValueError("motor duty %d is outside [-65535, 65535]" % duty)
            if self._on is not self._f:
                self._r.duty_u16(0)
                self._on = self._f
            self._f.duty_u16(duty)
        else:
            if duty < -65535:
                raise ValueError("motor duty %d is outside [-65535, 65535]" % duty)
            if self._on is not self._r:
                self._f.duty_u16(0)
                self._on = self._r
            self._r.duty_u16(-duty)
        self.duty = duty

    def coast(self):
        self.duty = 0
        self._on = None           # the input that may be non-zero: None = both may be
        self.a.duty_u16(0)
        self.b.duty_u16(0)

    def brake(self):
        self.coast()
        self.a.duty_u16(65535)
        self.b.duty_u16(65535)

    off = coast


# ---------------------------------------------------------------------------- encoders
class QuadPCNT:
    """esp32 quadrature counter on a PCNT unit through machine.Encoder (MicroPython >= 1.26)."""

    def __init__(self, unit, pin_a, pin_b, invert=False, filter_ns=ENC_FILTER_NS):
        a = machine.Pin(pin_a, machine.Pin.IN)
        b = machine.Pin(pin_b, machine.Pin.IN)
        self.enc = machine.Encoder(unit, a, b, phases=4, filter_ns=filter_ns)
        self.sign = -1 if invert else 1
        self._zero = 0

    def count(self):
        return self.enc.value() * self.sign - self._zero

    def zero(self, at=0):
        self._zero = self.enc.value() * self.sign - at


# ---------------------------------------------------------------------------- switches
class Switch:
    """A switch on a GPIO; active_low: closed pulls the pin to ground (pull-up on)."""

    def __init__(self, gpio, active_low=True, pull_up=True):
        pull = machine.Pin.PULL_UP if pull_up else None
        self.pin = machine.Pin(gpio, machine.Pin.IN, pull)
        self.active = 0 if active_low else 1

    def closed(self):
        return self.pin.value() == self.active

    def irq(self, handler):
        """Call handler(pin) when the switch closes."""
        trig = machine.Pin.IRQ_FALLING if self.active == 0 else machine.Pin.IRQ_RISING
        self.pin.irq(handler, trig)


# ---------------------------------------------------------------------------- the board
class Board:
    """All hardware of the arm on one board, from validated params. name: 'rp2' / 'esp32'.

    servo_pwm: joint name -> PWM; motor, encoder, endstop, estop (or None); warnings."""

    def __init__(self, p, name=None):
        import board_pins         # the wiring from the pin map: boot-only code (board_pins.py)
        board_pins.wire(self, p, name or detect())

    def estop_pressed(self):
        return self.estop is not None and self.estop.closed()

    def off(self):
        """Everything safe: motor coasting, no servo pulses."""
        self.motor.coast()
        for n in self.servo_pwm:
            self.servo_pwm[n].duty_ns(0)


def watchdog(timeout_ms):
    """A started machine.WDT (feed() it), or None where the port has none or timeout_ms is 0.

    Once started it cannot be stopped: after Ctrl-C the REPL is reset timeout_ms later,
    so it is off by default (control.watchdog_ms = 0) and meant for a finished build."""
    if not timeout_ms or not hasattr(machine, "WDT"):
        return None
    return machine.WDT(timeout=int(timeout_ms))


def reset():
    """Restart the board (machine.reset)."""
    machine.reset()
