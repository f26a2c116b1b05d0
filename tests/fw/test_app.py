# test_app.py - the firmware application on the simulated board (both interpreters).
import main
from fwtest import close
from rig import Rig, ready


def test_boot_banner_and_status_shape():
    r = Rig("boot")
    out = r.take()
    assert out[0].startswith("Grbl 1.1"), out
    assert any("RobotWorks" in s for s in out)
    st = r.status()
    assert st["state"] == "Idle"
    close(st["MPos"][:3], [0.0, 118.0, 48.0], 1e-3, "MPos")
    close(st["Q"], [0.0] * 6, 1e-3, "Q")
    r.close()


def test_the_boot_leaves_the_heap_collecting_early():
    """main.boot sets gc.threshold to collect_every(the free heap after it): all but RESERVE,
    at least half, so the survivors of a collection lie low and a large block stays free."""
    assert main.collect_every(200000) == 200000 - main.RESERVE
    assert main.collect_every(40000) == 20000
    import gc
    if not hasattr(gc, "threshold"):      # CPython: nothing to set
        return
    gc.threshold(-1)
    r = Rig("heap")
    every = gc.threshold()
    gc.collect()
    heap = gc.mem_free() + gc.mem_alloc()
    assert 0 < every < heap, (every, heap)
    assert every >= main.RESERVE // 2 and every >= (gc.mem_free() - main.RESERVE) // 2, every
    r.close()


def test_movej_moves_and_answers_ok_at_once():
    r = Rig("movej")
    assert r.cmd("MOVEJ 20 5 -10 15 30 -20") == ["ok"]
    assert r.status()["state"] == "Run"
    r.wait_idle(10)
    st = r.status()
    close(st["Q"], [20, 5, -10, 15, 30, -20], 0.05, "Q")
    # the plant did it too
    for n, v in (("q1", 20), ("q3", -10), ("q4", 15), ("q5", 30), ("q6", -20)):
        close(r.plant.servos[n].angle, v, 0.5, n)
    close(r.plant.l2, 5.0, 0.06, "l2")
    r.close()


def test_line_plans_between_cycles_then_runs_on_the_segment():
    r = Rig("line")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    st = r.status()
    x, y, z = st["MPos"][:3]
    r.take()
    r.send("LINE %.3f %.3f %.3f\n" % (x + 30.0, y - 20.0, z))
    assert r.take() == []                 # planning: the final line comes later
    r.send(b"?")
    assert r.take()[0].startswith("<")    # '?' answers while it plans
    for _ in range(50):
        r.cycles(1)
        if r.out:
            break
    assert r.take() == ["ok"]
    worst = 0.0
    for _ in range(400):
        r.cycles(1)
        q = r.app.estimate()
        p = r.app.arm.fk(q)[1]
        # distance of the estimated tool point from the segment
        t = max(0.0, min(1.0, ((p[0] - x) * 30.0 + (p[1] - y) * -20.0) / 1300.0))
        d = ((p[0] - x - 30 * t) ** 2 + (p[1] - y + 20 * t) ** 2 + (p[2] - z) ** 2) ** 0.5
        worst = max(worst, d)
        if r.app.state == "Idle":
            break
    r.wait_idle(5)
    close(r.status()["MPos"][:3], [x + 30, y - 20, z], 0.05, "end")
    assert worst < 0.5, worst
    r.close()


def test_line_refused_names_where():
    r = Rig("line_bad")
    out = r.cmd("LINE 0 118 300")
    assert len(out) == 1 and out[0].startswith("error:"), out
    assert "mm" in out[0]
    assert r.status()["state"] == "Idle"
    r.close()


def _final(out):
    return [s for s in out if s == "ok" or s.startswith("error:")]


def test_every_line_gets_exactly_one_final_line():
    r = Rig("finals")
    for line in ("", "FK 0 0 0 0 0 0", "IK 0 118 48 -90 -90 0", "JAC", "TORQUE", "SERVO", "CAL",
                 "TASK LIST", "HELP", "SPEED 50", "PAYLOAD", "NOPE 1", "FK 1 2", "FK 1 2 3 4 5 x",
                 "MOVEJ 1 2 3 4 5 nan", "MOVEJ 200 0 0 0 0 0", "IK 0 0 500 0 0 0", "JOG Q 1", "SPEED 0"):
        out = r.cmd(line)
        assert len(_final(out)) == 1, (line, out)
        assert out[-1] in _final(out), (line, out)
    r.close()


