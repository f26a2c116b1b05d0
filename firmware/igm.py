# igm.py - the closed-form IGM's solution tree (report, "IGM") for kinematics.Arm, and why a pose has none.
#
# The report's decoupling: the wrist centre 0P4 = 0P6 - L4 a fixes q1 (2 branches), q3 (2)
# and l2 (decoupled problem 1); W = 3R6 = 0R3^T R then fixes q5 (2) with q4 and q6
# (decoupled problem 2): 8 branches. Where the pose leaves a joint undetermined (the
# report's singular cases) the tree takes it from q_near. Those bands, and the float
# resolution they come from, are derived in docs/float32.md (single and double precision).
# Arm.ik and Arm.why (kinematics.py) are the entry points; nothing here keeps state.
from math import atan2, cos, pi, sin, sqrt

import rotation
from kinematics import ELBOW_EPS, EPS, SHOULDER_REL, WRIST_EPS, float_eps, thresholds  # noqa: F401

_PI = pi
_wrap = rotation.wrap


def solve(arm, R, p, q_near=None, limits=True, tol_mm=1e-3, tol_rot=1e-3, verify=False):
    """Arm.ik: the closed-form IGM, every valid q that puts the tool at (R, p).

    R: 3 row tuples, a rotation within tol_rot (a matrix typed to 4 decimals passes);
    p: mm. Returns a list of q tuples (rad, mm; angles in (-pi, pi]), no duplicates (1e-6),
    with limits=True only those inside the joint limits, sorted by Arm.distance() to q_near
    when given. Unreachable -> []; Arm.why() says why. Each branch is built to reproduce
    (R, p) (report's verifyIGM); verify=True also checks each one by fk within tol_mm /
    tol_rot. Example: q = (0.3, 5, 0.2, 0.4, 0.5, 0.6) -> arm.ik(*arm.fk(q)) == [q] with the
    default limits (the other 7 branches break a limit).
    """
    out = branches(arm, R, p, q_near, limits, tol_mm, tol_rot)
    if not out:
        return []
    if len(out) > 1:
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
            Rq, pq = arm.fk(q)
            if _pose_close(Rq, pq, R, p, tol_mm, tol_rot):
                keep.append(q)
        out = keep
    if q_near is not None and len(out) > 1:
        out.sort(key=lambda s: arm.distance(s, q_near))
    return out


