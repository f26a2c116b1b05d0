# machine.py (sim) - MicroPython's `machine` for the host, strict about what the chip can do.
#
# On MICROPYPATH (or sys.path) ahead of the built-in module it shadows the unix port's small
# `machine`, so firmware/board.py runs unchanged under CPython and the MicroPython unix port.
# Wrong use fails loudly instead of misbehaving quietly like real silicon: duty_u16 > 65535,
# duty_ns beyond the period, frequencies the chip cannot make, pins the chip lacks, outputs on
# input-only pins, a second frequency on one rp2 PWM slice, reading a floating input.
# Behind the API sits HW, the simulated chip: the plant (sim/plant.py) reads the outputs
# (pwm_of, level), drives the inputs (drive) and moves time (run_to); PIO state machines
# (sim/rp2.py), pin IRQs, timers and machine.Encoder run on that clock.
# Time is an integer count of microseconds (HW.now_us): a float clock stops advancing in
# single precision (ulp(2^24 us) = 1 us, so 16.8 s in, half-microsecond steps vanish) and
# the PIO's cycle count would stall after 0.13 s at 125 MHz.
class _Chip:
    def __init__(self, name, gpios, input_only, fmin, fmax, clock, slices):
        self.name = name
        self.gpios = gpios
        self.input_only = input_only
        self.fmin = fmin
        self.fmax = fmax
        self.clock = clock
        self.slices = slices     # rp2: two channels of a slice share one frequency


CHIPS = {
    "rp2": _Chip("rp2", tuple(range(30)), (), 8, 62500000, 125000000, True),
    "esp32": _Chip("esp32", tuple(i for i in range(40) if i not in (20, 24, 28, 29, 30, 31)),
                   (34, 35, 36, 37, 38, 39), 1, 40000000, 80000000, False),
}
_ESP32_FLASH = (6, 7, 8, 9, 10, 11)
_ESP32_TIMERS = 8            # LEDC: 4 timers in each of the two speed modes
_ESP32_CHANNELS = 16


class _HW:
    """The simulated chip: levels, outputs, time (integer us) and what runs on that time."""

    def __init__(self, chip="rp2"):
        if chip not in CHIPS:
            raise ValueError("unknown chip %r" % chip)
        self.chip = CHIPS[chip]
        self.now_us = 0          # simulated time, integer us
        self.version = 0         # bumped whenever an input level changes
        self.hook = None         # real-time mode: called before the firmware reads an input
        self._in_hook = False
        self.pins = {}           # gpio -> Pin (the latest object made for it)
        self.pwms = {}           # gpio -> PWM that is not deinit'd
        self.ext = {}            # gpio -> level an outside circuit drives on it
        self.out = {}            # gpio -> level the chip drives (Pin.OUT)
        self.machines = []       # objects with run_to(t_us): PIO state machines
        self.encoders = []       # machine.Encoder instances
        self.timers = []
        self.irq_latency_us = 30     # soft pin IRQ: from the edge to the handler (integer us)
        self._irqs = []          # (due_us, seq, handler, pin) pending soft IRQs
        self._seq = 0

    def poll(self):
        """Let a real-time plant catch up with the wall clock before an input is read."""
        if self.hook is not None and not self._in_hook:
            self._in_hook = True
            try:
                self.hook()
            finally:
                self._in_hook = False

    # ---- what the plant uses
    def level(self, gpio):
        """The level on a pin: driven from outside, else by the chip, else by its pull."""
        if gpio in self.ext:
            return self.ext[gpio]
        if gpio in self.pwms:
            return 0
        if gpio in self.out:
            return self.out[gpio]
        p = self.pins.get(gpio)
        if p is not None and p._pull == Pin.PULL_UP:
            return 1
        if p is not None and p._pull == Pin.PULL_DOWN:
            return 0
        raise RuntimeError("GPIO %d is floating: nothing drives it and it has no pull" % gpio)

    def pwm_of(self, gpio):
        """The live PWM on gpio, or None."""
        return self.pwms.get(gpio)

    def drive(self, gpio, level):
        """An outside circuit sets gpio to level (0/1) at the present time."""
        level = 1 if level else 0
        old = self.ext.get(gpio)
        self.ext[gpio] = level
        if old == level:
            return
        self.version += 1
        if old is None:
            return
        for e in self.encoders:
            e._edge(gpio, level, self.now_us)
        p = self.pins.get(gpio)
        if p is not None and p._handler is not None:
            want = Pin.IRQ_RISING if level else Pin.IRQ_FALLING
            if p._trigger & want:
                self._seq += 1
                lat = 0 if p._hard else self.irq_latency_us
                self._irqs.append((self.now_us + lat, self._seq, p._handler, p))

    def release(self, gpio):
        """Nothing outside drives gpio any more."""
        if self.ext.pop(gpio, None) is not None:
            self.version += 1

    def run_to(self, t_us):
        """Move simulated time to t_us (an int), running IRQs, timers and state machines on
        the way."""
        if t_us < self.now_us:
            return
        if not self._irqs and not self.timers:
            for m in self.machines:
                m.run_to(t_us)
            self.now_us = t_us
            return
        while True:
            due = t_us
            first = None
            for item in self._irqs:
                if item[0] <= due and (first is None or item[0] < first[0]
                                       or (item[0] == first[0] and item[1] < first[1])):
                    first = item
            for tm in self.timers:
                if tm._next is not None and tm._next <= due and (first is None or tm._next < first[0]):
                    first = (tm._next, 0, None, tm)
            if first is None:
                break
            for m in self.machines:
                m.run_to(first[0])
            self.now_us = first[0]
            if first[2] is None:
                tm = first[3]
                tm._next = tm._next + tm._period if tm._mode == Timer.PERIODIC else None
                tm._callback(tm)
            else:
                self._irqs.remove(first)
                first[2](first[3])
        for m in self.machines:
            m.run_to(t_us)
        self.now_us = t_us


