# test_kinematics.py - DGM, IGM, Jacobian checks that run under CPython and MicroPython.
# Tolerances come from tol.py (this interpreter's float, the figures of docs/float32.md).
from math import cos, pi, sin, sqrt

import igm
import kinematics
import rotation
import tol
from fwtest import arm, close, params, random_q, report_params, rng
from ref_poses import POSES

DEG = pi / 180.0
GUI_R = ((0.2960, -0.5000, 0.8140), (-0.1710, -0.8660, -0.4700), (0.9400, 0.0, -0.3420))
GUI_P = (104.939, -60.587, 61.544)


def report_arm():
    return kinematics.Arm(report_params())


def test_home_pose_is_0_118_48():
    # exact in any precision: every sine is 0 and every cosine 1
    R, p = arm().fk((0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    close(p, (0.0, 118.0, 48.0), 0.0, "p")
    close(R, ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)), 0.0, "R")


def test_l2_moves_along_y_at_home():
    R, p = arm().fk((0.0, 15.0, 0.0, 0.0, 0.0, 0.0))
    close(p, (0.0, 133.0, 48.0), 0.0, "p")


def test_float_probe_is_this_interpreters_epsilon():
    e = igm.EPS
    assert 1.0 + e > 1.0 and 1.0 + e / 2 == 1.0, e
    assert e in (2.0 ** -23, 2.0 ** -52), e          # single or double precision
    assert kinematics.WRIST_EPS == igm.WRIST_EPS == 128 * e


def test_frames_match_fk_and_report_orientations():
    a = arm()
    r = rng(1)
    for _ in range(50):
        q = random_q(r, a)
        fr = a.frames(q)
        R, p = a.fk(q)
        close(fr[6][0], R, tol.FRAMES_R, "R")
        close(fr[6][1], p, tol.FRAMES_MM, "p")
    fr = a.frames((0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    # report, Measurements Adaptation: x4 = z0, y4 = -y0, z4 = x0; x5 = z0, y5 = x0, z5 = y0
    # (exact at q = 0)
    close(rotation.transpose(fr[4][0]), ((0, 0, 1), (0, -1, 0), (1, 0, 0)), 0.0, "R4 columns")
    close(rotation.transpose(fr[5][0]), ((0, 0, 1), (1, 0, 0), (0, 1, 0)), 0.0, "R5 columns")
    close(fr[4][1], (0.0, 64.0, 48.0), 0.0, "p4")


def test_tool_point_matches_the_double_precision_reference():
    """fk and ik against tool poses the NumPy reference computed in double (ref_poses.py,
    q exact in any float): within the derived figures, far inside the 0.01 mm budget."""
    a = arm()
    for q, p_ref, r in POSES:
        R_ref = (tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9]))
        read = tol.n_u(1, tol.LAMBDA)             # reading p_ref's decimals into this float
        R, p = a.fk(q)
        close(p, p_ref, tol.FK_MM + read, "fk tool point")
        close(R, R_ref, tol.FK_R + tol.n_u(1), "fk R")
        sols = a.ik(R_ref, p_ref, q_near=q)
        assert sols, a.why(R_ref, p_ref)
        tol.close_q(sols[0], q, tol.ik_joints(a, q, read, tol.n_u(1)), "ik")
        for s in sols:
            Rs, ps = a.fk(s)
            close(ps, p_ref, tol.IK_MM + read, "tool point of an ik solution")
            close(Rs, R_ref, tol.IK_R + tol.n_u(1), "R of an ik solution")
    assert tol.IK_MM + tol.n_u(1, tol.LAMBDA) < 0.01      # the budget, in single precision too


def test_gui_matrix_has_four_solutions_with_report_limits():
    a = report_arm()
    sols = a.ik(GUI_R, GUI_P)
    assert len(sols) == 4, sols
    for q in sols:
        assert abs(abs(q[1]) - 15.0) < 0.05, q
        R, p = a.fk(q)
        close(p, GUI_P, 1e-3, "p")
        close(R, GUI_R, 1e-3, "R")
    # the report's first solution: q1 = -120, l2 = 15, q3 = 30, q5 = +-50 deg
    assert any(abs(q[0] / DEG + 120) < 0.05 and abs(q[2] / DEG - 30) < 0.05 for q in sols)


