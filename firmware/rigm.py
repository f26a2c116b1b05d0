# rigm.py - iterative IGM (the report's RIGM): damped least squares from q_init to the nearest q.
#
# Two forms:
#   * full 6-D pose (R, p). The Jacobian is taken at the wrist centre, where it is block
#     triangular, [A 0; B C] (joints 4-6 do not move the wrist centre), instead of at the
#     tool point: the same Newton step, far cheaper. In the frame (z2, z1, z0) A is
#     triangular with pivots -rho (shoulder, the report's case 3), 1 (l2) and L3 cos q3
#     (elbow, case 1); C = [z3 z4 z5] has C^T C = [[1, 0, c5], [0, 1, 0], [c5, 0, 1]]
#     (wrist, case 2: sin q5 = 0). Each pivot has its own damping lambda^2, 0 beyond
#     sing_eps of its singularity and growing to (sing_eps * scale)^2 on it, so only the
#     direction that is being lost is damped; lambda^2 also fades with the error
#     (Levenberg-Marquardt), so targets near a singularity still converge to tolerance.
#   * position only (the report's RIGM): the tool point's 3x6 Jacobian, minimum-norm step
#     dq = J^T (J J^T + lambda^2 I)^-1 e, lambda^2 from J J^T's smallest eigenvalue.
# Every iteration limits the step (max_step_rad / max_step_mm per joint; the whole step is
# scaled, its direction kept) and clamps q to the joint limits; a joint at a limit that
# the step pushes outwards is locked (its column removed) and the step recomputed, so the
# other joints do what they can. q never leaves the limits.
# Status: "converged", "limit:<joint>", "singular:<elbow|wrist|shoulder>", "not converged".
from math import atan2, cos, sin, sqrt

import rotation

from compat import const

CONVERGED = "converged"
NOT_CONVERGED = "not converged"
LIMIT = "limit:"         # + joint name, e.g. "limit:q3"
SINGULAR = "singular:"   # + "elbow", "wrist" or "shoulder" (the names kinematics uses)

_STALL_ITERS = const(4)
_NAMES = ("elbow", "wrist", "shoulder")
_TINY = 1e-30


def fk_axes(arm, q):
    """Arm.fk_axes: the DGM plus the joint axes the solvers need (see kinematics.py)."""
    return arm.fk_axes(q)


def rot_error(Rt, R):
    """Rotation vector (axis * angle, rad, base frame) turning R into Rt: log(Rt R^T).

    rot_error(rotation.rpy_to_R(0, 0, 0.1), rotation.IDENTITY) -> (0, 0, 0.1).
    """
    a00, a01, a02 = Rt[0]
    a10, a11, a12 = Rt[1]
    a20, a21, a22 = Rt[2]
    b00, b01, b02 = R[0]
    b10, b11, b12 = R[1]
    b20, b21, b22 = R[2]
    # E = Rt R^T: only its skew part and trace are needed
    vx = (a20 * b10 + a21 * b11 + a22 * b12) - (a10 * b20 + a11 * b21 + a12 * b22)
    vy = (a00 * b20 + a01 * b21 + a02 * b22) - (a20 * b00 + a21 * b01 + a22 * b02)
    vz = (a10 * b00 + a11 * b01 + a12 * b02) - (a00 * b10 + a01 * b11 + a02 * b12)
    tr = ((a00 * b00 + a01 * b01 + a02 * b02) + (a10 * b10 + a11 * b11 + a12 * b12)
          + (a20 * b20 + a21 * b21 + a22 * b22))
    s = 0.5 * sqrt(vx * vx + vy * vy + vz * vz)       # sin(angle)
    c = 0.5 * (tr - 1.0)                              # cos(angle)
    if c > 0.0 and s < 1e-3:
        # angle / (2 sin angle) = 0.5 (1 + s^2 / 6 + ...): 0.5 is within 2e-7
        return (0.5 * vx, 0.5 * vy, 0.5 * vz)
    if s > 1e-6:
        k = atan2(s, c) / (2.0 * s)
        return (vx * k, vy * k, vz * k)
    # angle ~ pi (rare): the full matrix and rotation.log's axis from the diagonal
    return rotation.log(rotation.mul(Rt, rotation.transpose(R)))


