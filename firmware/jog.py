# jog.py - one control-cycle jog step: Cartesian (base or tool frame) or one joint, with a
# MoveIt-Servo-style slow-down near singularities and a stop at the joint limits.
#
# A Jog keeps the commanded tool pose. Each cartesian() call moves that pose by the
# increment and takes ONE damped Newton step (rigm.newton6) from the current q toward it,
# so the work per call is bounded and the small second-order residual of a step is
# corrected by the next one instead of piling up: coordinates that are not jogged stay
# where they were (orientation held when only position is jogged, and the other way).
#
# Singularities (the report's det factors, rigm.factors: |cos q3|, |sin q5|, rho/(L3+L4)):
# with m the smallest factor, the increment is scaled by (m - stop_at) / (slow_at - stop_at)
# once m < slow_at and the step brings m down; at m <= stop_at it is stopped. A step that
# raises m (leaves the singularity) or leaves it unchanged is let through unscaled.
# Joint limits: a step that would take a joint beyond [lo + margin, hi - margin] is cut
# where that joint meets the bound; a joint on its bound moving outwards stops the step.
from math import cos, sin, sqrt

import rigm
import rotation

BASE = 0
TOOL = 1

OK = "ok"
SLOWED = "slowed"
UNREACHABLE = "unreachable"
LIMIT = rigm.LIMIT          # + joint name
SINGULAR = rigm.SINGULAR    # + elbow / wrist / shoulder
_NAMES = ("elbow", "wrist", "shoulder")