def test_queries_answer_data_lines():
    r = Rig("queries")
    out = r.cmd("FK 0 0 0 0 0 0")
    assert out == ["[FK:0.000,118.000,48.000,-90.000,-90.000,0.000]", "ok"], out
    out = r.cmd("IK 0 118 48 -90 -90 0")
    assert out[0].startswith("[IK:") and out[-1] == "ok"
    out = r.cmd("JAC 0 10 0 0 90 0")
    assert len([s for s in out if s.startswith("[JAC:")]) == 6
    assert "[DET:4736.000,4736.000]" in out and "[SING:none]" in out
    out = r.cmd("TORQUE")
    assert out[0].startswith("[TORQUE:") and out[2].startswith("[MARGIN:") and out[-1] == "ok"
    assert r.cmd("SERVO")[0].startswith("[SERVO:q1=1500.0")
    assert len([s for s in r.cmd("HELP") if s.startswith("[HELP:")]) >= 15
    r.close()


def test_servo_report_is_the_pulse_sent_with_its_lead():
    r = Rig("servo_lead")
    assert r.cmd("MOVEJ 9 0 -9 0 0 0")[-1] == "ok"
    r.wait_idle()
    line = r.cmd("SERVO")[0]
    got = dict(kv.split("=") for kv in line[len("[SERVO:"):-1].split(","))
    # 9 deg is 1600 us on the default calibration; the move went up, so the pulse leads by
    # half the 4 us dead band; q3 went down; q4 never moved (no lead)
    assert got["q1"] == "1602.0" and got["q3"] == "1398.0" and got["q4"] == "1500.0", line
    true = r.plant.servos["q1"].angle
    assert abs(true - 9.0) <= 2.0 * 180.0 / 2000.0 + 1e-9, true
    r.close()


def test_refusals_move_nothing():
    r = Rig("refuse")
    before = r.app.q_cmd
    for line, code in (("MOVEJ 200 0 0 0 0 0", 204), ("MOVEP 0 0 500 0 0 0", 203),
                       ("MOVEJ 1 2 3", 201), ("MOVEJ 1 2 3 4 5 inf", 2), ("FROB", 200),
                       ("JOG X", 201), ("JOG W 1", 209), ("SPEED 500", 209)):
        out = r.cmd(line)
        assert out[-1].startswith("error:%d " % code), (line, out)
    r.cycles(5)
    assert r.app.q_cmd == before and r.app.queue == [] and r.app.motion is None
    r.close()


def test_torque_check_refuses_a_pose_with_a_heavy_payload():
    r = Rig("payload")
    assert r.cmd("PAYLOAD 0.5") == ["ok"]
    out = r.cmd("MOVEJ 0 22 0 0 0 0")
    assert out[-1].startswith("error:206"), out
    assert r.cmd("PAYLOAD 0.2") == ["ok"]
    assert r.cmd("MOVEJ 0 22 0 0 0 0") == ["ok"]    # the report's 2.59 < 3.1 kgf.cm
    r.close()


def test_the_kept_parameters_give_the_torques_the_whole_file_gives():
    """The App keeps of the joints and servo models only what statics reads: its torque
    model is the one made from the whole parameters, number for number."""
    import statics
    r = Rig("kept")
    full = statics.Statics(r.app.arm, r.p)
    kept = r.app.statics()
    assert "min" not in r.app.params()["joints"][0]
    for qu in ((0, 22, 0, 0, 0, 0), (30, 5, -40, 20, 60, -10), (-80, 15, 85, -90, 120, 45)):
        q = r.app.arm.to_internal(qu)
        assert kept.torques(q, 0.2) == full.torques(q, 0.2)
        assert kept.margins(kept.torques(q, 0.2)) == full.margins(full.torques(q, 0.2))
    r.close()


