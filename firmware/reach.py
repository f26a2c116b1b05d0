# reach.py - the RIGM outside the firmware's own loops: the position-only step, one iteration at a time, a pose's error.
#
# rigm.solve with position_only=True takes its step from here (newton3), and so does step();
# step() and pose_error() are for the host and the tests (one iteration for a caller's own
# loop, how far a solve landed). Imported on first use: the host's solves and a jog out of a
# singular pose need it, the firmware's jogs and lines never do.
from math import sqrt

import rigm


def jv_columns(arm, q, p, aux, R):
    # the tool point's linear Jacobian, columns 1..5 (column 6 is zero), base frame, mm
    c1, s1, c3, s3, rho, z3x, z3y, z4x, z4y, z4z, c5, s5 = aux
    px, py, pz = p
    l2 = q[1] + arm.d2
    dx = px + l2 * s1          # p6 - p2
    dy = py - l2 * c1
    dz = pz - arm.L1
    L4 = arm.L4
    ex = L4 * R[0][2]          # L4 z5
    ey = L4 * R[1][2]
    ez = L4 * R[2][2]
    return ((-py, px, 0.0),
            (-s1, c1, 0.0),
            (s1 * dz, -c1 * dz, c1 * dy - s1 * dx),
            (z3y * ez - s3 * ey, s3 * ex - z3x * ez, z3x * ey - z3y * ex),
            (z4y * ez - z4z * ey, z4z * ex - z4x * ez, z4x * ey - z4y * ex))


def newton3(arm, q, R, p, aux, pt, at_limit=0, sing_eps=0.05, damp_scale=1.0):
    """The damped minimum-norm position-only step at q toward the point pt (mm):
    (dq, locked, damped) as newton6; damped is 8 when J J^T's smallest eigenvalue is below
    (sing_eps (L3 + L4))^2. l2 is weighted as in Arm.distance (L3 mm of l2 count as 1 rad);
    q6 does not move the tool point and never moves here.
    """
    cols = jv_columns(arm, q, p, aux, R)
    ex = pt[0] - p[0]
    ey = pt[1] - p[1]
    ez = pt[2] - p[2]
    L3 = arm.L3
    w2 = L3 * L3
    eps2 = sing_eps * (L3 + arm.L4)
    eps2 *= eps2
    locked = 0
    while True:
        m11 = m12 = m13 = m22 = m23 = m33 = 0.0
        for k in range(5):
            if (locked >> k) & 1:
                continue
            cx, cy, cz = cols[k]
            w = w2 if k == 1 else 1.0
            m11 += w * cx * cx
            m12 += w * cx * cy
            m13 += w * cx * cz
            m22 += w * cy * cy
            m23 += w * cy * cz
            m33 += w * cz * cz
        a11 = m22 * m33 - m23 * m23
        a22 = m11 * m33 - m13 * m13
        a33 = m11 * m22 - m12 * m12
        det = m11 * a11 + m12 * (m13 * m23 - m12 * m33) + m13 * (m12 * m23 - m13 * m22)
        minors = a11 + a22 + a33
        if minors <= 0.0:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), locked, 8
        # smallest eigenvalue of J J^T (mm^2) ~ det / (sum of the 2x2 principal minors)
        e = det / minors
        if e < eps2:
            lam = damp_scale * (eps2 - (e if e > 0.0 else 0.0)) + rigm._TINY
            damped = 8
        else:
            lam = rigm._TINY
            damped = 0
        m11 += lam
        m22 += lam
        m33 += lam
        a11 = m22 * m33 - m23 * m23
        a12 = m13 * m23 - m12 * m33
        a13 = m12 * m23 - m13 * m22
        a22 = m11 * m33 - m13 * m13
        a23 = m12 * m13 - m11 * m23
        a33 = m11 * m22 - m12 * m12
        det = m11 * a11 + m12 * a12 + m13 * a13
        y0 = (a11 * ex + a12 * ey + a13 * ez) / det
        y1 = (a12 * ex + a22 * ey + a23 * ez) / det
        y2 = (a13 * ex + a23 * ey + a33 * ez) / det
        dq = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for k in range(5):
            if not (locked >> k) & 1:
                cx, cy, cz = cols[k]
                dq[k] = (w2 if k == 1 else 1.0) * (cx * y0 + cy * y1 + cz * y2)
        dq = tuple(dq)
        more = rigm._pushed_out(arm, q, dq, at_limit & ~locked) if at_limit else 0
        if not more:
            return dq, locked, damped
        locked |= more


def step(arm, q, R, p, position_only=False, at_limit=0, max_step_rad=0.25, max_step_mm=5.0,
         sing_eps=0.05, damp_scale=1.0):
    """One RIGM iteration from q (inside the limits) toward (R, p): the bounded unit of
    work rigm.solve() repeats, for a loop that spreads a solve over control cycles.

    Returns (q_next, at_limit, position error mm, rotation error rad), the errors being
    those at q (before the step); feed at_limit back in on the next call.
    """
    Rq, pq, aux = rigm.fk_axes(arm, q)
    dx = p[0] - pq[0]
    dy = p[1] - pq[1]
    dz = p[2] - pq[2]
    ep = sqrt(dx * dx + dy * dy + dz * dz)
    if position_only:
        er_n = 0.0
        dq, lk, _ = newton3(arm, q, Rq, pq, aux, p, at_limit, sing_eps, damp_scale)
    else:
        er = rigm.rot_error(R, Rq)
        er_n = sqrt(er[0] * er[0] + er[1] * er[1] + er[2] * er[2])
        dq, lk, _ = rigm.newton6(arm, q, Rq, aux, er, R, p, at_limit, sing_eps, damp_scale)
    qn, bits = rigm.apply_step(arm, q, dq, max_step_rad, max_step_mm)
    return qn, bits | lk, ep, er_n


def pose_error(arm, q, R, p):
    """(position error mm, rotation error rad) of the tool at q from the pose (R, p);
    R = None: position only (rotation error 0.0). pose_error(arm, q, *arm.fk(q)) -> (0, 0).
    """
    Rq, pq, _ = rigm.fk_axes(arm, q)
    dx = p[0] - pq[0]
    dy = p[1] - pq[1]
    dz = p[2] - pq[2]
    ep = sqrt(dx * dx + dy * dy + dz * dz)
    if R is None:
        return ep, 0.0
    w = rigm.rot_error(R, Rq)
    return ep, sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
