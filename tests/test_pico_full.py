"""The Pico image on the emulated RP2040, the full set (`make test-pico`; smoke set: test_pico.py).

Times are emulated: a control cycle is 20 ms of the chip's clock whatever the host's speed.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import serial
from conftest import ROOT, tool
from test_pico import PARAMS, booted, joint_tolerance_deg, reference_point, tool_tolerance_mm

from host.pico_chip import HZ
from host.vboard import VBoardProcess

pytestmark = pytest.mark.pico_full

RP2 = PARAMS["boards"]["rp2"]
SERVO_PINS = RP2["servo_pins"]
CYCLE_S = 1.0 / PARAMS["control"]["rate_hz"]
DEADBAND_US = max(m.get("deadband_us", 0.0) for m in PARAMS["servo_models"].values())


def commanded_us(joint: str, angle_deg: float) -> float:
    """The pulse a joint angle means by the calibration in shared_params.json."""
    c = PARAMS["servo_calibration"][joint]
    k = (c["pulse_b_us"] - c["pulse_a_us"]) / (c["angle_b_deg"] - c["angle_a_deg"])
    return c["pulse_a_us"] + (angle_deg + c["zero_offset_deg"] - c["angle_a_deg"]) * k


def servo_changes(sim, since_cycle: int) -> list[int]:
    """Cycles (after since_cycle) at which a servo pin's pulse changed."""
    pins = set(SERVO_PINS.values())
    return [c for c, g, _ in sim.pin_log if g in pins and c > since_cycle]


# A PIO square wave at a fractional clock divider (125 MHz / 2 MHz = 62.5) with delays: 64 PIO
# clocks a period, 4000 cycles; a 1 kHz machine.Timer; the pads as the SDK leaves them
EMULATOR_RUN = """
import rp2, machine, time
pads = [machine.mem32[0x4001c004 + 4 * g] for g in (0, 22, 25, 26, 29)]
@rp2.asm_pio(set_init=rp2.PIO.OUT_LOW)
def square():
    set(pins, 1) [31]
    set(pins, 0) [31]
sm = rp2.StateMachine(0, square, freq=2000000, set_base=machine.Pin(22))
n = [0]
def tick(t):
    n[0] += 1
t0 = time.ticks_us()
tim = machine.Timer(freq=1000, callback=tick)
sm.active(1)
time.sleep_ms(100)
tim.deinit()
dt = time.ticks_diff(time.ticks_us(), t0)
sm.active(0)
print('PADS', ' '.join('%x' % v for v in pads))
print('TIMER', n[0], dt)
"""


def test_pio_clock_divider_and_delays_timer_irqs_and_pads():
    s = booted()
    try:
        s.watch(22)
        out = s.exec_raw(EMULATOR_RUN)
        ed = [(c, lv) for c, g, lv in s.edges if g == 22]
        rises = [c for c, lv in ed if lv == 1]
        highs = [c2 - c1 for (c1, l1), (c2, l2) in zip(ed, ed[1:]) if l1 == 1 and l2 == 0]
        assert len(rises) >= 0.09 * HZ / 4000, len(rises)          # all of the 100 ms
        assert set(np.diff(rises)) == {4000}, sorted(set(np.diff(rises)))   # 64 x 62.5 cycles
        assert set(highs) == {2000}, sorted(set(highs))
        # pads: the silicon's reset state (input enabled, pull-down), and IE off on the ADC
        # pins 26-29, which pico-sdk's runtime_init_rp2040_gpio_ie_disable clears
        assert re.search(r"PADS 56 56 56 16 16", out), out
        n, dt = (int(v) for v in re.search(r"TIMER (\d+) (\d+)", out).groups())
        assert abs(n - dt / 1000) <= 1, (n, dt)                      # 1 kHz in emulated time
    finally:
        s.close()