def test_hold_stops_within_two_cycles_and_resume_goes_on():
    r = Rig("hold")
    r.cmd("MOVEJ 60 0 0 0 0 0")
    r.cycles(10)
    r.send(b"!")
    r.cycles(2)
    q_held = r.app.q_cmd
    r.cycles(10)
    assert r.app.q_cmd == q_held
    assert r.status()["state"].startswith("Hold")
    r.send(b"~")
    r.wait_idle(10)
    close(r.status()["Q"][0], 60.0, 0.05, "q1 after resume")
    r.close()


def test_jog_increment_and_joint_jog():
    r = Rig("jog")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    p0 = r.status()["MPos"]
    assert r.cmd("JOG X 5") == ["ok"]
    r.wait_idle(5)
    p1 = r.status()["MPos"]
    close(p1[0] - p0[0], 5.0, 0.02, "dx")
    close(p1[1:], p0[1:], 0.05, "the rest held")
    assert r.cmd("JOG J3 -10") == ["ok"]
    r.wait_idle(5)
    close(r.status()["Q"][2], -10.0, 0.05, "q3")
    r.close()


def test_continuous_jog_stops_by_itself_without_renewal():
    r = Rig("deadman")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    assert r.cmd("JOGV Y 10") == ["ok"]
    r.cycles(10)
    assert r.app.state == "Jog"
    r.cmd("JOGV Y 10")                   # renewed within 0.5 s
    r.run(0.45)
    assert r.app.state == "Jog"
    r.run(0.6)                           # no renewal: the dead-man ends it
    assert r.app.motion is None and r.app.state == "Idle", r.app.status()
    r.close()


def test_continuous_jog_ramps_and_the_dead_man_brakes():
    r = Rig("jog_ramp")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    acc = r.app.jog_accel_mm_s2
    assert acc == r.app.params()["control"]["jog_accel_mm_s2"] == 200.0
    ys = [r.app.arm.fk(r.app.q_cmd)[1][1]]

    def cycle():
        r.cycles(1)
        ys.append(r.app.arm.fk(r.app.q_cmd)[1][1])
    assert r.cmd("JOGV Y 20") == ["ok"]
    for _ in range(20):
        cycle()
    r.send("JOGV Y 20\n")                 # renewed: full speed
    for _ in range(20):
        cycle()
    steps = [b - a for a, b in zip(ys, ys[1:])]
    moving = [d for d in steps if abs(d) > 1e-9]
    # up from rest at 200 mm/s^2: 4 mm/s more per cycle, to 20 mm/s (0.4 mm per cycle)
    assert 0.0 < moving[0] <= acc * 0.02 * 0.02 + 0.01, moving[:3]
    assert abs(max(steps) - 0.4) < 0.01, max(steps)
    worst = max(abs(b - a) for a, b in zip(steps, steps[1:]))
    assert worst <= acc * 0.02 * 0.02 + 0.01, worst
    # no renewal: the dead-man brakes at the same rate, 1 mm (v^2 / 2a) after it fires
    y_fire = None
    for n in range(60):
        cycle()
        if y_fire is None and r.app.motion is not None and r.app.motion.stopping:
            y_fire = ys[-2]
        if r.app.motion is None:
            break
    assert r.app.motion is None and r.app.state == "Idle", r.app.status()
    assert y_fire is not None
    assert 0.7 < ys[-1] - y_fire < 1.4, ys[-1] - y_fire
    steps = [b - a for a, b in zip(ys, ys[1:])]
    worst = max(abs(b - a) for a, b in zip(steps, steps[1:]))
    assert worst <= acc * 0.02 * 0.02 + 0.01, worst
    r.close()


def test_hold_stops_a_continuous_jog_within_two_cycles():
    r = Rig("jog_hold")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    r.cmd("JOGV Y 20")
    r.cycles(15)
    r.send(b"!")
    r.cycles(2)
    q2 = r.app.q_cmd
    r.cycles(3)
    close(r.app.q_cmd, q2, 1e-6, "still after the hold")
    assert r.app.state in ("Idle", "Jog"), r.app.state
    r.close()


