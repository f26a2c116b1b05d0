# qemu_load.py - the firmware's share of each 20 ms period on the qemu board, the arm's plant on its pins.
#
# Sent by `python -m host.bench --target qemu` to the qemu board's raw REPL (-icount: a us is
# 125 instructions). main.boot() on the simulated arm (bench/boardrig.py); each period is ten
# axis updates (App.axis_update, 500 Hz) and one control cycle (App.step, 50 Hz), as main.run calls
# them, the plant advancing in between (not timed). The firmware's calls run with the
# collector off, so a period's figure is its own work; the garbage they leave is collected
# while the plant runs, and its share comes from the bytes (host/bench.py). Cases: jogging
# (JOGV X +-10, renewed every 10 cycles as a console holding a key) and lines (four LINEs,
# each checked a slice a cycle, then played).
# The simulated board's stand-ins for the chip (machine.PWM, machine.Pin, rp2.StateMachine
# with its PIO emulator: C and hardware on a board) run in Python here. So everything runs
# twice: once as it is, once with those methods timed, and the time inside them is taken
# off the first run's figures (see report()). Prints per case
#   PERIOD case periods mean_us median_us worst_us step_mean_us fast_mean_us bytes_mean
#          plan_periods worst_planned sim_mean_us
# (times: the firmware's own, a period's, the control cycle's and one axis update's;
# plan_periods: the periods with a line being checked, whose planning slice is in the
# figure; bytes per period, including what the stand-ins allocate; sim_mean_us: the
# stand-ins' time per period, taken off).
import gc

import time

import boardrig
import machine
import rp2

ticks_us = time.ticks_us
diff = time.ticks_diff
ROOM = 64 * 1024     # collect (untimed) before a firmware call when less than this is free
SIM = [0]            # us spent inside the stand-ins while they are timed
STANDINS = ((machine.PWM, ("duty_u16", "duty_ns")), (machine.Pin, ("value",)),
            (rp2.StateMachine, ("rx_fifo", "get")))


def _timed(f):
    def w(self, v=None):
        t0 = ticks_us()
        r = f(self) if v is None else f(self, v)
        SIM[0] += diff(ticks_us(), t0)
        return r
    return w


def _off():
    if gc.mem_free() < ROOM:
        gc.collect()
    gc.disable()


def _call(fn, arg):
    # one firmware call with the collector off: (us it took, bytes it allocated)
    _off()
    m0 = gc.mem_alloc()
    t0 = ticks_us()
    fn(arg)
    d = diff(ticks_us(), t0)
    by = gc.mem_alloc() - m0
    gc.enable()
    return d, by


def period(r, acc):
    # one period: the plant and ten axis updates, then the control cycle
    a = r.app
    p = r.plant
    s0 = SIM[0]
    fast_us = 0
    by = 0
    for _ in range(boardrig.AXIS_PERIODS):
        p.advance(boardrig.AXIS_DT)
        r.t_us += 2000
        d, b = _call(a.axis_update, boardrig.AXIS_US)
        by += b
        fast_us += d
    planned = a.job is not None
    s1 = SIM[0]
    step_us, b = _call(a.step, boardrig.CYCLE_DT)
    by += b
    acc.append((step_us + fast_us, step_us, fast_us, by, planned, SIM[0] - s1, s1 - s0))


def jogging(r, n=150):
    a = r.app
    r.send("MOVEJ 0 0 0 0 30 0")
    r.run_until_idle()
    acc = []
    k = 0
    while len(acc) < n:
        if k % 10 == 0:
            r.send(b"JOGV X 10\n" if (k // 60) % 2 == 0 else b"JOGV X -10\n")
        k += 1
        st = a.state
        period(r, acc)
        if st != "Jog":
            acc.pop()         # the periods before the jog starts
    assert a.state == "Jog", a.status()
    r.send(b"\x85")
    r.run_until_idle()
    return acc


def lines(r):
    a = r.app
    acc = []
    for line in ("LINE 10 100 90", "LINE -20 90 70", "LINE 0 110 75", "LINE 10 100 90"):
        r.send(line)
        for _ in range(1500):
            st = a.state
            period(r, acc)
            if st != "Run" and a.job is None:
                acc.pop()     # neither checking nor playing the line
            if r.idle():
                break
    assert not [s for s in r.out if s.startswith("error")], r.out[-5:]
    return acc


def report(name, acc, sim):
    # acc: the periods as they ran; sim: the same case run again with the stand-ins timed.
    # The mean time inside them comes off the mean, the least off the worst period (so the
    # worst is not understated); the planner's time budget lets the two runs differ by a
    # period or two
    n = len(acc)
    sim_step = sum(x[5] for x in sim) / len(sim)
    sim_fast = sum(x[6] for x in sim) / len(sim)
    sim_least = min(x[5] + x[6] for x in sim)
    tot = sorted(x[0] for x in acc)
    worst = max(acc)
    print("PERIOD %s %d %.1f %.1f %.1f %.1f %.1f %d %d %d %.1f" % (
        name, n, sum(tot) / n - sim_step - sim_fast, tot[n // 2] - sim_step - sim_fast,
        worst[0] - sim_least, sum(x[1] for x in acc) / n - sim_step,
        (sum(x[2] for x in acc) / n - sim_fast) / boardrig.AXIS_PERIODS,
        sum(x[3] for x in acc) // n, sum(1 for x in acc if x[4]), worst[4], sim_step + sim_fast))


def runs():
    r = boardrig.BoardRig("rp2")
    r.app.clock_us = (ticks_us, diff)   # the line planner's budget on the board's clock
    out = (jogging(r), lines(r))
    r = None
    gc.collect()
    return out


plain = runs()
for cls, names in STANDINS:
    for name in names:
        setattr(cls, name, _timed(getattr(cls, name)))
timed = runs()
report("jogging", plain[0], timed[0])
report("line", plain[1], timed[1])
