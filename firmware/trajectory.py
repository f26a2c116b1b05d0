# trajectory.py - straight tool lines (RIGM point by point) and timed joint moves (MOVEJ).
#
# Line: from a start q to a target pose, points spaced by arc length along the segment
# (any direction: the report's StraightLine3D divides dx and fails when dx = 0), the
# orientation slerped (R(s) = exp(s w) R0, the geodesic from R0 to R1), each point solved
# by rigm.solve from the previous one. The whole line is solved once when the Line is made;
# anything wrong (unreachable, a joint limit, a singularity, a branch jump) makes the line
# refused with where it happens (mm from the start) and nothing is kept but the verdict and
# how many RIGM iterations each point took (a byte a point). The control loop (motion.py)
# then solves the same points again, one a segment, as replay.points() does for the host: the
# same arithmetic gives the same q, without the last pose check of each solve, and no list
# of points is stored on the board.
#
# JointMove: q_start -> q_end in joint space with one time law s(t) shared by all joints
# (so they arrive together), trapezoidal or quintic, the duration set by the slowest joint
# against its maximum speed (servo speeds from servo_models, l2 from the axis section).
from math import ceil, pi, sqrt

import rigm
import rotation

OK = "ok"
UNREACHABLE = "unreachable"
LIMIT = rigm.LIMIT            # + joint name
SINGULAR = rigm.SINGULAR      # + elbow / wrist / shoulder
JUMP = "jump:"                # + joint name: a branch switch between two points

TRAPEZOID = "trapezoid"
QUINTIC = "quintic"

# l2 speed when shared_params.json has neither axis.max_speed_mm_s nor joints[1].max_speed_mm_s:
# a 2 mm lead screw behind a 10:1 gearbox at a cautious 300 motor rpm.
DEFAULT_L2_SPEED_MM_S = 10.0
DEG = pi / 180.0
_RESTART = 0x80               # Line._how: the point was solved again from the point before
_SOLVE = (1e-3, 1e-5, 30, 0.05)   # Line's default tol_mm, tol_rad, max_iter, sing_eps


