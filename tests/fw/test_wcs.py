# test_wcs.py - GRBL's work coordinates: G10 L2/L20, G54-G59, G92, G28/G30, $#, WCO, the flash (both interpreters).
from fwtest import close
from rig import Rig, ready



def _offsets(r):
    """{name: [6 floats]} from $#."""
    out = r.cmd("$#")
    assert out[-1] == "ok", out
    rows = {}
    for s in out[:-1]:
        name, vals = s[1:-1].split(":", 1)
        rows[name] = [float(v) for v in vals.split(":")[0].split(",")]
    return rows


def _wco(r, n=40):
    """The WCO field of the next status report that carries one (None if n reports carry none)."""
    for _ in range(n):
        st = r.status()
        if "WCO" in st:
            return st["WCO"]
    return None


def test_g10_l20_zeroes_the_work_position_and_g0_g1_jog_move_in_work_coordinates():
    r = ready("gc_wcs")
    x0, y0, z0, a0, b0, c0 = r.status()["MPos"]
    assert r.cmd("G10 L20 P1 X0 Y0 Z0") == ["ok"]          # the DRO's "zero" button
    g54 = _offsets(r)["G54"]
    close(g54, [x0, y0, z0, 0.0, 0.0, 0.0], 2e-3, "G54 = the machine position")
    close(_wco(r, 1), g54, 1e-3, "WCO in the next report")
    assert r.cmd("G0 X5 Y-3") == ["ok"]                      # work coordinates
    r.wait_idle(10)
    close(r.status()["MPos"][:3], [x0 + 5, y0 - 3, z0], 0.03, "G0 in G54")
    assert r.cmd("G1 X0 Y0 F600") == ["ok"]
    r.wait_idle(10)
    close(r.status()["MPos"][:3], [x0, y0, z0], 0.03, "G1 in G54")
    assert r.cmd("$J=G90 X2 F600") == ["ok"]                # an absolute jog: work coordinates too
    r.wait_idle(10)
    close(r.status()["MPos"][0], x0 + 2, 0.03, "$J=G90 in G54")
    assert r.cmd("$J=G53 X%.3f F600" % x0) == ["ok"]         # G53: machine coordinates
    r.wait_idle(10)
    close(r.status()["MPos"][0], x0, 0.03, "$J=G53")
    # P0 is the active system; L20 leaves the other axes alone; G20 takes inches
    assert r.cmd("G10 L20 P0 X-1") == ["ok"]
    close(_offsets(r)["G54"], [x0 + 1, y0, z0, 0.0, 0.0, 0.0], 2e-3, "P0 = G54")
    assert r.cmd("G20 G10 L2 P2 X1 C2") == ["ok"] and r.cmd("G21") == ["ok"]
    close(_offsets(r)["G55"], [25.4, 0.0, 0.0, 0.0, 0.0, 2.0], 1e-3, "L2 in inches (A B C in degrees)")
    # an offset that puts the target out of reach: refused, nothing moves
    assert r.cmd("G10 L2 P3 X400") == ["ok"]
    q = r.app.q_cmd
    assert r.cmd("G56 G0 X0")[-1].startswith("error:203"), "out of reach through the offset"
    r.cycles(5)
    assert r.app.q_cmd == q and r.app.queue == []
    assert r.cmd("$G")[0].startswith("[GC:G1 G54 "), "a refused block changes no mode"
    r.close()


