# test_gcode.py - GRBL 1.1 senders: $ commands, $J= jogs, G-code blocks (both interpreters).
from fwtest import close, params
from rig import Rig, ready



def test_sender_start_up_sequence():
    r = Rig("gc_start")
    r.take()
    r.send(b"\x18")
    out = r.take()
    assert out[0].startswith("Grbl 1.1") and "[MSG:RobotWorks" in out[1], out
    out = r.cmd("$$")
    assert out[-1] == "ok"
    settings = dict(s[1:].split("=") for s in out[:-1])
    assert settings["20"] == "1" and settings["22"] == "1"
    for n in ("110", "111", "112", "113", "114", "115", "130", "131", "132", "133", "134", "135"):
        assert float(settings[n]) > 0, n
    assert settings["11"] == "0.010" and settings["120"] == "200.000", settings
    assert abs(float(settings["123"]) - 200.0 / 50.0 * 180.0 / 3.141592653589793) < 1e-3
    ax = params()["axis"]                 # homing: the l2 axis's own settings
    assert settings["23"] == ("1" if ax["home_dir"] < 0 else "0")
    assert float(settings["24"]) == ax["home_slow_mm_s"] * 60 and float(settings["25"]) == ax["home_speed_mm_s"] * 60
    assert float(settings["27"]) == ax["home_backoff_mm"]
    assert r.cmd("$G") == ["[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", "ok"]
    out = r.cmd("$#")
    assert out[0].startswith("[G54:") and out[-1] == "ok" and any(s.startswith("[TLO:") for s in out)
    out = r.cmd("$I")
    assert out[0].startswith("[VER:1.1h.") and "RobotWorks" in out[0] and out[1].startswith("[OPT:")
    st = r.status()
    assert st["state"] == "Idle" and len(st["MPos"]) == 6 and "FS" in st and "Bf" in st
    assert r.cmd("$") [-1] == "ok"
    assert r.cmd("$Q")[-1].startswith("error:3")
    assert r.cmd("$110=100")[-1].startswith("error:3")
    r.close()


def test_jog_happy_path_and_modes():
    r = ready("gc_jog")
    p0 = r.status()["MPos"]
    assert r.cmd("$J=G91X5F600") == ["ok"]
    r.cycles(2)
    assert r.status()["state"] == "Jog"
    r.wait_idle(5)
    p1 = r.status()["MPos"]
    close(p1[0] - p0[0], 5.0, 0.02, "dx")
    close(p1[1:3], p0[1:3], 0.02, "y z held")
    assert r.cmd("$J=G21 G91 Y-0.1 F300") == ["ok"]       # spaces, G21
    r.wait_idle(5)
    assert r.cmd("$J=G20G91Z0.1F10") == ["ok"]            # inches: 2.54 mm
    r.wait_idle(5)
    close(r.status()["MPos"][2] - p0[2], 2.54, 0.02, "dz inches")
    x, y, z = r.status()["MPos"][:3]
    assert r.cmd("$J=G53X%.3fY%.3fZ%.3fF500" % (x - 3, y, z)) == ["ok"]   # absolute, machine
    r.wait_idle(5)
    close(r.status()["MPos"][0], x - 3, 0.02, "G53 absolute")
    assert r.cmd("$G")[0].startswith("[GC:G0 G54 G17 G21 G90")   # the jog left the modes alone
    r.close()


def test_jog_errors():
    r = ready("gc_jog_err")
    before = r.app.q_cmd
    assert r.cmd("$J=G91X5")[-1].startswith("error:22")          # no F
    assert r.cmd("$J=G1G91X5F100")[-1].startswith("error:16")    # G1 not allowed
    assert r.cmd("$J=M3X5F100")[-1].startswith("error:16")
    assert r.cmd("$J=G91X5F100S10")[-1].startswith("error:16")
    assert r.cmd("$J=G91F100")[-1].startswith("error:26")
    assert r.cmd("$J=G91X500F600")[-1].startswith("error:15"), "beyond reach: travel exceeded"
    assert r.cmd("$J=G91X5Q1F100")[-1].startswith("error:20")
    r.cycles(5)
    assert r.app.q_cmd == before and r.app.state == "Idle"
    assert r.cmd("MOVEJ 10 0 0 0 30 0") == ["ok"]
    assert r.cmd("$J=G91X5F100")[-1].startswith("error:8")       # not in Run
    r.close()