def test_feed_override_scales_a_line_once():
    # a 20 mm LINE at the default 1200 mm/min takes 1.1 s; with the override at 50 % it
    # moves at 10 mm/s (the override applies once, as it plays), and its ramps keep the
    # configured acceleration
    r = Rig("override")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    x, y, z = r.app.arm.fk(r.app.q_cmd)[1]
    times = []
    for pct, ty in ((100, y - 20.0), (50, y)):          # 20 mm away and back
        while r.app.feed_override > pct:
            r.send(b"\x92")                # -10 %
        assert r.app.feed_override == pct
        assert r.cmd("LINE %.3f %.3f %.3f" % (x, ty, z)) == ["ok"]
        t = 0
        while r.app.state != "Idle" and t < 500:
            r.cycles(1)
            t += 1
        times.append(t * 0.02)
    # 20 mm at 20 mm/s with the 200 mm/s^2 ramps: L / v + v / a = 1.1 s; at 10 mm/s with the
    # same real acceleration 2.05 s
    close(times[0], 1.1, 0.06, "100 %")
    close(times[1], 2.05, 0.06, "50 %")
    assert "Ov:50," in r.app.status()
    r.send(b"\x18")                        # a soft reset puts the override back to 100 %
    assert r.app.feed_override == 100.0 and "Ov:100," in r.app.status()
    r.close()


def test_jog_cancel_and_soft_reset():
    r = Rig("cancel")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    r.cmd("JOG Z 20")
    r.cycles(5)
    r.send(b"\x85")
    r.cycles(5)
    assert r.app.state == "Idle" and r.app.motion is None
    r.cmd("MOVEJ 40 0 0 0 30 0")
    r.cycles(10)
    q = r.app.estimate()
    r.take()
    r.send(b"\x18")
    out = r.take()
    assert out[0].startswith("Grbl 1.1")
    assert r.app.state == "Idle" and r.app.queue == []
    close(r.app.q_cmd, q, 1e-9, "estimate kept")
    r.close()


def test_tasks_save_list_go_line_delete():
    r = Rig("tasks")
    r.cmd("MOVEJ 10 0 10 0 30 0")
    r.wait_idle(10)
    assert r.cmd("TASK SAVE a") == ["ok"]
    r.cmd("MOVEJ -10 5 20 0 40 0")
    r.wait_idle(10)
    assert r.cmd("TASK SAVE b") == ["ok"]
    out = r.cmd("TASK LIST")
    assert [s[:8] for s in out] == ["[TASK:a:", "[TASK:b:", "ok"], out
    assert r.cmd("TASK GO a") == ["ok"]
    r.wait_idle(10)
    close(r.status()["Q"], [10, 0, 10, 0, 30, 0], 0.05, "at a")
    assert r.cmd("TASK LINE a b", wait=5) == ["ok"]
    r.wait_idle(15)
    close(r.status()["Q"], [-10, 5, 20, 0, 40, 0], 0.1, "at b")
    assert r.cmd("TASK DEL a") == ["ok"]
    assert r.cmd("TASK GO a")[-1].startswith("error:207")
    r.close()


def test_task_set_checks_and_moves_nothing():
    r = Rig("task_set")
    before = r.app.q_cmd
    assert r.cmd("TASK SET pick 10 5 -20 30 40 -50") == ["ok"]
    assert r.app.task_store().get("pick") == (10.0, 5.0, -20.0, 30.0, 40.0, -50.0)
    assert r.app.q_cmd == before and r.app.state == "Idle"
    assert r.cmd("TASK LIST")[0] == "[TASK:pick:10.000,5.000,-20.000,30.000,40.000,-50.000]"
    for line, code in (("TASK SET far 0 30 0 0 0 0", "error:204"),        # l2 beyond 22 mm
                       ("TASK SET x 1 2 3", "error:201"),
                       ("TASK SET x 1 2 3 4 5 nan", "error:2"),
                       ("TASK SET bad/name 0 0 0 0 0 0", "error:209")):
        out = r.cmd(line)
        assert out[-1].startswith(code), (line, out)
    assert r.app.task_store().names() == ["pick"] and r.app.q_cmd == before
    r.close()


