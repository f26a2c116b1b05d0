"""The Pico image on the emulated RP2040, smoke set (in `make test`; the rest: test_pico_full.py).

build/robotworks-pico.uf2 (make firmware) runs on rp2040js with the arm's plant (sim/plant.py)
on its pins (host/pico_sim.py). Everything waits on emulated time, so a slow or busy host makes
these tests slower, never wrong. A missing image, Node or rp2040js fails them (ChipError names
the command to run); nothing is skipped.
"""
from __future__ import annotations

import json
import math
import re
import subprocess
import time

import numpy as np
import pytest
import serial
from conftest import ROOT, tool

from host import reference as ref
from host.pico_sim import PicoSim
from host.vboard import VBoardProcess

PARAMS = json.loads((ROOT / "shared_params.json").read_text())

# A script for the raw REPL: the firmware's own board.py on the image's real machine and rp2,
# the motor at full effort both ways, then the PIO count
ENCODER_RUN = """
import time, params, board
b = board.Board(params.load())
for e, ms in ((1.0, 250), (-1.0, 450), (1.0, 250), (0.0, 300)):
    if e:
        b.motor.drive(e)
    else:
        b.motor.coast()
    time.sleep_ms(ms)
print('COUNT', b.encoder.count())
"""


def booted(**kw) -> PicoSim:
    """A PicoSim whose firmware has printed its banner."""
    s = PicoSim(**kw)
    try:
        s.expect(rb"Grbl 1\.1h \['\$' for help\]", 3.0)
    except BaseException:
        s.close()
        raise
    return s


@pytest.fixture(scope="module")
def pico():
    s = booted()
    yield s
    s.close()


def joint_tolerance_deg(p: dict, tick_ns: float) -> float:
    """How far a servo horn may end from its command in the plant: the firmware's dead-band
    lead turns after b/16 (docs/hardware.md), plus half a count of the PWM slice (the pulse is
    rounded to it), on the 500-2500 us = 180 deg scale."""
    b = max(m.get("deadband_us", 0.0) for m in p["servo_models"].values())
    return (b / 16 + 0.5 * tick_ns / 1000.0) * 180.0 / 2000.0


def tool_tolerance_mm(p: dict, q: list[float], dq_deg: float, dl2_mm: float) -> float:
    """Worst-case tool point error from joint errors dq_deg (each revolute) and dl2_mm: the
    sum over joints of |column of the position Jacobian| times the joint's error."""
    qr = [v if i == 1 else math.radians(v) for i, v in enumerate(q)]
    J = ref.jacobian_fd(p, qr)[:3]
    err = [dl2_mm if i == 1 else math.radians(dq_deg) for i in range(6)]
    return float(sum(np.linalg.norm(J[:, i]) * err[i] for i in range(6)))


def reference_point(p: dict, q: list[float]) -> np.ndarray:
    qr = [v if i == 1 else math.radians(v) for i, v in enumerate(q)]
    return ref.fkine(p, qr)[:3, 3]


def test_the_image_boots_its_frozen_firmware_on_the_real_port(pico):
    out = pico.exec_raw(
        "import sys, gc, machine, params, board\n"
        "gc.collect()\n"
        "print(sys.implementation._machine)\n"
        "print(1/3)\n"
        "import os\n"
        "print(sorted(os.listdir()))\n"
        "print(hasattr(machine, 'HW'), hasattr(machine, 'sim_reset'))\n"
        "print(gc.mem_free() + gc.mem_alloc())\n"
        "print(params.load()['robot'][:10])\n")
    pico.resume()
    lines = out.split()
    assert "Raspberry Pi Pico with RP2040" in out
    assert "0.33333334" in lines                       # single-precision floats
    assert "[]" in lines                                # a blank filesystem: the modules,
    assert "False False" in out                         # the real machine, no mock
    heap = int(re.search(r"^(\d+)\r?$", out, re.M).group(1))
    assert 240_000 <= heap <= 250_000                   # the RPI_PICO build's GC heap
    assert out.splitlines()[-1].strip() == "RobotWorks"   # and the parameters, are frozen


def test_lines_end_in_cr_lf_on_the_wire(pico):
    # the rp2 port's stdout sends each "\n" as "\r\n": a firmware writing "\r\n" would give
    # a sender "ok\r\r\n" (an empty line after every answer)
    since = len(pico.serial)
    pico.write(b"$I\n?")
    pico.expect(rb"\[VER:[^\r\n]*\]\r\n\[OPT:[^\r\n]*\]\r\nok\r\n", 1.0, since)
    pico.expect(rb">\r\n", 1.0, since)
    assert b"\r\r\n" not in pico.serial, bytes(pico.serial)   # banner, answers, REPL, all of it
    assert not re.search(rb"[^\r]\n", bytes(pico.serial[since:]))