HW = _HW("rp2")


def sim_reset(chip="rp2"):
    """Forget every pin, PWM and state machine; start a fresh chip at t = 0."""
    global HW
    HW = _HW(chip)
    return HW


def hw():
    return HW


# --------------------------------------------------------------------------- Pin
class Pin:
    IN = 0
    OUT = 1
    OPEN_DRAIN = 2
    ALT = 3
    PULL_UP = 1
    PULL_DOWN = 2
    IRQ_FALLING = 4
    IRQ_RISING = 8

    def __init__(self, id, mode=-1, pull=-1, value=None, **kw):
        if isinstance(id, Pin):
            id = id.id
        if not isinstance(id, int) or id not in HW.chip.gpios:
            raise ValueError("invalid pin %r: %s has no such GPIO" % (id, HW.chip.name))
        if HW.chip.name == "esp32" and id in _ESP32_FLASH:
            raise ValueError("GPIO %d drives the ESP32's flash" % id)
        self.id = id
        self._mode = Pin.IN
        self._pull = None
        self._handler = None
        self._trigger = 0
        self._hard = False
        HW.pins[id] = self
        self.init(mode, pull, value)

    def init(self, mode=-1, pull=-1, value=None, **kw):
        if mode != -1:
            if mode not in (Pin.IN, Pin.OUT, Pin.OPEN_DRAIN, Pin.ALT):
                raise ValueError("invalid pin mode %r" % mode)
            if mode in (Pin.OUT, Pin.OPEN_DRAIN) and self.id in HW.chip.input_only:
                raise ValueError("GPIO %d is input-only" % self.id)
            self._mode = mode
        if pull != -1:
            if pull not in (None, Pin.PULL_UP, Pin.PULL_DOWN):
                raise ValueError("invalid pull %r" % pull)
            if pull is not None and self.id in HW.chip.input_only:
                raise ValueError("GPIO %d has no internal pull resistors" % self.id)
            self._pull = pull
        if value is not None:
            self.value(value)
        if self._mode == Pin.OUT and self.id not in HW.out:
            HW.out[self.id] = 0
        elif self._mode == Pin.IN:
            HW.out.pop(self.id, None)

    def value(self, v=None):
        if v is None:
            if self._mode == Pin.OUT and self.id not in HW.ext:
                return HW.out.get(self.id, 0)
            HW.poll()
            return HW.level(self.id)
        if self._mode == Pin.OUT or self._mode == Pin.OPEN_DRAIN:
            HW.out[self.id] = 1 if v else 0
        return None

    def __call__(self, v=None):
        return self.value(v)

    def on(self):
        self.value(1)

    def off(self):
        self.value(0)

    def irq(self, handler=None, trigger=IRQ_FALLING | IRQ_RISING, hard=False, **kw):
        if trigger & ~(Pin.IRQ_FALLING | Pin.IRQ_RISING):
            raise ValueError("invalid trigger %r" % trigger)
        self._handler = handler
        self._trigger = trigger
        self._hard = hard
        return None

    def __repr__(self):
        return "Pin(%d)" % self.id


