# motion.py - what the control loop plays, one cycle at a time: joint moves, lines, jogs, dwells.
#
# Every motion has next(q, dt) -> q_next: the commanded joint values (rad, mm) after dt
# seconds of motion time (the app scales dt for SPEED, holds and overrides), done (bool),
# end (q at the end, or None while unknown) and status ("" or why it stopped early, e.g.
# "limit:q3"). Motions keep no list of points: a line solves its next point when the
# previous one is reached (as replay.points() does for the host).
from array import array
from math import sqrt

import jog as _jog
from ramp import stop_speed

_INF = float("inf")
_FLOAT = "f" if 1.0 + 1e-9 == 1.0 else "d"     # the interpreter's own float: a record holds it exactly
MM_PER_RAD = 50            # a pure reorientation at a feed of F mm/s turns at F / MM_PER_RAD rad/s
DEADMAN_MS = 500           # a continuous jog brakes to a stop without a new JOGV within this time


class JointMotion:
    """trajectory.JointMove played in time: all joints arrive together. kind "jog": a $J=
    jog that leaves a singularity (planner.singular_jog): 0x85 and ! end it where it is."""

    amount = 0.0               # not a continuous jog (no dead-man)

    def __init__(self, move, kind="run"):
        self.kind = kind
        self.move = move
        self.t = 0.0
        self.done = move.duration <= 0.0
        self.end = move.q_end
        self.status = ""
        self.leftover = 0.0
        self.stopping = False

    def stop(self, soft=False):
        """Jog cancel: end here (the commanded pose stays where the arm is)."""
        self.stopping = True

    def next(self, q, dt):
        if self.stopping:
            self.done = True
            return q
        self.t += dt
        if self.t >= self.move.duration:
            self.done = True
            self.leftover = self.t - self.move.duration
            return self.end
        return self.move.at(self.t)


