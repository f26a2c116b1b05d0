# board.py - the one firmware module that touches hardware: servo PWMs, H-bridge, encoder, switches.
#
#   b = Board(params)                 # pin map from params["boards"][detect()]
#   b.servo_pwm["q3"]                 # machine.PWM at 50 Hz for servo.Servo
#   b.motor.drive(-0.4)               # signed effort -1..1 to the H-bridge
#   b.motor.drive_u16(-26214)         # the same as a signed duty (65535 = full supply)
#   b.encoder.count()                 # signed quadrature count (x4), never loses an edge
#   b.endstop.closed(), b.estop_pressed()
# Everything else receives these objects and never imports machine. rp2: the encoder is a
# PIO state machine (QuadPIO); esp32: machine.Encoder (PCNT) where the MicroPython has it,
# else pin IRQs (QuadIRQ, with a warning: soft IRQs drop edges at speed).
# Under CPython or the unix port, sim/ on the path supplies machine and rp2 (sim/machine.py).
from array import array

import machine

try:
    import rp2
except ImportError:
    rp2 = None

from compat import const

SERVO_HZ = const(50)
OFFSET = const(0x20000000)   # the PIO count starts here: raw values stay small ints on the chip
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


class PwmDir:
    """PWM + direction H-bridge (DRV8838 PH/EN, Cytron; TB6612 with dir2 = the inverted AIN2).

    drive(effort), drive_u16(duty) and `duty` as HBridge's; the direction pins and the PWM
    are written only when they change."""

    def __init__(self, pwm, dir, freq, dir2=None, invert=False):
        self.p = machine.PWM(machine.Pin(pwm))
        self.p.freq(freq)
        self.d = machine.Pin(dir, machine.Pin.OUT, value=0)
        self.d2 = machine.Pin(dir2, machine.Pin.OUT, value=1) if dir2 is not None else None
        self.sign = -1 if invert else 1
        self._fwd = 0             # the level on dir now
        self.coast()

    def drive(self, effort):
        self.drive_u16(effort_duty(effort))

    def drive_u16(self, duty):
        if not -65535 <= duty <= 65535:
            raise ValueError("motor duty %r is outside [-65535, 65535]" % duty)
        self.duty = duty
        d = duty * self.sign
        fwd = 1 if d >= 0 else 0
        if fwd != self._fwd:
            self.d.value(fwd)
            if self.d2 is not None:
                self.d2.value(1 - fwd)
            self._fwd = fwd
        if d < 0:
            d = -d
        if d != self._p:
            self.p.duty_u16(d)
            self._p = d

    def coast(self):
        self.duty = 0
        self._p = 0
        self.p.duty_u16(0)

    brake = coast
    off = coast


# ---------------------------------------------------------------------------- encoders
# PIO quadrature counter, x4. State = B << 1 | A (in_base = A, A + 1 = B). Each time round the
# loop builds index = old state << 2 | new state in ISR, keeps it in Y (its low two bits are
# the next round's old state), publishes the count X with a non-blocking push and jumps
# through the table at addresses 0..15: forward edges (00>01>11>10>00 as B,A) to "up", reverse
# to "down", no change and impossible double changes straight back. The computed jump needs
# the program at offset 0, so it is padded to the full 32 words (the SDK loads at the highest
# offset that fits). 8 cycles a round with no edge, 11 with one: at 125 MHz an edge must only
# last 88 ns. X counts down with jmp(x_dec); up is ~(~X - 1).
def _quad_program():
    jmp("sample")        # 0  00 -> 00
    jmp("up")            # 1  00 -> 01
    jmp("down")          # 2  00 -> 10
    jmp("sample")        # 3  00 -> 11  (both changed: no count)
    jmp("down")          # 4  01 -> 00
    jmp("sample")        # 5  01 -> 01
    jmp("sample")        # 6  01 -> 10  (both changed)
    jmp("up")            # 7  01 -> 11
    jmp("up")            # 8  10 -> 00
    jmp("sample")        # 9  10 -> 01  (both changed)
    jmp("sample")        # 10 10 -> 10
    jmp("down")          # 11 10 -> 11
    jmp("sample")        # 12 11 -> 00  (both changed)
    jmp("down")          # 13 11 -> 01
    jmp("up")            # 14 11 -> 10
    jmp("sample")        # 15 11 -> 11
    label("down")
    jmp(x_dec, "sample")           # 16 (falls into sample when X was 0)
    wrap_target()
    label("sample")
    mov(isr, null)                 # 17
    in_(y, 2)                      # 18 old state
    in_(pins, 2)                   # 19 new state
    mov(y, isr)                    # 20 index, 0..15
    mov(isr, x)                    # 21
    push(noblock)                  # 22 publish the count (a full FIFO drops it)
    mov(pc, y)                     # 23 through the table
    label("up")
    mov(x, invert(x))              # 24
    jmp(x_dec, "up2")              # 25
    label("up2")
    mov(x, invert(x))              # 26
    wrap()
    nop()                          # 27..31: pad to 32 words so the table sits at 0
    nop()
    nop()
    nop()
    nop()


_PROG = []