class Jog:
    """Jog stepper for one arm. All increments are per control cycle.

    slow_at, stop_at: singularity factor where the slow-down starts and where motion
    towards the singularity stops (dimensionless, see rigm.factors; 0.15 is q5 = 8.6 deg
    from 0, q3 = 8.6 deg from +-90, or the wrist centre 17.7 mm from z0). margin: distance
    kept from each joint limit (rad, mm). max_step_rad / max_step_mm: most a joint moves
    in one step (the increment is scaled down to respect it). gap_mm / gap_rad: how far
    the arm may lag the commanded pose before the jog gives up ("unreachable" or
    "singular:<name>") and re-syncs the command to where the arm is.

    >>> jog = Jog(arm)
    >>> q = arm.to_internal((0, 0, 0, 0, 30, 0))
    >>> q, status, scale = jog.cartesian(q, (1.0, 0, 0, 0, 0, 0))   # 1 mm along x0
    >>> status, scale
    ('ok', 1.0)
    """

    def __init__(self, arm, slow_at=0.15, stop_at=0.03, margin=0.0, max_step_rad=0.1,
                 max_step_mm=2.0, gap_mm=0.5, gap_rad=0.01, sing_eps=0.05):
        if not 0.0 <= stop_at < slow_at:
            raise ValueError("Invalid thresholds: need 0 <= stop_at < slow_at")
        self.arm = arm
        self.slow_at = slow_at
        self.stop_at = stop_at
        self.max_step_rad = max_step_rad
        self.max_step_mm = max_step_mm
        self.gap_mm = gap_mm
        self.gap_rad = gap_rad
        self.sing_eps = sing_eps
        self._k = 1.0 / (slow_at - stop_at)
        self._max_step_rad_n = -max_step_rad
        self._max_step_mm_n = -max_step_mm
        # the slow zone seen from fk_axes' aux (a step ahead): |c3|, |s5| < zone, |rho| < zone_mm
        self._zone = slow_at + 0.02
        self._zone_n = -self._zone
        self._zone_mm = self._zone * (arm.L3 + arm.L4)
        self._zone_mm_n = -self._zone_mm
        self._inv_reach = 1.0 / (arm.L3 + arm.L4)
        if margin:
            self._lo = tuple(arm.lo[i] + margin for i in range(6))
            self._hi = tuple(arm.hi[i] - margin for i in range(6))
        else:                     # the arm's own tuples (12 floats: 0.25 KB on a board)
            self._lo = arm.lo
            self._hi = arm.hi
        self._q = None
        self._R = None
        self._p = None
        self._dq = None
        self._inc = None
        self._frame = None
        self._W = None
        self._gp = self._gpn = 0.0
        self._gr = self._grn = 0.0

    # ------------------------------------------------------------ command pose
    def sync(self, q):
        """Make the commanded pose the tool pose at q (after anything else moved the arm)."""
        R, p, _ = rigm.fk_axes(self.arm, q)
        self._q = q
        self._R = R
        self._p = p
        self._dq = None

    def forget(self):
        """Drop the commanded pose and the last step (a jog has ended; the next one starts
        with sync): while Idle a board's heap does not hold them (~0.8 KB)."""
        self._q = self._R = self._p = self._dq = self._inc = self._W = None

    def target(self):
        """The commanded tool pose (R, p) the jog is tracking (None before the first step)."""
        return self._R, self._p

    def _synced(self, q):
        last = self._q
        if last is None:
            return False
        if q is last:
            return True
        for i in range(6):
            d = q[i] - last[i]
            if d > 1e-9 or d < -1e-9:
                return False
        return True

    # ------------------------------------------------------------ Cartesian
    def cartesian(self, q, inc, frame=BASE):
        """One Cartesian jog step from q (rad, mm).

        inc = (dx, dy, dz mm, drx, dry, drz rad): a translation of the tool point and a
        rotation about it (rotation vector, at most about 0.1 rad per step), in the base
        frame (frame=BASE) or the tool frame (frame=TOOL). What inc leaves at zero is held:
        a pure translation keeps the orientation, a pure rotation keeps the tool point. An
        all-zero inc settles the small residual the previous steps left (under 0.01 mm
        and 3e-5 rad at 1 mm per step).

        Returns (q_next, status, scale): scale in [0, 1] is the fraction of inc performed;
        status "ok" (scale 1), "slowed" (near a singularity, or a joint step capped at
        max_step_*), "limit:<joint>" (that joint stops the motion at its bound),
        "singular:<elbow|wrist|shoulder>" (stopped: moving closer is refused) or
        "unreachable" (the arm cannot follow; the command is re-synced to q).
        """
        # The report's RIGM step, once per control cycle: the command (R_c, p_c) moves by
        # inc, then dq = J(q)^-1 e with e the pose error toward it (rigm.newton6, the
        # Jacobian at the wrist centre), capped, slowed near det J = 0, cut at the limits.
        # Written out joint by joint (d0..d5) on purpose: a tuple or list per operation
        # would allocate on every cycle, and this runs 50 times a second on the board.
        arm = self.arm
        if q is not self._q and not self._synced(q):
            self.sync(q)
        dx, dy, dz, rx, ry, rz = inc
        # steady jogging (the same increment as last time): predict the step from the last
        # one, and reuse what depends on the increment alone
        c = self._inc
        if (c is not None and frame == self._frame and dx == c[0] and dy == c[1] and dz == c[2]
                and rx == c[3] and ry == c[4] and rz == c[5]):
            pred = self._dq
        else:
            pred = None
            self._inc = (dx, dy, dz, rx, ry, rz)      # a copy: inc may be a reused buffer
            self._frame = frame
            self._W = rotation.exp((rx, ry, rz)) if rx or ry or rz else None
            # how far (per component) the arm may lag behind the moved command: |inc|
            # (L1 norms bound every component in any frame) + the gaps
            self._gp = abs(dx) + abs(dy) + abs(dz) + self.gap_mm
            self._gpn = -self._gp
            self._gr = abs(rx) + abs(ry) + abs(rz) + self.gap_rad
            self._grn = -self._gr
        R0 = self._R
        p0 = self._p
        if frame == TOOL:
            dx, dy, dz = rotation.apply(R0, (dx, dy, dz))
        W = self._W
        rot = W is not None
        if rot:
            Rt = rotation.mul(R0, W) if frame == TOOL else rotation.mul(W, R0)
        else:
            Rt = R0
        pt = (p0[0] + dx, p0[1] + dy, p0[2] + dz)
        # one damped Newton step toward the moved command, taken from where the previous
        # step predicts the arm should be (steady jogging: the lag drops to third order)
        base = q
        if pred is not None:
            base = (q[0] + pred[0], q[1] + pred[1], q[2] + pred[2], q[3] + pred[3],
                    q[4] + pred[4], q[5] + pred[5])
            if not _inside(self._lo, self._hi, base):
                base = q
                pred = None
        R, p, aux = rigm.fk_axes(arm, base)
        er = rigm.rot_error_small(Rt, R)
        ex = pt[0] - p[0]
        ey = pt[1] - p[1]
        ez = pt[2] - p[2]
        g = self._gp
        gn = self._gpn
        h = self._gr
        hn = self._grn
        e0, e1, e2 = er
        if (ex > g or ex < gn or ey > g or ey < gn or ez > g or ez < gn
                or e0 > h or e0 < hn or e1 > h or e1 < hn or e2 > h or e2 < hn):
            # the arm is not following (damped at a singularity): give up, hold still
            self.sync(q)
            name, m = _smallest(_factors(arm, self._inv_reach, q, None, 0.0))
            return q, (SINGULAR + name if m < self.slow_at else UNREACHABLE), 0.0
        dq, _, _ = rigm.newton6(arm, base, R, aux, er, Rt, pt, 0, self.sing_eps)
        d0, d1, d2, d3, d4, d5 = dq
        if pred is not None:
            d0 += pred[0]
            d1 += pred[1]
            d2 += pred[2]
            d3 += pred[3]
            d4 += pred[4]
            d5 += pred[5]
        elif ex or ey or ez or e0 or e1 or e2:
            # a new increment, nothing to predict from: a second Newton step instead
            d0, d1, d2, d3, d4, d5 = self._refine(q, (d0, d1, d2, d3, d4, d5), Rt, pt)
        status = OK
        # joint step cap
        scale = 1.0
        g = self.max_step_rad
        h = self._max_step_rad_n
        if (d0 > g or d0 < h or d2 > g or d2 < h or d3 > g or d3 < h or d4 > g or d4 < h
                or d5 > g or d5 < h):
            scale = g / max(abs(d0), abs(d2), abs(d3), abs(d4), abs(d5))
        g = self.max_step_mm
        if d1 > g or d1 < self._max_step_mm_n:
            v = abs(d1) * scale
            if v > g:
                scale *= g / v
        if scale < 1.0:
            status = SLOWED
        # singularity: slow down while getting closer, let through what moves away. aux is
        # at q or one step ahead of it: close enough to tell the slow zone; inside it the
        # factors are evaluated at q and after the step (signed, so a step that would jump
        # across a singularity counts as going into it). A zero increment only settles the
        # residual the steps before left: it is not slowed, or a slowed jog never settles
        z = self._zone
        zn = self._zone_n
        c3 = aux[2]
        s5 = aux[11]
        rho = aux[4]
        if (dx or dy or dz or rot) and (zn < c3 < z or zn < s5 < z
                                        or self._zone_mm_n < rho < self._zone_mm):
            f0 = _factors(arm, self._inv_reach, q, None, 0.0)
            name, m0 = _smallest(f0)
            f1 = _factors(arm, self._inv_reach, q, (d0, d1, d2, d3, d4, d5), scale)
            m1 = _smallest(f1)[1]
            if f0[0] * f1[0] < 0.0 or f0[1] * f1[1] < 0.0 or f0[2] * f1[2] < 0.0:
                m1 = -1.0
            elif m1 >= m0 and m0 < self.slow_at:
                # not closer; but on the singularity a motion along the lost direction
                # is damped away, not done: that counts as going into it
                rp, rr = rigm.residual6(arm, aux, R, er, Rt, pt, dq)
                ep = sqrt(ex * ex + ey * ey + ez * ez)
                en = sqrt(e0 * e0 + e1 * e1 + e2 * e2)
                if rp + arm.L3 * rr > 0.1 * (ep + arm.L3 * en) + 1e-9:
                    m1 = -1.0
            if m1 < m0 and m0 < self.slow_at:
                k = (m0 - self.stop_at) * self._k
                if k <= 0.02:       # hard stop (the ramp alone would only creep closer)
                    self._dq = None
                    return q, SINGULAR + name, 0.0
                if k < 1.0:
                    scale *= k
                    status = SLOWED
        Rs = Rt
        ps = pt
        if scale < 1.0:
            d0 *= scale
            d1 *= scale
            d2 *= scale
            d3 *= scale
            d4 *= scale
            d5 *= scale
            # the scaled step is a chord of the curved joint path: one Newton step from its
            # end toward the command moved by the part performed lands on it again
            Rs, ps = _moved(R0, p0, (dx, dy, dz), (rx, ry, rz), scale, frame)
            d0, d1, d2, d3, d4, d5 = self._refine(q, (d0, d1, d2, d3, d4, d5), Rs, ps)
        q0, q1, q2, q3, q4, q5 = q
        qn = (q0 + d0, q1 + d1, q2 + d2, q3 + d3, q4 + d4, q5 + d5)
        if not _inside(self._lo, self._hi, qn):
            # joint limits: cut the step where the first joint meets its bound
            qn, s, hit = _cut(self._lo, self._hi, q, (d0, d1, d2, d3, d4, d5))
            if hit >= 0:
                status = LIMIT + arm.names[hit]
                if s <= 0.0:
                    self._dq = None
                    return q, status, 0.0
                # the cut step is straight in joint space, so it lands off the commanded
                # line by its second-order terms: move onto the line, that joint on its bound
                qn, s = _land(arm, self.sing_eps, self._lo, self._hi, (rx, ry, rz), qn, hit, scale * s,
                              R0, p0, (dx, dy, dz), frame)
                self.sync(qn)
                return qn, status, s
        # the command advances by the part of the increment performed
        self._R = Rs
        self._p = ps
        self._q = qn
        self._dq = (d0, d1, d2, d3, d4, d5)
        return qn, status, scale

    def _refine(self, q, d, Rt, pt):
        # d plus one more Newton step toward (Rt, pt) from q + d (d alone where q + d
        # leaves the limits): the second-order part a single step leaves
        b = (q[0] + d[0], q[1] + d[1], q[2] + d[2], q[3] + d[3], q[4] + d[4], q[5] + d[5])
        if not _inside(self._lo, self._hi, b):
            return d
        R, p, aux = rigm.fk_axes(self.arm, b)
        e = rigm.newton6(self.arm, b, R, aux, rigm.rot_error_small(Rt, R), Rt, pt, 0, self.sing_eps)[0]
        return (d[0] + e[0], d[1] + e[1], d[2] + e[2], d[3] + e[3], d[4] + e[4], d[5] + e[5])

    # ------------------------------------------------------------ joint
    def joint(self, q, i, d):
        """One joint jog step: joint i (0..5) by d (rad; mm for l2). The other joints stay.

        Returns (q_next, status, scale) as cartesian(): "ok", or "limit:<joint>" when the
        bound stops it (q_next on the bound, scale the fraction of d performed; 0 when it
        already sat there). Joint jogs are not slowed near singularities: they are how the
        arm is moved out of one.
        """
        if not 0 <= i < 6:
            raise ValueError("Invalid joint index %r" % (i,))
        v = q[i] + d
        status = OK
        scale = 1.0
        if v > self._hi[i] and d > 0.0:
            v = self._hi[i]
        elif v < self._lo[i] and d < 0.0:
            v = self._lo[i]
        else:
            v = None
        if v is not None:
            status = LIMIT + self.arm.names[i]
            scale = (v - q[i]) / d
            if scale <= 0.0:
                return q, status, 0.0
        else:
            v = q[i] + d
        qn = list(q)
        qn[i] = v
        qn = tuple(qn)
        self._q = None       # the tool moved: the next Cartesian step re-syncs
        return qn, status, scale


