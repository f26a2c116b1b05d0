# kinematics.py - the arm's DGM, closed-form IGM (all branches), Jacobian and singularities.
#
# Standard DH (report, "DH Parameters"), joints R-P-R-R-R-R:
#   i  theta      d    alpha  a
#   1  q1         L1   -90    0
#   2  -90 fixed  l2   -90    0
#   3  q3         0    +90    0
#   4  q4         L3   -90    0
#   5  q5         0    +90    0
#   6  q6         L4    0     0
# Internal units: q = (q1 rad, l2 mm, q3..q6 rad); positions mm; R as three row tuples.
# Plain floats and math: the same file runs on the board, the MicroPython unix port and CPython.
from math import atan2, cos, pi, sin, sqrt

import rotation

from compat import const

DEG = pi / 180.0
_RAD = 180.0 / pi
_PI = pi
_TWO_PI = 2.0 * pi

# singularity names (report, "Robot Singularities", cases 1 to 3)
ELBOW = "elbow"        # case 1: cos q3 = 0 (q3 = +-90 deg)
WRIST = "wrist"        # case 2: sin q5 = 0 (q5 = 0 or 180 deg)
SHOULDER = "shoulder"  # case 3: l2 + L3 cos q3 = 0 (wrist centre on the z0 axis)

# below this sin q5 the IGM treats the wrist as singular (float32 noise is ~1e-7)
WRIST_EPS = 1e-5

_REVOLUTE = const(0)
_PRISMATIC = const(1)


def _wrap(a):
    if -_PI < a <= _PI:
        return a
    a = a % _TWO_PI
    if a > _PI:
        a -= _TWO_PI
    return a


