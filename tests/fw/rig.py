# rig.py - the firmware application on the simulated board, in simulated time (both interpreters).
#
#   r = Rig("movej")                 # a fresh flash folder (a temporary one), plant at l2 = 0
#   r.cmd("MOVEJ 5 0 0 0 0 0")       # -> ["ok"]
#   r.run(1.5)                       # 1.5 s: plant, 1 kHz axis loop, 50 Hz control cycle
#   r.status()                       # the '?' report, parsed: {"state": "Idle", "Q": [...], ...}
#   r.close()                        # the flash folder goes
# The firmware is built by main.boot, as on a board. Files it writes (pose, tasks,
# calibration) go to the rig's flash folder under one temporary folder of this process
# (TMPDIR or /tmp), which cleanup() removes whole: tests/fw/run.py calls it after every
# test, pass or fail, and it runs at exit as well.
import os

import main
import params as _params
import persist
import plant as _plant

_root = []            # the temporary folder of this process, once made


def root():
    """This process's temporary folder for flash folders (made on first use)."""
    if not _root:
        # a board's os has neither getenv nor urandom: its /tmp is on its own flash, one
        # process at a time, so a counter names the folder there
        getenv = getattr(os, "getenv", None)
        base = ((getenv and getenv("TMPDIR")) or "/tmp").rstrip("/")
        urandom = getattr(os, "urandom", None)
        n = 0
        while True:
            # MicroPython has no getpid: a random tag names the folder in both interpreters
            tag = "".join("%02x" % b for b in urandom(6)) if urandom else "b%d" % n
            path = "%s/robotworks_rig_%s" % (base, tag)
            try:
                os.mkdir(path)
                break
            except OSError:
                n += 1
                if n > 1000:
                    raise
        _root.append(path)
    return _root[0]


def folder_of(name):
    """The flash folder of the rig named name."""
    return root() + "/" + name


def wipe(folder):
    """Remove a flash folder and its files (nothing when there is none)."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for n in names:
        os.remove(folder + "/" + n)
    os.rmdir(folder)


def cleanup():
    """Remove every flash folder of this process, and the temporary folder itself."""
    if not _root:
        return
    for n in os.listdir(_root[0]):
        wipe(_root[0] + "/" + n)
    os.rmdir(_root[0])
    del _root[:]


try:
    import atexit
    atexit.register(cleanup)
except ImportError:   # MicroPython: run.py cleans up after every test
    pass


class DirFS(persist._OS):
    """persist's file operations inside one folder (the board's flash)."""

    def __init__(self, base):
        self.base = base

    def _p(self, path):
        return self.base + "/" + path

    def open(self, path, mode):
        return open(self._p(path), mode)

    def rename(self, a, b):
        os.rename(self._p(a), self._p(b))

    def remove(self, path):
        os.remove(self._p(path))

    def exists(self, path):
        try:
            os.stat(self._p(path))
            return True
        except OSError:
            return False

    def listdir(self):
        return sorted(os.listdir(self.base))


class Rig:
    def __init__(self, name, params=None, l2=0.0, keep=False, h=5e-4, clock_us=None):
        """name: the flash folder (keep=True: use what is in it); params: a parameter dict
        (default shared_params.json); l2: where the plant's carriage starts (mm); h: the
        plant's integration step (s); clock_us: (ticks_us, ticks_diff) that bounds line
        planning (default the simulated time, which stands still within a cycle)."""
        self.folder = folder_of(name)
        if not keep:
            wipe(self.folder)
        try:
            os.mkdir(self.folder)
        except OSError:
            pass
        self.fs = DirFS(self.folder)
        self.p = params or _params.load("shared_params.json")
        self.l2 = l2
        self.h = h
        self.out = []
        self.t_ms = 0
        self.clock_us = clock_us or (self.now_us, _diff)
        rate = self.p.get("control", {}).get("axis_rate_hz", 500)
        self.axis_ms = max(1, int(1000 / rate + 0.5))
        self.boot()

    def boot(self):
        """Power-up: a fresh chip and plant, the firmware built by main.boot."""
        self.plant = _plant.Plant(self.p, "rp2", l2=self.l2, h=self.h)
        self.app, self.board = main.boot(write=self.out.append, p=self.p, fs=self.fs, now_ms=self.now,
                                         clock_us=self.clock_us)
        assert self.app is not None, self.out
        self.app.banner()

    def now(self):
        return self.t_ms

    def now_us(self):
        return self.t_ms * 1000

    def tick(self):
        """One axis period (params control.axis_rate_hz, as main.py): the plant, the axis
        loop, and every 20 ms the control cycle."""
        ms = self.axis_ms
        self.plant.advance(ms / 1000.0)
        self.app.fast_us(ms * 1000)
        self.t_ms += ms
        if self.t_ms % 20 == 0:
            self.app.step(0.02)

    def run(self, seconds):
        for _ in range(int(seconds * 1000 / self.axis_ms + 0.5)):
            self.tick()

    def cycles(self, n):
        self.run(0.02 * n)

    def take(self):
        out = self.out[:]
        del self.out[:]
        return out

    def send(self, data):
        if isinstance(data, str):
            data = data.encode()
        self.app.feed(data)

    def cmd(self, line, wait=3.0):
        """Send a line; run until its final line arrives (at most wait s); return all output."""
        self.take()
        self.send(line + "\n")
        t = 0.0
        while not self._final() and t < wait:
            self.cycles(1)
            t += 0.02
        return self.take()

    def _final(self):
        for s in self.out:
            if s == "ok" or s.startswith("error:"):
                return True
        return False

    def status(self):
        self.take()
        self.send(b"?")
        line = self.take()[-1]
        return parse_status(line)

    def wait_idle(self, limit=20.0):
        t = 0.0
        while t < limit:
            self.cycles(5)
            t += 0.1
            if self.app.state == "Idle" and self.app.idle() and self.app.executor.settled():
                return t
        raise AssertionError("not idle after %g s: %s" % (limit, self.app.status()))

    def close(self):
        wipe(self.folder)


def _diff(a, b):
    return a - b


def parse_status(line):
    assert line[0] == "<" and line[-1] == ">", line
    parts = line[1:-1].split("|")
    out = {"state": parts[0]}
    for f in parts[1:]:
        k, v = f.split(":", 1)
        vals = v.split(",")
        try:
            out[k] = [float(x) for x in vals]
        except ValueError:
            out[k] = vals
    return out


def ready(name):
    """A rig with the arm out of the power-up pose's wrist singularity (q5 = 30 deg)."""
    r = Rig(name)
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    r.take()
    return r
