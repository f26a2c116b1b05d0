# fw_app.py - benchmark of one full control cycle while jogging and while running a line, the
# axis loop, and one full garbage collection with the firmware booted.
#
# The firmware runs on the simulated board (sim/machine.py) with no plant advancing, so the
# time is the firmware's own: App.step(0.02) (continuous jog step with its singularity and
# limit checks, five servo updates; or the next point of a straight line) plus one
# App.axis_update(1000) (the l2 position loop, in whole µs, as main.run calls it).
import gc

import app as _app
import axis as _axis
import benchkit
import board as _board
import machine
import params as _params
import persist
import servo as _servo


class _NoFS(persist._OS):
    def open(self, path, mode):
        raise OSError("no flash in the benchmark")

    def exists(self, path):
        return False


p = _params.load("shared_params.json")
machine.sim_reset("rp2")
b = _board.Board(p, "rp2")
servos = {}
for j in p["joints"]:
    if j["type"] == "revolute":
        servos[j["name"]] = _servo.from_params(b.servo_pwm[j["name"]], p, j["name"])
ax = _axis.from_params(b.motor, b.encoder, b.endstop, p)
t = [0]
out = []
a = _app.App(p, servos, ax, out.append, lambda: t[0], fs=_NoFS())
a.feed(b"MOVEJ 0 0 0 0 30 0\n")
for _ in range(200):
    a.step(0.02)
    t[0] += 20
now, diff = benchkit.clock()
times = []
allocs = []
for k in range(1200):
    if k % 10 == 0:       # renew the continuous jog (not timed): +10 mm/s, then -10 mm/s
        a.feed(b"JOGV X 10\n" if (k // 60) % 2 == 0 else b"JOGV X -10\n")
    if benchkit.MICROPYTHON and k % 3 == 0:
        gc.collect()
        gc.disable()
        m0 = gc.mem_alloc()
        a.step(0.02)
        a.axis_update(1000)
        allocs.append(gc.mem_alloc() - m0)
        gc.enable()
    else:
        benchkit.gc_off()
        t0 = now()
        a.step(0.02)
        a.axis_update(1000)
        times.append(diff(t0, now()) / 1000.0)
        benchkit.gc_on()
    t[0] += 20
assert a.state == "Jog", a.status()
benchkit.report("control_cycle_jogging", times, allocs, target_us=150, target_bytes=10240)
times = []
allocs = []
for _ in range(10):        # 10 groups of 20 updates (a board's heap holds 20 updates' garbage)
    benchkit.gc_off()
    t0 = now()
    for _ in range(20):
        a.axis_update(1000)
    times.append(diff(t0, now()) / 1000.0 / 20)
    benchkit.gc_on()
    if benchkit.MICROPYTHON:
        gc.collect()
        gc.disable()
        m0 = gc.mem_alloc()
        a.axis_update(1000)
        allocs.append(gc.mem_alloc() - m0)
        gc.enable()
benchkit.report("axis_loop", times, allocs)

# a straight line playing: 40 mm back and forth, each line planned (not timed), then its
# cycles timed while it runs (the l2 axis stays put: the lines keep l2)
a.feed(b"\x85")
for _ in range(100):
    a.step(0.02)
    t[0] += 20
times = []
allocs = []
ends = (b"LINE 20 100 60\n", b"LINE -20 100 60\n")
for k in range(6):
    a.feed(ends[k % 2])
    n = 0
    while a.state != "Run" and n < 400:     # planned a few points a cycle, then it plays
        a.step(0.02)
        a.axis_update(1000)
        t[0] += 20
        n += 1
    while a.state == "Run" and len(times) + len(allocs) < 600:
        if benchkit.MICROPYTHON and n % 3 == 0:
            gc.collect()
            gc.disable()
            m0 = gc.mem_alloc()
            a.step(0.02)
            a.axis_update(1000)
            allocs.append(gc.mem_alloc() - m0)
            gc.enable()
        else:
            benchkit.gc_off()
            t0 = now()
            a.step(0.02)
            a.axis_update(1000)
            times.append(diff(t0, now()) / 1000.0)
            benchkit.gc_on()
        t[0] += 20
        n += 1
assert len(times) > 100, (len(times), a.status(), out[-3:])
benchkit.report("control_cycle_line", times, allocs)

# one full collection with all of that live (the heap as the interpreter was started with),
# and what is live and free then (bytes; the time column is 0): how often a board collects
if benchkit.MICROPYTHON:
    times = []
    for _ in range(5):
        t0 = now()
        gc.collect()
        times.append(diff(t0, now()) / 1000.0)
    benchkit.report("gc_collect", times)
    gc.collect()
    benchkit.report("heap_live", [0.0], [gc.mem_alloc()])
    benchkit.report("heap_free", [0.0], [gc.mem_free()])
    import main
    benchkit.report("heap_collect_every", [0.0], [main.collect_every(gc.mem_free())])