# ---------------------------------------------------------------- the step's pure helpers
def _inside(lo, hi, q):
    # q within [lo, hi] joint by joint
    l0, l1, l2, l3, l4, l5 = lo
    h0, h1, h2, h3, h4, h5 = hi
    return (l0 <= q[0] <= h0 and l1 <= q[1] <= h1 and l2 <= q[2] <= h2
            and l3 <= q[3] <= h3 and l4 <= q[4] <= h4 and l5 <= q[5] <= h5)


def _cut(lo, hi, q, dq):
    # (q + s dq, s, joint) for the largest s in [0, 1] keeping every joint that moves
    # outwards within [lo, hi]; the joint that limits s lands exactly on its bound
    s = 1.0
    hit = -1
    for i in range(6):
        d = dq[i]
        v = q[i] + d
        if v > hi[i] and d > 0.0:
            t = (hi[i] - q[i]) / d
        elif v < lo[i] and d < 0.0:
            t = (lo[i] - q[i]) / d
        else:
            continue
        if t < 0.0:
            t = 0.0
        if t < s:
            s = t
            hit = i
    out = [q[i] + s * dq[i] for i in range(6)]
    if hit >= 0:
        out[hit] = hi[hit] if dq[hit] > 0.0 else lo[hit]
    return tuple(out), s, hit