class QuadPIO:
    """rp2 quadrature counter on a PIO state machine (sm_id 0..7; 4..7 are PIO1)."""

    def __init__(self, sm_id, pin_a, pin_b, invert=False, pull_up=True):
        if pin_b != pin_a + 1:
            raise ValueError("QuadPIO needs B on the pin after A (got %d, %d)" % (pin_a, pin_b))
        pull = machine.Pin.PULL_UP if pull_up else None
        a = machine.Pin(pin_a, machine.Pin.IN, pull)
        machine.Pin(pin_b, machine.Pin.IN, pull)
        if not _PROG:
            _PROG.append(rp2.asm_pio(in_shiftdir=rp2.PIO.SHIFT_LEFT)(_quad_program))
        sm = rp2.StateMachine(sm_id, _PROG[0], in_base=a)
        sm.put(OFFSET)
        sm.exec("pull()")
        sm.exec("mov(x, osr)")
        sm.exec("mov(isr, null)")
        sm.exec("in_(pins, 2)")
        sm.exec("mov(y, isr)")       # old state = the pins now: no phantom first edge
        sm.active(1)
        self.sm = sm
        self.sign = -1 if invert else 1
        self._raw = OFFSET
        self._base = OFFSET       # the raw value of count 0
        # count(): a buffer for each FIFO level (read in one call), preallocated
        self._bufs = (None, array("I", [0]), array("I", [0, 0]), array("I", [0, 0, 0]),
                      array("I", [0, 0, 0, 0, 0]))

    def count(self):
        """Signed count since construction or the last zero() (4 per encoder cycle)."""
        sm = self.sm
        n = sm.rx_fifo()
        if n:
            # one get() reads them all; a full FIFO held old values, so five words are read:
            # the fifth was pushed as soon as the first left (a few PIO cycles)
            b = self._bufs[n]
            sm.get(b)
            raw = b[-1]
            self._raw = raw
        else:
            raw = self._raw
        return (raw - self._base) * self.sign

    def zero(self, at=0):
        """Make the present position count `at`."""
        self._base += (self.count() - at) * self.sign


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


# step for index old << 2 | new (state B << 1 | A): the same table as the PIO program
_STEP = (0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0)


class QuadIRQ:
    """Quadrature decoding in pin IRQs: the fallback when no counter hardware is reachable.

    Soft IRQs run late; two edges inside that latency read as one double change, which is
    counted in `errors` and loses the step. Fine for hand-turned knobs, not for this motor at
    full speed: Board warns when it falls back to it.
    """

    def __init__(self, pin_a, pin_b, invert=False, pull_up=False):
        pull = machine.Pin.PULL_UP if pull_up else None
        self.a = machine.Pin(pin_a, machine.Pin.IN, pull)
        self.b = machine.Pin(pin_b, machine.Pin.IN, pull)
        self.sign = -1 if invert else 1
        self.n = 0
        self.errors = 0
        self._s = self.a.value() | (self.b.value() << 1)
        self._zero = 0
        cb = self._isr
        trig = machine.Pin.IRQ_RISING | machine.Pin.IRQ_FALLING
        self.a.irq(cb, trig)
        self.b.irq(cb, trig)

    def _isr(self, pin):
        s = self.a.value() | (self.b.value() << 1)
        i = (self._s << 2) | s
        self._s = s
        d = _STEP[i]
        if d:
            self.n += d
        elif i in (3, 6, 9, 12):
            self.errors += 1

    def count(self):
        return self.n * self.sign - self._zero

    def zero(self, at=0):
        self._zero = self.n * self.sign - at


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
    """All hardware of the arm on one board, from validated params. name: 'rp2' / 'esp32'."""

    def __init__(self, p, name=None):
        name = name or detect()
        boards = p.get("boards", {})
        if name not in boards:
            raise ValueError("boards.%s: no pin map for this board" % name)
        b = boards[name]
        ax = p["axis"]
        self.name = name
        self.warnings = []
        self.servo_pwm = {}
        for n in b["servo_pins"]:
            self.servo_pwm[n] = servo_pwm(b["servo_pins"][n])
        m = b["motor"]
        hz = ax["motor_pwm_hz"]
        if m["driver"] == "in_in":
            self.motor = HBridge(m["in1"], m["in2"], hz, ax["motor_invert"])
        else:
            self.motor = PwmDir(m["pwm"], m["dir"], hz, m.get("dir2"), ax["motor_invert"])
        e = b["encoder"]
        inv = ax["encoder_invert"]
        if name == "rp2":
            if rp2 is None:
                raise ValueError("rp2 board without the rp2 module")
            self.encoder = QuadPIO(e.get("pio_sm", 4), e["a"], e["b"], inv)
        elif getattr(machine, "Encoder", None) is not None:
            self.encoder = QuadPCNT(e.get("unit", 0), e["a"], e["b"], inv)
        else:
            self.encoder = QuadIRQ(e["a"], e["b"], inv)
            self.warnings.append("encoder: no machine.Encoder in this MicroPython; decoding in pin "
                                 "IRQs, which drop counts at speed - use MicroPython >= 1.26")
        s = b["endstop"]
        self.endstop = Switch(s["pin"], s["active_low"], s.get("pull_up", True))
        s = b.get("estop")
        self.estop = Switch(s["pin"], s["active_low"], s.get("pull_up", True)) if s else None
        for w in self.warnings:
            print("warning:", w)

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
