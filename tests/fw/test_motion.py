# test_motion.py - jog speed ramps (motion.JogMotion with accel): up, down, reversal, stops.
from math import pi, sqrt

import jog
import motion
import ramp
import tol
from fwtest import arm, close, rng, uniform

DEG = pi / 180.0
DT = 0.02


def _x(a, q):
    return a.fk(q)[1][0]


def _run(m, a, q, cycles=400, on_cycle=None):
    """Play m until done: (q, per-cycle x displacements of the tool point, mm)."""
    steps = []
    x = _x(a, q)
    n = 0
    while not m.done and n < cycles:
        q = m.next(q, DT)
        x1 = _x(a, q)
        steps.append(x1 - x)
        x = x1
        n += 1
        if on_cycle is not None:
            on_cycle(n, m)
    assert m.done, "the jog did not end"
    return q, steps


def _ramps_within(steps, accel, slack=0.02):
    # consecutive per-cycle displacements differ by at most accel dt^2 (plus the jog's
    # small tracking residual): no velocity step
    worst = 0.0
    for i in range(1, len(steps)):
        d = abs(steps[i] - steps[i - 1])
        worst = d if d > worst else worst
    assert worst <= accel * DT * DT + slack, (worst, accel * DT * DT)
    return worst


def test_increment_ramps_up_and_lands_exactly():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    J = jog.Jog(a)
    J.sync(q0)
    m = motion.JogMotion(J, ("cart", jog.BASE, 0), 5.0, 10.0, 200.0)
    q, steps = _run(m, a, q0)
    close(_x(a, q) - _x(a, q0), 5.0, 0.02, "lands on the increment")
    moving = [s for s in steps if s > 1e-6]
    # from rest and to rest: the first and last steps are at most accel dt^2
    assert moving[0] <= 200.0 * DT * DT + 0.01 and moving[-1] <= 200.0 * DT * DT + 0.01, (
        moving[:3], moving[-3:])
    assert max(steps) <= 10.0 * DT + 0.01                                    # never over speed
    _ramps_within(steps, 200.0)
    # 0.05 s up, 0.45 s at 10 mm/s, 0.05 s down: 0.55 s, plus the settle steps
    assert 26 <= len(moving) <= 30, len(moving)
    # without accel: full speed from the first cycle (the old behaviour, still there)
    J.sync(q0)
    m = motion.JogMotion(J, ("cart", jog.BASE, 0), 5.0, 10.0)
    q, steps = _run(m, a, q0)
    assert steps[0] > 0.19, steps[:2]
    close(_x(a, q) - _x(a, q0), 5.0, 0.02, "no accel")


def test_continuous_jog_soft_stop_and_reversal():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    J = jog.Jog(a)
    J.sync(q0)
    v = 20.0
    acc = 200.0
    m = motion.JogMotion(J, ("cart", jog.BASE, 0), None, v, acc)

    def script(n, mo):
        if n == 30:
            mo.set_velocity(-v)        # reverse: through a ramp, not a jump
        elif n == 70:
            mo.stop(soft=True)         # the dead-man: decelerate
    q, steps = _run(m, a, q0, on_cycle=script)
    _ramps_within(steps, acc)
    assert max(steps) > 0.39 and min(steps) < -0.39, (max(steps), min(steps))
    # the soft stop runs out over v / a = 0.1 s: v^2 / 2a = 1 mm beyond where it began
    after = steps[69:]
    moved = -sum(after)
    assert 0.8 < moved < 1.3, moved
    # a hard stop (jog cancel, '!') ends at once: no step after it
    J.sync(q0)
    m = motion.JogMotion(J, ("cart", jog.BASE, 0), None, v, acc)
    q = q0
    for _ in range(20):
        q = m.next(q, DT)
    m.stop()
    x = _x(a, q)
    q1 = m.next(q, DT)
    assert abs(_x(a, q1) - x) < 0.01


def test_joint_jog_ramps_in_its_own_units():
    a = arm()
    q0 = a.to_internal((0, 0, 0, 0, 30, 0))
    J = jog.Jog(a)
    acc = 720.0 * DEG
    m = motion.JogMotion(J, ("joint", 2), 10.0 * DEG, 30.0 * DEG, acc)
    q = q0
    last = 0.0
    worst = 0.0
    n = 0
    while not m.done and n < 200:
        qn = m.next(q, DT)
        d = qn[2] - q[2]
        worst = max(worst, abs(d - last))
        last = d
        q = qn
        n += 1
    close(q[2] - q0[2], 10.0 * DEG, 1e-9 + tol.n_u(n + 2, 0.35), "q3 lands")      # n sums (tol.py)
    assert worst <= acc * DT * DT + 1e-9 + tol.n_u(4, 0.35), (worst, acc * DT * DT)
    # JOGV 0 stands still (the ramp does not creep)
    m = motion.JogMotion(J, ("joint", 2), None, 0.0, acc)
    q = q0
    for _ in range(10):
        q = m.next(q, DT)
    close(q, q0, 1e-12, "JOGV 0")