def rot_error_small(Rt, R):
    """rot_error for rotations known to be less than about 0.1 rad apart (a jog step): half
    the axial vector of Rt R^T - R Rt^T, i.e. sin(angle) * axis, within angle^2 / 6 of
    rot_error and without its trace, square root and arctangent."""
    a00, a01, a02 = Rt[0]
    a10, a11, a12 = Rt[1]
    a20, a21, a22 = Rt[2]
    b00, b01, b02 = R[0]
    b10, b11, b12 = R[1]
    b20, b21, b22 = R[2]
    return (0.5 * ((a20 * b10 + a21 * b11 + a22 * b12) - (a10 * b20 + a11 * b21 + a12 * b22)),
            0.5 * ((a00 * b20 + a01 * b21 + a02 * b22) - (a20 * b00 + a21 * b01 + a22 * b02)),
            0.5 * ((a10 * b00 + a11 * b01 + a12 * b02) - (a00 * b10 + a01 * b11 + a02 * b12)))


def factors(arm, q):
    """The report's det J factors (|cos q3|, |sin q5|, |rho| / (L3 + L4)), each in [0, 1]
    and 0 exactly at the elbow, wrist and shoulder singularity (rho = l2 + L3 cos q3).

    factors(arm, (0, 10, 0, 0, 0.5, 0)) -> (1.0, 0.479, 0.627).
    """
    c3 = cos(q[2])
    rho = q[1] + arm.d2 + arm.L3 * c3
    return (abs(c3), abs(sin(q[4])), abs(rho) / (arm.L3 + arm.L4))


def nearest_singularity(arm, q):
    """(name, factor): the smallest of factors() and its singularity's name.

    nearest_singularity(arm, (0, 10, 0, 0, 0.5, 0)) -> ("wrist", 0.479).
    """
    f = factors(arm, q)
    i = 0
    if f[1] < f[i]:
        i = 1
    if f[2] < f[i]:
        i = 2
    return _NAMES[i], f[i]