class Arm:
    """The arm described by a validated parameter dict (firmware/params.py).

    >>> arm = Arm(params.load("shared_params.json"))
    >>> arm.fk((0, 0, 0, 0, 0, 0))[1]
    (0.0, 118.0, 48.0)
    """

    def __init__(self, params, limit_tol_rad=1e-5, limit_tol_mm=1e-4):
        dh = params["dh"]
        self.L1 = float(dh[0]["d_mm"])
        self.L3 = float(dh[3]["d_mm"])
        self.L4 = float(dh[5]["d_mm"])
        self.d2 = float(dh[1]["d_mm"])     # 0 in the report: l2 is measured from frame 1
        self.sigma = (0, 1, 0, 0, 0, 0)
        joints = params["joints"]
        self.names = tuple(j["name"] for j in joints)
        lo = []
        hi = []
        for i in range(6):
            k = 1.0 if self.sigma[i] else DEG
            lo.append(joints[i]["min"] * k)
            hi.append(joints[i]["max"] * k)
        self.lo = tuple(lo)
        self.hi = tuple(hi)
        # ik accepts a branch up to this far past a limit (a solution computed exactly at a
        # limit, or a float32 board's rounding) and returns it snapped onto the limit
        tol = tuple(limit_tol_mm if self.sigma[i] else limit_tol_rad for i in range(6))
        self._lo = tuple(lo[i] - tol[i] for i in range(6))
        self._hi = tuple(hi[i] + tol[i] for i in range(6))

    # ---------------------------------------------------------------- units
    def to_internal(self, q_user):
        """Degrees and mm (user units) -> rad and mm (l2, the prismatic joint 2, stays mm)."""
        q1, l2, q3, q4, q5, q6 = q_user
        return (q1 * DEG, float(l2), q3 * DEG, q4 * DEG, q5 * DEG, q6 * DEG)

    def to_user(self, q):
        """rad and mm -> degrees and mm (called every control cycle: no generator)."""
        q1, l2, q3, q4, q5, q6 = q
        k = _RAD
        return (q1 * k, l2, q3 * k, q4 * k, q5 * k, q6 * k)

    # ---------------------------------------------------------------- limits
    def limit_violation(self, q, tol=1e-9):
        """Index of the first joint outside its limits (tol in rad or mm), or -1."""
        lo = self.lo
        hi = self.hi
        for i in range(6):
            if q[i] < lo[i] - tol or q[i] > hi[i] + tol:
                return i
        return -1

    def within_limits(self, q, tol=1e-9):
        return self.limit_violation(q, tol) < 0

    def inside(self, q):
        """within_limits with ik's limit tolerance (1e-5 rad, 1e-4 mm), allocation-free:
        the control loop's check of every commanded q."""
        lo = self._lo
        hi = self._hi
        for i in range(6):
            v = q[i]
            if v < lo[i] or v > hi[i]:
                return False
        return True

    # ---------------------------------------------------------------- DGM
    def frames(self, q):
        """Every frame 0..6 as a list of (R, p): the DGM's intermediate products.

        frames(q)[k] is 0T_k; frames(q)[6] == fk(q).
        """
        q1, l2, q3, q4, q5, q6 = q
        l2 = l2 + self.d2
        L1 = self.L1
        c1 = cos(q1)
        s1 = sin(q1)
        c3 = cos(q3)
        s3 = sin(q3)
        R0 = rotation.IDENTITY
        p0 = (0.0, 0.0, 0.0)
        R1 = ((c1, 0.0, -s1), (s1, 0.0, c1), (0.0, -1.0, 0.0))
        p1 = (0.0, 0.0, L1)
        R2 = ((0.0, s1, c1), (0.0, -c1, s1), (1.0, 0.0, 0.0))
        p2 = (-l2 * s1, l2 * c1, L1)
        R3 = ((s1 * s3, c1, -c3 * s1), (-c1 * s3, s1, c1 * c3), (c3, 0.0, s3))
        p3 = p2
        out = [(R0, p0), (R1, p1), (R2, p2), (R3, p3)]
        R, p = R3, p3
        L3 = self.L3
        L4 = self.L4
        for th, d, sa in ((q4, L3, -1.0), (q5, 0.0, 1.0), (q6, L4, 0.0)):
            ct = cos(th)
            st = sin(th)
            if sa == 0.0:
                T = ((ct, -st, 0.0), (st, ct, 0.0), (0.0, 0.0, 1.0))
            else:   # alpha = +-90: rows (ct, 0, st sa), (st, 0, -ct sa), (0, sa, 0)
                T = ((ct, 0.0, st * sa), (st, 0.0, -ct * sa), (0.0, sa, 0.0))
            p = (p[0] + R[0][2] * d, p[1] + R[1][2] * d, p[2] + R[2][2] * d)
            R = rotation.mul(R, T)
            out.append((R, p))
        return out

    def fk(self, q):
        """DGM: (R, p) of the tool frame 6 in the base frame; q in rad and mm, p in mm.

        fk((0, 0, 0, 0, 0, 0)) -> (((0, 1, 0), (0, 0, 1), (1, 0, 0)), (0.0, 118.0, 48.0))
        """
        R, p, _ = self.fk_axes(q, False)
        return R, p

    def fk_axes(self, q, axes=True):
        """DGM plus the joint axes the solvers need (RIGM, jog), from one set of sines and
        cosines. 0R6 = Rz(q1) . M(q3) . 3R6(q4, q5, q6) with M = Rz(-q1) 0R3, whose rows
        (0, 1, 0), (-s3, 0, c3), (c3, 0, s3) hold no q1: about 60 multiply-adds in all.

        Returns (R, p, aux): R (3 row tuples) and p (mm) as Arm.fk; aux = (c1, s1, c3, s3,
        rho, z3x, z3y, z4x, z4y, z4z, c5, s5) with rho = l2 + L3 cos q3 (mm, signed distance
        of the wrist centre from z0), z3 = (z3x, z3y, s3) and z4 the axes of joints 4 and 5 in
        the base frame (z5 is R's third column).
        fk_axes((0, 0, 0, 0, 0, 0))[1] -> (0.0, 118.0, 48.0).
        """
        q1, l2, q3, q4, q5, q6 = q
        c1 = cos(q1)
        s1 = sin(q1)
        c3 = cos(q3)
        s3 = sin(q3)
        c4 = cos(q4)
        s4 = sin(q4)
        c5 = cos(q5)
        s5 = sin(q5)
        c6 = cos(q6)
        s6 = sin(q6)
        a = c4 * c5
        b = s4 * c5
        w11 = a * c6 - s4 * s6
        m12 = a * s6 + s4 * c6
        w13 = c4 * s5
        w21 = b * c6 + c4 * s6
        w22 = c4 * c6 - b * s6
        w23 = s4 * s5
        m31 = s5 * c6
        w32 = s5 * s6
        a21 = -(c3 * m31 + s3 * w11)
        a22 = c3 * w32 + s3 * m12
        a23 = c3 * c5 - s3 * w13
        r13 = c1 * w23 - s1 * a23
        r23 = s1 * w23 + c1 * a23
        r33 = c3 * w13 + s3 * c5
        R = ((c1 * w21 - s1 * a21, c1 * w22 - s1 * a22, r13),
             (s1 * w21 + c1 * a21, s1 * w22 + c1 * a22, r23),
             (c3 * w11 - s3 * m31, s3 * w32 - c3 * m12, r33))
        L3 = self.L3
        L4 = self.L4
        rho = l2 + self.d2 + L3 * c3
        p = (L4 * r13 - rho * s1, rho * c1 + L4 * r23, self.L1 + L3 * s3 + L4 * r33)
        if not axes:                      # fk(): the pose only
            return R, p, None
        t = s3 * s4
        aux = (c1, s1, c3, s3, rho, -c3 * s1, c1 * c3,
               c1 * c4 - s1 * t, s1 * c4 + c1 * t, -c3 * s4, c5, s5)
        return R, p, aux

    # ---------------------------------------------------------------- Jacobian
    def jacobian(self, q):
        """Geometric Jacobian at the tool point in the base frame (the report's sigma form).

        Six rows (vx, vy, vz in mm per unit joint speed; wx, wy, wz in rad per unit), six
        columns: column k = (sigma_k z_{k-1} + (1 - sigma_k) z_{k-1} x (p6 - p_{k-1}),
        (1 - sigma_k) z_{k-1}). Evaluated for this structure: z0 = (0, 0, 1), z1 = (-s1, c1, 0),
        z2 = (c1, s1, 0), p3 = p2, p5 = p4, and p6 - p2 = L3 z3 + L4 z5, so column 4 is
        L4 z3 x z5, column 5 L4 z4 x z5 and column 6 has no linear part.
        jacobian((0, 0, 0, 0, 0, 0)) column 1 -> (-118, 0, 0, 0, 0, 1).
        """
        q1, l2, q3, q4, q5, q6 = q
        c1 = cos(q1)
        s1 = sin(q1)
        c3 = cos(q3)
        s3 = sin(q3)
        c4 = cos(q4)
        s4 = sin(q4)
        c5 = cos(q5)
        s5 = sin(q5)
        L3 = self.L3
        L4 = self.L4
        # z3 = 0R3 (0, 0, 1); z4 = 0R3 (-s4, c4, 0); z5 = 0R3 (c4 s5, s4 s5, c5); 0R3 = Rz(q1) M
        z3x = -c3 * s1
        z3y = c1 * c3
        t = s3 * s4
        z4x = c1 * c4 - s1 * t
        z4y = s1 * c4 + c1 * t
        z4z = -c3 * s4
        m1 = s4 * s5
        t = c4 * s5
        m2 = c3 * c5 - s3 * t
        m3 = c3 * t + s3 * c5
        ex = L4 * (c1 * m1 - s1 * m2)     # e = L4 z5
        ey = L4 * (s1 * m1 + c1 * m2)
        ez = L4 * m3
        dx = L3 * z3x + ex               # d = p6 - p2
        dy = L3 * z3y + ey
        dz = L3 * s3 + ez
        l2 += self.d2
        px = dx - l2 * s1                # p6 = p2 + d
        py = dy + l2 * c1
        return ((-py, -s1, s1 * dz, z3y * ez - s3 * ey, z4y * ez - z4z * ey, 0.0),
                (px, c1, -c1 * dz, s3 * ex - z3x * ez, z4z * ex - z4x * ez, 0.0),
                (0.0, 0.0, c1 * dy - s1 * dx, z3x * ey - z3y * ex, z4x * ey - z4y * ex, 0.0),
                (0.0, 0.0, c1, z3x, z4x, ex / L4),
                (0.0, 0.0, s1, z3y, z4y, ey / L4),
                (1.0, 0.0, 0.0, s3, z4z, m3))

    def det_closed(self, q):
        """The report's closed-form det J = L3 cos q3 sin q5 (l2 + L3 cos q3), in mm^3.

        det_closed((0, 0, 0, 0, 0, 0)) -> 0 (q5 = 0 is the wrist singularity);
        det_closed((0, 10, 0, 0, pi/2, 0)) -> 64 * 1 * 1 * 74 = 4736.
        """
        c3 = cos(q[2])
        return self.L3 * c3 * sin(q[4]) * (q[1] + self.d2 + self.L3 * c3)

    def singularity_factors(self, q):
        """(cos q3, sin q5, rho / (L3 + L4)): the report's three factors of det J, each
        dimensionless and 0 exactly at its singularity (rho = l2 + L3 cos q3, mm)."""
        c3 = cos(q[2])
        return (c3, sin(q[4]), (q[1] + self.d2 + self.L3 * c3) / (self.L3 + self.L4))

    def singularities(self, q, tol=1e-3):
        """Names of the report's singular cases q is within tol of (empty tuple: none)."""
        f = self.singularity_factors(q)
        out = []
        if abs(f[0]) < tol:
            out.append(ELBOW)
        if abs(f[1]) < tol:
            out.append(WRIST)
        if abs(f[2]) < tol:
            out.append(SHOULDER)
        return tuple(out)

    # ---------------------------------------------------------------- IGM
    def ik(self, R, p, q_near=None, limits=True, tol_mm=1e-3, tol_rot=1e-3, verify=False):
        """Closed-form IGM: every valid q that puts the tool at (R, p).

        R: 3 row tuples, a rotation within tol_rot (a matrix typed to 4 decimals passes);
        p: mm. Returns a list of q tuples (rad, mm; angles in (-pi, pi]), no duplicates, with
        limits=True only those inside the joint limits, sorted by distance() to q_near when
        given. Unreachable -> []; why() says why. Each branch is built to reproduce (R, p)
        (report's verifyIGM); verify=True also checks each one by fk within tol_mm / tol_rot.
        Example: q = (0.3, 5, 0.2, 0.4, 0.5, 0.6) -> ik(*fk(q)) == [q] with the default limits
        (the other 7 branches break a limit).
        """
        out = self._branches(R, p, q_near, limits, tol_mm, tol_rot)
        if not out:
            return []
        n = len(out)
        if n > 1:
            # near a degenerate case two branches can coincide: keep one of each
            i = 1
            while i < len(out):
                q = out[i]
                for j in range(i):
                    if _close(q, out[j]):
                        out.pop(i)
                        break
                else:
                    i += 1
        if verify:
            keep = []
            for q in out:
                Rq, pq = self.fk(q)
                if _pose_close(Rq, pq, R, p, tol_mm, tol_rot):
                    keep.append(q)
            out = keep
        if q_near is not None and len(out) > 1:
            out.sort(key=lambda s: self.distance(s, q_near))
        return out

    def why(self, R, p, tol_mm=1e-3, tol_rot=1e-3):
        """Why the pose has no valid solution: '' if it has one, else a one-line reason:
        'not a rotation matrix ...', 'out of reach: ...' (the wrist centre's height, or no
        branch with l2 inside its travel) or 'in reach but outside the joint limits:
        q1=-120.00deg outside [-90, 90]; ...' (the revolute limits)."""
        if self._branches(R, p, None, True, tol_mm, tol_rot):
            return ""
        try:
            err = rotation.orthonormality_error(R)
            det = rotation.det3(R)
        except (TypeError, IndexError, ValueError):
            return "not a 3x3 matrix of numbers"
        if not err <= tol_rot or det <= 0:
            return ("not a rotation matrix (orthonormality error %.2g, det %.3g; tolerance %g)"
                    % (err, det, tol_rot))
        na = sqrt(R[0][2] * R[0][2] + R[1][2] * R[1][2] + R[2][2] * R[2][2])
        wz = p[2] - self.L4 * R[2][2] / na
        if abs(wz - self.L1) > self.L3 + tol_mm:
            return ("out of reach: wrist centre height %.3f mm is outside L1 +- L3 = [%g, %g] mm"
                    % (wz, self.L1 - self.L3, self.L1 + self.L3))
        every = self._branches(R, p, None, False, tol_mm, tol_rot)
        if not every:
            return "no branch reproduces the pose within %g mm / %g" % (tol_mm, tol_rot)
        lo = self._lo[1]
        hi = self._hi[1]
        if not any(lo <= q[1] <= hi for q in every):
            # l2's travel is what sets the reach along the arm: no branch fits in it
            return ("out of reach: l2 would have to be %s mm, its travel is [%g, %g] mm"
                    % (" or ".join("%.1f" % q[1] for q in every[::2]), self.lo[1], self.hi[1]))
        return self._limit_reason(every)

    def _branches(self, R, p, q_near, limits, tol_mm, tol_rot):
        # The report's solution tree: q1 (2 branches) and q3 (2) from the wrist centre,
        # l2 from both, then q5 (2) with q4 and q6 from 3R6. Branches outside the limits
        # are cut as soon as their first joint is known.
        sx, nx, ax = R[0]
        sy, ny, ay = R[1]
        sz, nz, az = R[2]
        hi_t = tol_rot
        lo_t = -tol_rot
        # R must be a rotation within tol_rot: a unit, s unit and orthogonal to a, n = a x s
        # (right-handed). The branches below then reproduce R, so verifyIGM's DGM check
        # holds by construction (tests check every branch by fk and the NumPy reference).
        na = ax * ax + ay * ay + az * az
        if not lo_t <= na - 1.0 <= hi_t:
            return None
        na = sqrt(na)
        ax /= na
        ay /= na
        az /= na
        t = sx * sx + sy * sy + sz * sz - 1.0
        if not lo_t <= t <= hi_t:
            return None
        t = sx * ax + sy * ay + sz * az
        if not lo_t <= t <= hi_t:
            return None
        t = ay * sz - az * sy - nx
        if not lo_t <= t <= hi_t:
            return None
        t = az * sx - ax * sz - ny
        if not lo_t <= t <= hi_t:
            return None
        t = ax * sy - ay * sx - nz
        if not lo_t <= t <= hi_t:
            return None
        L3 = self.L3
        L4 = self.L4
        # decoupled problem 1: the wrist centre 0P4 = 0P6 - L4 a
        wx = p[0] - L4 * ax
        wy = p[1] - L4 * ay
        s3 = (p[2] - L4 * az - self.L1) / L3
        if s3 > 1.0 or s3 < -1.0:
            if s3 > 1.0 + tol_mm / L3 or s3 < -1.0 - tol_mm / L3:
                return None
            s3 = 1.0 if s3 > 0 else -1.0
        c3a = sqrt((1.0 - s3) * (1.0 + s3))   # better than 1 - s3^2 near +-1
        r = sqrt(wx * wx + wy * wy)
        lo = self._lo
        hi = self._hi
        elo = self.lo
        ehi = self.hi
        if r < tol_mm:
            # case 3: wrist centre on z0, q1 does not move it: keep q_near's q1; if that
            # leaves no branch inside the limits, the q1 nearest to it that does
            t1 = _wrap(q_near[0]) if q_near is not None else 0.0
            cands = [t1]
            if limits:
                grid = [elo[0] + (ehi[0] - elo[0]) * i / 24.0 for i in range(25)]
                grid.sort(key=lambda v: abs(v - t1))
                cands += grid
            tree = [(t, cos(t), sin(t), cos(t) * wy - sin(t) * wx) for t in cands]
            first_only = True
        else:
            c1 = wy / r
            s1 = -wx / r
            t1 = atan2(s1, c1)
            tree = ((t1, c1, s1, r), (t1 - _PI if t1 > 0 else t1 + _PI, -c1, -s1, -r))
            first_only = False
        c3s = (c3a, -c3a) if c3a > 1e-12 else (0.0,)
        d2 = self.d2
        qn4 = _wrap(q_near[3]) if q_near is not None else 0.0
        out = []
        for t1, c1, s1, rho in tree:
            if first_only and out:
                break
            if limits:
                if not lo[0] <= t1 <= hi[0]:
                    continue
                t1 = elo[0] if t1 < elo[0] else (ehi[0] if t1 > ehi[0] else t1)
            # B = Rz(-q1) R, the entries decoupled problem 2 needs
            b13 = c1 * ax + s1 * ay
            b21 = c1 * sy - s1 * sx
            b22 = c1 * ny - s1 * nx
            b23 = c1 * ay - s1 * ax
            w21 = c1 * sx + s1 * sy
            w22 = c1 * nx + s1 * ny
            for c3 in c3s:
                t3 = atan2(s3, c3)
                l2 = rho - L3 * c3 - d2
                if limits:
                    if not (lo[2] <= t3 <= hi[2] and lo[1] <= l2 <= hi[1]):
                        continue
                    t3 = elo[2] if t3 < elo[2] else (ehi[2] if t3 > ehi[2] else t3)
                    l2 = elo[1] if l2 < elo[1] else (ehi[1] if l2 > ehi[1] else l2)
                # decoupled problem 2 (Paul's method): W = 3R6 = M^T B with M^T rows
                # (0, -s3, c3), (1, 0, 0), (0, c3, s3); then 4R6 = 3R4^T W
                w13 = c3 * az - s3 * b23
                w33 = c3 * b23 + s3 * az
                w11 = c3 * sz - s3 * b21
                w12 = c3 * nz - s3 * b22
                s5 = sqrt(w13 * w13 + b13 * b13)
                if s5 < WRIST_EPS:
                    # case 2: q5 = 0 or 180 deg, only q4 -+ q6 matters: q6 = sig + sgn q4;
                    # q4 nearest q_near's q4 such that both stay inside their limits
                    sig = atan2(w21, w22)
                    sgn = -1.0 if w33 > 0 else 1.0
                    t4 = self._split(sig, sgn, qn4) if limits else qn4
                    c4 = cos(t4)
                    s4 = sin(t4)
                    sols = ((t4, atan2(c4 * w13 + s4 * b13, w33), _wrap(sig + sgn * t4)),)
                else:
                    c4 = w13 / s5
                    s4 = b13 / s5
                    t4 = atan2(b13, w13)
                    t5 = atan2(s5, w33)
                    # the report's q6 given q4 (row 3 of 4R6 = (s6, c6, 0)): well conditioned
                    # for every q5, unlike atan2 of W's third row which divides by sin q5
                    t6 = atan2(c4 * w21 - s4 * w11, c4 * w22 - s4 * w12)
                    sols = ((t4, t5, t6),
                            (t4 - _PI if t4 > 0 else t4 + _PI, -t5, t6 - _PI if t6 > 0 else t6 + _PI))
                for t4, t5, t6 in sols:
                    if limits:
                        if not (lo[3] <= t4 <= hi[3] and lo[4] <= t5 <= hi[4] and lo[5] <= t6 <= hi[5]):
                            continue
                        t4 = elo[3] if t4 < elo[3] else (ehi[3] if t4 > ehi[3] else t4)
                        t5 = elo[4] if t5 < elo[4] else (ehi[4] if t5 > ehi[4] else t5)
                        t6 = elo[5] if t6 < elo[5] else (ehi[5] if t6 > ehi[5] else t6)
                    out.append((t1, l2, t3, t4, t5, t6))
        return out

    def _split(self, sig, sgn, pref):
        """At q5 = 0 / 180 deg: the q4 nearest pref with q4 and q6 = wrap(sig + sgn q4) both
        inside their limits (pref itself when no such q4 exists)."""
        lo4 = self.lo[3]
        hi4 = self.hi[3]
        lo6 = self.lo[5]
        hi6 = self.hi[5]
        best = pref
        bd = -1.0
        for k in (-1, 0, 1):
            off = sig + k * _TWO_PI
            if sgn < 0:
                a = off - hi6
                b = off - lo6
            else:
                a = lo6 - off
                b = hi6 - off
            if a < lo4:
                a = lo4
            if b > hi4:
                b = hi4
            if a > b:
                continue
            c = pref if a <= pref <= b else (a if pref < a else b)
            d = abs(c - pref)
            if bd < 0 or d < bd:
                best = c
                bd = d
        return best

    def _limit_reason(self, cands):
        parts = []
        for q in cands:
            j = self.limit_violation(q)
            if j < 0:
                continue
            u = self.to_user(q)
            unit = "mm" if self.sigma[j] else "deg"
            lo = self.lo[j] if self.sigma[j] else self.lo[j] / DEG
            hi = self.hi[j] if self.sigma[j] else self.hi[j] / DEG
            s = "%s=%.2f%s outside [%g, %g]" % (self.names[j], u[j], unit, lo, hi)
            if s not in parts:
                parts.append(s)
        return "in reach but outside the joint limits: " + "; ".join(parts)

    def distance(self, a, b):
        """Distance between two configurations: wrapped angle differences in rad, and the
        prismatic difference divided by L3 (64 mm of l2 weigh as 1 rad)."""
        s = 0.0
        for i in range(6):
            d = a[i] - b[i]
            if self.sigma[i]:
                d /= self.L3
            else:
                d = _wrap(d)
            s += d * d
        return s