def test_stop_speed_lands_exactly():
    close(ramp.stop_speed(1.0, 4.0, 0.02), 18.0, 1e-9, "the docstring's example")
    assert ramp.stop_speed(0.0, 4.0, 0.02) == 0.0 and ramp.stop_speed(1.0, 0.0, 0.02) == 0.0
    r = rng(7)
    for _ in range(300):
        dist = uniform(r, 0.0, 50.0)
        adt = uniform(r, 0.01, 10.0)
        dt = uniform(r, 0.001, 0.05)
        v = ramp.stop_speed(dist, adt, dt)
        v0 = v
        # brake from v by adt per cycle: the steps add up to dist, the last is <= adt dt
        left = dist
        last = 0.0
        n = 0
        while v > 1e-12 and n < 100000:
            last = v * dt
            left -= last
            v -= adt
            n += 1
        # + the rounding of this loop's own sums (docs/float32.md, "Lines and moves")
        assert abs(left) <= 1e-9 * (1.0 + dist) + tol.n_u(18 + 2 * n, dist), (dist, adt, dt, left)
        assert last <= adt * dt * (1.0 + 1e-9) + tol.n_u(n + 10, v0 * dt), (last, adt * dt)


# ------------------------------------------------------------------ lines: speed profile
class _Leg:
    """What junction() reads of a LineMotion."""

    def __init__(self, d, kind="run"):
        self.d = d
        self.kind = kind

    def heading(self):
        return self.d


def test_junction_speeds():
    x = (1.0, 0.0, 0.0)
    y = (0.0, 1.0, 0.0)
    close(motion.junction(_Leg(x), _Leg(y), 200.0, 0.01), 2.1974, 1e-3, "90 deg")
    assert motion.junction(_Leg(x), _Leg(x), 200.0, 0.01) == float("inf")
    assert motion.junction(_Leg(x), _Leg((-1.0, 0.0, 0.0)), 200.0, 0.01) == 0.0
    assert motion.junction(_Leg(x), _Leg(None), 200.0, 0.01) == 0.0          # a pure turn
    assert motion.junction(_Leg(x), _Leg(y, "jog"), 200.0, 0.01) == 0.0
    c5 = motion.junction(_Leg(x), _Leg((0.9962, 0.0872, 0.0)), 200.0, 0.01)   # a 5 deg bend
    assert c5 > 20.0, c5


def _play(r, lines, cycles=600):
    """Send the LINE commands at once (as a streaming sender does), then play until Idle:
    the tool point every cycle from the first."""
    import rotation
    a = r.app.arm
    R = a.fk(r.app.q_cmd)[0]
    rpy = [v / DEG for v in rotation.R_to_rpy(R)]
    r.take()
    r.send("".join("LINE %.4f %.4f %.4f %.4f %.4f %.4f\n" % (tuple(p) + tuple(rpy)) for p in lines))
    pts = [a.fk(r.app.q_cmd)[1]]
    for _ in range(cycles):
        r.cycles(1)
        pts.append(a.fk(r.app.q_cmd)[1])
        if r.app.state == "Idle" and r.app.idle():
            break
    assert r.take().count("ok") == len(lines)
    assert r.app.state == "Idle"
    return pts


def _ramp_steps(pts):
    """Speed changes (mm/s per cycle) between consecutive cycles that move the same way
    (cycles that turn a corner mix two legs into one chord and are left out)."""
    out = []
    for a, b, c in zip(pts, pts[1:], pts[2:]):
        u = [b[i] - a[i] for i in range(3)]
        w = [c[i] - b[i] for i in range(3)]
        nu = sqrt(sum(x * x for x in u))
        nw = sqrt(sum(x * x for x in w))
        if nu > 1e-9 and nw > 1e-9 and sum(u[i] * w[i] for i in range(3)) / (nu * nw) < 0.99:
            continue
        out.append(abs(nw - nu) / DT)
    return out


def _speeds(pts):
    out = []
    for a, b in zip(pts, pts[1:]):
        out.append(sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2) / DT)
    return out


def test_lines_ramp_flow_straight_on_and_slow_for_corners():
    from rig import Rig
    r = Rig("line_profile")
    r.cmd("MOVEJ 0 0 0 0 30 0")
    r.wait_idle(10)
    x, y, z = r.app.arm.fk(r.app.q_cmd)[1]
    acc = r.app.line_accel_mm_s2
    # two collinear 10 mm lines queued at once, then a corner and a reversal
    pts = _play(r, [(x, y - 10.0, z), (x, y - 20.0, z), (x + 10.0, y - 20.0, z), (x + 5.0, y - 20.0, z)])
    v = _speeds(pts)
    # no speed step larger than accel dt (4 mm/s per cycle), block hand-overs included
    worst = max(_ramp_steps(pts))
    assert worst <= acc * DT + 0.1, (worst, acc * DT)
    moving = [s for s in v if s > 1e-6]
    assert moving[0] <= acc * DT + 0.1 and moving[-1] <= acc * DT + 0.1, (moving[:2], moving[-2:])
    # straight on at full speed through the first junction (y - 10)
    near = [i for i, p in enumerate(pts) if abs(p[1] - (y - 10.0)) < 0.3 and abs(p[0] - x) < 0.05]
    assert near and min(v[i] for i in near if i < len(v)) > 19.0, [v[i] for i in near if i < len(v)]
    # the 90 deg corner at (x, y - 20): down to about the junction speed, not to rest
    k = min(range(len(pts)), key=lambda i: (pts[i][0] - x) ** 2 + (pts[i][1] - y + 20.0) ** 2)
    vc = min(v[max(0, k - 2):k + 2])
    assert 0.5 < vc < 6.0, vc
    # the reversal at (x + 10, y - 20): to rest
    k = min(range(len(pts)), key=lambda i: (pts[i][0] - x - 10.0) ** 2 + (pts[i][1] - y + 20.0) ** 2)
    assert min(v[max(0, k - 2):k + 2]) < acc * DT + 0.5
    # and it all ends where it should
    close(pts[-1], (x + 5.0, y - 20.0, z), 0.01, "end")
    r.close()
