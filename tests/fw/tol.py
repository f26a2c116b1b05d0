# tol.py - the firmware tests' tolerances: this interpreter's rounding unit times the figures docs/float32.md derives.
#
# Every figure is "n roundings at a magnitude": n U mag, U the unit roundoff of the float
# the tests run on (2^-24 single, 2^-53 double), found by igm.float_eps (no sys.float_info
# or repr on MicroPython). The counts n and magnitudes come from docs/float32.md, one
# section per figure; the tests name the figure they use. Nothing here is tuned to pass:
# the measured errors (same document) are at most half of these bounds, in both precisions.
from igm import EPS, ELBOW_EPS, WRIST_EPS   # the firmware's probe of this float, its IGM bands

U = EPS / 2.0                  # unit roundoff: |fl(x op y) - x op y| <= U |x op y|
SINGLE = EPS > 1e-10           # single-precision floats (a board; the float build of the unix port)
LAMBDA = 188.0                 # mm: L1 + L3 + L4 + 22, the largest length fk's sums add up


def n_u(n, mag=1.0):
    """The first-order bound of n roundings at magnitude mag: n U mag (docs/float32.md, "Model")."""
    return n * U * mag


# fk (section "fk"): R entries 17 roundings at magnitude 1, p 16 U LAMBDA
FK_R = n_u(17)
FK_MM = n_u(16, LAMBDA)
# Arm.frames against Arm.fk: two evaluations of the same pose, each within the fk bounds
FRAMES_R = 2 * FK_R
FRAMES_MM = 2 * FK_MM
# Jacobian (section "Jacobian"): linear rows as fk's position, angular rows as R's entries
JAC_V = FK_MM
JAC_W = FK_R
# ik (section "ik"): a branch reproduces the pose it solved: the tool point within
# 24 U LAMBDA (+ fk's own error when checked by the same interpreter's fk), R within 32 U;
# in the wrist band (sin q5 < WRIST_EPS) the wrist's q4 / q6 split costs up to WRIST_EPS
# of orientation and L4 WRIST_EPS of tool point
IK_MM = n_u(24, LAMBDA) + FK_MM
IK_R = n_u(32) + FK_R
IK_BAND_R = IK_R + WRIST_EPS
IK_BAND_MM = IK_MM + 54.0 * WRIST_EPS + 64.0 * ELBOW_EPS * ELBOW_EPS / 2.0


def ik_joints(arm, q, pose_mm=FK_MM, pose_r=FK_R):
    """Per-joint bound (rad, mm for l2) on how far the ik branch nearest q lies from q when
    the pose was known to pose_mm / pose_r (default: computed by fk), section "ik joints".
    The wrist centre is known to dw = pose_mm + L4 pose_r + 4 U LAMBDA, so sin q3 to
    ds = dw / L3: q3 to ds / |cos q3|, l2 to dw + L3 times q3's error; q1 to dw / |rho|;
    W = 3R6 to dW = pose_r + 32 U + dq1 + dq3: q5 to dW, q4 and q6 to dW / |sin q5|.
    Inside an IGM band (igm.py) the joint is q_near's (q = q_near here), except that the
    elbow band clamps cos q3 into the noisy +-sqrt(1 - sin^2 q3): min(|cos q3|, 2 ds /
    |cos q3|). Within a factor 2 of a band's edge the computed value may land on either
    side, so both bounds apply."""
    from math import cos, sin
    inf = float("inf")
    c3 = abs(cos(q[2]))
    s5 = abs(sin(q[4]))
    rho = abs(q[1] + arm.d2 + arm.L3 * cos(q[2]))
    dw = pose_mm + arm.L4 * pose_r + n_u(4, LAMBDA)
    ds = dw / arm.L3
    reg = ds / c3 if c3 > 0.0 else inf            # q3 from atan2(sin q3, +-cos q3)
    band = min(c3, 2.0 * ds / c3) if c3 > 0.0 else 0.0
    e = ELBOW_EPS
    dc = band if c3 < e / 2 else (max(band, reg) if c3 < 2 * e else reg)
    d3 = dc + n_u(4, 1.0 + abs(q[2]))            # + atan2's own rounding at |q3|
    dl2 = dw + arm.L3 * dc
    r = arm._r_eps
    if rho < r / 2:                               # q1 is q_near's; l2 takes rho's rest
        d1 = n_u(4, 1.0 + abs(q[0]))
        dl2 += rho
    else:
        d1 = dw / rho if rho >= 2 * r else max(dw / r, dw / rho)
        if rho < 2 * r:
            dl2 += rho
    dW = pose_r + n_u(32) + d1 + d3
    w = WRIST_EPS
    if s5 < w / 2:                                # q4 is q_near's, q6 = sig + sgn q4
        d4 = n_u(4, 1.0 + abs(q[3]))
        d6 = 2.0 * dW
    else:
        d4 = d6 = dW / s5 if s5 >= 2 * w else dW / w
    return (d1, dl2, d3, d4, dW, d6)


def close_q(a, b, tols, what=""):
    """Assert |a_i - b_i| <= tols_i per joint (angles wrapped)."""
    from math import pi
    for i in range(6):
        d = a[i] - b[i]
        if i != 1:
            d = (d + pi) % (2.0 * pi) - pi
        assert abs(d) <= tols[i], "%s joint %d: %r != %r (tol %g)" % (what, i + 1, a[i], b[i], tols[i])


def fd(f3_mag, noise):
    """Central differences (f(x + h) - f(x - h)) / (x+ - x-) of a function whose third
    derivative is at most f3_mag and whose values carry an absolute rounding error <= noise:
    (h, bound), h minimising the truncation h^2 f3_mag / 6 plus the rounding noise / h,
    section "Finite differences". Divide by the steps' true difference (x + h) - (x - h),
    not 2 h: that difference is exact, 2 h is not what x + h and x - h hold."""
    h = (3.0 * noise / f3_mag) ** (1.0 / 3.0)
    return h, h * h * f3_mag / 6.0 + noise / h


# statics (section "Statics"): a moment is a sum of masses times horizontal levers, the
# levers fk-type positions (16 U LAMBDA) plus centre-of-mass offsets (< 40 mm) turned by
# fk-type axes (17 U per mm), crossed with a joint axis: 80 U at M LAMBDA (kg mm) per joint;
# a wrench adds its lever (twice fk's position) times the force and the axes times the moment
def statics_nm(mass_kg, force_n=0.0, moment_nm=0.0):
    """Bound (N m; N for l2) on a static torque's rounding for mass_kg hanging on the arm
    and a wrench of |F| <= force_n, |M| <= moment_nm."""
    return (n_u(80, 9.81e-3 * mass_kg * LAMBDA) + n_u(56, 1e-3 * LAMBDA * force_n)
            + n_u(20, moment_nm))


# servo mapping (section "Servo mapping"): pulse_ns = k deg + c, k and c from the two-point
# calibration in 4 roundings each, one multiply-add and a division by 1000: 8 U at the
# largest pulse; back to degrees the same again, over k (us per deg)
def servo_us(pmax_us):
    """Bound (us) on Servo.pulse_us's rounding for pulses up to pmax_us."""
    return n_u(8, pmax_us)


def servo_deg(pmax_us, k_us_per_deg):
    """Bound (deg) on an angle mapped to a pulse and back (Servo.angle_of), or read off the
    calibrated range, for pulses up to pmax_us at k_us_per_deg."""
    return n_u(16, pmax_us / k_us_per_deg)

