# jacobian.py - the Jacobian, the DGM's every frame and the determinants, for kinematics.Arm.
#
# Imported on first use (Arm.jacobian, Arm.frames, Arm.det_closed, kinematics.det6): the JAC
# command, the host's pictures and the tests need them; jogs and lines never do (rigm.py
# builds the columns it needs from Arm.fk_axes), so a board's heap does not hold them.
from math import cos, sin

import rotation


def frames(arm, q):
    """Arm.frames: every frame 0..6 as a list of (R, p), the DGM's intermediate products.

    frames(arm, q)[k] is 0T_k; frames(arm, q)[6] == arm.fk(q).
    """
    q1, l2, q3, q4, q5, q6 = q
    l2 = l2 + arm.d2
    L1 = arm.L1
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
    L3 = arm.L3
    L4 = arm.L4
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


def jacobian(arm, q):
    """Geometric Jacobian at the tool point in the base frame (the report's sigma form).

    Six rows (vx, vy, vz in mm per unit joint speed; wx, wy, wz in rad per unit), six
    columns: column k = (sigma_k z_{k-1} + (1 - sigma_k) z_{k-1} x (p6 - p_{k-1}),
    (1 - sigma_k) z_{k-1}). Evaluated for this structure: z0 = (0, 0, 1), z1 = (-s1, c1, 0),
    z2 = (c1, s1, 0), p3 = p2, p5 = p4, and p6 - p2 = L3 z3 + L4 z5, so column 4 is
    L4 z3 x z5, column 5 L4 z4 x z5 and column 6 has no linear part.
    jacobian(arm, (0, 0, 0, 0, 0, 0)) column 1 -> (-118, 0, 0, 0, 0, 1).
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
    L3 = arm.L3
    L4 = arm.L4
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
    l2 += arm.d2
    px = dx - l2 * s1                # p6 = p2 + d
    py = dy + l2 * c1
    return ((-py, -s1, s1 * dz, z3y * ez - s3 * ey, z4y * ez - z4z * ey, 0.0),
            (px, c1, -c1 * dz, s3 * ex - z3x * ez, z4z * ex - z4x * ez, 0.0),
            (0.0, 0.0, c1 * dy - s1 * dx, z3x * ey - z3y * ex, z4x * ey - z4y * ex, 0.0),
            (0.0, 0.0, c1, z3x, z4x, ex / L4),
            (0.0, 0.0, s1, z3y, z4y, ey / L4),
            (1.0, 0.0, 0.0, s3, z4z, m3))

def det_closed(arm, q):
    """The report's closed-form det J = L3 cos q3 sin q5 (l2 + L3 cos q3), in mm^3.

    det_closed(arm, (0, 0, 0, 0, 0, 0)) -> 0 (q5 = 0 is the wrist singularity);
    det_closed(arm, (0, 10, 0, 0, pi/2, 0)) -> 64 * 1 * 1 * 74 = 4736.
    """
    c3 = cos(q[2])
    return arm.L3 * c3 * sin(q[4]) * (q[1] + arm.d2 + arm.L3 * c3)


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