def newton6(arm, q, R, aux, er, Rt, pt, at_limit=0, sing_eps=0.05, damp_scale=1.0):
    """The damped 6-D step at q toward the pose (Rt, pt): (dq, locked, damped).

    R, aux: fk_axes(arm, q); er: rot_error(Rt, R). dq in rad and mm. at_limit: bit i set
    when joint i sits at a limit; such a joint that the step pushes outwards is locked
    (bit i of locked) and the step recomputed without it. damped: bits 1 elbow, 2 wrist,
    4 shoulder for the pivots inside sing_eps. damp_scale in [0, 1] scales every lambda^2.
    With nothing damped or locked, dq is the Newton step J^-1 e exactly.
    """
    c1, s1, c3, s3, rho, z3x, z3y, z4x, z4y, z4z, c5, s5 = aux
    L3 = arm.L3
    L4 = arm.L4
    # wrist centre error in the frame (u, v, z) = (z2, z1, z0)
    ex = pt[0] - L4 * Rt[0][2] + rho * s1
    ey = pt[1] - L4 * Rt[1][2] - rho * c1
    ez = pt[2] - L4 * Rt[2][2] - arm.L1 - L3 * s3
    eu = c1 * ex + s1 * ey
    ev = c1 * ey - s1 * ex
    k = L3 * c3
    damped = 0
    # lambda^2 = eps^2 - d^2 inside eps of each pivot d (0 outside)
    e = sing_eps * (L3 + L4)
    d = rho if rho > 0.0 else -rho
    if d < e:
        ls = damp_scale * (e * e - d * d) + _TINY
        damped = 4
    else:
        ls = _TINY
    e = sing_eps * L3
    d = k if k > 0.0 else -k
    if d < e:
        le = damp_scale * (e * e - d * d) + _TINY
        damped |= 1
    else:
        le = _TINY
    d = s5 if s5 > 0.0 else -s5
    if d < sing_eps:
        lw = 0.5 * damp_scale * (sing_eps * sing_eps - d * d)
        damped |= 2
    else:
        lw = 0.0
    er0, er1, er2 = er
    R0, R1, R2 = R
    z5x = R0[2]
    z5y = R1[2]
    z5z = R2[2]
    locked = 0
    while True:
        # shoulder pivot: the u-motion of the wrist centre is -rho dq1
        d1 = 0.0 if locked & 1 else -rho * eu / (rho * rho + ls)
        # elbow pivot: the z-motion is L3 c3 dq3, the v-motion dl2 - L3 s3 dq3
        if locked & 4:
            d3 = 0.0
            d2 = 0.0 if locked & 2 else ev
        elif locked & 2:
            d2 = 0.0
            d3 = (k * ez - L3 * s3 * ev) / (L3 * L3)     # q3 alone, least squares
        else:
            d3 = k * ez / (k * k + le)
            d2 = ev + L3 * s3 * d3
        # the wrist turns what is left once q1 and q3 have turned (z0 d1 + z2 d3)
        wx = er0 - c1 * d3
        wy = er1 - s1 * d3
        wz = er2 - d1
        d5 = 0.0 if locked & 16 else z4x * wx + z4y * wy + z4z * wz
        b4 = z3x * wx + z3y * wy + s3 * wz
        b6 = z5x * wx + z5y * wy + z5z * wz
        if locked & 8:
            d4 = 0.0
            d6 = 0.0 if locked & 32 else b6
        elif locked & 32:
            d4 = b4
            d6 = 0.0
        else:
            g = 1.0 + lw
            det = g * g - c5 * c5 + _TINY
            d4 = (g * b4 - c5 * b6) / det
            d6 = (g * b6 - c5 * b4) / det
        dq = (d1, d2, d3, d4, d5, d6)
        if not at_limit:
            return dq, locked, damped
        more = _pushed_out(arm, q, dq, at_limit & ~locked)
        if not more:
            return dq, locked, damped
        locked |= more


def residual6(arm, aux, R, er, Rt, pt, dq):
    """How much of the error the linear model says the step dq leaves undone:
    (wrist-centre residual mm, rotation residual rad). 0 for an undamped Newton step; near a
    singularity it is the part of the motion along the lost direction (the damped pivot).
    Arguments as newton6; dq its step.
    """
    c1, s1, c3, s3, rho, z3x, z3y, z4x, z4y, z4z, c5, s5 = aux
    d1, d2, d3, d4, d5, d6 = dq
    L3 = arm.L3
    L4 = arm.L4
    ex = pt[0] - L4 * Rt[0][2] + rho * s1
    ey = pt[1] - L4 * Rt[1][2] - rho * c1
    ez = pt[2] - L4 * Rt[2][2] - arm.L1 - L3 * s3
    ru = c1 * ex + s1 * ey + rho * d1
    rv = c1 * ey - s1 * ex - d2 + L3 * s3 * d3
    rz = ez - L3 * c3 * d3
    # rotation done: z0 d1 + z2 d3 + z3 d4 + z4 d5 + z5 d6
    wx = er[0] - c1 * d3 - z3x * d4 - z4x * d5 - R[0][2] * d6
    wy = er[1] - s1 * d3 - z3y * d4 - z4y * d5 - R[1][2] * d6
    wz = er[2] - d1 - s3 * d4 - z4z * d5 - R[2][2] * d6
    return sqrt(ru * ru + rv * rv + rz * rz), sqrt(wx * wx + wy * wy + wz * wz)


def _pushed_out(arm, q, dq, bits):
    # the joints among bits that sit at a limit and that dq pushes beyond it
    out = 0
    lo = arm.lo
    hi = arm.hi
    for i in range(6):
        if (bits >> i) & 1:
            d = dq[i]
            if (d > 0.0 and q[i] >= hi[i]) or (d < 0.0 and q[i] <= lo[i]):
                out |= 1 << i
    return out


def _newton3():
    # the position-only step (reach.py), imported on first use: only a position-only solve
    # (the host's, a jog out of a singular pose) needs it
    import reach
    return reach.newton3


