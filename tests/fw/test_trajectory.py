# test_trajectory.py - straight lines (on the segment, slerped, refused where infeasible)
# and joint moves (speeds respected, all joints arriving together).
from math import pi, sqrt

import reach
import rigm
import rotation
import tol
import replay
import trajectory
from fwtest import arm, close, params

DEG = pi / 180.0


def dist_to_segment(p, a, b):
    d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    L2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    v = (p[0] - a[0], p[1] - a[1], p[2] - a[2])
    t = 0.0 if L2 == 0 else (v[0] * d[0] + v[1] * d[1] + v[2] * d[2]) / L2
    t = min(1.0, max(0.0, t))
    e = (v[0] - t * d[0], v[1] - t * d[1], v[2] - t * d[2])
    return sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), t


def check_line(a, line, step_mm):
    prev_t = -1.0
    count = 0
    prev_p = None
    for k, q in replay.points(line):
        assert a.within_limits(q, 0.0)
        R, p = a.fk(q)
        Rk, pk = line.pose(k)
        ep, er = reach.pose_error(a, q, Rk, pk)
        assert ep <= 1e-3 and er <= 1e-5, (k, ep, er)
        dist, t = dist_to_segment(p, line.p0, line.p_end)
        assert dist <= 1e-3, (k, dist)
        assert t >= prev_t - 1e-9, "points go forward"
        prev_t = t
        if prev_p is not None:
            step = sqrt(sum((p[i] - prev_p[i]) ** 2 for i in range(3)))
            assert step <= step_mm + 2e-3, step
        prev_p = p
        count += 1
    assert count == line.n
    close(prev_p, line.p_end, 1e-3, "ends at the target")


def test_pure_x_and_pure_z_lines():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    R0, p0 = a.fk(q0)
    for d in ((25.0, 0.0, 0.0), (-25.0, 0.0, 0.0), (0.0, 0.0, 30.0), (0.0, 0.0, -30.0),
              (0.0, 12.0, 0.0)):
        pe = (p0[0] + d[0], p0[1] + d[1], p0[2] + d[2])
        line = trajectory.Line(a, q0, R0, pe)
        assert line.ok, (d, line.reason)
        assert line.n == int(abs(sum(d))) + 1, line.n
        check_line(a, line, 1.0)


def test_orientation_is_slerped():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    R0, p0 = a.fk(q0)
    R1 = rotation.mul(rotation.rpy_to_R(0.3, 0.0, 0.0), R0)
    line = trajectory.Line(a, q0, R1, (p0[0] + 15.0, p0[1], p0[2]))
    assert line.ok, line.reason
    w = rigm.rot_error(R1, R0)
    n = line.n - 1
    for k, q in replay.points(line):
        R, p = a.fk(q)
        s = k / n
        want = rotation.mul(rotation.exp((s * w[0], s * w[1], s * w[2])), R0)
        e = rigm.rot_error(want, R)
        assert sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2) < 1e-5, k
    # 17.2 deg at 1 deg per point sets the spacing: 18 segments, not 15
    assert line.n == 19, line.n


def test_point_count_and_step_options():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    R0, p0 = a.fk(q0)
    pe = (p0[0] + 20.0, p0[1], p0[2] - 10.0)
    line = trajectory.Line(a, q0, R0, pe, points=5)
    assert line.ok and line.n == 5
    check_line(a, line, line.length_mm / 4)
    line = trajectory.Line(a, q0, R0, pe, step_mm=0.5)
    assert line.ok and line.n == 46, line.n


def test_refused_at_a_limit_with_the_distance():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 45, 0))
    R0, p0 = a.fk(q0)
    line = trajectory.Line(a, q0, R0, (p0[0], p0[1], p0[2] + 100.0))
    assert not line.ok
    assert line.status == "limit:l2", line.status
    assert 40.0 < line.at_mm < 60.0, line.at_mm
    assert "mm of 100.0 mm" in line.reason and "l2" in line.reason, line.reason
    assert line.q_end is None
    raised = False
    try:
        for _ in replay.points(line):
            pass
    except ValueError:
        raised = True
    assert raised, "an infeasible line must not be played"


def test_refused_near_the_wrist_singularity_never_jumps():
    a = arm()
    qa = a.to_internal((0, 0, 0, 30, 20, 0))
    qb = a.to_internal((0, 0, 0, -30, -20, 0))
    Rb, pb = a.fk(qb)
    line = trajectory.Line(a, qa, Rb, pb)
    assert not line.ok
    assert line.status == "singular:wrist", line.status
    assert "wrist singularity" in line.reason


def test_start_outside_limits_refused():
    a = arm()
    q0 = (0.0, 30.0, 0.0, 0.0, 0.5, 0.0)
    R0, p0 = a.fk(q0)
    line = trajectory.Line(a, q0, R0, (p0[0] + 5, p0[1], p0[2]))
    assert not line.ok and line.status == "limit:l2" and line.at_mm == 0.0