class Signal:
    def __init__(self, pin, invert=False):
        self.pin = pin
        self.invert = invert

    def value(self, v=None):
        if v is None:
            return self.pin.value() ^ (1 if self.invert else 0)
        self.pin.value((1 if v else 0) ^ (1 if self.invert else 0))

    def on(self):
        self.value(1)

    def off(self):
        self.value(0)


# --------------------------------------------------------------------------- PWM
def _slice(gpio):
    return (gpio >> 1) & 7


class PWM:
    def __init__(self, dest, freq=None, duty_u16=None, duty_ns=None, invert=False, **kw):
        pin = dest if isinstance(dest, Pin) else Pin(dest)
        if pin.id in HW.chip.input_only:
            raise ValueError("GPIO %d is input-only: no PWM" % pin.id)
        if duty_u16 is not None and duty_ns is not None:
            raise ValueError("give duty_u16 or duty_ns, not both")
        self.pin = pin
        self.gpio = pin.id
        self._freq = None
        self._u16 = 0            # duty as the chip holds it (fraction of 65536)
        self._ns = None          # duty_ns as set, while the frequency is unchanged
        self.invert = bool(invert)
        self.alive = True
        old = HW.pwms.get(self.gpio)
        if old is not None:
            old.alive = False
        if HW.chip.name == "esp32" and len(HW.pwms) >= _ESP32_CHANNELS:
            raise ValueError("out of PWM channels (%d)" % _ESP32_CHANNELS)
        HW.pwms[self.gpio] = self
        if freq is not None:
            self.freq(freq)
        elif HW.chip.slices:
            mate = HW.pwms.get(self.gpio ^ 1)
            if mate is not None and mate.alive:
                self._freq = mate._freq
        if duty_u16 is not None:
            self.duty_u16(duty_u16)
        if duty_ns is not None:
            self.duty_ns(duty_ns)

    def _live(self):
        if not self.alive:
            raise ValueError("PWM on GPIO %d was deinit'd" % self.gpio)

    def freq(self, f=None):
        self._live()
        if f is None:
            if self._freq is None:
                raise ValueError("PWM on GPIO %d: frequency never set" % self.gpio)
            return self._freq
        if not isinstance(f, int):
            raise TypeError("freq must be an int, got %r" % (f,))
        if not HW.chip.fmin <= f <= HW.chip.fmax:
            raise ValueError("freq %d Hz is outside %s's %d..%d Hz" % (f, HW.chip.name, HW.chip.fmin, HW.chip.fmax))
        if HW.chip.slices:
            mate = HW.pwms.get(self.gpio ^ 1)
            if mate is not None and mate.alive and mate._freq is not None and mate._freq != f:
                raise ValueError("GPIO %d and GPIO %d share PWM slice %d: %d Hz and %d Hz cannot coexist"
                                 % (self.gpio, mate.gpio, _slice(self.gpio), f, mate._freq))
        else:
            freqs = []
            for g in HW.pwms:
                p = HW.pwms[g]
                if p is not self and p._freq is not None and p._freq not in freqs:
                    freqs.append(p._freq)
            if f not in freqs and len(freqs) >= _ESP32_TIMERS:
                raise ValueError("out of LEDC timers: %d frequencies in use" % len(freqs))
        self._freq = f
        if self._ns is not None and self._ns > self.period_ns():
            self._ns = None
        return None

    def period_ns(self):
        return 1000000000 // self.freq()

    def duty_u16(self, v=None):
        self._live()
        if v is None:
            return self._u16
        if not isinstance(v, int):
            raise TypeError("duty_u16 must be an int, got %r" % (v,))
        if not 0 <= v <= 65535:
            raise ValueError("duty_u16 %d is outside 0..65535" % v)
        self._u16 = v
        self._ns = None
        return None

    def duty_ns(self, v=None):
        self._live()
        if v is None:
            if self._ns is not None:
                return self._ns
            return self._u16 * self.period_ns() // 65535
        if not isinstance(v, int):
            raise TypeError("duty_ns must be an int, got %r" % (v,))
        per = self.period_ns()
        if not 0 <= v <= per:
            raise ValueError("duty_ns %d is outside 0..%d (the period at %d Hz)" % (v, per, self._freq))
        self._ns = v
        self._u16 = v * 65535 // per
        return None

    def deinit(self):
        if self.alive and HW.pwms.get(self.gpio) is self:
            del HW.pwms[self.gpio]
        self.alive = False

    # ---- what the plant reads
    def high_ns(self):
        """Length of the high part of each period, in ns (after inversion)."""
        if not self.alive or self._freq is None:
            return 0
        per = 1000000000 // self._freq
        h = self._ns if self._ns is not None else self._u16 * per // 65535
        return per - h if self.invert else h

    def fraction(self):
        """Duty as a fraction 0..1 of the period (after inversion)."""
        if not self.alive or self._freq is None:
            return 0.0
        return self.high_ns() / (1000000000.0 / self._freq)


