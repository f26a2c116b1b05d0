# test_rigm.py - iterative IGM: convergence, limits, status, under CPython and MicroPython.
from math import cos, pi, sin, sqrt

import kinematics
import reach
import rigm
import rotation
import tol
from fwtest import arm, close, random_q, report_params, rng, uniform

DEG = pi / 180.0


def wide_arm():
    # the report's free revolute joints and a longer l2 travel (+-60 mm)
    p = report_params()
    p["joints"][1]["min"] = -60.0
    p["joints"][1]["max"] = 60.0
    return kinematics.Arm(p)


def regular_q(r, a, f_min=0.1, margin=0.1):
    # a random configuration away from the limits and from the three singularities
    while True:
        q = random_q(r, a, margin)
        if rigm.nearest_singularity(a, q)[1] >= f_min:
            return q


def nearby(r, a, q, d_rad=0.1, d_mm=3.0):
    return tuple(q[i] + uniform(r, -1.0, 1.0) * (d_mm if i == 1 else d_rad) for i in range(6))


def test_docstring_example():
    a = arm()
    q = (0.3, 5.0, 0.2, 0.4, 0.5, 0.6)
    R, p = a.fk(q)
    stats = []
    qs, status = rigm.solve(a, R, p, (0.25, 3.0, 0.25, 0.3, 0.6, 0.5), stats=stats)
    assert status == rigm.CONVERGED, status
    # quadratic convergence takes 0.05 to below 1e-8 in 3 steps; the floor is the rounding
    # of the residual, which reaches q through the same conditioning as ik's
    tol.close_q(qs, q, [1e-8 + t for t in tol.ik_joints(a, q)], "q")
    assert stats[0] <= 4, stats


def test_fk_axes_matches_arm_fk_and_jacobian_axes():
    a = arm()
    r = rng(21)
    for _ in range(30):
        q = random_q(r, a)
        R, p, aux = rigm.fk_axes(a, q)
        Ra, pa = a.fk(q)
        # the same expressions in the same order: equal in any precision
        close(R, Ra, 0.0, "R")
        close(p, pa, 0.0, "p")
        J = a.jacobian(q)
        # angular rows of columns 4 and 5 are z3 and z4 (again the same expressions)
        close((aux[5], aux[6], aux[3]), (J[3][3], J[4][3], J[5][3]), 0.0, "z3")
        close((aux[7], aux[8], aux[9]), (J[3][4], J[4][4], J[5][4]), 0.0, "z4")


def test_converges_from_nearby_starts_6d():
    a = arm()
    r = rng(1)
    for _ in range(60):
        q = regular_q(r, a)
        R, p = a.fk(q)
        qs, status = rigm.solve(a, R, p, nearby(r, a, q))
        assert status == rigm.CONVERGED, (q, status)
        assert a.within_limits(qs, 0.0), qs
        ep, er = reach.pose_error(a, qs, R, p)
        assert ep <= 1e-3 and er <= 1e-5, (ep, er)


def test_converges_position_only():
    a = arm()
    r = rng(2)
    for _ in range(60):
        q = regular_q(r, a)
        R, p = a.fk(q)
        qs, status = rigm.solve(a, None, p, nearby(r, a, q, 0.2, 5.0), position_only=True)
        assert status == rigm.CONVERGED, (q, status)
        assert a.within_limits(qs, 0.0), qs
        ep, _ = reach.pose_error(a, qs, None, p)
        assert ep <= 1e-3, ep


def test_newton_step_is_quadratic_at_a_regular_pose():
    a = arm()
    q = (0.3, 5.0, 0.2, 0.4, 0.5, 0.6)
    R, p = a.fk(q)
    q0 = (0.31, 5.2, 0.19, 0.41, 0.49, 0.61)
    errs = []
    at = 0
    for _ in range(3):
        q0, at, ep, er = reach.step(a, q0, R, p, damp_scale=0.0)
        errs.append(ep + 64.0 * er)
    assert errs[1] < 0.05 * errs[0] and errs[2] < 0.05 * errs[1], errs


def test_never_leaves_the_limits_even_for_unreachable_targets():
    a = arm()
    r = rng(3)
    R = rotation.rpy_to_R(0.3, -0.2, 1.0)
    for _ in range(20):
        p = (uniform(r, -300, 300), uniform(r, -300, 300), uniform(r, -200, 300))
        q0 = random_q(r, a)
        for po in (False, True):
            qs, status = rigm.solve(a, R, p, q0, position_only=po, max_iter=20)
            assert a.within_limits(qs, 0.0), (qs, status)
    # a start outside the limits is clamped first
    qs, status = rigm.solve(a, R, (0.0, 100.0, 60.0), (3.0, 40.0, 0.0, 0.0, 0.5, 0.0), max_iter=5)
    assert a.within_limits(qs, 0.0), qs


