# board_irq.py - quadrature decoding in pin IRQs: board.py's encoder where no counter hardware is reachable.
#
# Part of the board layer (board.py falls back to it, with a warning, on an ESP32 whose
# MicroPython has no machine.Encoder): a board with a counter never loads it.
import machine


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