def test_gui_matrix_has_no_solution_with_servo_limits_and_says_why():
    a = arm()
    assert a.ik(GUI_R, GUI_P) == []
    why = a.why(GUI_R, GUI_P)
    assert why.startswith("in reach but outside the joint limits"), why
    # per arm configuration, the user's terms: the report's l2 = +-15 mm candidates and how
    # far each joint is outside its limits; the l2 = +-125.8 mm branches in one clause
    assert "(q1 -120.0deg, l2 15.0mm, q3 30.0deg): q1 is 30.0deg outside [-90, 90]" in why, why
    assert ("(q1 60.0deg, l2 -15.0mm, q3 150.0deg): q3 is 60.0deg outside [-90, 90], "
            "q6 is 90.0deg outside [-90, 90]") in why, why
    assert why.endswith("the other 2 need l2 = -125.8 or 125.8 mm, outside its travel [-22, 22]"), why
    assert why.index("l2 15.0mm") < why.index("l2 -15.0mm") < why.index("125.8")   # nearest first


def test_out_of_reach_is_empty_with_reason():
    a = arm()
    R = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0))
    assert a.ik(R, (0.0, 118.0, 200.0)) == []
    assert a.why(R, (0.0, 118.0, 200.0)).startswith("out of reach")
    assert a.why(R, (0.0, 118.0, 48.0)) == ""


def test_not_a_rotation_is_refused():
    a = arm()
    bad = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))   # det = -1
    assert a.ik(bad, (0.0, 100.0, 48.0)) == []
    assert "rotation" in a.why(bad, (0.0, 100.0, 48.0))
    zero = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert a.ik(zero, (0.0, 100.0, 48.0)) == []


def test_fk_ik_round_trip_random():
    a = arm()
    r = rng(7)
    for _ in range(200):
        q = random_q(r, a, margin=0.01)
        R, p = a.fk(q)
        sols = a.ik(R, p, q_near=q)
        assert sols, q
        tol.close_q(sols[0], q, tol.ik_joints(a, q), "nearest solution")
        for s in sols:
            assert a.within_limits(s)
            Rs, ps = a.fk(s)
            close(ps, p, tol.IK_MM, "p")
            close(Rs, R, tol.IK_R, "R")
        for i in range(len(sols)):
            for j in range(i + 1, len(sols)):
                assert kinematics.Arm.distance(a, sols[i], sols[j]) > 1e-10


def test_without_limits_there_are_eight_branches():
    a = arm()
    q = (0.3, 5.0, 0.2, 0.4, 0.5, 0.6)
    R, p = a.fk(q)
    assert len(a.ik(R, p, limits=False)) == 8


def test_degenerate_wrist_q5_zero_keeps_q4_near():
    a = arm()
    q = (0.2, 4.0, 0.3, 0.5, 0.0, -0.4)
    R, p = a.fk(q)
    sols = a.ik(R, p, q_near=q)
    assert sols
    tol.close_q(sols[0], q, tol.ik_joints(a, q), "q5 = 0 solution keeps q4")
    for s in sols:
        Rs, ps = a.fk(s)
        close(ps, p, tol.IK_MM, "p")
        close(Rs, R, tol.IK_R, "R")