class LineMotion:
    """A checked trajectory.Line played at a feed: feed_mm_s along the path (and feed_rad_s
    for pure reorientations), slowed per segment so that no joint passes its largest speed
    (speeds: rad/s, mm/s for l2). Consecutive points are <= step_mm apart, so the joint
    interpolation between them stays on the line to well under 0.01 mm.

    accel (mm/s^2, None: none) gives the line a speed profile, as GRBL's planner does: the
    fraction sigma of the feed it moves at starts at sigma (0 from rest, or what the block
    before it handed over), rises by at most accel / feed per second and falls in time to
    reach sigma_exit at the end (0: stop; the executor sets it from plan_exit() whenever
    the queue behind the line changes, so it is raised when the next block continues the
    path). With a = accel / feed (1/s) and tau the line's nominal time left (s at full
    feed), sigma <= sqrt(sigma_exit^2 + 2 a tau), taken in discrete steps (ramp.stop_speed)
    so a stop lands exactly at the end.
    """

    # A block waits in the queue (a board holds 16) as one record of floats, _w: end (0-5),
    # the direction (6-8; 0 0 0 for a pure turn), t_path, a_sig, t_seg (9-11), and the few
    # attributes below it sets; begin(q) unpacks it when the block starts to play from q,
    # where the block before it ended (its start, as planned).
    # What has not changed yet stays on the class: an instance's attribute table grows as
    # its attributes are set (a board: 8 bytes a slot, a float 16, a 6-tuple 128; a record
    # 96, of floats single or double as the interpreter's own)
    kind = "run"              # "jog" for a $J= jog: 0x85 and ! cancel it
    amount = 0.0
    stopping = False
    leftover = 0.0
    sigma = 0.0
    sigma_exit = 0.0
    accel_scale = 1.0         # motion time runs at the feed override k: 1 / k^2 (executor)
    _k = 0                    # segments done
    _q0 = None                # the point before qa (the predictor's)
    qa = None                 # None: not begun
    qb = None                 # kept from the start only for a line of several segments
    end = None
    direction = None
    u = 0.0
    t_seg = 0.0
    done = False
    status = ""

    def __init__(self, line, feed_mm_s, feed_rad_s, speeds, kind="run", accel=None):
        if kind != "run":
            self.kind = kind
        if not line.ok:
            raise ValueError("Invalid line: " + line.reason)
        self.line = line
        self.speeds = speeds
        self.feed = feed_mm_s
        seg = line.segments
        L = line.length_mm
        t_lin = L / seg / feed_mm_s if feed_mm_s > 0 else _INF
        t_ang = line.angle_rad / seg / feed_rad_s if feed_rad_s > 0 else _INF
        t_path = max(t_lin if L > 0 else 0.0, t_ang if line.angle_rad > 0 else 0.0)
        d = line.d
        u = (d[0] / L, d[1] / L, d[2] / L) if L > 1e-9 else (0.0, 0.0, 0.0)
        a_sig = accel / feed_mm_s if accel and feed_mm_s > 0 else 0.0
        if not a_sig:
            self.sigma = 1.0      # no speed profile: the full feed at once
        qa = line.q_start         # the points the first segment joins, solved as
        qb = line.q_end           # replay.points() solves them; the last is the checked end
        if seg > 1:
            qb = self.qb = line._next(qa, None, 1)[0]
        self._w = array(_FLOAT, line.q_end + u + (t_path, a_sig, _t_seg(qa, qb, speeds, t_path)))

    def begin(self, q):
        """Unpack the waiting record: the block starts to play from q, the commanded joints
        (rad, mm) where the block before it ended, which is the line's start (the executor
        calls it when it takes the block from the queue; next(q, dt) does if nobody has). A
        one-segment line lets its Line go now if it has not yet (release)."""
        w = self._w
        if w is None:
            return
        self._w = None
        self.qa = q
        self.end = (w[0], w[1], w[2], w[3], w[4], w[5])
        if w[6] != 0.0 or w[7] != 0.0 or w[8] != 0.0:
            self.direction = (w[6], w[7], w[8])
        self.t_path = w[9]
        self.a_sig = w[10]
        self.t_seg = w[11]
        if self.qb is None:
            self.qb = self.end
            self.line = None      # one segment: it plays from qa to end, the Line is done with

    def heading(self):
        """The unit direction of the path (x, y, z), None for a pure turn of the tool: begun
        or waiting."""
        w = self._w
        if w is None:
            return self.direction
        if w[6] != 0.0 or w[7] != 0.0 or w[8] != 0.0:
            return (w[6], w[7], w[8])
        return None

    def release(self):
        """While it waits in the queue: a one-segment line lets its Line go (it plays from qa
        to end, both in its record, and asks the Line nothing more); a longer one has its
        Line forget what it can make again (Line.release)."""
        line = self.line
        if line.segments == 1:
            self.line = None
        else:
            line.release()

    def _advance(self):
        # the next point, solved as replay.points() solves it, and the time to it
        k = self._k + 1
        line = self.line
        if line is None or k >= line.n:   # (None: a released one-segment line, at its end)
            self.qb = None
            self.done = True
            return
        # the last point is the checked end, which replaying its solve gives again
        self.qb = self.end if k == line.segments else line._next(self.qa, self._q0, k)[0]
        self.t_seg = _t_seg(self.qa, self.qb, self.speeds, self.t_path)

    def stop(self, soft=False):
        """Jog cancel: end here (the commanded pose stays where the arm is)."""
        self.stopping = True

    def tau_left(self):
        """The nominal time left (s at the full feed; segments a joint slows count as not
        slowed, so braking starts early rather than late)."""
        line = self.line
        n = 1 if line is None else line.segments
        w = self._w
        if w is not None:
            return w[11] + (n - 1) * w[9]
        return (1.0 - self.u) * self.t_seg + (n - self._k - 1) * self.t_path

    def _sigma(self, dt):
        a = self.a_sig
        if not a:
            return 1.0
        adt = a * dt * self.accel_scale
        s = self.sigma
        v = stop_speed(self.tau_left(), adt, dt)
        se = self.sigma_exit
        top = sqrt(se * se + v * v) if se > 0.0 else v
        if top > 1.0:
            top = 1.0
        if s < top:
            s = s + adt if s + adt < top else top
        else:
            s = top
        if s <= 0.0:              # at the very end of a stop: the last step still moves
            s = adt
        self.sigma = s
        return s

    def next(self, q, dt):
        if self.stopping:
            self.done = True
            return q
        if self.qa is None:
            self.begin(q)
        sig = self._sigma(dt)
        dt = dt * sig                      # nominal time this cycle
        while dt > 0.0 and not self.done:
            left = (1.0 - self.u) * self.t_seg
            if dt < left:
                self.u += dt / self.t_seg
                dt = 0.0
            else:
                dt -= left
                self._q0 = self.qa
                self.qa = self.qb
                self.u = 0.0
                self._k += 1
                self._advance()
        if self.done:
            self.leftover = dt / sig       # back to motion time, for the next block
            return self.end
        u = self.u
        qa = self.qa
        qb = self.qb
        return (qa[0] + u * (qb[0] - qa[0]), qa[1] + u * (qb[1] - qa[1]), qa[2] + u * (qb[2] - qa[2]),
                qa[3] + u * (qb[3] - qa[3]), qa[4] + u * (qb[4] - qa[4]), qa[5] + u * (qb[5] - qa[5]))


