# main.py - boot the arm: parameters, hardware, the app, then the fixed-rate loop on the serial line.
#
# The serial line is the REPL's stdin/stdout (USB CDC on a Pico, UART0 on an ESP32, the
# pseudo-terminal of the virtual board). Ctrl-C raises KeyboardInterrupt, which nothing
# here catches, so mpremote always reaches the REPL. Bad parameters: the error is printed,
# the outputs stay off and main.py returns to the REPL.
import gc
import sys

import time

try:
    import select
except ImportError:  # very old ports
    import uselect as select

PARAMS = "shared_params.json"
# needed at boot only: startup.py (builds the App), params.py (the checks), the calibration
# file's code and the task list's (imported again by CAL and TASK), what the Arm, the Board
# and the l2 axis are made from
_BOOT_ONLY = ("startup", "params", "calibration", "tasks", "arm_setup", "board_pins", "axis_config")
# The collector does not move objects, so whatever is alive at a collection stays where it was
# made. Collected only when the heap is full, the survivors lie all over it and the largest
# free block falls to 1-4 KB with 70 KB free: a file open (littlefs: 1148 B in one piece) then
# fails. So the heap collects early: during the boot once BOOT_SHARE of it was allocated
# (a fraction), then once all but RESERVE bytes of what the boot left free were: a block of
# about RESERVE stays free above the survivors (docs/performance.md, "Fragmentation").
BOOT_SHARE = 4
RESERVE = 32 * 1024

if hasattr(time, "ticks_ms"):
    ticks_ms = time.ticks_ms
    ticks_us = time.ticks_us
    ticks_diff = time.ticks_diff
    sleep_us = time.sleep_us
else:  # CPython, for tools that import this module
    def ticks_ms():
        return int(time.monotonic() * 1000)

    def ticks_us():
        return int(time.monotonic() * 1000000)

    def ticks_diff(a, b):
        return a - b

    def sleep_us(us):
        time.sleep(us / 1e6)


def _write(line):
    # "\n", not "\r\n": a board's stdout (rp2, esp32, qemu) sends each "\n" as "\r\n", so
    # "\r\n" would reach a sender as "\r\r\n"; the virtual board's pty does the same for the
    # unix port (host/vboard.py). GRBL's line end on the wire: "ok\r\n".
    sys.stdout.write(line)
    sys.stdout.write("\n")


def boot(path=PARAMS, write=_write, p=None, fs=None, now_ms=ticks_ms, clock_us=None):
    """Build the App from the parameter file and the board; (None, None), after saying why,
    when the parameters are bad: nothing is started, no output is driven.

    p: parameters already decoded (checked here as the file would be) instead of the file
    at path; fs: persist's file operations for the flash files (None: the board's own);
    now_ms: the millisecond clock; clock_us: (ticks_us, ticks_diff), which bounds line
    planning per cycle (None: the board's). The test rig passes its simulated ones."""
    had = [n for n in _BOOT_ONLY if n in sys.modules]
    heap = hasattr(gc, "threshold")       # (not on CPython)
    if heap:
        gc.collect()
        gc.threshold((gc.mem_free() + gc.mem_alloc()) // BOOT_SHARE)
    try:
        import startup
        return startup.build(path, write, p, fs, now_ms, clock_us or (ticks_us, ticks_diff))
    finally:
        # what only the boot needs is forgotten, unless it was loaded before (a board's RAM)
        for n in _BOOT_ONLY:
            if n not in had and n in sys.modules:
                del sys.modules[n]
        if heap:
            gc.collect()
            gc.threshold(collect_every(gc.mem_free()))


def collect_every(free):
    """The bytes allocated between two collections once booted (gc.threshold), for `free`
    bytes left free by the boot: all but RESERVE, at least half. 200000 -> 167232."""
    return max(free - RESERVE, free // 2)


def run(a, b, rate_hz=50, axis_rate_hz=500, watchdog_ms=0):
    """The control loop: every 1/axis_rate_hz the l2 position loop, every 1/rate_hz a full
    cycle (serial input, motion, servo and axis outputs, housekeeping). Never returns
    except by KeyboardInterrupt (Ctrl-C), which it lets through."""
    import board as _board
    poll = select.poll()
    poll.register(sys.stdin, select.POLLIN)
    rd = sys.stdin.buffer.read
    period = int(1000000 / rate_hz)
    fast = int(1000000 / axis_rate_hz)
    wdt = _board.watchdog(watchdog_ms)
    buf = bytearray(1)
    t_fast = ticks_us()
    t_slow = t_fast
    t_last = t_fast - fast
    a.banner()
    try:
        while True:
            now = ticks_us()
            if ticks_diff(now, t_fast) >= 0:
                # the real time since the last axis update (a slow cycle may have delayed it)
                dt = ticks_diff(now, t_last)
                t_last = now
                upd = a.axis_update       # (read each period: a bench may swap it)
                if upd is not None:
                    try:
                        upd(min(dt, 10 * fast))
                    except Exception as e:    # a bug: hold the arm, alarm, go on answering
                        a.fault(e)
                t_fast += fast
                if ticks_diff(now, t_fast) > 10 * fast:   # fell behind: do not try to catch up
                    t_fast = now + fast
            if ticks_diff(now, t_slow) >= 0:
                n = 0
                while n < 256 and poll.poll(0):
                    c = rd(1)
                    if not c:
                        break
                    buf[0] = c[0]
                    a.feed(buf)
                    n += 1
                a.step(period / 1e6)
                if wdt is not None:
                    wdt.feed()
                t_slow += period
                if ticks_diff(now, t_slow) > 5 * period:
                    t_slow = now + period
            wait = ticks_diff(t_fast, ticks_us())
            if wait > 0:
                sleep_us(wait)
    finally:
        # leaving for the REPL (Ctrl-C) or on an error: the l2 motor coasts (its lead screw
        # holds the carriage); the servos keep their last pulse, so the arm does not drop
        b.motor.coast()


def main():
    a, b = boot()
    if a is None:
        return
    c = a.params().get("control", {})
    run(a, b, c.get("rate_hz", 50), c.get("axis_rate_hz", 500), c.get("watchdog_ms", 0))


if __name__ == "__main__":
    main()