def test_wrist_case_takes_q4_from_q_near_and_q6_from_q4():
    """docs/kinematics.md, "Degenerate cases": below WRIST_EPS only q4 + q6 (q5 = 0) is
    fixed, so q4 is q_near's and q6 = sig - q4 with sig from W's second row."""
    a = arm()
    q = (0.2, 4.0, 0.3, 0.5, 0.0, -0.4)
    R, p = a.fk(q)
    for q4 in (-0.6, 0.0, 0.3, 0.9):
        near = (q[0], q[1], q[2], q4, 0.0, q[5])
        s = a.ik(R, p, q_near=near)[0]
        close(s[3], q4, 0.0, "q4 is q_near's")
        close(s[5] + s[3], q[5] + q[3], tol.ik_joints(a, q)[5], "q4 + q6 fixed by the pose")
        Rs, ps = a.fk(s)
        close(Rs, R, tol.IK_R, "R")
        close(ps, p, tol.IK_MM, "p")
    # just above the band the wrist is solved from W's third column: q4 is the pose's
    q = (0.2, 4.0, 0.3, 0.5, 4 * kinematics.WRIST_EPS, -0.4)
    R, p = a.fk(q)
    s = a.ik(R, p, q_near=(0.2, 4.0, 0.3, -0.6, 0.0, -0.4))[0]
    Rs, ps = a.fk(s)
    close(Rs, R, tol.IK_R, "R above the band")


def test_degenerate_wrist_centre_on_z0_keeps_q1_near():
    a = arm()
    # rho = l2 + L3 cos q3 = 0 with q3 = 60 deg: l2 = -32 is outside +-22, so q3 = 80 deg
    q3 = 80 * DEG
    l2 = -64.0 * cos(q3)
    q = (0.7, l2, q3, 0.3, 0.9, 0.2)
    R, p = a.fk(q)
    assert kinematics.SHOULDER in a.singularities(q)
    sols = a.ik(R, p, q_near=q)
    assert sols
    tol.close_q(sols[0], q, tol.ik_joints(a, q), "wrist centre on z0 keeps q1")


def test_degenerate_elbow_q3_90():
    a = report_arm()
    q = (0.1, 10.0, pi / 2, 0.4, 0.6, 0.7)
    R, p = a.fk(q)
    sols = a.ik(R, p, q_near=q)
    assert sols
    # the height fixes cos q3 only to the float's resolution there: the IGM takes q_near's
    # q3 (and l2 with it) inside that band, so q comes back as it went in
    tol.close_q(sols[0], q, tol.ik_joints(a, q), "q3 = 90 deg")
    Rs, ps = a.fk(sols[0])
    close(ps, p, tol.IK_BAND_MM, "p")
    assert kinematics.ELBOW in a.singularities(q)
    # the two q3 branches merged into one, q_near's; without q_near q3 is 90 deg, l2 = rho
    assert len(a.ik(R, p, limits=False)) == 4
    s = a.ik(R, p)[0]
    close(s[2], pi / 2, tol.n_u(4), "q3")
    Rs, ps = a.fk(s)
    close(ps, p, tol.IK_BAND_MM, "p without q_near")


def test_matrix_rounded_to_4_decimals_still_solves():
    a = arm()
    r = rng(11)
    for _ in range(50):
        q = random_q(r, a, margin=0.05)
        R, p = a.fk(q)
        Rr = tuple(tuple(round(v, 4) for v in row) for row in R)
        pr = tuple(round(v, 3) for v in p)
        assert a.ik(Rr, pr, q_near=q), q


def test_jacobian_matches_finite_differences():
    a = arm()
    r = rng(3)
    # central differences of fk (docs/float32.md, "Finite differences"): fk's position has
    # |d3p/dq3| <= LAMBDA and carries FK_MM of rounding, R's entries 1 and FK_R
    hv, ev = tol.fd(tol.LAMBDA, tol.FK_MM)
    hw, ew = tol.fd(1.0, tol.FK_R)
    for _ in range(30):
        q = random_q(r, a)
        J = a.jacobian(q)
        R0, p0 = a.fk(q)
        for k in range(6):
            for h, check in ((hv, "v"), (hw, "w")):
                qp = list(q)
                qm = list(q)
                qp[k] += h
                qm[k] -= h
                d = qp[k] - qm[k]                   # exact, unlike 2 h
                Rp, pp = a.fk(qp)
                Rm, pm = a.fk(qm)
                if check == "v":
                    for i in range(3):
                        close(J[i][k], (pp[i] - pm[i]) / d, ev + tol.JAC_V, "v[%d][%d]" % (i, k))
                    continue
                # angular velocity: skew(w) = dR/dq R^T (|dR/dq| <= 1 per entry: R0's error adds)
                dR = [[(Rp[i][j] - Rm[i][j]) / d for j in range(3)] for i in range(3)]
                W = [[sum(dR[i][m] * R0[j][m] for m in range(3)) for j in range(3)] for i in range(3)]
                close((W[2][1], W[0][2], W[1][0]), (J[3][k], J[4][k], J[5][k]),
                      3 * (ew + tol.FK_R) + tol.JAC_W, "w col %d" % k)


