"""The arm on the emulated Pico's pins: sim/plant.py (the one plant model) bridged to PicoChip.

Time goes in chunks of 1 ms of emulated time (CHUNK cycles). For each chunk the plant runs
first, on the chip's outputs as they were at the chunk's start (as Plant.advance reads its
servos and H-bridge once per millisecond anyway), and places its input edges (encoder A/B,
end stop, e-stop) at their exact instants; then the chip runs the chunk with those edges
applied at their cycles, and its outputs at the chunk's end are the plant's for the next one.
So the encoder's edges reach the firmware's PIO program on the cycle they happen, and the
plant sees a pulse or a duty change at most 1 ms late.

sim/plant.py reads the chip through `machine.HW` (sim/machine.py's hook for the simulated
chip): PicoPins stands in for it, built from the pins the chip reports (PWM slice registers,
SIO levels). Nothing of sim/machine.py's mock runs inside the emulated Pico: it runs the
image's real `machine` and `rp2`.

PicoSim is synchronous: a test advances emulated time itself and waits on emulated time
(run_until), so a slow or busy host cannot make it flaky. host/vboard_pico.py puts it on a
pseudo-terminal in real time.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Callable, Iterable

from host.pico_chip import HZ, UF2, PicoChip, Step, cycles

ROOT = Path(__file__).resolve().parent.parent
SIM = ROOT / "sim"
FIRMWARE = ROOT / "firmware"
PARAMS = ROOT / "shared_params.json"
CHUNK = HZ // 1000                     # 1 ms of emulated time
TRACE_PERIOD = 0.02                    # s of plant time between true tool points


def _sim_modules():
    """sim/machine.py and sim/plant.py, imported as the plant expects them (`import machine`)."""
    for p in (str(FIRMWARE), str(SIM)):
        if p not in sys.path:
            sys.path.insert(0, p)
    import machine
    import plant
    if not hasattr(machine, "sim_reset"):
        raise ImportError(f"`machine` is {machine!r}, not sim/machine.py")
    return machine, plant


class PwmView:
    """A chip PWM output as sim/plant.py reads it: _freq (Hz), high_ns(), fraction()."""

    def __init__(self, period_ns: float, high_ns: float, tick_ns: float = 0.0) -> None:
        self.period = period_ns
        self.high = high_ns
        self.tick = tick_ns             # one count of the slice's counter: the resolution
        self._freq = 1e9 / period_ns if period_ns > 0 else None

    def high_ns(self) -> float:
        return self.high

    def fraction(self) -> float:
        return self.high / self.period if self.period > 0 else 0.0


class PicoPins:
    """The emulated chip's pins in the shape of sim/machine.py's HW, which Plant uses."""

    def __init__(self) -> None:
        self.now = 0.0                  # us of emulated time
        self.version = 0
        self.hook = None
        self.out: dict[int, int] = {}   # gpio -> level the chip drives (SIO output)
        self.pwms: dict[int, PwmView] = {}
        self.ext: dict[int, int] = {}   # gpio -> level the plant drives
        self.edges: list[tuple[float, int, int]] = []   # (us, gpio, level) not yet sent

    # ---- what the plant calls
    def pwm_of(self, gpio: int) -> PwmView | None:
        return self.pwms.get(gpio)

    def drive(self, gpio: int, level: int) -> None:
        level = 1 if level else 0
        if self.ext.get(gpio) != level:
            self.ext[gpio] = level
            self.version += 1
            self.edges.append((self.now, gpio, level))

    def release(self, gpio: int) -> None:
        self.ext.pop(gpio, None)

    def run_to(self, t_us: float) -> None:
        if t_us > self.now:
            self.now = t_us

    def poll(self) -> None:
        pass

    # ---- what the bridge calls
    def output(self, gpio: int, desc: dict) -> None:
        """A pin's output as the chip reports it (pico/runner.js pinOutput)."""
        self.pwms.pop(gpio, None)
        self.out.pop(gpio, None)
        pwm = desc.get("pwm")
        if pwm:
            self.pwms[gpio] = PwmView(*(float(v) for v in pwm))
        elif "level" in desc:
            self.out[gpio] = int(desc["level"])


