# kinematics.py - the arm's DGM, limits and singularities (the IGM in igm.py, the Jacobian in jacobian.py).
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
from math import cos, pi, sin, sqrt

import rotation


DEG = pi / 180.0
_RAD = 180.0 / pi

# singularity names (report, "Robot Singularities", cases 1 to 3)
ELBOW = "elbow"        # case 1: cos q3 = 0 (q3 = +-90 deg)
WRIST = "wrist"        # case 2: sin q5 = 0 (q5 = 0 or 180 deg)
SHOULDER = "shoulder"  # case 3: l2 + L3 cos q3 = 0 (wrist centre on the z0 axis)

# the IGM's bands come from this interpreter's float (docs/float32.md); here, not in igm.py,
# so that the Arm's limits can use them without loading the IGM
def float_eps(one=1.0):
    """This interpreter's machine epsilon: the gap between 1.0 and the next float, found by
    halving (2^-23 with single-precision floats, 2^-52 with double). `one` sets the type.
    float_eps() -> 2.220446049250313e-16 on CPython."""
    e = one
    while one + e * 0.5 != one:
        e = e * 0.5
    return e


def thresholds(eps):
    """(WRIST_EPS, ELBOW_EPS, SHOULDER_REL) for a float of machine epsilon eps
    (docs/float32.md, "IGM bands"):
    - WRIST_EPS: below this sin q5 the wrist is singular (q4 and q6 coupled). 128 eps:
      16x the rounding noise of sin q5 (<= 8 eps), and the branch built there moves the
      tool point by at most L4 WRIST_EPS (8e-4 mm in single, 2e-12 mm in double precision).
    - ELBOW_EPS: below this |cos q3| the height no longer tells q3 from its mirror (the
      rounding noise of cos q3 is sqrt(2 * 4 eps)): sqrt(64 eps), where taking any q3 of the
      band moves the wrist centre by at most L3 * 32 eps.
    - SHOULDER_REL: the wrist centre is on z0 (q1 free) within SHOULDER_REL times the lengths
      summed into its horizontal distance (L3 + 2 L4 + the l2 travel, Arm._r_eps): 16 eps,
      8x that distance's rounding noise; choosing q1 there moves it by at most as much."""
    return 128.0 * eps, sqrt(64.0 * eps), 16.0 * eps


EPS = float_eps()
WRIST_EPS, ELBOW_EPS, SHOULDER_REL = thresholds(EPS)
# limit_violation's default tolerance: 8 ulps of pi, the degrees-to-rad rounding of a limit
# and of a joint value plus the limits' inward rounding (Arm.__init__): 3e-6 rad in single,
# 5.6e-15 in double precision
LIMIT_TOL = 8.0 * EPS * pi

_wrap = rotation.wrap


class Arm:
    """The arm described by a validated parameter dict (firmware/params.py).

    >>> arm = Arm(params.load("shared_params.json"))
    >>> arm.fk((0, 0, 0, 0, 0, 0))[1]
    (0.0, 118.0, 48.0)
    """

    def __init__(self, params, limit_tol_rad=1e-5, limit_tol_mm=1e-4):
        import arm_setup          # the numbers from params: boot-only code (arm_setup.py)
        arm_setup.setup(self, params, limit_tol_rad, limit_tol_mm, EPS, DEG, SHOULDER_REL)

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
    def limit_violation(self, q, tol=None):
        """Index of the first joint outside its limits (tol in rad or mm), or -1. The
        default tol, LIMIT_TOL, is the limits' own rounding: a joint commanded to exactly
        90 deg in this float counts as inside."""
        if tol is None:
            tol = LIMIT_TOL
        lo = self.lo
        hi = self.hi
        for i in range(6):
            if q[i] < lo[i] - tol or q[i] > hi[i] + tol:
                return i
        return -1

    def within_limits(self, q, tol=None):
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
        """jacobian.frames: every frame 0..6 as a list of (R, p); frames(q)[6] == fk(q)."""
        import jacobian
        return jacobian.frames(self, q)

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
    # in jacobian.py with frames() and the determinants, imported on first use: the JAC
    # command, the pictures and the tests need them; jogs and lines use rigm's own columns
    def jacobian(self, q):
        """jacobian.jacobian: the geometric Jacobian at the tool point, base frame."""
        import jacobian
        return jacobian.jacobian(self, q)

    def det_closed(self, q):
        """jacobian.det_closed: the report's closed-form det J (mm^3)."""
        import jacobian
        return jacobian.det_closed(self, q)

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
    # the solution tree is in igm.py (docstrings there), imported on first use: most
    # sessions jog and stream lines (RIGM) and never solve a pose in closed form
    def ik(self, R, p, q_near=None, limits=True, tol_mm=1e-3, tol_rot=1e-3, verify=False):
        """igm.solve: every valid q (rad, mm) that puts the tool at (R, p)."""
        import igm
        return igm.solve(self, R, p, q_near, limits, tol_mm, tol_rot, verify)

    def why(self, R, p, tol_mm=1e-3, tol_rot=1e-3):
        """igm.why: why (R, p) has no solution."""
        import igm
        return igm.why(self, R, p, tol_mm, tol_rot)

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


def det6(J):
    """jacobian.det6: determinant of a square matrix (rows of floats)."""
    import jacobian
    return jacobian.det6(J)