def _cofactor_bound(J, e_rows):
    # first order, det is linear in each entry: |d det| <= sum_ij |C_ij| e_i with C the
    # cofactors (det6 of the minors) and e_i the error bound of row i's entries
    n = len(J)
    s = 0.0
    for i in range(n):
        for j in range(n):
            m = [[J[r][c] for c in range(n) if c != j] for r in range(n) if r != i]
            s += abs(kinematics.det6(m)) * e_rows[i]
    return s


def test_det_closed_form_matches_numeric():
    """det6 by elimination against the report's closed form, within the determinant's
    sensitivity to the Jacobian's rounding (docs/float32.md, "Determinant"): entries of the
    linear rows JAC_V + 12 U |J|max of elimination, angular rows JAC_W + 12 U, and the
    closed form's own 8 roundings."""
    a = arm()
    r = rng(5)
    for _ in range(100):
        q = random_q(r, a)
        J = a.jacobian(q)
        d = kinematics.det6(J)
        dc = a.det_closed(q)
        big = max(abs(v) for row in J[:3] for v in row)
        e = [tol.JAC_V + tol.n_u(12, big)] * 3 + [tol.JAC_W + tol.n_u(12)] * 3
        assert abs(d - dc) <= _cofactor_bound(J, e) + tol.n_u(8, abs(dc)), (q, d, dc)
    close(a.det_closed((0.0, 10.0, 0.0, 0.0, pi / 2, 0.0)), 4736.0, 0.0, "det")   # exact


def test_singularity_cases_named():
    a = arm()
    assert a.singularities((0.0, 10.0, 0.3, 0.0, 0.0, 0.0)) == (kinematics.WRIST,)
    assert a.singularities((0.0, 10.0, pi / 2, 0.0, 0.5, 0.0)) == (kinematics.ELBOW,)
    assert a.singularities((0.0, 10.0, 0.3, 0.0, 0.5, 0.0)) == ()
    # cos of the float nearest pi/2 is the rounding of pi/2 (< U pi/2) plus cos's own 2 U
    c3 = tol.n_u(4)
    assert abs(a.det_closed((0.0, 10.0, pi / 2, 0.0, 0.5, 0.0))) <= 64.0 * c3 * (10.0 + 64.0)


def test_rpy_round_trip_and_convention():
    # pi/2 in a float is off by < U pi/2: its cosine is that, plus cos's own 2 U
    c = tol.n_u(4)
    close(rotation.rpy_to_R(0.0, 0.0, pi / 2), ((0, -1, 0), (1, 0, 0), (0, 0, 1)), c, "yaw")
    close(rotation.rpy_to_R(pi / 2, 0.0, 0.0), ((1, 0, 0), (0, 0, -1), (0, 1, 0)), c, "roll")
    r = rng(9)
    for _ in range(100):
        rpy = (r.random() * 6 - 3, r.random() * 3 - 1.5, r.random() * 6 - 3)
        # entries of R: 3 trig factors and 3 roundings (9 U); each angle is atan2 of two
        # of them over a denominator >= cos pitch, plus its own rounding
        e = tol.n_u(9) / cos(rpy[1]) + tol.n_u(4, 3.0)
        close(rotation.R_to_rpy(rotation.rpy_to_R(*rpy)), rpy, e, "rpy")
    R = rotation.rpy_to_R(0.3, pi / 2, 0.0)
    back = rotation.rpy_to_R(*rotation.R_to_rpy(R))
    close(back, R, tol.n_u(32), "gimbal lock")