def test_persistence_across_reset():
    r = Rig("persist")
    r.cmd("MOVEJ 15 3 -5 10 20 30")
    r.wait_idle(10)
    r.cycles(5)
    r.cmd("TASK SAVE p")
    r.cmd("CAL q3 -90 600 90 2400")
    r.cmd("CAL SAVE")
    r = None                                    # power off: one firmware in the heap at a time
    r2 = Rig("persist", keep=True, l2=3.0)      # power cycle: same flash, plant where it was
    close(r2.status()["Q"], [15, 3, -5, 10, 20, 30], 0.03, "restored pose")
    assert r2.app.task_store().names() == ["p"]
    assert r2.app.servos["q3"].cal["pulse_a_us"] == 600.0
    r2.close()


def test_corrupt_pose_file_reported_and_set_aside():
    r = Rig("corrupt")
    with open(r.folder + "/pose.json", "w") as f:
        f.write("{garbage")
    r = None
    r2 = Rig("corrupt", keep=True)
    out = r2.take()
    assert any(s.startswith("[MSG:pose:") for s in out), out
    assert "pose.json.bad" in r2.fs.listdir()
    close(r2.status()["Q"], [0.0] * 6, 1e-6, "defaults")
    r2.close()


def test_line_too_long_and_bad_bytes_one_error_each():
    r = Rig("framing")
    r.take()
    r.send(b"FK " + b"1 " * 80 + b"\n")
    r.send(b"FK 0 0 0 0 0 0\x01\n")
    r.send(b"FK 0 0 0 0 0 0\n")
    out = r.take()
    assert out[0].startswith("error:11") and out[1].startswith("error:202"), out
    assert out[-1] == "ok" and len(out) == 4
    # a byte >= 0x80 that is no realtime byte is dropped before framing (GRBL): no error
    r.send(b"\xffFK 0 0 0\xe9 0 0 0\xc2\n")
    assert r.take()[-1] == "ok"
    r.close()


def test_stall_raises_alarm_and_home_clears_it():
    r = Rig("stall")
    r.plant.jam()
    r.cmd("MOVEJ 0 15 0 0 0 0")
    r.run(2.0)
    assert r.app.state == "Alarm", r.app.status()
    assert r.cmd("MOVEJ 0 0 0 0 0 0")[-1].startswith("error:9")
    r.plant.jam(False)
    assert r.cmd("HOME")[-1] == "ok"
    r.wait_idle(20)
    assert r.app.state == "Idle"
    close(r.status()["Q"], [0.0, 0.0, 0.0, 0.0, 30.0, 0.0], 0.05, "HOME ends in the ready pose")
    r.close()


def test_pulse_calibration_aid():
    r = Rig("pulse")
    out = r.cmd("PULSE q3 1600")
    assert out[0].startswith("[PULSE:q3=1600.0") and out[-1] == "ok", out
    assert r.app.servos["q3"].enabled is False
    assert r.cmd("PULSE q3 5000")[-1].startswith("error:209")
    assert r.cmd("PULSE l2 1500")[-1].startswith("error:209")
    assert r.cmd("ENABLE") == ["ok"] and r.app.servos["q3"].enabled
    r.close()


def test_a_jog_beyond_the_travel_is_refused_as_a_grbl_jog_is():
    r = ready("jog_travel")
    q = r.app.q_cmd
    # huge but finite in single precision too (3e38 < 3.4e38; 1e300 is inf there, refused
    # as a bad number: error:2)
    for line in ("JOG X 3e38", "JOG J1 3e38", "JOG X 1e30", "JOG J2 30", "JOG Z 100", "JOG RX 200",
                 "$J=G91 X1000000 F100"):
        out = r.cmd(line)
        assert len(out) == 1 and out[0].startswith("error:15 "), (line, out)
        r.cycles(5)
        assert r.app.q_cmd == q and r.app.queue == [] and r.app.motion is None, line
        assert r.status()["state"] == "Idle"
    assert r.cmd("JOG X 1") == ["ok"]            # a jog inside the travel still goes
    r.wait_idle(5)
    close(r.app.arm.fk(r.app.q_cmd)[1][0] - r.app.arm.fk(q)[1][0], 1.0, 0.02, "dx")
    r.close()


