# pico_load.py - the firmware's share of each control period on a board, measured in main.run.
#
# Runs on the board (host/bench_pico.py sends it to the emulated Pico's raw REPL): main.boot()
# builds the real Board (PWM slices, the PIO encoder), then main.run() runs as it always does,
# with its sleep and App.step wrapped. busy = the period minus the sleep main.run asked for
# (an oversleep counts as busy) and minus the wrapper's own time: the control cycle, ten axis
# updates, the serial poll, the commands fed and any garbage collection they triggered. Commands are fed between cycles, as if from the serial
# line. App.axis_update is timed only in every 4th period (TIMED), whose busy is not counted, so the
# timing of 500 calls a second does not load the periods that are.
# Prints per case
#   LOAD case periods busy_mean busy_max step_med_us fast_med_us step_mean_us fast_mean_us
#        plan_periods gc_periods worst_step_us worst_gc worst_plan fast_per_period
# (plan_periods, gc_periods: the periods that checked line points, that collected garbage;
# worst_*: the control cycle of the busiest period, and whether it collected or planned;
# fast_per_period: axis updates per timed period, 10 unless long control cycles delay them)
# and `BENCH gc_collect us -1 - -` (one full collection of the booted
# firmware's heap).
import gc

import time

import main

ticks_us = time.ticks_us
diff = time.ticks_diff
TIMED = 4


class Done(Exception):
    pass


class Acc:
    """One case's figures (attributes: cheaper on a board than a dict's keys)."""

    def __init__(self, setup):
        self.slept = 0
        self.k = 0
        self.t = None
        self.off = 0
        self.setup = list(setup)
        self.busy = []          # (busy us, step us, planned, collected) per counted period
        self.fast = []
        self.steps = []
        self.timed_n = 0        # periods whose axis updates were timed


def median(xs):
    s = sorted(xs)
    return s[len(s) // 2] if s else 0


def case(name, setup, renew, state, periods, a, b):
    """Run main.run until `periods` cycles in `state` were counted; print the LOAD line."""
    acc = Acc(setup)
    step0 = a.step
    fast0 = a.axis_update
    sleep0 = main.sleep_us

    def sleep(us):
        acc.slept += us
        sleep0(us)

    def fast(us):
        t0 = ticks_us()
        fast0(us)
        acc.fast.append(diff(ticks_us(), t0))

    def step(dt):
        now = ticks_us()
        t_in = now
        k = acc.k
        acc.k = k + 1
        free = gc.mem_free()
        f0 = ticks_us()                          # feeding is the firmware's work: counted
        if acc.setup and a.state == "Idle":      # the setup, once the arm stands still
            for c in acc.setup:
                a.feed(c)
            acc.setup = []
        elif not acc.setup:
            for c in renew(a, k):
                a.feed(c)
        fed = diff(ticks_us(), f0)
        measuring = a.state == state
        timed = k % TIMED == TIMED - 1           # this period's axis updates are timed
        collected = free > acc.free       # the heap gained since the last period began
        acc.free = free
        if acc.t is not None and measuring and not acc.timed:
            acc.busy.append((diff(now, acc.t) - acc.slept - acc.own, acc.last, acc.planned,
                             collected))
        acc.t = now
        acc.slept = 0
        acc.timed = timed
        a.axis_update = fast if timed and measuring else fast0
        if timed and measuring:
            acc.timed_n += 1
        planned = a.job is not None
        t0 = ticks_us()
        step0(dt)
        t1 = ticks_us()
        acc.last = diff(t1, t0)
        acc.planned = planned
        if measuring:
            acc.steps.append(acc.last)
        acc.off = 0 if measuring else acc.off + 1
        if len(acc.busy) >= periods or k > 4000 or (acc.busy and acc.off > 25):
            raise Done()
        # this wrapper's own time, not the firmware's: all of it but step0 and the feeding
        acc.own = diff(t0, t_in) - fed + diff(ticks_us(), t1)

    acc.timed = False
    acc.own = 0
    acc.last = 0
    acc.planned = False
    acc.free = gc.mem_free()
    a.step = step
    main.sleep_us = sleep
    try:
        c = a.params().get("control", {})
        main.run(a, b, c.get("rate_hz", 50), c.get("axis_rate_hz", 500), 0)
    except Done:
        pass
    finally:
        a.step = step0
        a.axis_update = fast0
        main.sleep_us = sleep0
    period = 1000000 // a.params().get("control", {}).get("rate_hz", 50)
    busy = [r[0] for r in acc.busy]
    n = len(busy)
    worst = max(acc.busy) if acc.busy else (0, 0, False, False)
    fast = acc.fast
    print("LOAD %s %d %.4f %.4f %d %d %d %d %d %d %d %d %d %.2f" % (
        name, n, sum(busy) / n / period if n else 0.0, worst[0] / period,
        median(acc.steps), median(fast), sum(acc.steps) // max(1, len(acc.steps)),
        sum(fast) // max(1, len(fast)), sum(1 for r in acc.busy if r[2]),
        sum(1 for r in acc.busy if r[3]), worst[1], worst[3], worst[2],
        len(fast) / max(1, acc.timed_n)))


a, b = main.boot()
gc.collect()
t0 = ticks_us()
gc.collect()
print("BENCH gc_collect %.2f -1 - -" % diff(ticks_us(), t0))


def jog_renew(a, k):
    # a continuous Cartesian jog, renewed every 10 cycles (a console holds a key), +x then -x,
    # once the move to the start pose is over
    if k % 10 == 0 and a.state in ("Idle", "Jog"):
        return (b"JOGV X 10\n" if (k // 60) % 2 == 0 else b"JOGV X -10\n",)
    return ()


case("jogging", (b"MOVEJ 0 0 0 0 30 0\n",), jog_renew, "Jog", 150, a, b)
a.feed(b"\x85")
case("line", (b"LINE 10 100 90\n", b"LINE -20 90 70\n", b"LINE 0 110 75\n"),
     lambda a, k: (), "Run", 150, a, b)