def test_wrap():
    # one subtraction of 2 pi (2 pi itself rounded): 3 roundings at 2 pi
    close(rotation.wrap(3 * pi / 2), -pi / 2, tol.n_u(3, 2 * pi), "wrap")
    assert rotation.wrap(-pi) == pi
    assert rotation.wrap(pi) == pi
    # 7 pi lands on the (-pi, pi] boundary: compare on the circle (-pi + tiny is pi - tiny)
    close(rotation.wrap(rotation.wrap(7 * pi) - pi), 0.0, tol.n_u(3, 8 * pi), "7 pi")


def test_log_exp_round_trip():
    r = rng(13)
    for _ in range(100):
        w = (r.random() * 2 - 1, r.random() * 2 - 1, r.random() * 2 - 1)
        # exp's entries: 12 roundings at 1; log: the axial part and atan2 (docs/float32.md,
        # "Rotations"): angle * 24 U over sin(angle) >= sin(|w|) for |w| <= sqrt(3)
        t = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        close(rotation.log(rotation.exp(w)), w, tol.n_u(24, 1.0 + t / sin(t)), "log exp")
    # at pi the axis comes from the diagonal, sqrt((R_ii + 1) / 2): the square root of its
    # 4 U of noise, times pi (docs/float32.md, "Rotations")
    close(rotation.log(rotation.rpy_to_R(0, 0, pi)), (0, 0, pi),
          tol.n_u(4, pi) + pi * sqrt(tol.n_u(4)), "pi")


def test_ik_output_angles_wrapped():
    a = report_arm()
    sols = a.ik(GUI_R, GUI_P)
    for q in sols:
        for i in (0, 2, 3, 4, 5):
            assert -pi < q[i] <= pi


def test_wrist_singular_without_q_near_finds_a_split_inside_the_limits():
    a = arm()
    q = (0.2, 4.0, 0.3, 1.2, 0.0, 1.0)     # q4 + q6 = 2.2 rad: q4 = 0 would put q6 past 90 deg
    R, p = a.fk(q)
    sols = a.ik(R, p)
    assert sols, a.why(R, p)
    for s in sols:
        assert a.within_limits(s, tol=0.0)
        Rs, ps = a.fk(s)
        close(ps, p, tol.IK_MM, "p")
        close(Rs, R, tol.IK_R, "R")
        close(s[3] + s[5], 2.2, tol.ik_joints(a, q)[5], "q4 + q6")


def test_shoulder_singular_without_q_near_searches_q1():
    a = arm()
    q3 = 80 * DEG
    q = (1.2, -64.0 * cos(q3), q3, 1.4, 0.9, 1.3)    # wrist centre on z0, q1 = 1.2 rad
    R, p = a.fk(q)
    sols = a.ik(R, p)
    assert sols, a.why(R, p)
    Rs, ps = a.fk(sols[0])
    close(ps, p, tol.IK_MM, "p")
    close(Rs, R, tol.IK_R, "R")


def test_pose_exactly_at_the_limits_is_solved_and_snapped_inside():
    a = arm()
    q = (a.hi[0], a.lo[1], a.hi[2] - 1e-12, 0.3, a.lo[4], a.hi[5])
    R, p = a.fk(q)
    sols = a.ik(R, p, q_near=q)
    assert sols, a.why(R, p)
    assert a.within_limits(sols[0], tol=0.0)
    close(sols[0], q, 1e-4, "at the limits")


def test_wrist_near_singular_orientation_is_well_conditioned():
    a = arm()
    for q5 in (1e-3, 1e-4, 1e-6):
        q = (0.2, 4.0, 0.3, 0.5, q5, -0.4)
        R, p = a.fk(q)
        Rr = tuple(tuple(round(v, 4) for v in row) for row in R)
        sols = a.ik(Rr, p, q_near=q)
        assert sols
        Rs, ps = a.fk(sols[0])
        close(Rs, Rr, 5e-4, "typed R near q5 = 0")