def _t_seg(qa, qb, speeds, t):
    # the time (s) from qa to qb: t at the feed, longer if a joint would pass its speed
    for i in range(6):
        d = qb[i] - qa[i]
        if d < 0:
            d = -d
        ti = d / speeds[i]
        if ti > t:
            t = ti
    return t if t > 0 else 1e-6


def junction(a, b, accel, deviation_mm):
    """The speed (mm/s) a path may keep through the corner from line a into line b (two
    LineMotions), GRBL's junction deviation: the largest speed whose centripetal acceleration
    on a circle deviation_mm from the corner is accel. Straight on: no limit (inf); a
    reversal, a pure turn of the tool or another kind of block: 0.
    junction of two lines at 90 deg, accel 200 mm/s^2, 0.01 mm -> 2.20 mm/s.
    """
    u = a.heading()
    w = b.heading()
    if u is None or w is None or a.kind != b.kind:
        return 0.0
    c = -(u[0] * w[0] + u[1] * w[1] + u[2] * w[2])    # cos of the angle between the legs
    if c > 0.999999:
        return 0.0
    if c < -0.999999:
        return _INF
    sh = sqrt(0.5 * (1.0 - c))                        # sin of half that angle
    return sqrt(accel * deviation_mm * sh / (1.0 - sh))


def plan_exit(cur, queue, accel, deviation_mm):
    """sigma_exit for the playing line cur (a LineMotion) behind the queued blocks: the
    fastest exit from which every queued line, back to front, can still slow down for its
    own corner and the last one stop (GRBL plans to a stop over what is queued). A block
    that is not a LineMotion of cur's kind ends the chain with a stop."""
    n = 0
    for m in queue:
        if not isinstance(m, LineMotion) or m.kind != cur.kind:
            break
        n += 1
    entry = 0.0                  # speed (mm/s) the block after the chain may be entered at
    for i in range(n - 1, -1, -1):
        m = queue[i]
        ex = entry
        if i + 1 < n:
            j = junction(m, queue[i + 1], accel, deviation_mm)
            ex = j if j < ex else ex
        top = sqrt(ex * ex + 2.0 * accel * m.tau_left() * m.feed)
        entry = m.feed if top > m.feed else top
    if n == 0:
        return 0.0
    j = junction(cur, queue[0], accel, deviation_mm)
    v = j if j < entry else entry
    s = v / cur.feed if cur.feed > 0.0 else 0.0
    return 1.0 if s > 1.0 else s