def _boom(*args):
    raise ZeroDivisionError("injected")


def test_an_exception_in_a_cycle_holds_the_arm_and_raises_an_alarm():
    r = ready("fault_cycle")
    assert r.cmd("MOVEJ 80 0 0 0 30 0") == ["ok"]
    r.cycles(3)
    r.app.motion.next = _boom                     # a bug in the playing motion
    r.cycles(1)
    out = r.take()
    assert "ALARM:14" in out, out
    assert [s for s in out if s.startswith("[MSG:internal error: ZeroDivisionError: injected")], out
    q = r.app.q_cmd
    r.cycles(20)                                  # held where it was, no alarm every cycle
    assert r.app.q_cmd == q and r.app.motion is None and r.take() == []
    st = r.status()
    assert st["state"] == "Alarm" and st["A"] == [14.0], st
    assert r.cmd("MOVEJ 0 0 0 0 30 0")[-1].startswith("error:9 ")
    assert r.cmd("$X")[-1] == "ok"
    assert r.cmd("MOVEJ 0 0 0 0 30 0") == ["ok"]
    r.wait_idle(10)
    close(r.status()["Q"], [0, 0, 0, 0, 30, 0], 0.05, "Q")
    r.close()


def test_an_exception_in_a_command_answers_61_then_the_arm_holds_in_an_alarm():
    r = ready("fault_cmd")
    r.app.arm.fk = _boom
    out = r.cmd("FK 0 0 0 0 0 0")
    assert out[0].startswith("error:211 internal error: ZeroDivisionError"), out
    assert out[1:] == ["ALARM:14", "[MSG:internal error: ZeroDivisionError: injected]"], out
    del r.app.arm.fk
    assert r.status()["state"] == "Alarm"
    r.close()


def test_an_exception_in_the_axis_loop_holds_the_arm_too():
    r = ready("fault_axis")
    r.app.axis_update = _boom
    r.run(0.1)
    assert r.app.state == "Alarm" and r.app.alarm == 14
    assert r.take().count("ALARM:14") == 1
    r.close()


class _NoInput:
    """main.run's select module with nothing ever waiting on the serial line."""
    POLLIN = 1

    class poll:
        def register(self, stream, mask):
            pass

        def poll(self, timeout):
            return []


def test_main_run_calls_the_axis_update_itself_and_holds_the_arm_when_it_raises():
    """main.run calls App.axis_update with no App method between (the l2 loop's cost on a
    board): an exception from it is a fault there too, ALARM:14 once, and the loop runs on
    (the control cycles go on) until Ctrl-C, which goes through."""
    r = ready("fault_run")
    calls = []

    def update(us):
        calls.append(us)
        _boom()

    r.app.axis_update = update
    cycles = [0]
    step0 = r.app.step

    def step(dt):
        cycles[0] += 1
        if cycles[0] > 4:
            raise KeyboardInterrupt
        step0(dt)

    r.app.step = step
    select0 = main.select
    main.select = _NoInput
    try:
        main.run(r.app, r.board, 50, 500)
    except KeyboardInterrupt:
        pass
    else:
        raise AssertionError("main.run returned")
    finally:
        main.select = select0
        r.app.step = step0
    assert len(calls) >= 20 and all(0 < us <= 20000 for us in calls), calls
    assert r.app.state == "Alarm" and r.app.alarm == 14, r.app.status()
    assert r.take().count("ALARM:14") == 1
    r.close()


def _interrupt(*args):
    raise KeyboardInterrupt


def test_keyboard_interrupt_goes_through_the_loop():
    r = ready("fault_kbd")
    r.cmd("MOVEJ 40 0 0 0 30 0")
    r.cycles(2)
    r.app.motion.next = _interrupt
    try:
        r.cycles(1)
    except KeyboardInterrupt:
        pass
    else:
        raise AssertionError("KeyboardInterrupt was caught")
    r.close()