class Line:
    """A straight line of the tool point from q_start to the pose (R_end, p_end), checked.

    q_start: rad, mm (inside the limits). R_end: 3 row tuples; p_end: mm, base frame.
    step_mm: largest distance between points (default 1 mm); step_rad: largest rotation
    between points (default 1 deg), which sets the spacing of pure reorientations;
    points > 1 fixes the number of points instead (start and end included). Each point is
    solved by RIGM to tol_mm / tol_rad from the previous one (with a linear predictor).
    max_dq_rad / max_dq_mm: largest joint move between two neighbouring points before
    the move is looked at: bisection (the pose half way solved from the earlier point)
    tells a continuous move (the halves of similar size) from a branch switch (the jump
    stays in one half). Continuous and with every singularity factor >= 0.15: accepted
    (coarse points on a smooth stretch). Continuous but nearer: "singular:<name>" (the
    joints race through a singular stretch; denser points may pass). A branch switch:
    "singular:<name>" within 0.15 of a singularity, else "jump:<joint>".

    After construction (with defer=True: once plan() has returned True): ok (bool),
    status ("ok", "unreachable", "limit:<joint>", "singular:<name>", "jump:<joint>"),
    at_mm (mm from the start where it fails, else the length), at_point, reason (one
    line, "" when ok), n (number of points, start included), length_mm, angle_rad, q_end.

    >>> q0 = arm.to_internal((0, 0, 0, 0, 30, 0))          # tool at (0, 110.77, 75)
    >>> R0, p0 = arm.fk(q0)
    >>> line = Line(arm, q0, R0, (p0[0] + 20.0, p0[1], p0[2]))   # 20 mm along x0
    >>> line.ok, line.n
    (True, 21)
    >>> for k, q in replay.points(line): servo_out(q)    # one call per control cycle
    """

    def __init__(self, arm, q_start, R_end, p_end, step_mm=1.0, step_rad=DEG, points=0,
                 tol_mm=1e-3, tol_rad=1e-5, max_dq_rad=0.15, max_dq_mm=5.0, sing_eps=0.05,
                 max_iter=30, defer=False):
        if not step_mm > 0.0 or not step_rad > 0.0:
            raise ValueError("Invalid step: step_mm and step_rad must be > 0")
        if not 0 < max_iter < _RESTART:
            raise ValueError("Invalid max_iter: 1 to %d" % (_RESTART - 1))
        # 23 attributes: an instance's table on a board holds 23 (184 bytes; one more takes
        # 29), and 16 queued lines each have one: the check's scratch stays in _check
        self.arm = arm
        self.q_start = tuple(q_start)
        self.R_end = R_end
        self.p_end = tuple(p_end)
        self._frame()
        d = self.d
        self.length_mm = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        w = self.w
        self.angle_rad = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        if points:
            if points < 2:
                raise ValueError("Invalid points: need at least 2 (start and end)")
            n = points - 1
        else:
            n = max(1, int(ceil(self.length_mm / step_mm - 1e-9)),
                    int(ceil(self.angle_rad / step_rad - 1e-9)))
        self.segments = n
        self.n = n + 1
        self._how = bytearray(n + 1)   # per point: RIGM iterations (+ _RESTART: from q_prev)
        s = (tol_mm, tol_rad, max_iter, sing_eps)
        self._solve = _SOLVE if s == _SOLVE else s      # the usual one shared by every line
        self.max_dq_rad = max_dq_rad
        self.max_dq_mm = max_dq_mm
        self.q_end = None
        self.ok = False
        self.status = "planning"
        self.at_point = 0
        self.reason = ""
        self.at_mm = 0.0
        self._steps = self._check()
        if not defer:
            self.plan(self.n + 1)

    def _frame(self):
        # the start frame R0, p0 (DGM of q_start), the segment d and the turn w to the target:
        # made here, forgotten by release() and made again, the same, when next needed
        R0, p0, _ = rigm.fk_axes(self.arm, self.q_start)
        p_end = self.p_end
        self.R0 = R0
        self.p0 = p0
        self.d = (p_end[0] - p0[0], p_end[1] - p0[1], p_end[2] - p0[2])
        self.w = rigm.rot_error(self.R_end, R0)

    def release(self):
        """Forget what a checked line can make again (R0, p0, d, w) while it waits in the
        motion queue: a board holds 16 queued lines (a one-segment one is let go whole:
        motion.LineMotion.release)."""
        self.R0 = self.p0 = self.d = self.w = None

    def plan(self, budget):
        """Check up to `budget` more points (defer=True lets the control loop spread the
        check over several cycles); True once the verdict (ok, status, ...) is in."""
        steps = self._steps
        if steps is None:
            return True
        for _ in range(budget):
            r = next(steps)
            if r is not None:
                self.status, self.at_point, self.reason = r
                self.ok = self.status == OK
                n = self.segments
                self.at_mm = self.length_mm if self.at_point == n else self.length_mm * self.at_point / n
                self._steps = None
                return True
        return False

    def pose(self, k):
        """(R, p) of point k (0 = start, n - 1 = end; fractions allowed): p on the segment
        at arc length k/(n-1) of it, R = exp((k/(n-1)) w) R0."""
        n = self.segments
        if k >= n:
            return self.R_end, self.p_end
        s = k / n
        p0 = self.p0
        if p0 is None:                 # released while it was queued
            self._frame()
            p0 = self.p0
        d = self.d
        p = (p0[0] + s * d[0], p0[1] + s * d[1], p0[2] + s * d[2])
        w = self.w
        if not (w[0] or w[1] or w[2]):  # exp(0) R0 is R0: no need to compute it
            return self.R0, p
        return rotation.mul(rotation.exp((s * w[0], s * w[1], s * w[2])), self.R0), p

    def _next(self, q_prev, q_prev2, k, st=None):
        # solve point k from the previous point, the guess extrapolated from the two before;
        # st: the check's scratch list (rigm's iteration count), which records how (_how[k]);
        # None: solve it as the check did, for replay.points()
        arm = self.arm
        R, p = self.pose(k)
        if q_prev2 is None:
            guess = q_prev
        else:
            a0, a1, a2, a3, a4, a5 = q_prev
            b0, b1, b2, b3, b4, b5 = q_prev2
            guess = (2.0 * a0 - b0, 2.0 * a1 - b1, 2.0 * a2 - b2, 2.0 * a3 - b3,
                     2.0 * a4 - b4, 2.0 * a5 - b5)
        tol_mm, tol_rad, max_iter, sing_eps = self._solve
        if st is None:
            how = self._how[k]
            return rigm.solve(arm, R, p, q_prev if how & _RESTART else guess, False, tol_mm,
                              tol_rad, max_iter, 0.25, 5.0, sing_eps, 0, None,
                              how & ~_RESTART)
        q, status = rigm.solve(arm, R, p, guess, False, tol_mm, tol_rad, max_iter,
                               0.25, 5.0, sing_eps, 0, st)
        how = st[0]
        if status != rigm.CONVERGED and guess is not q_prev:
            # the predictor overshot (a limit, a bend): start again from the point itself
            q, status = rigm.solve(arm, R, p, q_prev, False, tol_mm, tol_rad, max_iter,
                                   0.25, 5.0, sing_eps, 0, st)
            how = st[0] | _RESTART
        self._how[k] = how
        return q, status

    def _jump(self, qa, qb):
        # index of a joint that moves more than allowed between two points, else -1
        for i in range(6):
            d = qb[i] - qa[i]
            if d < 0.0:
                d = -d
            if d > (self.max_dq_mm if i == 1 else self.max_dq_rad):
                return i
        return -1

    def _continuous(self, qa, qb, ka, kb, i, depth=2):
        # is a big move of joint i between points ka and kb continuous? Solve the pose half
        # way from qa: a continuous move splits in two parts of similar size (checked again
        # on the bigger part, depth levels), a branch switch keeps its jump in one half
        arm = self.arm
        tol_mm, tol_rad, max_iter, sing_eps = self._solve
        km = 0.5 * (ka + kb)
        R, p = self.pose(km)
        qm, status = rigm.solve(arm, R, p, qa, False, tol_mm, tol_rad, max_iter, 0.25, 5.0,
                                sing_eps, 0)
        if status != rigm.CONVERGED:
            return False
        whole = qb[i] - qa[i]
        a = qm[i] - qa[i]
        b = qb[i] - qm[i]
        if a * whole < 0.0 or b * whole < 0.0:
            return False
        if abs(a) > 0.75 * abs(whole) or abs(b) > 0.75 * abs(whole):
            return False
        if depth <= 1:
            return True
        if abs(a) > abs(b):
            return self._continuous(qa, qm, ka, km, i, depth - 1)
        return self._continuous(qm, qb, km, kb, i, depth - 1)

    def _check(self):
        # a generator: None after each point, then (status, point, reason)
        arm = self.arm
        q = self.q_start
        j = arm.limit_violation(q)
        if j >= 0:
            yield LIMIT + arm.names[j], 0, self._say("starts outside the limits of %s" % arm.names[j], 0)
            return
        prev2 = None
        st = []
        for k in range(1, self.n):
            qn, status = self._next(q, prev2, k, st)
            if status != rigm.CONVERGED:
                if status.startswith(rigm.LIMIT):
                    what = "needs %s beyond its limit" % status[len(rigm.LIMIT):]
                elif status.startswith(rigm.SINGULAR):
                    what = "runs into the %s singularity" % status[len(rigm.SINGULAR):]
                else:
                    status = UNREACHABLE
                    what = "is out of reach (RIGM did not converge)"
                yield status, k, self._say(what, k)
                return
            i = self._jump(q, qn)
            if i >= 0:
                name, f = rigm.nearest_singularity(arm, qn)
                step = qn[i] - q[i]
                unit = "mm" if i == 1 else "deg"
                if i != 1:
                    step /= DEG
                smooth = self._continuous(q, qn, k - 1, k, i)
                if smooth and f >= 0.15:
                    # coarse points on a smooth stretch, away from the singularities: fine
                    i = -1
                elif smooth:
                    # no branch switch, but the joints race through a singular stretch
                    yield (SINGULAR + name, k,
                           self._say("passes close to the %s singularity (%s would move %.1f %s"
                                     " between two points; denser points may pass)"
                                     % (name, arm.names[i], step, unit), k))
                elif f < 0.15:
                    yield (SINGULAR + name, k,
                           self._say("passes the %s singularity (%s would jump %.1f %s between"
                                     " two points)" % (name, arm.names[i], step, unit), k))
                else:
                    yield (JUMP + arm.names[i], k,
                           self._say("would switch branch (%s jumps %.1f %s between two points)"
                                     % (arm.names[i], step, unit), k))
                if i >= 0:
                    return
            prev2 = q
            q = qn
            yield None
        self.q_end = q
        yield OK, self.n - 1, ""

    def _say(self, what, k):
        n = self.segments
        where = "at %.1f mm of %.1f mm (point %d of %d)" % (self.length_mm * k / n,
                                                           self.length_mm, k, n)
        if self.angle_rad > 1e-9:
            where += ", %.1f of %.1f deg turned" % (self.angle_rad * k / n / DEG,
                                                    self.angle_rad / DEG)
        return "line refused: " + where + ": the line " + what