def _factors(arm, inv_reach, q, dq, scale):
    # the signed factors (cos q3, sin q5, rho / (L3 + L4)) at q + scale dq (dq None: q);
    # inv_reach = 1 / (L3 + L4)
    if dq is None:
        q3 = q[2]
        q5 = q[4]
        l2 = q[1]
    else:
        q3 = q[2] + scale * dq[2]
        q5 = q[4] + scale * dq[4]
        l2 = q[1] + scale * dq[1]
    c3 = cos(q3)
    return c3, sin(q5), (l2 + arm.d2 + arm.L3 * c3) * inv_reach


def _smallest(f):
    # (name, |factor|) of the smallest of signed factors
    a = abs(f[0])
    b = abs(f[1])
    c = abs(f[2])
    if b < a:
        if c < b:
            return _NAMES[2], c
        return _NAMES[1], b
    if c < a:
        return _NAMES[2], c
    return _NAMES[0], a


def _moved(R0, p0, dp, w, f, frame):
    # the pose (R0, p0) moved by the fraction f of an increment: translation dp (base
    # frame), rotation vector w in the frame
    pt = (p0[0] + f * dp[0], p0[1] + f * dp[1], p0[2] + f * dp[2])
    if w[0] or w[1] or w[2]:
        W = rotation.exp((f * w[0], f * w[1], f * w[2]))
        return (rotation.mul(R0, W) if frame == TOOL else rotation.mul(W, R0)), pt
    return R0, pt


