# benchkit.py - timing and allocation measurement that runs under CPython and MicroPython.
#
# A bench script calls measure() for each case; each prints one line
#   BENCH <name> <median_us> <alloc_bytes|-1> <target_us|-> <target_bytes|->
# that host/bench.py collects from both interpreters into a table (docs/performance.md).
import gc
import sys

import time

MICROPYTHON = sys.implementation.name == "micropython"
# on a board (the qemu board, a Pico): fewer random cases (their tables must fit a small heap
# without fragmenting it) and each case timed with the collector off, after a collection, so
# a figure is the call's own cost; the collection is a case of its own (fw_app gc_collect)
BOARD = MICROPYTHON and sys.platform not in ("linux", "darwin", "win32")
BOARD_CASES = 200
BOARD_JOGS = 60                 # jog cases each keep a Jog object: fewer still



def cases(n, board=None):
    """How many random cases a script draws: n, on a board at most `board` (default
    BOARD_CASES)."""
    if not BOARD:
        return n
    return min(n, BOARD_CASES if board is None else board)

if MICROPYTHON:
    def _now_ns():
        return time.ticks_us() * 1000

    def _diff_ns(a, b):
        return time.ticks_diff(b // 1000, a // 1000) * 1000
else:
    _now_ns = time.perf_counter_ns

    def _diff_ns(a, b):
        return b - a


def median(xs):
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def gc_off(on_board=True):
    """On a board: a full collection, then the collector off, so what follows is timed alone."""
    if BOARD and on_board:
        gc.collect()
        gc.disable()


def gc_on():
    gc.enable()


def measure(name, fn, cases, inner=10, target_us=None, target_bytes=None, cpython_target_us=None,
            nogc=True):
    """Median time per call of fn(*case) over the cases (each timed over `inner` calls), and
    under MicroPython the median bytes allocated per call with the collector disabled.
    nogc=False: a case that allocates more than a board's heap holds, collections included."""
    times = []
    allocs = []
    if BOARD and nogc:
        for case in cases:
            times.append(_board_case(fn, case, inner, allocs))
        report(name, times, allocs, target_us, target_bytes, cpython_target_us)
        return
    for case in cases:
        gc_off(nogc)
        t0 = _now_ns()
        for _ in range(inner):
            fn(*case)
        t1 = _now_ns()
        gc_on()
        times.append(_diff_ns(t0, t1) / inner / 1000.0)
    if MICROPYTHON and nogc:
        for case in cases[:200]:
            gc.collect()
            gc.disable()
            a = gc.mem_alloc()
            fn(*case)
            b = gc.mem_alloc()
            gc.enable()
            allocs.append(b - a)
    report(name, times, allocs, target_us, target_bytes, cpython_target_us)


def _board_case(fn, case, inner, allocs):
    """µs per call of one case on a board, the collector off: a first call, after a
    collection, gives the bytes it allocates (into allocs); then `inner` calls in a row, or,
    when that many would fill half the free heap (a jog step that lands on a joint limit
    allocates ~10x a plain step), each after a collection of its own."""
    gc.collect()
    gc.disable()
    a = gc.mem_alloc()
    fn(*case)
    used = gc.mem_alloc() - a
    gc.enable()
    if len(allocs) < 200:
        allocs.append(used)
    gc.collect()
    if used * inner < gc.mem_free() // 2:
        gc.disable()
        t0 = _now_ns()
        for _ in range(inner):
            fn(*case)
        t1 = _now_ns()
        gc.enable()
        return _diff_ns(t0, t1) / inner / 1000.0
    total = 0
    for _ in range(inner):
        gc.collect()
        gc.disable()
        t0 = _now_ns()
        fn(*case)
        t1 = _now_ns()
        gc.enable()
        total += _diff_ns(t0, t1)
    return total / inner / 1000.0


def report(name, times_us, allocs=None, target_us=None, target_bytes=None, cpython_target_us=None):
    """Print the BENCH line of measurements taken by the caller (µs per call, bytes)."""
    if MICROPYTHON:
        alloc = median(allocs) if allocs else -1
        tu = target_us
        tb = target_bytes
    else:
        alloc = -1
        tu = cpython_target_us
        tb = None
    print("BENCH %s %.2f %d %s %s" % (name, median(times_us), alloc,
                                       "-" if tu is None else tu, "-" if tb is None else tb))


def clock():
    """(now_ns, diff_ns) for callers that time their own loops."""
    return _now_ns, _diff_ns


def lcg(seed):
    """A tiny deterministic generator (same numbers in both interpreters)."""
    state = [seed & 0x7FFFFFFF]

    def rnd():
        state[0] = (1103515245 * state[0] + 12345) & 0x7FFFFFFF
        return state[0] / 2147483648.0
    return rnd