def test_feeds_below_one_mm_per_min_play_at_one():
    # GRBL's MINIMUM_FEED_RATE: F0.0000001 would take 1e7 min a millimetre (the fuzz's
    # 1.4e-45, 1e45) and hold every line after it (a G10 waits for the queue) for ever
    r = ready("gc_min_feed")
    for line in ("$J=G91X1F0.0000001", "G1 G91 X1 F0.0000001"):
        x0 = r.status()["MPos"][0]
        out = r.cmd(line)
        assert out == ["ok"], (line, out)
        r.cycles(150)                       # 3 s: 0.05 mm at 1 mm/min
        dx = r.status()["MPos"][0] - x0
        assert 0.03 < dx < 0.07, (line, dx)
        r.send(b"\x85" if line[0] == "$" else b"!\x18")
        r.cycles(5)
        r.take()
        if line[0] != "$":
            r.cmd("$X")
    r.close()


def test_jog_cancel_and_hold_cancel_a_jog():
    r = ready("gc_cancel")
    r.cmd("$J=G91X30F300")
    r.cycles(10)
    r.send(b"\x85")
    r.cycles(3)
    assert r.app.state == "Idle" and r.app.motion is None and r.app.queue == []
    r.cmd("$J=G91Y-20F300")
    r.cycles(10)
    r.send(b"!")
    r.cycles(3)
    assert r.app.state == "Idle" and r.app.motion is None
    # the parser follows the arm: an incremental G-code move starts from where the jog stopped
    x = r.status()["MPos"][0]
    r.cmd("G91 G0 X1")
    r.wait_idle(5)
    close(r.status()["MPos"][0], x + 1, 0.02, "after cancel")
    r.close()


def test_gcode_program_square():
    r = ready("gc_square")
    x0, y0, z0, a, b, c = r.status()["MPos"]
    prog = ["G21 G90 (millimetres, absolute)", "F600",
            "G0 X%.3f Y%.3f" % (x0 + 10, y0),
            "g01 x%.3f y%.3f ; lower case, G01" % (x0 + 10, y0 - 10),
            "N30G1X%.3fY%.3f" % (x0, y0 - 10),
            "G1 X%.3f Y%.3f" % (x0, y0), "G4 P0.1", "M2"]
    for line in prog:
        out = r.cmd(line)
        assert out == ["ok"], (line, out)
    r.wait_idle(15)
    st = r.status()
    close(st["MPos"][:3], [x0, y0, z0], 0.05, "back at the start")
    close(st["MPos"][3:], [a, b, c], 0.05, "orientation kept")
    r.close()


def test_gcode_words_and_errors():
    r = ready("gc_err")
    before = r.app.q_cmd
    for line, code in (("G2 X1 Y1 I1", 20), ("G59.1", 29), ("M6", 20), ("G0 G1 X1", 21),
                       ("G0 X1 X2", 25), ("G4", 28), ("F-1", 4), ("G1 X1", 22), ("G0 Xa", 2),
                       ("1X", 1), ("G80 X1", 31), ("G0 X1 P1", 36), ("G80 G53", 30), ("G53 G4 P1", 21),
                       ("G0 X500", 203), ("G0 Z400", 203), ("G0.5", 23), ("G93", 20), ("N99999999 G0", 27),
                       ("G43.1 Z1", 20), ("G0 X1 L2", 36)):
        out = r.cmd(line)
        assert out[-1].startswith("error:%d " % code), (line, out)
    r.cycles(5)
    assert r.app.q_cmd == before and r.app.queue == []
    for line in ("G17 G40 G49 G54 G61 G94 G90 G21", "M5", "M9", "S0 T0", "(only a comment)", "; another",
                 "%", "G91.1"):
        out = r.cmd(line)
        assert out == ["ok"], (line, out)
    r.close()