def test_servo_pulses_on_the_pins_match_the_commanded_angles():
    s = booted()
    try:
        q = [30.0, 0.0, -45.0, 60.5, 20.25, -70.0]
        assert s.command("MOVEJ " + " ".join(f"{v:g}" for v in q)).rstrip().endswith("ok")
        s.wait_state(("Idle",), timeout=5.0)
        for g in SERVO_PINS.values():
            s.watch(g)
        start = s.cycle
        s.advance(0.1)
        names = [j["name"] for j in PARAMS["joints"]]
        for joint, g in SERVO_PINS.items():
            ed = [(c, lv) for c, gg, lv in s.edges if gg == g and c >= start]
            rises = [c for c, lv in ed if lv == 1]
            highs = [c2 - c1 for (c1, l1), (c2, l2) in zip(ed, ed[1:]) if l1 == 1 and l2 == 0]
            assert len(highs) >= 4, (joint, ed[:6])
            period = np.diff(rises) / HZ
            assert np.allclose(period, 0.02, atol=1e-6), period          # 50 Hz frames
            pulse = np.median(highs) / HZ * 1e6
            view = s.pins.pwm_of(g)
            assert abs(pulse - view.high / 1000.0) <= 0.05                 # edges = registers
            want = commanded_us(joint, q[names.index(joint)])
            # the firmware leads the pulse by b/2 toward the last motion (dead-band lead);
            # the slice rounds it to one count
            assert abs(pulse - want) <= DEADBAND_US / 2 + view.tick / 1000.0, (joint, pulse, want)
    finally:
        s.close()


def test_a_line_lands_where_the_reference_puts_it():
    s = booted()
    try:
        s.pin_log = []
        assert s.command("MOVEJ 0 0 0 0 30 0").rstrip().endswith("ok")
        s.wait_state(("Idle",), timeout=5.0)
        n0 = len(s.trace)
        assert s.command("LINE 10 100 90").rstrip().endswith("ok")
        s.wait_state(("Idle",), timeout=10.0)
        s.advance(0.2)
        q = s.true_q()
        tick = s.pins.pwm_of(SERVO_PINS["q1"]).tick
        dq = joint_tolerance_deg(PARAMS, tick)
        dl2 = PARAMS["axis"]["in_position_mm"] + 1.0 / 140.0
        bound = tool_tolerance_mm(PARAMS, q, dq, dl2)
        end = np.array(s.true_point())
        assert np.linalg.norm(end - np.array([10.0, 100.0, 90.0])) <= bound
        assert np.linalg.norm(end - reference_point(PARAMS, q)) <= 1e-3   # the plant's own DGM
        # on the way: every true point near the straight segment
        a = np.array(s.trace[n0][1:])
        b = np.array([10.0, 100.0, 90.0])
        u = (b - a) / np.linalg.norm(b - a)
        dev = [np.linalg.norm((p - a) - np.dot(p - a, u) * u)
               for p in (np.array(t[1:]) for t in s.trace[n0:])]
        assert max(dev) <= 1.0, max(dev)
    finally:
        s.close()