# ---------------------------------------------------------------------- joint moves
def joint_limits(params):
    """(speeds, accels): each joint's largest speed (rad/s; mm/s for l2) and acceleration
    (None where the parameters give none: the servos are speed-limited only).

    Servo speed from servo_models[actuator].speed_s_per_60deg: MG92B 0.13 s/60 deg ->
    8.06 rad/s, MG995 0.2 s/60 deg -> 5.24 rad/s. l2: axis.max_speed_mm_s (40 mm/s in
    shared_params.json), else joints[1].max_speed_mm_s, else DEFAULT_L2_SPEED_MM_S;
    its acceleration axis.max_accel_mm_s2 when given.
    """
    joints = params["joints"]
    models = params["servo_models"]
    axis = params.get("axis") or {}
    speeds = []
    accels = []
    for j in joints:
        if j["type"] == "prismatic":
            v = axis.get("max_speed_mm_s") or j.get("max_speed_mm_s") or DEFAULT_L2_SPEED_MM_S
            speeds.append(float(v))
            a = axis.get("max_accel_mm_s2") or j.get("max_accel_mm_s2")
            accels.append(float(a) if a else None)
        else:
            m = models.get(j.get("actuator", ""))
            if m is None:
                raise ValueError("Invalid joint %s: no servo model to take its speed from"
                                 % j["name"])
            speeds.append((pi / 3.0) / m["speed_s_per_60deg"])
            accels.append(None)
    return tuple(speeds), tuple(accels)