def branches(arm, R, p, q_near, limits, tol_mm, tol_rot):
    """The solution tree: a list of q (rad, mm), None if R is not a rotation within tol_rot,
    [] when no branch exists (out of reach, or every branch outside the limits)."""
    # Unrolled on purpose: ik runs inside G-code and MOVEL planning, and every tuple,
    # list or generator allocates on a board. In the report's notation, with R = [s n a]
    # and 0P6 = p: the wrist centre 0P4 = p - L4 a gives
    #   q1 = atan2(-Y, X) from row 1 of 1T0 0P4 = (0, ., l2 + L3 C3), and q1' = q1 + pi
    #        (X = b06 - ay L4, Y = a06 - ax L4; the primed branch has a negative rho);
    #   S3 = (c06 - az L4 - L1) / L3 (row 2), q3 = atan2(S3, +-sqrt(1 - S3^2));
    #   l2 = rho - L3 C3 (row 3), rho = +-sqrt(X^2 + Y^2);
    # then W = 3R6 = 0R3^T R: q5 = +-atan2(sqrt(W13^2 + W23^2), W33), q4 from W's third
    # column (the report's a36, b36), q6 from row 3 of 4R6 = 3R4^T W = (S6, C6, 0).
    # A branch outside the joint limits is cut as soon as its first joint is known.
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
    L3 = arm.L3
    L4 = arm.L4
    # decoupled problem 1: the wrist centre 0P4 = 0P6 - L4 a
    wx = p[0] - L4 * ax
    wy = p[1] - L4 * ay
    h = p[2] - L4 * az - arm.L1          # L3 S3
    s3 = h / L3
    if s3 > 1.0 or s3 < -1.0:
        if s3 > 1.0 + tol_mm / L3 or s3 < -1.0 - tol_mm / L3:
            return None
        s3 = 1.0 if s3 > 0 else -1.0
        h = L3 * s3
    # C3 = sqrt((L3 - h)(L3 + h)) / L3: the differences before the product, so no rounding
    # of S3 is squared away near the elbow (|S3| ~ 1)
    c3a = sqrt((L3 - h) * (L3 + h)) / L3
    r = sqrt(wx * wx + wy * wy)
    lo = arm._lo
    hi = arm._hi
    elo = arm.lo
    ehi = arm.hi
    if r <= arm._r_eps:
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
    if c3a < ELBOW_EPS:
        # case 1: the height leaves C3 inside +-c3a, below the float resolution: every q3
        # of the band reproduces the pose (the wrist centre moves <= L3 c3a^2 / 2), so the
        # two q3 branches merge into q_near's (0 without one: q3 = +-90 deg, l2 = rho)
        c = cos(q_near[2]) if q_near is not None else 0.0
        c = c3a if c > c3a else (-c3a if c < -c3a else c)
        n = sqrt(s3 * s3 + c * c)
        c3s = (c / n,)
        s3 = s3 / n
    else:
        c3s = (c3a, -c3a)
    d2 = arm.d2
    qn4 = _wrap(q_near[3]) if q_near is not None else 0.0
    # the wrist band widens by the rounding of the q1 and q3 this branch computed: W, and
    # so sin q5, turns with their errors. dq3 = dh / (L3 c3) near the elbow (h rounded to
    # 3 eps of its terms), dq1 = 4 eps of the wrist centre's terms / r near the shoulder
    c3b = c3a if c3a > ELBOW_EPS else ELBOW_EPS
    weps = WRIST_EPS + 3.0 * EPS * (abs(p[2]) + L4 + arm.L1) / (L3 * c3b)
    if not first_only:
        weps += 4.0 * EPS * (abs(p[0]) + abs(p[1]) + 2.0 * L4) / r
    # a wrist re-split (below) may turn the tool by this much, rad: 1e-3 of the
    # tolerances (the tool point moves L4 times as far)
    split_tol = 1e-3 * (tol_rot if tol_rot < tol_mm / L4 else tol_mm / L4)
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
            if s5 < weps:
                # case 2: q5 = 0 or 180 deg, only q4 + q6 (q4 - q6 at 180 deg) matters: W's
                # second row is (sin sig, cos sig, 0) with sig = q6 - sgn q4 (sgn = -1 at
                # q5 = 0), so q6 = sig + sgn q4 for the q4 nearest q_near's q4 that keeps
                # both inside their limits
                sig = atan2(w21, w22)
                sgn = -1.0 if w33 > 0 else 1.0
                t4 = _split(arm, sig, sgn, qn4) if limits else qn4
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
                    if not lo[4] <= t5 <= hi[4]:
                        continue
                    if not (lo[3] <= t4 <= hi[3] and lo[5] <= t6 <= hi[5]):
                        # near the wrist singularity (sin q5 small but above the band) q4
                        # and q6 each carry the input's rounding / sin q5; only q4 + q6
                        # (q6 - q4 at 180 deg) is well determined. Re-split it inside the
                        # limits when that turns the tool by <= split_tol (2 sin q5 dq4);
                        # q4 moves at least as far as the joint furthest outside (x)
                        x = elo[3] - t4 if t4 < elo[3] else t4 - ehi[3]
                        y = elo[5] - t6 if t6 < elo[5] else t6 - ehi[5]
                        if 2.0 * s5 * (x if x > y else y) > split_tol:
                            continue
                        sgn = -1.0 if w33 > 0 else 1.0
                        n4 = _split(arm, _wrap(t6 - sgn * t4), sgn, t4)
                        if 2.0 * s5 * abs(n4 - t4) > split_tol:
                            continue
                        t6 = _wrap(t6 + sgn * (n4 - t4))
                        t4 = n4
                        if not (lo[3] <= t4 <= hi[3] and lo[5] <= t6 <= hi[5]):
                            continue
                    t4 = elo[3] if t4 < elo[3] else (ehi[3] if t4 > ehi[3] else t4)
                    t5 = elo[4] if t5 < elo[4] else (ehi[4] if t5 > ehi[4] else t5)
                    t6 = elo[5] if t6 < elo[5] else (ehi[5] if t6 > ehi[5] else t6)
                out.append((t1, l2, t3, t4, t5, t6))
    return out


def _split(arm, sig, sgn, pref):
    """At q5 = 0 / 180 deg: the q4 nearest pref with q4 and q6 = wrap(sig + sgn q4) both
    inside their limits (pref itself when no such q4 exists)."""
    lo4 = arm.lo[3]
    hi4 = arm.hi[3]
    lo6 = arm.lo[5]
    hi6 = arm.hi[5]
    best = pref
    bd = -1.0
    for k in (-1, 0, 1):
        off = sig + k * 2.0 * _PI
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