def test_limit_status_names_the_joint():
    a = arm()
    w = wide_arm()
    # the pose of l2 = 30 mm (beyond +22): the solver pins l2 at 22 and says so
    q = (0.2, 30.0, 0.3, 0.2, 0.6, 0.1)
    R, p = w.fk(q)
    qs, status = rigm.solve(a, R, p, (0.2, 20.0, 0.3, 0.2, 0.6, 0.1))
    assert status == "limit:l2", status
    assert rigm.limit_joint(status) == "l2"
    assert abs(qs[1] - 22.0) < 1e-12, qs
    # a revolute joint: q3 = 100 deg is beyond +90
    q = (0.2, 5.0, 100 * DEG, 0.2, 0.6, 0.1)
    R, p = w.fk(q)
    qs, status = rigm.solve(a, R, p, (0.2, 5.0, 80 * DEG, 0.2, 0.6, 0.1), position_only=True)
    assert a.within_limits(qs, 0.0)
    if status != rigm.CONVERGED:      # position only: the other joints may make up for q3
        assert status.startswith(rigm.LIMIT), status


def test_stuck_on_the_wrist_singularity_without_escape():
    a = arm()
    # from home (q5 = 0) a turn about z0 needs the direction the aligned wrist has lost
    R0, p0 = a.fk((0.0,) * 6)
    R = rotation.mul(rotation.rpy_to_R(0.0, 0.0, 0.2), R0)
    qs, status = rigm.solve(a, R, p0, (0.0,) * 6, escape=0)
    assert status == "singular:wrist", status
    # allowed to nudge q5 off zero, it gets there
    qs, status = rigm.solve(a, R, p0, (0.0,) * 6)
    assert status == rigm.CONVERGED, status
    ep, er = reach.pose_error(a, qs, R, p0)
    assert ep <= 1e-3 and er <= 1e-5


def test_targets_next_to_a_singularity_still_converge():
    a = arm()
    for q in ((0.2, 5.0, 0.3, 0.4, 0.01, 0.2),          # wrist: q5 = 0.6 deg
              (0.2, 5.0, 88.5 * DEG, 0.4, 0.7, 0.2),    # elbow: q3 = 88.5 deg
              (0.2, -1.5, 89.0 * DEG, 0.4, 0.7, 0.2)):  # shoulder: rho = -0.38 mm
        R, p = a.fk(q)
        q0 = tuple(q[i] + (0.5 if i == 1 else 0.02) for i in range(6))
        qs, status = rigm.solve(a, R, p, q0)
        assert status == rigm.CONVERGED, (q, status)
        ep, er = reach.pose_error(a, qs, R, p)
        assert ep <= 1e-3 and er <= 1e-5, (ep, er)


def test_rot_error_is_the_rotation_vector():
    r = rng(4)
    for _ in range(50):
        w = (uniform(r, -1.5, 1.5), uniform(r, -1.5, 1.5), uniform(r, -1.5, 1.5))
        R0 = rotation.rpy_to_R(uniform(r, -3, 3), uniform(r, -1.5, 1.5), uniform(r, -3, 3))
        Rt = rotation.mul(rotation.exp(w), R0)
        # docs/float32.md, "Rotations": Rt's and R0's entries carry ~30 U, the axial part
        # doubles that, and the angle / (2 sin angle) scale is at most 1 + t / sin t
        t = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        close(rigm.rot_error(Rt, R0), w, tol.n_u(64, 1.0 + t / sin(t)), "w")
    close(rigm.rot_error(rotation.rpy_to_R(0, 0, 0.1), rotation.IDENTITY), (0, 0, 0.1),
          tol.n_u(8, 0.1), "z")
    e = rigm.rot_error(rotation.rpy_to_R(0, 0, pi), rotation.IDENTITY)
    # at pi the axis comes from the diagonal: sqrt of its 4 U noise, times pi
    close(sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), pi, tol.n_u(4, pi) + pi * sqrt(tol.n_u(4)), "pi")
    small = rigm.rot_error_small(rotation.rpy_to_R(0.0, 0.0, 0.01), rotation.IDENTITY)
    close(small, (0.0, 0.0, sin(0.01)), tol.n_u(8, 0.01), "small")


def test_factors_and_nearest_singularity():
    a = arm()
    f = rigm.factors(a, (0.0, 10.0, 0.0, 0.0, 0.5, 0.0))
    close(f, (1.0, sin(0.5), 74.0 / 118.0), tol.n_u(4), "factors")
    assert rigm.nearest_singularity(a, (0.0, 10.0, 0.0, 0.0, 0.5, 0.0))[0] == "wrist"
    assert rigm.nearest_singularity(a, (0.0, 10.0, 89 * DEG, 0.0, 0.5, 0.0))[0] == "elbow"
    q3 = 80 * DEG
    assert rigm.nearest_singularity(a, (0.0, -64.0 * cos(q3), q3, 0.0, 0.5, 0.0))[0] == "shoulder"


def test_apply_step_limits_and_clamps():
    a = arm()
    q, bits = rigm.apply_step(a, (0.0, 0.0, 0.0, 0.0, 0.5, 0.0), (0.5, 0.0, 0.0, 0.0, 0.0, 0.0))
    close(q[0], 0.25, 1e-12, "scaled to max_step_rad")
    assert bits == 0
    q, bits = rigm.apply_step(a, (1.5, 21.0, 0.0, 0.0, 0.5, 0.0), (0.2, 4.0, 0.0, 0.0, 0.0, 0.0))
    close(q[0], a.hi[0], 0.0, "q1 clamped")
    close(a.hi[0], pi / 2, tol.n_u(6, pi / 2), "q1's limit: 90 deg, rounded inward")
    assert a.hi[0] < pi / 2
    close(q[1], 22.0, 0.0, "l2 clamped")
    assert bits == 3, bits