def test_g54_to_g59_g92_and_program_end():
    r = ready("gc_wcs_sel")
    x0, y0, z0 = r.status()["MPos"][:3]
    assert r.cmd("G10 L2 P2 X%.3f Y%.3f Z%.3f" % (x0 - 10, y0, z0)) == ["ok"]
    assert r.cmd("G55") == ["ok"]
    assert r.cmd("$G")[0].startswith("[GC:G0 G55 ")
    close(_wco(r, 1), [x0 - 10, y0, z0, 0, 0, 0], 1e-3, "WCO = G55 after the change")
    assert r.cmd("G0 X12") == ["ok"]
    r.wait_idle(10)
    close(r.status()["MPos"][0], x0 + 2, 0.03, "X12 in G55")
    # G92: here becomes X0 on top of G55; G92.1 drops it
    assert r.cmd("G92 X0") == ["ok"]
    rows = _offsets(r)
    close(rows["G92"][0], 12.0, 2e-3, "G92 = work position - 0")
    close(_wco(r, 1)[0], x0 - 10 + 12, 2e-3, "WCO = G55 + G92")
    assert r.cmd("G0 X-2") == ["ok"]
    r.wait_idle(10)
    close(r.status()["MPos"][0], x0, 0.03, "X-2 with G92")
    assert r.cmd("G92.1") == ["ok"]
    close(_offsets(r)["G92"], [0.0] * 6, 0.0, "G92.1")
    assert r.cmd("M2") == ["ok"]                                # program end: back to G54
    assert r.cmd("$G")[0].startswith("[GC:G1 G54 ")
    close(_wco(r, 1), [0.0] * 6, 0.0, "G54 is zero")
    # a soft reset clears G92 and selects G54; the G54..G59 rows stay
    assert r.cmd("G55 G92 X1") == ["ok"]
    r.send(b"\x18")
    r.take()
    rows = _offsets(r)
    assert rows["G92"] == [0.0] * 6 and r.cmd("$G")[0].startswith("[GC:G0 G54 ")
    close(rows["G55"], [x0 - 10, y0, z0, 0, 0, 0], 1e-3, "G55 kept over a reset")
    r.close()


def test_wco_is_sent_first_on_change_then_every_10th_report_idle_30th_moving():
    r = ready("gc_wco")
    sent = [i for i in range(25) if "WCO" in r.status()]
    assert sent[:1] == [0] or sent == [i for i in range(25) if i % 10 == sent[0] % 10], sent
    assert [b - a for a, b in zip(sent, sent[1:])] == [10] * (len(sent) - 1) and len(sent) >= 2, sent
    assert r.cmd("G92 X0") == ["ok"]
    assert "WCO" in r.status(), "a change is sent in the next report"
    x = r.status()["MPos"][0]
    assert r.cmd("G1 X20 F120") == ["ok"]                       # 10 s of motion
    r.cycles(5)
    sent = []
    for i in range(70):
        st = r.status()
        assert st["state"] == "Run", st
        if "WCO" in st:
            sent.append(i)
        r.cycles(1)
    assert [b - a for a, b in zip(sent, sent[1:])] == [30] * (len(sent) - 1) and len(sent) >= 2, sent
    r.send(b"!")
    r.close()


def test_g28_g30_stored_positions():
    r = ready("gc_g28")
    home = _offsets(r)["G28"]
    close(home[:3], r.app.arm.fk(r.app.ready_q)[1], 1e-3, "G28 defaults to the ready pose")
    x0, y0, z0, a0, b0, c0 = r.status()["MPos"]
    assert r.cmd("G0 X%.3f Y%.3f" % (x0 + 8, y0 - 4)) == ["ok"]
    r.wait_idle(10)
    assert r.cmd("G28.1") == ["ok"] and r.cmd("G30.1") == ["ok"]
    close(_offsets(r)["G28"], [x0 + 8, y0 - 4, z0, a0, b0, c0], 2e-3, "G28.1 stores the position")
    assert r.cmd("G0 X%.3f Y%.3f" % (x0, y0)) == ["ok"]
    r.wait_idle(10)
    assert r.cmd("G28") == ["ok"]                                 # back to the stored position
    r.wait_idle(10)
    close(r.status()["MPos"][:3], [x0 + 8, y0 - 4, z0], 0.03, "G28")
    # with axis words: through that point (work coordinates, incremental here), then only those axes
    assert r.cmd("G0 X%.3f Y%.3f" % (x0, y0)) == ["ok"]
    r.wait_idle(10)
    assert r.cmd("G91 G30 Z2") == ["ok"] and r.cmd("G90") == ["ok"]
    r.wait_idle(10)
    close(r.status()["MPos"][:3], [x0, y0, z0], 0.03, "G30 Z: x, y stay, z to the stored")
    # refused: G28.1 with axis words, G28 out of reach through its axis words; nothing moves
    q = r.app.q_cmd
    assert r.cmd("G28.1 X1")[-1].startswith("error:31")
    assert r.cmd("G28 Z400")[-1].startswith("error:203")
    r.cycles(5)
    assert r.app.q_cmd == q and r.app.queue == []
    r.close()