def apply_step(arm, q, dq, max_step_rad=0.25, max_step_mm=5.0):
    """q + s dq, s <= 1 the largest scale keeping every |s dq_i| within max_step_rad (rad)
    or max_step_mm (l2, mm), then clamped to the joint limits.

    Returns (q_next, at_limit): bit i of at_limit set when joint i ended on a limit.
    apply_step(arm, (0, 0, 0, 0, 0.5, 0), (0.5, 0, 0, 0, 0, 0)) -> q1 = 0.25, at_limit 0.
    """
    d0, d1, d2, d3, d4, d5 = dq
    m = abs(d0)
    t = abs(d2)
    if t > m:
        m = t
    t = abs(d3)
    if t > m:
        m = t
    t = abs(d4)
    if t > m:
        m = t
    t = abs(d5)
    if t > m:
        m = t
    s = max_step_rad / m if m > max_step_rad else 1.0
    t = abs(d1) * s
    if t > max_step_mm:
        s *= max_step_mm / t
    q0, q1, q2, q3, q4, q5 = q
    if s < 1.0:
        d0 *= s
        d1 *= s
        d2 *= s
        d3 *= s
        d4 *= s
        d5 *= s
    q0 += d0
    q1 += d1
    q2 += d2
    q3 += d3
    q4 += d4
    q5 += d5
    l0, l1, l2, l3, l4, l5 = arm.lo
    h0, h1, h2, h3, h4, h5 = arm.hi
    if (l0 < q0 < h0 and l1 < q1 < h1 and l2 < q2 < h2 and l3 < q3 < h3 and l4 < q4 < h4
            and l5 < q5 < h5):
        return (q0, q1, q2, q3, q4, q5), 0
    return clip(arm, (q0, q1, q2, q3, q4, q5))


def clip(arm, q):
    """(q clamped into the joint limits, at_limit bits: joints on or beyond a limit).

    clip(arm, (2.0, 0, 0, 0, 0, 0)) -> ((pi/2, 0, 0, 0, 0, 0), 1) with the default limits.
    """
    q0, q1, q2, q3, q4, q5 = q
    l0, l1, l2, l3, l4, l5 = arm.lo
    h0, h1, h2, h3, h4, h5 = arm.hi
    if (l0 < q0 < h0 and l1 < q1 < h1 and l2 < q2 < h2 and l3 < q3 < h3 and l4 < q4 < h4
            and l5 < q5 < h5):
        return q, 0           # (the common case, without the loop)
    lo = arm.lo
    hi = arm.hi
    bits = 0
    for i in range(6):
        v = q[i]
        if v <= lo[i] or v >= hi[i]:
            bits |= 1 << i
    if not bits:
        return q, 0
    out = list(q)
    for i in range(6):
        if (bits >> i) & 1:
            out[i] = lo[i] if out[i] <= lo[i] else hi[i]
    return tuple(out), bits