def _close(a, b, eps=1e-6):
    for i in range(6):
        d = a[i] - b[i]
        if i != 1:
            d = _wrap(d)
        if d > eps or d < -eps:
            return False
    return True


def _pose_close(R1, p1, R2, p2, tol_mm, tol_rot):
    for i in range(3):
        d = p1[i] - p2[i]
        if d > tol_mm or d < -tol_mm:
            return False
        a = R1[i]
        b = R2[i]
        for j in range(3):
            d = a[j] - b[j]
            if d > tol_rot or d < -tol_rot:
                return False
    return True


def det6(J):
    """Determinant of a square matrix (rows of floats) by Gaussian elimination with partial
    pivoting; used to check the closed form and by the JAC command."""
    n = len(J)
    A = [list(r) for r in J]
    det = 1.0
    for c in range(n):
        piv = c
        big = abs(A[c][c])
        for r in range(c + 1, n):
            v = abs(A[r][c])
            if v > big:
                big = v
                piv = r
        if big == 0.0:
            return 0.0
        if piv != c:
            A[c], A[piv] = A[piv], A[c]
            det = -det
        row = A[c]
        d = row[c]
        det *= d
        for r in range(c + 1, n):
            f = A[r][c] / d
            if f != 0.0:
                rr = A[r]
                for k in range(c + 1, n):
                    rr[k] -= f * row[k]
    return det