def test_joint_speeds_from_params():
    speeds, accels = trajectory.joint_limits(params())
    close(speeds[0], (pi / 3) / 0.2, 1e-12, "MG995")
    close(speeds[2], (pi / 3) / 0.13, 1e-12, "MG92B")
    p = params()
    if "axis" in p:
        close(speeds[1], p["axis"]["max_speed_mm_s"], 1e-12, "axis")
    del p["axis"]
    assert trajectory.joint_limits(p)[0][1] == trajectory.DEFAULT_L2_SPEED_MM_S
    p["joints"][1]["max_speed_mm_s"] = 12.5
    assert trajectory.joint_limits(p)[0][1] == 12.5


def test_joint_move_respects_speeds_and_arrives_together():
    a = arm()
    speeds, accels = trajectory.joint_limits(params())
    q0 = a.to_internal((-60, -20, 30, 80, -45, 10))
    q1 = a.to_internal((70, 15, -40, -80, 60, -90))
    for profile in (trajectory.TRAPEZOID, trajectory.QUINTIC):
        mv = trajectory.JointMove(a, speeds, accels, q0, q1, profile)
        assert mv.status == "ok"
        dt = 0.002
        prev = q0
        peak = [0.0] * 6
        n = 0
        # a sample is q0 + s d with s from the time law (8 roundings); two samples' difference
        # over dt, against the speed limit itself rounded (docs/float32.md, "Lines and moves")
        slack = [2.0 * tol.n_u(10, abs(q0[i]) + abs(q1[i] - q0[i])) / dt for i in range(6)]
        for q in replay.samples(mv, dt):
            for i in range(6):
                v = abs(q[i] - prev[i]) / dt
                assert v <= speeds[i] * (1 + tol.n_u(4)) + slack[i], (profile, i, v)
                peak[i] = max(peak[i], v)
            prev = q
            n += 1
        assert prev == mv.q_end
        assert abs(n * dt - mv.duration) <= dt
        # the slowest joint runs at (nearly) its top speed: the duration is the shortest
        assert max(peak[i] / speeds[i] for i in range(6)) > 0.98
        # all joints are on the same fraction of their way at every instant
        for t in (0.1 * mv.duration, 0.5 * mv.duration, 0.9 * mv.duration):
            q = mv.at(t)
            s = [(q[i] - q0[i]) / (q1[i] - q0[i]) for i in range(6)]
            e = max(tol.n_u(6, 1.0 + 2.0 * abs(q0[i]) / abs(q1[i] - q0[i])) for i in range(6))
            close(s, [s[0]] * 6, 2.0 * e, "same fraction")


def test_joint_move_l2_acceleration_and_limits():
    a = arm()
    speeds, accels = trajectory.joint_limits(params())
    mv = trajectory.JointMove(a, speeds, (None, 400.0, None, None, None, None),
                              (0.0,) * 6, (0.0, 4.0, 0.0, 0.0, 0.0, 0.0))
    # 4 mm at 40 mm/s would take 0.13 s; 400 mm/s^2 needs sqrt(4 * 5.33 / 400) = 0.23 s
    close(mv.duration, sqrt(4.0 * (1 / 0.75 / 0.25) / 400.0), tol.n_u(12, 0.23), "accel-bound")
    mv = trajectory.JointMove(a, speeds, accels, (0.0,) * 6, (0.0, 30.0, 0.0, 0.0, 0.0, 0.0))
    assert mv.status == "limit:l2"
    mv = trajectory.JointMove(a, speeds, accels, (0.0,) * 6, (0.0,) * 6)
    assert mv.duration == 0.0 and list(replay.samples(mv, 0.02)) == [(0.0,) * 6]
    half = trajectory.JointMove(a, speeds, accels, (0.0,) * 6, (1.0, 0, 0, 0, 0, 0),
                                speed_scale=0.5)
    full = trajectory.JointMove(a, speeds, accels, (0.0,) * 6, (1.0, 0, 0, 0, 0, 0))
    close(half.duration, 2 * full.duration, tol.n_u(6, half.duration), "speed_scale")


def test_deferred_planning_gives_the_same_verdict():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    R0, p0 = a.fk(q0)
    for pe in ((p0[0] + 20.0, p0[1], p0[2]), (p0[0], p0[1], p0[2] + 100.0)):
        now = trajectory.Line(a, q0, R0, pe)
        later = trajectory.Line(a, q0, R0, pe, defer=True)
        assert later.status == "planning"
        rounds = 0
        while not later.plan(4):
            rounds += 1
        assert rounds >= 1
        assert (later.ok, later.status, later.at_point, later.reason) == \
            (now.ok, now.status, now.at_point, now.reason)


def test_a_line_from_outside_the_limits_says_so_in_plain_words():
    a = arm()
    q = a.to_internal((0, 0, 0, 0, 95, 0))          # q5 beyond its 90 deg
    R, p = a.fk(q)
    line = trajectory.Line(a, q, R, (p[0] + 5.0, p[1], p[2]))
    assert not line.ok and line.status == "limit:q5", line.status
    assert line.reason.endswith(": the line starts outside the limits of q5"), line.reason