class PicoSim:
    """The emulated Pico with the arm on its pins, on emulated time.

    params: the parameter file the plant is built from (the firmware reads its own from the
    flash, or the frozen default). plant: keyword arguments for sim/plant.py's Plant (e.g.
    supply_V). pose: the arm's joints at the start (deg, l2 mm), as pose.json has them.
    """

    def __init__(self, params: str | Path = PARAMS, uf2: str | Path = UF2,
                 flash_image: str | Path | None = None, plant: dict | None = None,
                 pose: Iterable[float] | None = None, trace: str | Path | None = None,
                 h: float = 1e-4) -> None:
        self.machine, plant_mod = _sim_modules()
        import kinematics
        import params as fw_params
        self.params = fw_params.load(str(params))
        self.pins = PicoPins()
        self._install()
        q = list(pose) if pose is not None else None
        l2 = float(q[1]) if q else 0.0
        self.plant = plant_mod.Plant(self.params, "rp2", l2=l2, h=h, reset=False, **(plant or {}))
        names = [j["name"] for j in self.params["joints"]]
        if q:
            for i, n in enumerate(names):
                s = self.plant.servos.get(n)
                if s is not None:
                    s.servo_deg = float(q[i]) + s.horn
        self.names = names
        self.arm = kinematics.Arm(self.params)
        self.chip = PicoChip(uf2, flash_image)
        self.cycle = 0
        self.serial = bytearray()           # everything the USB CDC sent, from the start
        self.serial_at: list[tuple[int, int]] = []   # (offset into serial, cycle it arrived)
        self.resets: list[tuple[int, str]] = []
        self.edges: list[tuple[int, int, int]] = []  # watched pins
        self.pin_log: list[tuple[int, int, dict]] | None = None   # (cycle, gpio, desc) if on
        self.trace: list[tuple[float, float, float, float]] = []  # t, true tool x y z
        self._trace_file = open(trace, "a") if trace else None
        self._next_trace = 0.0
        self.on_serial: Callable[[bytes], None] | None = None
        self.on_reset: Callable[[str], None] | None = None

    def _install(self) -> None:
        self.machine.HW = self.pins      # the plant reads the chip through machine.HW

    # ------------------------------------------------------------------ time
    @property
    def t(self) -> float:
        """Emulated seconds since power-on."""
        return self.cycle / HZ

    def step(self) -> Step:
        """One chunk (1 ms): the plant, then the chip with the plant's edges."""
        self._install()
        start, until = self.cycle, self.cycle + CHUNK
        self.plant.advance(CHUNK / HZ)
        edges = []
        for t_us, g, lv in self.pins.edges:
            c = int(round(t_us * (HZ / 1e6)))
            edges.append((min(until, max(start, c)), g, lv))
        self.pins.edges.clear()
        edges.sort(key=lambda e: e[0])
        st = self.chip.run(until, edges)
        self.cycle = self.chip.cycle
        self._took(st)
        self._sample()
        return st

    def _took(self, st: Step) -> None:
        for g, desc in st.pins.items():
            self.pins.output(g, desc)
            if self.pin_log is not None:
                self.pin_log.append((self.cycle, g, desc))
        if st.serial:
            self.serial_at.append((len(self.serial), self.cycle))
            self.serial += st.serial
            if self.on_serial is not None:
                self.on_serial(st.serial)
        self.edges += st.edges
        for r in st.resets:
            self.resets.append(r)
            if self.on_reset is not None:
                self.on_reset(r[1])

    def _sample(self) -> None:
        t = self.plant.t
        if t + 1e-9 < self._next_trace:
            return
        self._next_trace = t + TRACE_PERIOD
        x, y, z = self.true_point()
        self.trace.append((t, x, y, z))
        if self._trace_file is not None:
            self._trace_file.write("%.4f %.4f %.4f %.4f\n" % (t, x, y, z))
            self._trace_file.flush()

    def true_q(self) -> list[float]:
        """The arm's true joints (deg, l2 mm): the plant's servo horns and carriage."""
        q = []
        for n in self.names:
            s = self.plant.servos.get(n)
            q.append(self.plant.l2 if s is None else s.angle)
        return q

    def true_point(self) -> tuple[float, float, float]:
        """The true tool point (mm): the DGM of the plant's joints."""
        import kinematics
        q = self.true_q()
        qr = [q[i] if self.names[i] == "l2" else q[i] * kinematics.DEG for i in range(6)]
        x, y, z = self.arm.fk(qr)[1]
        return x, y, z

    def advance(self, seconds: float) -> None:
        """Run for `seconds` of emulated time (whole milliseconds)."""
        end = self.cycle + cycles(seconds)
        while self.cycle < end:
            self.step()

    def run_until(self, pred: Callable[[], bool], timeout: float, what: str = "condition") -> float:
        """Run until pred() holds; the emulated time it took. TimeoutError after `timeout`
        emulated seconds."""
        t0 = self.cycle
        end = t0 + cycles(timeout)
        while not pred():
            if self.cycle >= end:
                raise TimeoutError(f"{what}: not within {timeout:g} s of emulated time "
                                   f"(serial tail {bytes(self.serial[-300:])!r})")
            self.step()
        return (self.cycle - t0) / HZ

    # ------------------------------------------------------------------ serial
    def write(self, data: bytes) -> None:
        """Bytes from the host into the USB CDC, now."""
        self._took(self.chip.write(data))

    def watch(self, gpio: int, on: bool = True) -> None:
        """Record every edge on output pin gpio in self.edges: (cycle, gpio, level)."""
        self._took(self.chip.watch(gpio, on))

    def arrived(self, offset: int) -> int:
        """The cycle at which serial byte `offset` arrived."""
        cyc = 0
        for off, c in self.serial_at:
            if off > offset:
                break
            cyc = c
        return cyc

    def expect(self, pattern: bytes | str, timeout: float, since: int = 0) -> re.Match:
        """Run until the serial output after offset `since` matches the regex; the match."""
        rx = re.compile(pattern.encode() if isinstance(pattern, str) else pattern)
        found: list[re.Match] = []

        def seen() -> bool:
            m = rx.search(bytes(self.serial), since)
            if m:
                found.append(m)
            return bool(m)
        self.run_until(seen, timeout, f"serial {rx.pattern!r}")
        return found[0]

    def command(self, line: str, timeout: float = 5.0) -> str:
        """Send one protocol line, return the lines up to its answer (ok / error:N and its text)."""
        since = len(self.serial)
        self.write(line.encode() + b"\n")
        m = self.expect(rb"(?m)^(ok|error:\d+)( [^\r\n]*)?\r*$", timeout, since)
        return bytes(self.serial[since:m.end()]).decode(errors="replace")

    def status(self, timeout: float = 1.0) -> str:
        """Send `?` and return the status report (<...>)."""
        since = len(self.serial)
        self.write(b"?")
        return self.expect(rb"<[^>\r\n]*>", timeout, since).group().decode()

    def wait_state(self, states: Iterable[str] = ("Idle",), timeout: float = 10.0,
                   poll: float = 0.05) -> str:
        """Poll `?` every `poll` s of emulated time until the state is one of `states`; the
        report. TimeoutError after `timeout` emulated seconds."""
        want = tuple(states)
        end = self.cycle + cycles(timeout)
        while True:
            st = self.status()
            if st[1:].split("|")[0].split(":")[0] in want:
                return st
            if self.cycle >= end:
                raise TimeoutError(f"state {want}: not within {timeout:g} s (last {st})")
            self.advance(poll)

    def exec_raw(self, code: str, timeout: float = 10.0, fresh: bool = False) -> str:
        """Run code at the raw REPL (stopping the firmware); its output. RuntimeError with the
        traceback when it raised. fresh: soft-reset first (an empty heap, no globals left)."""
        since = len(self.serial)
        self.write(b"\r\x03\x03")
        self.advance(0.05)
        self.write(b"\x01")
        self.expect(rb"raw REPL; CTRL-B to exit\r\n>", timeout, since)
        if fresh:
            since = len(self.serial)
            self.write(b"\x04")
            self.expect(rb"soft reboot\r\n[\s\S]*raw REPL; CTRL-B to exit\r\n>", timeout, since)
        since = len(self.serial)
        self.write(code.encode() + b"\x04")
        m = self.expect(rb"OK([\s\S]*?)\x04([\s\S]*?)\x04>", timeout, since)
        out, err = m.group(1).decode(errors="replace"), m.group(2).decode(errors="replace")
        if err.strip():
            raise RuntimeError(err.strip())
        return out

    def resume(self, timeout: float = 3.0) -> None:
        """From the raw REPL back to the firmware: friendly REPL, soft reset, main.py's banner."""
        since = len(self.serial)
        self.write(b"\x02")
        self.expect(rb">>> ", timeout, since)
        self.write(b"\x04")
        self.expect(rb"Grbl 1\.1h", timeout, since)

    # ------------------------------------------------------------------ life cycle
    def state(self) -> dict:
        """The arm's true joints, to start the next run where this one left it."""
        return {"q": self.true_q()}

    def close(self) -> None:
        self.chip.close()
        if self._trace_file is not None:
            self._trace_file.close()
            self._trace_file = None

    def __enter__(self) -> "PicoSim":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_state(path: Path) -> list[float] | None:
    """The joints saved by a previous run (plant.json in a --flash folder), or None."""
    try:
        q = json.loads(Path(path).read_text()).get("q")
    except (OSError, ValueError, AttributeError):
        return None
    if isinstance(q, list) and len(q) == 6 and all(isinstance(v, (int, float)) for v in q):
        return [float(v) for v in q]
    return None
