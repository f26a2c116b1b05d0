# board_soak.py - many control cycles of mixed commands on a board: no MemoryError, the heap bounded.
#
# Frozen into the qemu board's build: `import board_soak; board_soak.soak(cycles, chip)`
# (tests/test_qemu_memory.py). The firmware booted by main.boot() on the simulated arm
# (bench/boardrig.py), `cycles` control cycles of 20 ms. Every few cycles, picked by
# a fixed pseudo-random sequence: continuous and incremental jogs (and their cancel), joint
# moves, straight lines, G-code streamed as a sender does (a line when the last one was
# answered), status queries, feed overrides, bad lines. Prints 'SOAK <key> <value>' lines:
# cycles, most live heap (gc.mem_alloc after gc.collect, every 250 cycles), lines answered
# ok / error, internal errors and MemoryErrors seen (both must stay 0), the final state.
# After each of those collections micropython.mem_info(), whose "max free sz" is the largest
# free block (in 16-byte blocks): what a file open or an import can still get in one piece.
import gc

import boardrig
import protocol

try:
    from micropython import mem_info
except ImportError:  # CPython
    def mem_info():
        pass

INTERNAL = "error:%d" % protocol.E_INTERNAL    # an exception in a command (the arm holds)

BAD = ("FROB", "G1 X1e999", "$J=G91 Q1 F100", "MOVEJ 1 2 3", "LINE 1e9 0 0", "G2 X1",
       "JOGV X", "MOVEJ 0 0 0 0 300 0", "TASK GO nowhere", "\x01\x02junk")
GOOD = ("MOVEJ 0 0 0 0 30 0", "MOVEJ 10 3 -10 15 40 -20", "MOVEJ -15 -4 20 -10 50 30",
        "LINE 0 100 80", "LINE 15 95 70", "$J=G91 X2 F300", "$J=G91 Y-2 Z1 F300",
        "JOG J1 5", "JOG Z -3", "TASK SAVE p", "TASK GO p")


class Lcg:
    def __init__(self, seed):
        self.s = seed

    def __call__(self, n):
        self.s = (1103515245 * self.s + 12345) & 0x7FFFFFFF
        return self.s % n


class CountingRig(boardrig.BoardRig):
    """Counts the answers, internal errors (error:211) and MemoryErrors in the output."""

    def __init__(self, chip):
        self.oks = self.errors = self.internal = self.memory = 0
        self.first_bad = None     # the first internal error or MemoryError line, kept as sent
        self.bad_at = 0           # and the simulated time then (us)
        # the last few output lines only: 200 status reports would hold ~30 KB of the heap
        boardrig.BoardRig.__init__(self, chip, keep=5)

    def write(self, line):
        if line == "ok":
            self.oks += 1
        elif line.startswith("error:"):
            self.errors += 1
            if line.startswith(INTERNAL):
                self.internal += 1
                if self.first_bad is None:
                    self.first_bad = line
                    self.bad_at = self.t_us
        if "MemoryError" in line:
            self.memory += 1
            if self.first_bad is None:
                self.first_bad = line
                self.bad_at = self.t_us
        boardrig.BoardRig.write(self, line)


def gcode_block(k):
    """A small G1 zig-zag in relative moves (5 mm each way, so it stays in reach)."""
    return "G1 X%.1f Y%.1f F600" % ((1.0 if (k // 5) % 2 == 0 else -1.0), (0.5 if k % 2 else -0.5))


def soak(cycles=20000, chip="esp32", seed=7):
    rnd = Lcg(seed)
    rig = CountingRig(chip)
    rig.send("MOVEJ 0 0 0 0 30 0")
    rig.run_until_idle()
    most = boardrig.live()
    stream = 0              # G-code lines left to stream
    waiting = False         # a streamed line is not answered yet
    answered = rig.oks + rig.errors
    k = 0
    mem_error = None
    try:
        for k in range(cycles):
            a = rig.app
            if stream and (not waiting or rig.oks + rig.errors > answered):
                answered = rig.oks + rig.errors
                rig.send(gcode_block(stream))
                stream -= 1
                waiting = True
            elif k % 7 == 0:
                pick = rnd(20)
                if pick < 4:
                    rig.send("JOGV %s %d" % ("XYZ"[pick % 3], 8 if rnd(2) else -8))
                elif pick == 4:
                    rig.send(b"\x85")
                elif pick < 8 and a.idle():
                    rig.send(GOOD[rnd(len(GOOD))])
                elif pick < 10:
                    rig.send(BAD[rnd(len(BAD))])
                elif pick < 12:
                    rig.send(b"?")
                elif pick == 12:
                    rig.send(b"\x91" if rnd(2) else b"\x92")    # feed override +10 % / -10 %
                elif pick == 13 and a.idle() and not stream:
                    rig.send("G21 G91")
                    stream = 24
                    waiting = False
                    answered = rig.oks + rig.errors
                elif pick == 14:
                    rig.send(b"!")
                    rig.cycle()
                    rig.send(b"~")
                elif pick == 15 and a.state == "Alarm":
                    rig.send("$X")
            rig.cycle()
            if k % 250 == 0:
                most = max(most, boardrig.live())
                mem_info()
            if stream == 0 and waiting and rig.oks + rig.errors > answered:
                waiting = False
    except MemoryError as e:
        mem_error = "cycle %d: %s" % (k, e)
    print("SOAK cycles %d" % (k + 1))
    print("SOAK most_live %d" % max(most, boardrig.live()))
    print("SOAK heap %d" % (gc.mem_alloc() + gc.mem_free()))
    print("SOAK ok %d" % rig.oks)
    print("SOAK error %d" % rig.errors)
    print("SOAK internal %d" % rig.internal)
    print("SOAK memory_error %d" % (rig.memory + (1 if mem_error else 0)))
    print("SOAK state %s" % rig.app.state)
    if mem_error:
        print("SOAK raised %s" % mem_error)
    if rig.first_bad is not None:
        print("SOAK first_bad %s (at %d ms)" % (rig.first_bad, rig.bad_at // 1000))
    for line in rig.out[-5:]:
        print("SOAK last %s" % line)

