# boardrig.py - the firmware booted by main.boot(), as on a board, on the simulated arm in simulated time.
#
# For the scripts that run on the qemu board (board_memory.py, board_soak.py, fw_app.py's line
# cycle): the plant (sim/plant.py, frozen into the qemu build) is built first, as
# sim/vboard_boot.py does, then main.boot() reads the flash and makes the App; its clocks are
# the rig's (now_ms, clock_us), so a cycle is exactly 20 ms of plant time.
#
#   r = BoardRig("rp2")        # a Pico's pins (PIO encoder); "esp32": PCNT
#   r.send("MOVEJ 0 0 0 0 30 0"); r.run_until_idle()
#   r.cycle()                  # 10 axis periods of 2 ms (500 Hz), then the 50 Hz control cycle
#   live()                     # gc.collect(); gc.mem_alloc()
import gc
import json

import plant as _plant

AXIS_PERIODS = 10          # 500 Hz axis loop in a 50 Hz control cycle (shared_params control)
AXIS_DT = 0.002
AXIS_US = 2000                 # what main.run hands App.axis_update at 500 Hz
CYCLE_DT = 0.02


def _ticks_diff(a, b):
    return a - b


def live():
    """Bytes live on the heap after a full collection."""
    gc.collect()
    return gc.mem_alloc()


class BoardRig:
    """The plant at once (with its own copy of the parameters, as sim/vboard_boot.py); the
    firmware when boot() is called (or at once unless boot=False)."""

    def __init__(self, chip="rp2", path="shared_params.json", keep=200, boot=True):
        self.t_us = 0
        self.out = []
        self.keep = keep
        self.seen = 0
        self.path = path
        self.app = self.board = None
        # the file as it is (the firmware checks it at boot): the rig loads none of the
        # firmware's modules, so what they cost is all the firmware's, qstrs included
        with open(path) as f:
            self.plant = _plant.Plant(json.loads(f.read()), chip, h=1e-3)
        if boot:
            self.boot()

    def boot(self):
        import main
        self.app, self.board = main.boot(self.path, self.write, now_ms=self.ticks_ms,
                                         clock_us=(self.ticks_us, _ticks_diff))
        self.app.banner()

    def ticks_ms(self):
        return self.t_us // 1000

    def ticks_us(self):
        return self.t_us

    def write(self, line):
        """The App's serial output: the last `keep` lines are kept."""
        self.seen += 1
        out = self.out
        out.append(line)
        if len(out) > self.keep:
            del out[0]

    def send(self, data):
        if isinstance(data, str):
            data = data.encode() + b"\n"
        self.app.feed(data)

    def cycle(self):
        a = self.app
        p = self.plant
        for _ in range(AXIS_PERIODS):
            p.advance(AXIS_DT)
            self.t_us += 2000
            a.fast_us(AXIS_US)
        a.step(CYCLE_DT)

    def cycles(self, n):
        for _ in range(n):
            self.cycle()

    def idle(self):
        a = self.app
        return a.state == "Idle" and a.idle()

    def run_until_idle(self, limit=1500):
        for n in range(limit):
            self.cycle()
            if self.idle():
                return n
        raise AssertionError("not idle after %d cycles: %s" % (limit, self.app.status()))

    def answers(self):
        """The 'ok' / 'error:N' lines so far, and forget the output."""
        got = [s for s in self.out if s == "ok" or s.startswith("error:")]
        del self.out[:]
        return got