MIN_MOVE = 1e-12        # rad or mm: a JointMove shorter than this takes no time


class JointMove:
    """q_start -> q_end (rad, mm), every joint on the same time law so all arrive together.

    speeds, accels: from joint_limits(params). profile: "trapezoid" (constant acceleration
    for accel_frac of the time at each end, cruise between) or "quintic" (10t^3 - 15t^4 +
    6t^5: zero speed and acceleration at both ends). speed_scale in (0, 1] slows the move.
    The duration is the shortest for which no joint exceeds speed_scale times its
    largest speed (nor, where given, its acceleration). A joint moving less than MIN_MOVE
    (rad or mm, far below any servo's or encoder's step) takes no time: a move made only of
    such joints has duration 0 and is at q_end at once (a 5e-324 rad move took 5e-324 s).

    >>> mv = JointMove(arm, *joint_limits(params), q0, q1)
    >>> mv.duration                                  # s
    >>> for q in replay.samples(mv, 0.02): servo_out(q)  # 50 Hz
    """

    def __init__(self, arm, speeds, accels, q_start, q_end, profile=TRAPEZOID,
                 accel_frac=0.25, speed_scale=1.0):
        if profile not in (TRAPEZOID, QUINTIC):
            raise ValueError("Invalid profile %r" % (profile,))
        if not 0.0 < accel_frac <= 0.5:
            raise ValueError("Invalid accel_frac: must be in (0, 0.5]")
        if not 0.0 < speed_scale <= 1.0:
            raise ValueError("Invalid speed_scale: must be in (0, 1]")
        self.q_start = tuple(q_start)
        self.q_end = tuple(q_end)
        j = arm.limit_violation(self.q_end)
        self.status = OK if j < 0 else LIMIT + arm.names[j]
        self.profile = profile
        self.f = accel_frac
        if profile == TRAPEZOID:
            kv = 1.0 / (1.0 - accel_frac)                 # peak speed * T / distance
            ka = kv / accel_frac                          # peak accel * T^2 / distance
        else:
            kv = 1.875
            ka = 5.773502691896258                        # 10 / sqrt(3)
        self.kv = kv
        T = 0.0
        self.delta = tuple(self.q_end[i] - self.q_start[i] for i in range(6))
        for i in range(6):
            d = abs(self.delta[i])
            if d < MIN_MOVE:
                continue
            t = kv * d / (speeds[i] * speed_scale)
            if t > T:
                T = t
            a = accels[i]
            if a:
                t = sqrt(ka * d / (a * speed_scale))
                if t > T:
                    T = t
        self.duration = T

    def s(self, t):
        """The shared time law: fraction of the way done at time t (s), 0 .. 1."""
        T = self.duration
        if T <= 0.0 or t >= T:
            return 1.0
        if t <= 0.0:
            return 0.0
        u = t / T
        if self.profile == QUINTIC:
            return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        f = self.f
        v = 1.0 / (1.0 - f)                     # peak speed in units of 1 / T
        if u < f:
            return 0.5 * v * u * u / f
        if u > 1.0 - f:
            r = 1.0 - u
            return 1.0 - 0.5 * v * r * r / f
        return v * (u - 0.5 * f)

    def at(self, t):
        """q at time t (s) after the start; q_end from t >= duration on."""
        s = self.s(t)
        a = self.q_start
        d = self.delta
        if s >= 1.0:
            return self.q_end
        return (a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2],
                a[3] + s * d[3], a[4] + s * d[4], a[5] + s * d[5])