def solve(arm, R, p, q_init, position_only=False, tol_mm=1e-3, tol_rad=1e-5, max_iter=50,
          max_step_rad=0.25, max_step_mm=5.0, sing_eps=0.05, escape=2, stats=None, steps=-1):
    """RIGM: from q_init (rad, mm) to the nearest q putting the tool at (R, p).

    R: target rotation (3 row tuples), ignored (may be None) with position_only; p: mm,
    base frame. Converged: position error <= tol_mm (mm) and, unless position_only,
    rotation error <= tol_rad (rad). max_step_rad / max_step_mm bound each joint's move
    per iteration. sing_eps: how close to a singularity (report's det factors, see
    factors()) damping starts. escape: how many times a solve stuck exactly on a
    singularity may nudge the joint off it (2 sing_eps) and go on; 0 never moves q except
    by damped steps (the line planner uses 0).

    Returns (q, status), q always inside the joint limits (q_init is clamped into them
    first). status: "converged"; "limit:<joint>" (that joint is held at its limit and the
    target needs it beyond); "singular:<elbow|wrist|shoulder>" (no more progress, damped
    at that singularity); "not converged" (max_iter iterations). stats, if a list, is
    filled with [iterations, position error mm, rotation error rad]. steps >= 0: the
    replay of a solve that converged after that many iterations (its stats[0]) with the same
    arguments: the same q, "converged", without the pose check that found it converged.

    Example: q = (0.3, 5, 0.2, 0.4, 0.5, 0.6); R, p = arm.fk(q)
    solve(arm, R, p, (0.25, 3, 0.25, 0.3, 0.6, 0.5)) -> (q within 1e-9, "converged"),
    3 iterations.
    """
    q, at_limit = clip(arm, tuple(q_init))
    step3 = _newton3() if position_only else None
    L3 = arm.L3
    locked = 0
    damped = 0
    best = 1e30        # fits a float32 too
    stall = 0
    ep = er_n = 0.0
    it = 0
    er = None
    while True:
        if it == steps:
            status = CONVERGED
            break
        Rq, pq, aux = fk_axes(arm, q)
        dx = p[0] - pq[0]
        dy = p[1] - pq[1]
        dz = p[2] - pq[2]
        ep = sqrt(dx * dx + dy * dy + dz * dz)
        if not position_only:
            er = rot_error(R, Rq)
            er_n = sqrt(er[0] * er[0] + er[1] * er[1] + er[2] * er[2])
        if ep <= tol_mm and er_n <= tol_rad:
            status = CONVERGED
            break
        E = ep + L3 * er_n
        if E < best * 0.999:
            best = E
            stall = 0
        else:
            stall += 1
        if it >= max_iter:
            status = _why(arm, q, locked, damped)
            break
        if stall >= _STALL_ITERS:
            status = _why(arm, q, locked, damped)
            if status.startswith(SINGULAR) and escape > 0:
                # stuck on a singularity the target does not need: nudge off it, go on
                q, at_limit = _nudge(arm, q, status[len(SINGULAR):], sing_eps)
                escape -= 1
                stall = 0
                best = 1e30        # fits a float32 too
                continue
            if status != NOT_CONVERGED:
                break
        # the damping fades with the error (Levenberg-Marquardt): full from 1 mm on
        ds = E if E < 1.0 else 1.0
        if position_only:
            dq, locked, damped = step3(arm, q, Rq, pq, aux, p, at_limit, sing_eps, ds)
        else:
            dq, locked, damped = newton6(arm, q, Rq, aux, er, R, p, at_limit, sing_eps, ds)
        q, at_limit = apply_step(arm, q, dq, max_step_rad, max_step_mm)
        at_limit |= locked
        it += 1
    if stats is not None:
        del stats[:]
        stats.append(it)
        stats.append(ep)
        stats.append(er_n)
    return q, status


def _nudge(arm, q, name, sing_eps):
    # move the joint that carries the singularity 2 sing_eps (rad; mm times L3 + L4 for
    # l2) off it, to the side with room (towards the middle of its range by preference)
    if name == "elbow":
        i = 2
        d = 2.0 * sing_eps
    elif name == "wrist":
        i = 4
        d = 2.0 * sing_eps
    else:
        i = 1
        d = 2.0 * sing_eps * (arm.L3 + arm.L4)
    v = q[i]
    if v > 0.5 * (arm.lo[i] + arm.hi[i]) or v + d > arm.hi[i]:
        d = -d
    out = list(q)
    out[i] = v + d
    return clip(arm, tuple(out))


def _why(arm, q, locked, damped):
    if locked:
        for i in range(6):
            if (locked >> i) & 1:
                return LIMIT + arm.names[i]
    if damped & 7:
        for i in range(3):
            if (damped >> i) & 1:
                return SINGULAR + _NAMES[i]
    if damped:
        return SINGULAR + nearest_singularity(arm, q)[0]
    return NOT_CONVERGED


def limit_joint(status):
    """The joint name in a "limit:<name>" status, else None. limit_joint("limit:q3") -> "q3"."""
    if status.startswith(LIMIT):
        return status[len(LIMIT):]
    return None