# ------------------------------------------------------------------------------ why not
def why(arm, R, p, tol_mm=1e-3, tol_rot=1e-3):
    """Arm.why: why the pose has no valid solution: '' if it has one, else a one-line
    reason: 'not a rotation matrix ...', 'out of reach: ...' (the wrist centre's height, or
    no branch with l2 inside its travel) or 'in reach but outside the joint limits: ...'
    naming for each arm configuration (q1, l2, q3) the joints outside their limits and by
    how much (limit_reason)."""
    if branches(arm, R, p, None, True, tol_mm, tol_rot):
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
    wz = p[2] - arm.L4 * R[2][2] / na
    if abs(wz - arm.L1) > arm.L3 + tol_mm:
        return ("out of reach: wrist centre height %.3f mm is outside L1 +- L3 = [%g, %g] mm"
                % (wz, arm.L1 - arm.L3, arm.L1 + arm.L3))
    every = branches(arm, R, p, None, False, tol_mm, tol_rot)
    if not every:
        return "no branch reproduces the pose within %g mm / %g" % (tol_mm, tol_rot)
    if not any(arm._lo[1] <= q[1] <= arm._hi[1] for q in every):
        # l2's travel is what sets the reach along the arm: no branch fits in it
        return ("out of reach: l2 would have to be %s mm, its travel is [%g, %g] mm"
                % (" or ".join("%.1f" % b[1][1] for b in _nearest_misses(arm, every)),
                   arm.lo[1], arm.hi[1]))
    return limit_reason(arm, every)


def _excess(arm, q):
    # [(joint, how far past its limit in user units)] and their sum (rad, l2 mm / L3); a
    # joint within ik's limit tolerance (Arm._lo, _hi) counts as inside
    out = []
    total = 0.0
    for i in range(6):
        v = q[i]
        if v < arm._lo[i]:
            d = arm.lo[i] - v
        elif v > arm._hi[i]:
            d = v - arm.hi[i]
        else:
            continue
        out.append((i, d if arm.sigma[i] else d * 180.0 / _PI))
        total += d / arm.L3 if arm.sigma[i] else d
    return out, total


def _nearest_misses(arm, cands):
    # per arm configuration (q1, l2, q3) its branch nearest to the limits: [total, q, excess],
    # the nearest miss first
    best = []
    for q in cands:
        ex, total = _excess(arm, q)
        for b in best:
            if _close(b[1], q, n=3):
                if total < b[0]:
                    b[0] = total
                    b[1] = q
                    b[2] = ex
                break
        else:
            best.append([total, q, ex])
    best.sort(key=lambda b: b[0])
    return best


def limit_reason(arm, cands):
    """'in reach but outside the joint limits: ...': per arm configuration (the q1, l2, q3
    of the branches; the wrist branch nearest to fitting), which joints are outside which
    limits and by how much, nearest miss first. The report's GUI matrix with the servo
    limits (+-90 deg) gives 'in reach but outside the joint limits: (q1 -120.0deg, l2 15.0mm,
    q3 30.0deg): q1 is 30.0deg outside [-90, 90]; (q1 60.0deg, l2 -15.0mm, q3 150.0deg): q3
    is 60.0deg outside [-90, 90], q6 is 90.0deg outside [-90, 90]; the other 2 need l2 =
    -125.8 or 125.8 mm, outside its travel [-22, 22]'. The l2 clause is left out when every
    configuration fits l2's travel."""
    u = arm.to_user
    parts = []
    far = []                       # l2 beyond its travel: said in one clause at the end
    for total, q, ex in _nearest_misses(arm, cands):
        if not ex:
            continue
        if not arm._lo[1] <= q[1] <= arm._hi[1]:
            far.append("%.1f" % q[1])
            continue
        qu = u(q)
        what = ", ".join("%s is %.1f%s outside [%g, %g]"
                         % (arm.names[i], d, _unit(arm, i), _user(arm, arm.lo[i], i),
                            _user(arm, arm.hi[i], i)) for i, d in ex)
        parts.append("(%s %.1fdeg, %s %.1fmm, %s %.1fdeg): %s"
                     % (arm.names[0], qu[0], arm.names[1], qu[1], arm.names[2], qu[2], what))
    if far:
        parts.append("the other %s need %s = %s mm, outside its travel [%g, %g]"
                     % (len(far), arm.names[1], " or ".join(far), arm.lo[1], arm.hi[1]))
    return "in reach but outside the joint limits: " + "; ".join(parts)


def _unit(arm, i):
    return "mm" if arm.sigma[i] else "deg"


def _user(arm, v, i):
    return v if arm.sigma[i] else v * 180.0 / _PI


def _close(a, b, eps=1e-6, n=6):
    # the first n joints within eps (angles wrapped); n = 3: the same arm configuration
    for i in range(n):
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
