# board_pio.py - the rp2 quadrature counter on a PIO state machine: board.py's encoder on a Pico.
#
# Part of the board layer (board.py makes it when the board is an rp2: an ESP32 never loads
# it); machine and rp2 are the chip's, or sim/'s under CPython and the unix port.
from array import array

import machine
import rp2

from compat import const

OFFSET = const(0x20000000)   # the PIO count starts here: raw values stay small ints on the chip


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