def test_feed_hold_holds_within_two_control_cycles():
    s = booted()
    try:
        s.pin_log = []
        assert s.command("MOVEJ 80 0 -60 70 -50 60").rstrip().endswith("ok")
        s.advance(0.15)
        assert servo_changes(s, s.cycle - HZ // 20), "moving before the hold"
        held = s.cycle
        s.write(b"!")
        s.advance(0.5)
        late = servo_changes(s, held)
        assert late, "the move had not started"
        assert (max(late) - held) / HZ <= 2 * CYCLE_S + 0.001, (max(late) - held) / HZ
        assert s.status().startswith("<Hold")
    finally:
        s.close()


def test_the_dead_man_stops_a_continuous_jog():
    s = booted()
    try:
        assert s.command("MOVEJ 0 0 0 0 30 0").rstrip().endswith("ok")
        s.wait_state(("Idle",), timeout=5.0)
        s.pin_log = []
        v = 20.0
        sent = s.cycle
        s.write(b"JOGV J1 %g\n" % v)
        s.advance(1.5)
        moves = servo_changes(s, sent)
        assert moves and (max(moves) - sent) / HZ > 0.45, "it stopped early"
        brake = v / PARAMS["control"]["jog_accel_deg_s2"]
        # the dead-man fires 0.5 s after the last JOGV, at the next cycle, then brakes
        assert (max(moves) - sent) / HZ <= 0.5 + CYCLE_S + brake + 0.001, (max(moves) - sent) / HZ
        assert s.status().startswith("<Idle")
    finally:
        s.close()


def test_homing_finds_the_end_stop_and_the_e_stop_alarms_on_their_pins():
    # the carriage truly at l2 = 5 mm where the firmware (no pose.json) counts from 0
    s = booted(pose=[0.0, 5.0, 0.0, 0.0, 30.0, 0.0])
    try:
        low = [s.plant.l2]
        poll = [s.cycle]

        def homed() -> bool:
            # the carriage's lowest point every millisecond; `?` at 20 Hz, as a sender polls
            # (a `?` every millisecond starves the axis loop: the switch is then seen late)
            low[0] = min(low[0], s.plant.l2)
            if s.cycle < poll[0]:
                return False
            poll[0] = s.cycle + HZ // 20
            return s.status().startswith("<Idle")
        assert s.command("HOME").rstrip().endswith("ok")
        s.run_until(homed, PARAMS["axis"]["home_timeout_s"], "the homing")
        assert low[0] <= PARAMS["axis"]["endstop_mm"]          # it reached the switch
        # zeroed on the true switch: the firmware's l2 is the carriage's within one count and
        # the switch's travel in one axis period at the slow homing speed
        s.advance(0.3)
        fw_l2 = float(re.search(r"\|Q:[^,]+,([^,]+),", s.status()).group(1))
        slip = PARAMS["axis"]["home_slow_mm_s"] / PARAMS["control"]["axis_rate_hz"]
        assert abs(s.plant.l2 - fw_l2) <= 1.0 / 140.0 + slip, (s.plant.l2, fw_l2)
        s.pin_log = []
        assert s.command("MOVEJ 80 0 -60 70 -50 60").rstrip().endswith("ok")
        s.advance(0.1)
        assert servo_changes(s, s.cycle - HZ // 20), "moving before the e-stop"
        since, pressed = len(s.serial), s.cycle
        s.plant.press_estop()
        s.expect(rb"ALARM:10\r\n\[MSG:emergency stop\]\r\n", 2 * CYCLE_S, since)
        s.advance(0.3)
        late = servo_changes(s, pressed)
        assert not late or (max(late) - pressed) / HZ <= CYCLE_S, (max(late) - pressed) / HZ
        assert s.status().startswith("<Alarm")
        assert s.command("MOVEJ 0 0 0 0 30 0").rstrip().split("\n")[-1].startswith("error:9")
    finally:
        s.close()


def test_a_reset_keeps_calibration_tasks_and_the_pose():
    s = booted()
    try:
        assert s.command("MOVEJ 15 3 -25 10 40 -5").rstrip().endswith("ok")
        s.wait_state(("Idle",), timeout=5.0)
        assert s.command("TASK SAVE here").rstrip().endswith("ok")
        assert s.command("CAL q6 -90 520 90 2480 1.5").rstrip().endswith("ok")
        assert s.command("CAL SAVE").rstrip().endswith("ok")
        s.advance(0.3)
        saved = re.search(r"\[TASK:here:[^\]]+\]", s.command("TASK LIST")).group()
        before = s.status()
        since = len(s.serial)
        s.write(b"\x03")
        s.expect(rb">>> ", 1.0, since)
        s.write(b"import machine; machine.reset()\r")
        s.run_until(lambda: len(s.resets) == 1, 1.0, "the reset")
        s.expect(rb"Grbl 1\.1h", 3.0, since)
        q = [float(v) for v in saved[len("[TASK:here:"):-1].split(",")]
        # the pose as the firmware measures it: l2 from the encoder, within in_position
        assert q[:1] + q[2:] == [15.0, -25.0, 10.0, 40.0, -5.0]
        assert abs(q[1] - 3.0) <= PARAMS["axis"]["in_position_mm"] + 1.0 / 140.0, q
        assert saved in s.command("TASK LIST")
        assert re.search(r"q6.*520.*2480", s.command("CAL"))
        after = s.status()
        q_before = re.search(r"Q:([^|>]+)", before).group(1)
        q_after = re.search(r"Q:([^|>]+)", after).group(1)
        assert q_after == q_before, (before, after)
    finally:
        s.close()


def test_the_watchdog_resets_a_stopped_firmware():
    s = booted()
    try:
        p = dict(PARAMS)
        p["control"] = dict(PARAMS["control"], watchdog_ms=300)
        s.exec_raw("f=open('shared_params.json','w');f.write(%r);f.close()" % json.dumps(p))
        s.resume()
        s.advance(0.5)
        assert s.resets == []                      # fed every cycle while it runs
        since = len(s.serial)
        stopped = s.cycle
        s.write(b"\x03")                           # Ctrl-C: nobody feeds it now
        s.expect(rb">>> ", 1.0, since)
        s.run_until(lambda: s.resets, 1.0, "the watchdog")
        dt = (s.resets[0][0] - stopped) / HZ
        assert s.resets[0][1] == "watchdog" and 0.28 <= dt <= 0.34, dt
        s.expect(rb"Grbl 1\.1h", 3.0, since)
    finally:
        s.close()


def _serial_status(port: str, timeout: float = 60.0) -> bytes:
    sp = serial.Serial(port, 115200, timeout=0.1, exclusive=True)
    try:
        seen = b""
        end = time.monotonic() + timeout
        while b"<" not in seen and time.monotonic() < end:
            sp.write(b"?")
            seen += sp.read(4096)
        return seen
    finally:
        sp.close()


def test_the_flash_folder_keeps_the_filesystem_and_the_arm(tmp_path):
    flash = tmp_path / "pico"
    with VBoardProcess(extra=["--target", "pico"], flash=flash, timeout=30) as vb:
        assert b"<Idle" in _serial_status(vb.port)
        sp = serial.Serial(vb.port, 115200, timeout=0.2, exclusive=True)
        try:
            sp.write(b"MOVEJ 20 0 0 0 30 0\nTASK SET keep 1 2 3 4 5 6\n")
            seen = b""
            end = time.monotonic() + 60
            while seen.count(b"ok") < 2 and time.monotonic() < end:
                seen += sp.read(4096)
            assert seen.count(b"ok") == 2, seen
            # the move done (the plant's pose is kept when the board stops)
            end = time.monotonic() + 60
            while not re.search(rb"<Idle\|[^>]*\|Q:20\.000,", seen) and time.monotonic() < end:
                sp.write(b"?")
                seen += sp.read(4096)
            assert re.search(rb"<Idle\|[^>]*\|Q:20\.000,", seen), seen[-300:]
        finally:
            sp.close()
    assert (flash / "flash.img").stat().st_size == 1408 * 1024
    assert abs(json.loads((flash / "plant.json").read_text())["q"][0] - 20.0) < 0.1
    with VBoardProcess(extra=["--target", "pico"], flash=flash, timeout=30) as vb:
        _serial_status(vb.port)
        r = subprocess.run([sys.executable, "-m", "host", "tasks", "list", "--port", vb.port],
                           capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert r.returncode == 0 and "keep" in r.stdout, r.stdout + r.stderr


def test_host_flash_onto_a_blank_pico_then_stream_and_console(tmp_path):
    trace = tmp_path / "trace.txt"
    env = dict(os.environ, VBOARD_TRACE=str(trace))
    cmd = [sys.executable, "-m", "host", "vboard", "--target", "pico", "--blank"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, cwd=ROOT, env=env)
    try:
        port = proc.stdout.readline().decode().strip()
        r = subprocess.run([sys.executable, "-m", "host", "flash", "--port", port, "--json"],
                           capture_output=True, text=True, timeout=300, cwd=ROOT)
        assert r.returncode == 0, r.stderr
        done = json.loads(r.stdout)
        assert done["board"]["platform"] == "rp2" and done["board"]["arch"] == "armv6m"
        assert {f["name"] for f in done["files"]} >= {"main.py", "app.mpy", "shared_params.json"}
        # the flashed .mpy files come before the frozen modules; main.py stays the frozen one
        r = subprocess.run([tool("mpremote"), "connect", port, "exec",
                            "import sys, app; print(sys.path, app.__file__)", "reset"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert "['', '.frozen', '/lib'] app.mpy" in r.stdout, r.stdout
        assert b"<Idle" in _serial_status(port)          # booted again after the reset
        gcode = tmp_path / "square.gcode"
        gcode.write_text("G21 G90\nG0 X-30 Y45 Z-22 A180 B0 C90\nG1 X-30 Y45 Z-30 F600\n"
                         "G1 X-10 Y45 Z-30 F900\nG1 X-10 Y65 Z-30\nG1 X-30 Y65 Z-30\n")
        r = subprocess.run([sys.executable, "-m", "host", "stream", str(gcode), "--port", port],
                           capture_output=True, text=True, timeout=600, cwd=ROOT)
        assert r.returncode == 0, r.stdout + r.stderr
        r = subprocess.run([sys.executable, "-m", "host", "console", "--wait", "--port", port],
                           input="MOVEJ 0 0 0 0 30 0\n", capture_output=True, text=True,
                           timeout=300, cwd=ROOT)
        assert r.returncode == 0, r.stdout + r.stderr
        pts = np.array([[float(v) for v in line.split()[1:]]
                        for line in trace.read_text().splitlines() if line.strip()])
        assert len(pts) > 50
        corners = np.array([[-10, 45, -30], [-10, 65, -30], [-30, 65, -30]], dtype=float)
        for c in corners:          # the true pen passed every corner of the square
            assert np.min(np.linalg.norm(pts - c, axis=1)) <= 0.5, c
    finally:
        proc.terminate()
        proc.wait(30)