def test_a_released_line_plays_the_same_points():
    """A line waiting in the queue forgets its start frame (Line.release); played, it solves
    exactly the points the kept line does, and a LineMotion steps through those same points
    (as replay.points gives them) cycle by cycle."""
    import motion
    a = arm()
    q0 = a.to_internal((10, 5, -20, 15, 40, -25))
    R0, p0 = a.fk(q0)
    R1 = rotation.mul(rotation.rpy_to_R(0.0, 0.0, 10 * DEG), R0)
    target = (p0[0] + 6.0, p0[1] - 4.0, p0[2] + 3.0)
    kept = trajectory.Line(a, q0, R1, target)
    assert kept.ok and kept.n > 5, kept.reason
    released = trajectory.Line(a, q0, R1, target)
    released.release()
    assert released.R0 is None and released.p0 is None
    want = [q for _, q in replay.points(kept)]
    assert [q for _, q in replay.points(released)] == want
    speeds, _ = trajectory.joint_limits(params())
    seen = []
    for drop in (False, True):
        line = trajectory.Line(a, q0, R1, target)
        m = motion.LineMotion(line, 20.0, 0.4, speeds, accel=200.0)
        if drop:
            m.release()              # as the planner does to a line that waits
        m.begin(q0)
        pts = [m.qa]
        q = q0
        out = []
        for _ in range(2000):
            if m.done:
                break
            q = m.next(q, 0.02)
            out.append(q)
            if m.qa is not pts[-1]:
                pts.append(m.qa)
        assert m.done
        assert pts == want[:len(pts)] and len(pts) >= len(want) - 1, (len(pts), len(want))
        seen.append(out)
    assert seen[0] == seen[1]


def test_a_queued_line_keeps_its_attribute_tables_small():
    """What a queued line block holds of its own (a board keeps 16): a Line's attributes fit
    a table of 23 slots (24 would take 29), the usual solve settings are one shared tuple, an
    ok line's at_mm is its length itself; a LineMotion waits as one record of floats and at
    most 4 attributes (the rest are on the class until they change), a waiting one-segment
    block lets its Line go, and begun, it plays from its record exactly what it would have."""
    import motion
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    R0, p0 = a.fk(q0)
    line = trajectory.Line(a, q0, R0, (p0[0] + 0.5, p0[1] - 0.3, p0[2]))
    assert line.ok, line.reason
    speeds, _ = trajectory.joint_limits(params())
    assert len(line.__dict__) <= 23, sorted(line.__dict__)
    assert line._solve is trajectory._SOLVE
    assert line.at_mm is line.length_mm
    assert [q for _, q in replay.points(line)] == [q0, line.q_end]
    played = []
    d = line.d                            # (the line forgets it while it waits)
    for wait in (False, True):
        m = motion.LineMotion(line, 20.0, 0.4, speeds, accel=200.0)
        tau = m.tau_left()
        if wait:
            m.release()                   # as the planner does to a block that waits
            assert line.segments == 1 and m.line is None
            assert len(m.__dict__) <= 4, sorted(m.__dict__)
            assert m.tau_left() == tau and m.heading() == tuple(x / line.length_mm for x in d)
            assert (m.sigma, m.sigma_exit, m.u, m.done, m.stopping, m.kind) == (0.0, 0.0, 0.0, False, False, "run")
        m.begin(q0)
        assert m.qa is q0 and m.qb == line.q_end and m.end == line.q_end and m.tau_left() == tau
        q = q0
        out = []
        for _ in range(100):              # playing sets its own, and ends at the checked end
            q = m.next(q, 0.02)
            out.append(q)
            assert m.sigma > 0.0
            if m.done:
                break
        assert m.done and q == line.q_end
        played.append(out)
    assert played[0] == played[1]
    longer = trajectory.Line(a, q0, R0, (p0[0] + 5.0, p0[1] - 0.3, p0[2]))
    m = motion.LineMotion(longer, 20.0, 0.4, speeds, accel=200.0)
    m.release()
    assert m.line is longer and longer.R0 is None and longer.segments > 1
    assert len(m.__dict__) <= 5, sorted(m.__dict__)


def test_a_line_s_last_point_is_its_checked_end():
    """Replaying the last point's solve gives the checked end exactly, so a LineMotion takes
    line.q_end itself for it: a queued one-segment line (a short G-code block) holds one copy."""
    import motion
    a = arm()
    q0 = a.to_internal((10, 5, -20, 15, 40, -25))
    R0, p0 = a.fk(q0)
    speeds, _ = trajectory.joint_limits(params())
    for dx, n_min in ((0.6, 2), (6.0, 6)):
        line = trajectory.Line(a, q0, R0, (p0[0] + dx, p0[1] - 0.3, p0[2]))
        assert line.ok and line.n >= n_min, (line.reason, line.n)
        pts = [q for _, q in replay.points(line)]
        n = line.segments
        again = line._next(pts[n - 1], pts[n - 2] if n >= 2 else None, n)[0]   # replayed
        assert again == line.q_end and pts[-1] is line.q_end
        m = motion.LineMotion(line, 20.0, 0.4, speeds, accel=200.0)
        m.begin(line.q_start)
        assert (m.qb is m.end) == (line.segments == 1) and m.end == line.q_end