def test_check_mode_verifies_without_moving_then_resets():
    r = ready("gc_check")
    q0 = r.app.q_cmd
    x0, y0, z0 = r.status()["MPos"][:3]
    out = r.cmd("$C")
    assert out == ["[MSG:Enabled]", "ok"]
    assert r.status()["state"] == "Check"
    assert r.cmd("G1 X%.3f Y%.3f F300" % (x0 + 5, y0)) == ["ok"]
    assert r.cmd("G1 Z%.3f" % (z0 + 400))[-1].startswith("error:")
    assert r.cmd("G0 X%.3f" % (x0 - 5)) == ["ok"]
    r.cycles(20)
    assert r.app.q_cmd == q0 and r.app.motion is None and r.app.queue == []
    r.take()
    out = r.cmd("$C")
    assert out[0] == "[MSG:Disabled]" and out[1] == "ok" and out[2].startswith("Grbl 1.1"), out
    assert r.status()["state"] == "Idle"
    assert r.cmd("$G")[0] == "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"   # reset modes
    r.close()


def test_mixing_native_commands_and_gcode():
    r = ready("gc_mix")
    x0, y0, z0 = r.status()["MPos"][:3]
    assert r.cmd("G0 X%.3f" % (x0 + 5)) == ["ok"]
    assert r.cmd("JOG Y -3") == ["ok"]
    r.wait_idle(10)
    assert r.cmd("FK 0 0 0 0 0 0")[0].startswith("[FK:")
    close(r.status()["MPos"][:3], [x0 + 5, y0 - 3, z0], 0.05, "both moved")
    r.close()


def test_consecutive_g1_segments_flow_without_a_stop():
    r = ready("gc_flow")
    x0, y0, z0 = r.status()["MPos"][:3]
    r.cmd("G1 F600 X%.3f" % (x0 + 2))
    for k in range(2, 6):
        assert r.cmd("G1 X%.3f Y%.3f" % (x0 + 2 * k, y0 + 0.05 * k)) == ["ok"]
    # sample the commanded tool point every cycle: it never stands still until the end
    still = 0
    last = None
    for _ in range(200):
        r.cycles(1)
        p = r.app.arm.fk(r.app.q_cmd)[1]
        if last is not None and r.app.state == "Run":
            d = ((p[0] - last[0]) ** 2 + (p[1] - last[1]) ** 2) ** 0.5
            if d < 1e-6:
                still += 1
        last = p
        if r.app.state == "Idle":
            break
    assert still == 0, still
    r.close()


# ---------------------------------------------------------------------- UTF-8 realtime bytes
def test_bytes_over_0x7f_are_dropped_before_framing_and_utf8_realtime_bytes_act():
    r = ready("gc_utf8")
    x0, y0, z0 = r.status()["MPos"][:3]
    # a stream as a UTF-8 sender writes it: the override bytes 0x91 (+10 %) and 0x92 (-10 %)
    # as C2 91 / C2 92 in the middle of lines, a lone C2 just before a line, other bytes
    # >= 0x80 (a UTF-8 quote E2 80 99, 0xFF) between the words
    stream = (b"G21 G90\n"
              b"G1 X%.3f\xc2\x91 Y%.3f F300\n" % (x0 + 3, y0) +
              b"\xc2G1 X%.3f Y%.3f\n" % (x0 + 3, y0 - 3) +
              b"\xe2\x80\x99G1 X%.3f\xff Y%.3f\xc2\x91\xc2\x91\n" % (x0, y0 - 3) +
              b"G4 P0.1\xc2\x92\n")
    r.take()
    r.send(stream)
    r.wait_idle(20)
    out = r.take()
    assert out == ["ok"] * 5, out                      # every line framed as if the C2 were not there
    assert r.app.feed_override == 120.0, r.app.feed_override     # +10 +10 +10 -10
    assert r.app.bad_lines == 0
    close(r.status()["MPos"][:3], [x0, y0 - 3, z0], 0.05, "the program ran as written")
    # a UTF-8 jog cancel (C2 85) ends a jog, a UTF-8 door byte (C2 84) does nothing
    assert r.cmd("$J=G91 X20 F300") == ["ok"]
    r.cycles(10)
    r.send(b"\xc2\x84\xc2\x85")
    r.cycles(3)
    assert r.app.state == "Idle" and r.app.motion is None
    # control bytes below 0x20 (and DEL) in a line are still refused, one error each
    for bad in (b"G4\x01 P0", b"G4 P0\x7f", b"\x1bG4 P0"):
        out = r.cmd(bad.decode("latin-1"))
        assert len(out) == 1 and out[0].startswith("error:202 control byte"), (bad, out)
    assert r.cmd("G4 P0") == ["ok"]
    r.close()