def _jogv_into_the_q3_limit(r):
    r.cmd("MOVEJ 0 0 80 0 30 0")
    r.wait_idle(10)
    r.cmd("JOGV J3 30")
    for _ in range(40):
        r.cycles(1)
        if r.app.motion is None:
            break
    assert "Lim:q3" in r.app.status(), r.app.status()


def test_lim_in_the_status_goes_when_the_arm_moves_on_and_after_a_reset():
    r = Rig("lim")
    _jogv_into_the_q3_limit(r)
    assert r.cmd("MOVEJ 0 0 70 0 30 0") == ["ok"]     # away from the limit
    r.cycles(2)
    assert "Lim:" not in r.app.status(), r.app.status()
    r.wait_idle(5)
    assert "Lim:" not in r.app.status(), r.app.status()
    _jogv_into_the_q3_limit(r)
    r.send(b"\x18")
    assert "Lim:" not in r.app.status(), r.app.status()
    r.close()


def test_the_rig_flash_is_a_temporary_folder_that_cleanup_removes():
    import os

    import rig
    r = Rig("tmp_flash")
    getenv = getattr(os, "getenv", None)            # (a board's os has none)
    base = (getenv and getenv("TMPDIR")) or "/tmp"
    assert r.folder.startswith(base.rstrip("/") + "/") and "/tests/" not in r.folder, r.folder
    r.cmd("TASK SAVE a")
    assert "tasks.json" in r.fs.listdir()
    top = rig.root()
    rig.cleanup()                                 # what run.py does after every test
    for path in (r.folder, top):
        try:
            os.stat(path)
            raise AssertionError(path + " is still there")
        except OSError:
            pass
    r2 = Rig("tmp_flash")                         # a new temporary folder for the next rig
    assert r2.cmd("FK 0 0 0 0 0 0")[-1] == "ok"
    r2.close()


def test_a_broken_gcode_module_is_reported_at_boot_not_hidden():
    import sys

    import rig
    folder = rig.folder_of("gcode_broken_src")
    rig.wipe(folder)
    import os
    os.mkdir(folder)
    with open(folder + "/gcode.py", "w") as f:
        f.write("import no_such_module_in_this_build\n")     # gcode.py is there, its import fails
    saved = sys.modules.pop("gcode", None)
    sys.path.insert(0, folder)
    try:
        r = Rig("gcode_broken")
    finally:
        sys.path.remove(folder)
        sys.modules.pop("gcode", None)
        if saved is not None:
            sys.modules["gcode"] = saved
        rig.wipe(folder)
    out = r.take()
    msg = [s for s in out if s.startswith("[MSG:G-code off: ")]     # ImportError (CPython: a subclass)
    assert msg and "no_such_module_in_this_build" in msg[0], out
    assert r.app.gcode is None
    assert r.cmd("G0 X0")[-1].startswith("error:20 ")
    r.close()


def _cycles_to_plan(clock_us):
    r = Rig("plan_clock", clock_us=clock_us)
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    x, y, z = r.app.arm.fk(r.app.q_cmd)[1]
    r.take()
    r.send("LINE %.3f %.3f %.3f\n" % (x + 20.0, y, z))
    n = 0
    while not r.out and n < 100:
        r.cycles(1)
        n += 1
    assert r.take() == ["ok"]
    r.close()
    return n


def test_line_planning_keeps_to_its_time_budget_per_cycle():
    # a clock that runs 3 ms per reading: two checks fit the 5 ms budget of a cycle, so the
    # 20 mm line (20 points to check, then its verdict) takes 11 cycles, not the 3 that
    # PLAN_POINTS = 8 checks per cycle give
    t = [0]

    def slow_us():
        t[0] += 3000
        return t[0]

    fast = _cycles_to_plan(None)
    slow = _cycles_to_plan((slow_us, lambda a, b: a - b))
    assert fast == 3 and slow == 11, (fast, slow)