class JogMotion:
    """One jog increment (JOG axis delta) or a continuous jog (JOGV axis velocity).

    axis: ("cart", frame, index 0..5) with index 0-2 translations (mm) and 3-5 rotations
    (rad), or ("joint", i). amount: the whole increment (mm, rad), or None for a continuous
    jog at velocity v (mm/s, rad/s, signed) that the dead-man in the app ends. speed: how
    fast an increment is done (mm/s or rad/s, > 0). accel (mm/s^2 or rad/s^2, None: none)
    ramps the speed up from rest, down to the end of an increment (it lands exactly on
    it), through a reversal, and down after a soft stop() (the dead-man): no velocity
    steps for the servos to jerk at. Each cycle is one jog.Jog step.
    Example: JOG X 5 at 10 mm/s with 200 mm/s^2 takes 0.55 s (0.05 s up, 0.45 s at speed,
    0.05 s down) instead of 0.5 s.
    """

    kind = "jog"

    def __init__(self, jogger, axis, amount, speed, accel=None):
        self.jog = jogger
        self.axis = axis
        self.amount = amount
        self.left = abs(amount) if amount is not None else _INF
        self.sign = (1.0 if amount >= 0 else -1.0) if amount is not None else (1.0 if speed >= 0 else -1.0)
        self.speed = abs(speed)
        self.accel = accel if accel is not None and accel > 0.0 else 0.0
        self.v = 0.0             # the speed now along sign (< 0 while a reversal turns round)
        self.done = amount is not None and self.left == 0.0
        self.end = None
        self.status = ""
        self.scale = 1.0
        self.leftover = 0.0
        self.settle = 2          # zero steps after an increment: settle the residual
        self.stopping = False
        self.soft = False        # stopping by deceleration (the dead-man)
        self._want = self.speed
        self._dt = -1.0
        self._dv = 0.0
        self._inc = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    def set_velocity(self, v):
        """A new JOGV for the same axis: go on at v (through a ramp when accel is set)."""
        sign = 1.0 if v >= 0 else -1.0
        if sign != self.sign:
            if self.accel and self.v > 0.0:
                self.v = -self.v     # keep moving the old way: the ramp turns it round
            else:
                self.v = 0.0
            self.sign = sign
        self.speed = abs(v)

    def stop(self, soft=False):
        """Finish: at once and settle (jog cancel, hold), or soft=True: decelerate at accel
        first (the dead-man)."""
        if soft and self.accel and self.v > 0.0:
            self.stopping = True
            self.soft = True
            return
        self.left = 0.0
        self.stopping = True

    def _speed(self, dt):
        # the speed for this cycle: toward the target speed by at most accel dt, and no
        # faster than lands on what is left of an increment (ramp.stop_speed)
        a = self.accel
        if not a:
            self._want = self.speed
            return self.speed
        if dt != self._dt:          # the speed change per cycle, kept per control period
            self._dt = dt
            self._dv = a * dt
        dv = self._dv
        want = 0.0 if self.soft else self.speed
        if self.left != _INF:
            vmax = stop_speed(self.left, dv, dt)
            if want > vmax:
                want = vmax
        self._want = want
        v = self.v
        if v != want:               # steady jogging skips this (no float work per cycle)
            if v < want - dv:
                v += dv
            elif v > want + dv:
                v -= dv
            else:
                v = want
        if self.soft and v <= 0.0:
            v = 0.0
            self.left = 0.0
        self.v = v
        return v

    def next(self, q, dt):
        v = self._speed(dt)
        if self.left <= 0.0 or (v == 0.0 and self._want <= 0.0):
            # at the end (or asked to stand still): settle the residual, then done
            if self.axis[0] == "joint" or self.settle <= 0:
                self.done = True
                return q
            self.settle -= 1
            inc = self._inc
            inc[self.axis[2]] = 0.0   # (the only component ever set)
            qn, status, scale = self.jog.cartesian(q, inc, self.axis[1])
            return qn
        if v > 0.0:
            step = v * dt
            if step > self.left:
                step = self.left
            d = step * self.sign
        elif v < 0.0:               # still going the old way after a reversal
            step = 0.0
            d = v * dt * self.sign
        else:                       # passing through rest in a reversal
            return q
        if self.axis[0] == "joint":
            qn, status, scale = self.jog.joint(q, self.axis[1], d)
        else:
            inc = self._inc           # all 0.0 but this jog's own component
            inc[self.axis[2]] = d
            qn, status, scale = self.jog.cartesian(q, inc, self.axis[1])
        self.scale = scale
        if status != _jog.OK and status != _jog.SLOWED and scale <= 0.0:
            # a limit, a singularity or unreachable: this jog goes no further
            self.status = status
            self.done = True
            return qn
        if self.amount is not None:
            self.left -= step * scale if scale > 0 else step
            if self.left < 1e-9:
                self.left = 0.0
        if status != _jog.OK:
            self.status = status
        return qn


class Dwell:
    """G4: stand still for seconds."""

    kind = "run"

    def __init__(self, seconds):
        self.left = seconds
        self.done = seconds <= 0.0
        self.end = None
        self.status = ""
        self.leftover = 0.0

    def next(self, q, dt):
        self.left -= dt
        if self.left <= 0.0:
            self.done = True
            self.leftover = -self.left
        return q


class Pause:
    """M0: when the program gets here the app holds (resume with ~)."""

    kind = "run"

    def __init__(self, hold):
        self.hold = hold
        self.done = False
        self.end = None
        self.status = ""
        self.leftover = 0.0

    def next(self, q, dt):
        self.done = True
        self.hold()
        return q


def distance(a, b):
    """Largest joint difference of two configurations (rad or mm)."""
    m = 0.0
    for i in range(6):
        d = a[i] - b[i]
        if d < 0:
            d = -d
        if d > m:
            m = d
    return m