def test_the_frozen_parameters_are_the_default_and_a_file_overrides_them():
    s = booted()
    try:
        def setting(n: int) -> str:
            return re.search(r"\$%d=([^\r\n]*)" % n, s.command("$$")).group(1)
        assert setting(25) == "%.3f" % (PARAMS["axis"]["home_speed_mm_s"] * 60)   # frozen
        p = dict(PARAMS)
        p["axis"] = dict(PARAMS["axis"], home_speed_mm_s=12.5)
        s.exec_raw("f=open('shared_params.json','w');f.write(%r);f.close()" % json.dumps(p))
        s.resume()
        assert setting(25) == "750.000"                      # the flash's file wins
        s.exec_raw("f=open('shared_params.json','w');f.write('{broken');f.close()")
        since = len(s.serial)
        s.write(b"\x02")
        s.expect(rb">>> ", 1.0, since)
        s.write(b"\x04")                                     # soft reset: main.py again
        s.expect(rb"ALARM:12\r\n\[MSG:bad parameters, outputs off: shared_params.json: "
                 rb"not valid JSON[^\r\n]*\]\r\n[\s\S]*>>> ", 2.0, since)
        assert b"Grbl" not in s.serial[since:]               # refused, not replaced by the default
        assert s.exec_raw("print(open('shared_params.json').read())").strip() == "{broken"
        s.exec_raw("import os; os.remove('shared_params.json')")
        s.resume()
        assert setting(25) == "%.3f" % (PARAMS["axis"]["home_speed_mm_s"] * 60)   # frozen again
    finally:
        s.close()


def test_pio_quadrature_counts_every_edge_at_50_mm_s():
    # 7 V on the motor: the carriage reaches 50 mm/s against its friction and load
    s = booted(plant={"supply_V": 7.0})
    try:
        top = [0.0]
        l2 = [s.plant.l2, s.plant.l2]

        def watch():
            top[0] = max(top[0], abs(s.plant.speed_mm_s()))
            l2[0] = min(l2[0], s.plant.l2)
            l2[1] = max(l2[1], s.plant.l2)
        s.write(b"\r\x03\x03")
        s.advance(0.05)
        s.write(b"\x01")
        s.expect(rb"raw REPL; CTRL-B to exit\r\n>", 2.0)
        since = len(s.serial)
        s.write(ENCODER_RUN.encode() + b"\x04")
        s.run_until(lambda: watch() or b"COUNT" in s.serial[since:] and b"\x04>" in s.serial[since:],
                    5.0, "the encoder run")
        count = int(re.search(rb"COUNT (-?\d+)", bytes(s.serial[since:])).group(1))
        assert top[0] >= 50.0, top[0]
        assert l2[0] < -5.0 and l2[1] > 5.0                 # both ways, reversals on the way
        assert s.plant.counts != 0
        assert count == s.plant.counts                     # every edge, none lost or doubled
    finally:
        s.close()


def test_movej_lands_where_the_reference_puts_it(pico):
    q = [12.5, 6.0, -20.0, 35.0, 40.0, -25.0]
    assert pico.command("MOVEJ " + " ".join(f"{v:g}" for v in q)).rstrip().endswith("ok")
    pico.wait_state(("Idle",), timeout=5.0)
    pico.advance(0.1)
    tick = pico.pins.pwm_of(PARAMS["boards"]["rp2"]["servo_pins"]["q1"]).tick
    dq = joint_tolerance_deg(PARAMS, tick)
    dl2 = PARAMS["axis"]["in_position_mm"] + 1.0 / 140.0
    true_q = pico.true_q()
    for i in range(6):
        assert abs(true_q[i] - q[i]) <= (dl2 if i == 1 else dq), (i, true_q[i], q[i])
    err = np.linalg.norm(np.array(pico.true_point()) - reference_point(PARAMS, q))
    assert err <= tool_tolerance_mm(PARAMS, q, dq, dl2), err


def test_a_reset_keeps_the_saved_tasks():
    s = booted()
    try:
        assert s.command("TASK SET a 10 2 20 0 30 0").rstrip().endswith("ok")
        s.advance(0.2)
        since = len(s.serial)
        s.write(b"\x03")                                  # Ctrl-C: the REPL
        s.expect(rb">>> ", 1.0, since)
        s.write(b"import machine; machine.reset()\r")
        s.run_until(lambda: len(s.resets) == 1, 1.0, "the reset")
        assert s.resets[0][1] == "watchdog"
        s.expect(rb"Grbl 1\.1h", 3.0, since)
        listing = s.command("TASK LIST")
        assert "[TASK:a:10.000,2.000,20.000,0.000,30.000,0.000]" in listing
    finally:
        s.close()


def test_vboard_target_pico_on_a_pty_with_mpremote():
    with VBoardProcess(extra=["--target", "pico"], timeout=30) as vb:
        port = serial.Serial(vb.port, 115200, timeout=0.1, exclusive=True)
        try:
            seen = b""
            end = time.monotonic() + 60
            while b"<Idle" not in seen and time.monotonic() < end:
                port.write(b"?")
                seen += port.read(4096)
            assert b"<Idle|MPos:" in seen
        finally:
            port.close()
        r = subprocess.run([tool("mpremote"), "connect", vb.port, "exec",
                            "import sys; print(sys.implementation._machine, 1/3)"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert "Raspberry Pi Pico with RP2040 0.33333334" in r.stdout