# --------------------------------------------------------------------------- Timer
class Timer:
    ONE_SHOT = 0
    PERIODIC = 1

    def __init__(self, id=-1, **kw):
        self.id = id
        self._next = None
        self._callback = None
        self._period = 0          # us
        self._mode = Timer.PERIODIC
        if kw:
            self.init(**kw)

    def init(self, mode=1, freq=None, period=None, callback=None, **kw):
        if freq is not None:
            if not freq > 0:
                raise ValueError("freq must be > 0")
            per_us = int(1000000 / freq + 0.5)
        elif period is not None:
            if not period > 0:
                raise ValueError("period must be > 0")
            per_us = int(period * 1000 + 0.5)
        else:
            raise ValueError("give freq or period")
        if per_us < 1:
            raise ValueError("period below the simulated clock's 1 us")
        self._mode = mode
        self._period = per_us
        self._callback = callback
        self._next = HW.now_us + per_us
        if self not in HW.timers:
            HW.timers.append(self)

    def deinit(self):
        self._next = None
        if self in HW.timers:
            HW.timers.remove(self)


# --------------------------------------------------------------------------- Encoder
class Encoder:
    """machine.Encoder (ESP32 PCNT): counts quadrature edges of phase_a/phase_b in hardware."""

    def __init__(self, id, phase_a=None, phase_b=None, **kw):
        if HW.chip.name != "esp32":
            raise ValueError("machine.Encoder: not on %s" % HW.chip.name)
        if not 0 <= id <= 7:
            raise ValueError("Encoder id %r: the ESP32 has PCNT units 0..7" % id)
        self.id = id
        self._count = 0
        self._a = None
        self._b = None
        self._last = -(1 << 30)   # us of the last edge
        self.lost = 0            # edges dropped by the glitch filter (for tests)
        if phase_a is not None:
            self.init(phase_a, phase_b, **kw)

    def init(self, phase_a, phase_b, phases=1, filter_ns=0, **kw):
        if phases not in (1, 2, 4):
            raise ValueError("phases must be 1, 2 or 4")
        if not 0 <= filter_ns <= 12787:   # 1023 APB cycles at 80 MHz
            raise ValueError("filter_ns %r is outside 0..12787" % filter_ns)
        self._a = phase_a.id if isinstance(phase_a, Pin) else phase_a
        self._b = phase_b.id if isinstance(phase_b, Pin) else phase_b
        self._phases = phases
        self._filter_ns = filter_ns
        self._sa = HW.level(self._a)
        self._sb = HW.level(self._b)
        self._sub = 0
        self._count = 0
        if self not in HW.encoders:
            HW.encoders.append(self)

    def deinit(self):
        if self in HW.encoders:
            HW.encoders.remove(self)

    def value(self, v=None):
        HW.poll()
        c = self._count
        if v is not None:
            self._count = v
        return c

    def _edge(self, gpio, level, t):
        if gpio != self._a and gpio != self._b:
            return
        if (t - self._last) * 1000 < self._filter_ns:
            self.lost += 1
            self._last = t
            return
        self._last = t
        if gpio == self._a:
            d = 1 if level != self._sb else -1
            self._sa = level
        else:
            d = 1 if level == self._sa else -1
            self._sb = level
        # 4 edges a cycle; phases=1 counts one of them, 2 two of them
        self._sub += d
        step = 4 // self._phases
        while self._sub >= step:
            self._sub -= step
            self._count += 1
        while self._sub <= -step:
            self._sub += step
            self._count -= 1


# --------------------------------------------------------------------------- misc
def freq(f=None):
    if f is None:
        return HW.chip.clock
    return None


def idle():
    return None


def disable_irq():
    return 0


def enable_irq(state=0):
    return None


def unique_id():
    return b"\x52\x57\x53\x49\x4d\x00\x00\x01"


def reset():
    raise SystemExit("machine.reset()")


def soft_reset():
    raise SystemExit("machine.soft_reset()")


def sim_now_us():
    return HW.now_us
