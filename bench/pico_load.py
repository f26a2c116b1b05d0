# pico_load.py - the firmware's share of each control period on a board, measured in main.run.
#
# Runs on the board (host/bench_pico.py sends it to the emulated Pico's raw REPL): main.boot()
# builds the real Board (PWM slices, the PIO encoder), then main.run() runs as it always does,
# with its sleep and App.step / App.fast wrapped to time them. busy = the period minus the
# time main.run slept: the control cycle, ten axis updates, the serial poll and any garbage
# collection they triggered. Commands are fed between cycles, as if from the serial line.
# Prints `LOAD case periods busy_mean busy_max step_med_us fast_med_us` per case and
# `BENCH gc_collect us -1 - -` (one full collection of the booted firmware's heap).
import gc

import time

import main

ticks_us = time.ticks_us
diff = time.ticks_diff


class Done(Exception):
    pass


def median(xs):
    s = sorted(xs)
    return s[len(s) // 2] if s else 0


def case(name, setup, renew, state, periods, a, b):
    """Run main.run until `periods` cycles in `state` were timed; print the LOAD line."""
    acc = {"slept": 0, "k": 0, "t": None, "busy": [], "step": [], "fast": [], "setup": list(setup)}
    step0 = a.step
    fast0 = a.fast
    sleep0 = main.sleep_us

    def sleep(us):
        t0 = ticks_us()
        sleep0(us)
        acc["slept"] += diff(ticks_us(), t0)

    def fast(dt):
        t0 = ticks_us()
        fast0(dt)
        acc["fast"].append(diff(ticks_us(), t0))

    def step(dt):
        now = ticks_us()
        k = acc["k"]
        acc["k"] = k + 1
        if acc["setup"] and a.state == "Idle":      # the setup, once the arm stands still
            for c in acc["setup"]:
                a.feed(c)
            acc["setup"] = []
        elif not acc["setup"]:
            for c in renew(a, k):
                a.feed(c)
        measuring = a.state == state
        if acc["t"] is not None and measuring:
            acc["busy"].append(diff(now, acc["t"]) - acc["slept"])
        acc["t"] = now
        acc["slept"] = 0
        t0 = ticks_us()
        step0(dt)
        if measuring:
            acc["step"].append(diff(ticks_us(), t0))
        acc["off"] = 0 if measuring else acc.get("off", 0) + 1
        if len(acc["busy"]) >= periods or k > 3000 or (acc["busy"] and acc["off"] > 25):
            raise Done()

    a.step = step
    a.fast = fast
    main.sleep_us = sleep
    try:
        c = a.params.get("control", {})
        main.run(a, b, c.get("rate_hz", 50), c.get("axis_rate_hz", 500), 0)
    except Done:
        pass
    finally:
        a.step = step0
        a.fast = fast0
        main.sleep_us = sleep0
    period = 1000000 // a.params.get("control", {}).get("rate_hz", 50)
    busy = acc["busy"]
    mean = sum(busy) / len(busy) / period if busy else 0.0
    peak = max(busy) / period if busy else 0.0
    print("LOAD %s %d %.4f %.4f %d %d" % (name, len(busy), mean, peak, median(acc["step"]),
                                          median(acc["fast"][-len(busy) * 10:])))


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