# ---------------------------------------------------------------------- jogs from power-up and $H
def _pose_of(r):
    """(R, p) of the pose the firmware commands (the servos follow it to their dead band)."""
    return r.app.arm.fk(r.app.q_cmd)


def _rot_deg(Ra, Rb):
    import rigm
    w = rigm.rot_error(Ra, Rb)
    return (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) ** 0.5 * 180.0 / 3.141592653589793


def _jog_each_axis(r, step_mm, step_deg):
    """$J= every axis both ways from where the arm is: each lands on the step asked."""
    import rotation
    from kinematics import DEG
    msgs = []
    for k, axis in enumerate("XYZABC"):
        for sign in (1, -1):
            R0, p0 = _pose_of(r)
            a = rotation.R_to_rpy(R0)
            t = [p0[0], p0[1], p0[2], a[0] / DEG, a[1] / DEG, a[2] / DEG]
            step = sign * (step_mm if k < 3 else step_deg)
            t[k] += step
            out = r.cmd("$J=G91 %s%g F600" % (axis, step))
            assert out[-1] == "ok", (axis, step, out)
            msgs += out[:-1]
            r.wait_idle(10)
            R1, p1 = _pose_of(r)
            Rt = rotation.rpy_to_R(t[3] * DEG, t[4] * DEG, t[5] * DEG)
            close(list(p1), t[:3], 2e-3, "%s%g: the tool point" % (axis, step))     # RIGM's 1e-3 mm
            if k >= 3 or not [m for m in out if m.startswith("[MSG:jog from")]:
                assert _rot_deg(R1, Rt) < 1e-3, (axis, step, _rot_deg(R1, Rt), out)   # held / turned as asked
    return msgs


def test_jogs_move_by_the_step_from_the_power_up_pose_and_from_home():
    r = Rig("gc_jog_boot")                 # power-up at q = 0: the wrist singularity (q5 = 0)
    assert r.status()["Sing"] == ["wrist"]
    msgs = _jog_each_axis(r, 1.0, 2.0)
    # what the jogs that left the singularity could not hold is said
    assert [m for m in msgs if m.startswith("[MSG:jog from the wrist singularity: a joint move; ")], msgs
    assert r.cmd("$H")[-1] == "ok"
    r.wait_idle(30)
    close(r.status()["Q"], [0.0, 0.0, 0.0, 0.0, 30.0, 0.0], 0.05, "$H ends in the ready pose")
    assert "Sing" not in r.status()
    msgs = _jog_each_axis(r, 5.0, 5.0)    # straight lines from there, nothing to say
    assert msgs == [], msgs
    r.close()


def test_a_jog_that_cannot_leave_the_singularity_is_still_refused():
    r = Rig("gc_jog_sing")
    before = r.app.q_cmd
    out = r.cmd("$J=G91 X500 F600")        # out of reach from anywhere
    assert out[-1].startswith("error:15"), out
    r.cycles(5)
    assert r.app.q_cmd == before and r.app.queue == [] and r.app.motion is None
    r.close()