def test_soft_reset_drops_the_partial_line():
    r = ready("reset_partial")
    q = r.app.q_cmd
    r.send(b"MOVEJ 40 0 0 0 30 0")                # no end of line yet
    r.send(b"\x18")
    r.take()
    r.send(b"\n")                                 # ends an empty line: the MOVEJ is gone
    assert r.take() == ["ok"]
    r.send(b"FK 0 0 0\x18 0 0 0\n")               # what came before 0x18 is no part of the line
    out = r.take()
    assert out[-1].startswith("error:") and not [s for s in out if s.startswith("[FK:")], out
    r.cycles(20)
    assert r.app.q_cmd == q and r.app.queue == [] and r.app.motion is None
    r.close()


def test_a_calibration_with_an_absurd_angle_is_refused():
    r = Rig("cal_range")
    old = dict(r.app.servos["q3"].cal)
    for line in ("CAL q3 -1e38 600 90 2400", "CAL q3 -90 600 200 2400", "CAL q3 -90 600 90 2400 100"):
        assert r.cmd(line)[-1].startswith("error:209 "), line
        assert r.app.servos["q3"].cal == old
    assert r.cmd("CAL q3 -90 600 90 2400") == ["ok"]
    r.close()


_RESET_MSG = "[MSG:Reset during motion: stopped where it was, position kept, no alarm]"


def _reset_during(name, line, cycles):
    """GRBL raises ALARM:3 for a reset in motion (its steppers may have lost steps); here
    the servos hold what they are sent and the l2 encoder keeps counting: the arm stops
    where it is, says so, and stays Idle (docs/protocol.md, "Realtime bytes")."""
    r = ready(name)
    assert r.cmd(line)[-1] == "ok", line
    r.cycles(cycles)
    assert r.app.state in ("Run", "Jog"), (line, r.app.status())
    r.take()
    r.send(b"\x18")
    out = r.take()
    assert out[0].startswith("Grbl 1.1") and _RESET_MSG in out, (line, out)
    assert not [s for s in out if s.startswith("ALARM")], out
    q = r.app.q_cmd
    r.cycles(30)
    assert r.app.state == "Idle" and r.app.queue == [] and r.app.motion is None
    close(r.app.q_cmd, q, 0.0, line + ": nothing moves after the reset")
    close(r.status()["Q"], r.app.arm.to_user(q), 0.05, line + ": the arm is where it stopped")
    assert r.cmd("MOVEJ 0 5 0 0 30 0") == ["ok"], "no $X needed"
    r.wait_idle(10)
    close(r.status()["Q"], [0, 5, 0, 0, 30, 0], 0.05, line + ": moves again")
    r.close()


def test_a_soft_reset_during_a_line_stops_there_without_an_alarm():
    _reset_during("reset_run", "G1 X20 Y100 Z60 F300", 25)


def test_a_soft_reset_during_a_jog_stops_there_without_an_alarm():
    _reset_during("reset_jog", "$J=G91 Y-20 F300", 25)


def test_a_soft_reset_during_a_joint_move_stops_there_without_an_alarm():
    _reset_during("reset_joint", "MOVEJ 40 20 -40 0 30 0", 10)


def test_a_soft_reset_when_idle_says_nothing_of_motion():
    r = ready("reset_idle")
    r.take()
    r.send(b"\x18")
    out = r.take()
    assert out[0].startswith("Grbl 1.1") and _RESET_MSG not in out, out
    r.close()


def test_a_soft_reset_while_homing_keeps_l2_counting_from_its_last_zero():
    r = Rig("reset_home")
    assert r.cmd("HOME")[-1] == "ok"
    r.cycles(10)
    assert r.app.state == "Home"
    r.take()
    r.send(b"\x18")
    out = r.take()
    assert _RESET_MSG in out, out
    r.run(1.0)
    assert r.app.state == "Idle" and r.app.axis.homed
    assert r.cmd("MOVEJ 0 8 0 0 30 0") == ["ok"]
    r.wait_idle(10)
    close(r.status()["Q"][1], 8.0, 0.05, "l2 moves again")
    close(r.plant.l2, 8.0, 0.05, "and the plant's carriage with it")
    r.close()