def _land(arm, eps, lo, hi, w, q, hit, f, R0, p0, dp, frame):
    # (q, f): the pose of the commanded line (R0, p0) moved by the fraction f of the
    # increment (dp, w: see _moved) where joint hit sits exactly on its bound. q: the cut
    # step's end (hit on its bound, off the line by the step's second-order terms), f its
    # fraction. Newton on q and f together: the step toward the line's pose at f, plus df
    # times d q / d f (the step toward the pose at f + 1 less that one), df keeping joint
    # hit on its bound. A landing that does not settle inside [lo, hi] keeps the cut.
    bound = q[hit]
    qc = q
    fc = f
    for _ in range(4):
        R, p, aux = rigm.fk_axes(arm, qc)
        Rt, pt = _moved(R0, p0, dp, w, fc, frame)
        dq = rigm.newton6(arm, qc, R, aux, rigm.rot_error_small(Rt, R), Rt, pt, 0, eps)[0]
        Rt, pt = _moved(R0, p0, dp, w, fc + 1.0, frame)
        dv = rigm.newton6(arm, qc, R, aux, rigm.rot_error(Rt, R), Rt, pt, 0, eps)[0]
        rate = dv[hit] - dq[hit]
        if not (rate > 1e-12 or rate < -1e-12):
            return q, f
        df = (bound - qc[hit] - dq[hit]) / rate
        big = 0.0
        out = []
        for i in range(6):
            s = dq[i] + df * (dv[i] - dq[i])
            out.append(qc[i] + s)
            if abs(s) > big:
                big = abs(s)
        out[hit] = bound
        qc = tuple(out)
        fc += df
        if big < 1e-12:
            break
    if not 0.0 < fc <= 1.0 or not _inside(lo, hi, qc):
        return q, f
    return qc, fc
