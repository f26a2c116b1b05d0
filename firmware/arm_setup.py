# arm_setup.py - an Arm's numbers from the parameter file: DH lengths, joint limits in rad and mm, their tolerances.
#
# kinematics.Arm() calls setup() once (at boot on a board); main.boot forgets this module
# afterwards (a board's heap does not hold code that runs once).


def setup(arm, params, limit_tol_rad, limit_tol_mm, eps, deg, shoulder_rel):
    """Set the Arm arm's lengths (L1, L3, L4, d2; mm), joint names and limits (lo, hi: rad,
    and mm for l2) from validated params, and the tolerances ik and inside() allow. eps,
    deg, shoulder_rel: the float resolution, degree and shoulder band of the Arm's own module
    (kinematics.EPS, DEG, SHOULDER_REL: the tests' single-precision copies have their own)."""
    dh = params["dh"]
    arm.L1 = float(dh[0]["d_mm"])
    arm.L3 = float(dh[3]["d_mm"])
    arm.L4 = float(dh[5]["d_mm"])
    arm.d2 = float(dh[1]["d_mm"])     # 0 in the report: l2 is measured from frame 1
    arm.sigma = (0, 1, 0, 0, 0, 0)
    joints = params["joints"]
    arm.names = tuple(j["name"] for j in joints)
    lo = []
    hi = []
    for i in range(6):
        if arm.sigma[i]:                 # l2: mm as given
            lo.append(float(joints[i]["min"]))
            hi.append(float(joints[i]["max"]))
            continue
        # degrees to rad, rounded inward by an ulp or two: in single precision the
        # float nearest 90 deg lies past it, on the far side of the elbow singularity
        # (cos q3 = -4.4e-8), where the linearised motion of the wrist centre reverses
        e = eps
        v = joints[i]["min"] * deg
        lo.append(v + (v if v > 0 else -v) * e)
        v = joints[i]["max"] * deg
        hi.append(v - (v if v > 0 else -v) * e)
    arm.lo = tuple(lo)
    arm.hi = tuple(hi)
    # ik accepts a branch up to this far past a limit (a solution computed exactly at a
    # limit, or a float32 board's rounding) and returns it snapped onto the limit
    tol = tuple(limit_tol_mm if arm.sigma[i] else limit_tol_rad for i in range(6))
    arm._lo = tuple(lo[i] - tol[i] for i in range(6))
    arm._hi = tuple(hi[i] + tol[i] for i in range(6))
    # the wrist centre is on z0 (IGM case 3) below this distance, mm: the float's
    # resolution of it (thresholds), from the lengths summed into it
    arm._r_eps = shoulder_rel * (arm.L3 + 2.0 * arm.L4 + max(-lo[1], hi[1]))