def test_g10_errors_change_nothing():
    r = ready("gc_g10_err")
    before = _offsets(r)
    for line, code in (("G10 P1 X0", 28), ("G10 L2 X0", 28), ("G10 L3 P1 X0", 20), ("G10 L2 P7 X0", 29),
                       ("G10 L2 P1.5 X0", 29), ("G10 L2 P1", 26), ("G10 L-2 P1 X0", 4), ("L2", 36),
                       ("G0 G10 L2 P1 X1", 24), ("G10 G92 X0", 21), ("G92", 26), ("G10 L2 P1 X2000000", 209),
                       ("G59.3", 29), ("G10 L2 P1 G53 X0", 21)):
        out = r.cmd(line)
        assert out[-1].startswith("error:%d " % code), (line, out)
    assert _offsets(r) == before
    r.close()


def test_offsets_are_kept_on_flash_over_a_power_cycle():
    r = ready("gc_wcs_keep")
    assert r.cmd("G10 L2 P1 X1.5 Y-2 Z3 A4 B5 C6") == ["ok"]
    assert r.cmd("G10 L2 P6 X-7") == ["ok"]
    x, y, z, a, b, c = r.status()["MPos"]
    assert r.cmd("G30.1") == ["ok"]
    assert r.cmd("G92 X1") == ["ok"] and r.cmd("G55") == ["ok"]
    saved = _offsets(r)
    r = None                                # power off (one firmware in the heap at a time)
    r2 = Rig("gc_wcs_keep", keep=True)      # and on again: the same flash
    out = r2.take()
    assert not [s for s in out if s.startswith("[MSG:wcs")], out
    rows = _offsets(r2)
    for name in ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30"):
        close(rows[name], saved[name], 0.0, name)
    assert rows["G92"] == [0.0] * 6, "G92 is not kept (GRBL)"
    assert r2.cmd("$G")[0].startswith("[GC:G0 G54 ")
    r2.close()


def test_g10_while_moving_waits_for_the_queue_then_writes():
    r = ready("gc_g10_wait")
    x0 = r.status()["MPos"][0]
    assert r.cmd("G1 X%.3f F300" % (x0 + 6)) == ["ok"]           # about 1.3 s
    r.take()
    r.send("G10 L20 P1 X0\nG0 X1\n")
    r.cycles(10)
    assert r.take() == [] and r.app.state == "Run", "the G10 waits, the line after it too"
    assert not r.fs.exists("wcs.json")
    r.wait_idle(10)
    r.cycles(10)
    assert r.take() == ["ok", "ok"]
    assert r.fs.exists("wcs.json")
    r.wait_idle(10)
    close(r.status()["MPos"][0], x0 + 7, 0.03, "G0 X1 from the new zero")
    r.close()


def test_a_flash_that_fails_refuses_the_g10_and_keeps_the_offsets():
    r = ready("gc_g10_flash")
    before = _offsets(r)

    def broken(path, mode):
        raise OSError(28, "no space left")
    r.fs.open = broken
    out = r.cmd("G10 L20 P1 X0")
    assert out[-1].startswith("error:208 flash write failed"), out
    del r.fs.open
    assert _offsets(r) == before
    r.close()


def test_check_mode_changes_offsets_only_while_it_lasts():
    r = ready("gc_wcs_check")
    assert r.cmd("G10 L2 P1 X1") == ["ok"]
    assert r.cmd("$C")[-1] == "ok"
    assert r.cmd("G10 L2 P1 X9") == ["ok"] and r.cmd("G92 Y1") == ["ok"]
    assert _offsets(r)["G54"][0] == 9.0, "the checked lines see the offsets they set"
    assert r.cmd("$C")[1] == "ok"                                # off: a soft reset
    rows = _offsets(r)
    assert rows["G54"][0] == 1.0 and rows["G92"] == [0.0] * 6, rows
    r = None
    r2 = Rig("gc_wcs_check", keep=True)
    assert _offsets(r2)["G54"][0] == 1.0
    r2.close()
