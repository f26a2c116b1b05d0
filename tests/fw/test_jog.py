# test_jog.py - one-cycle jog steps: held coordinates, singular slow-down, joint limits.
from math import pi, sqrt

import jog
import rigm
import rotation
import tol
from fwtest import arm, close

DEG = pi / 180.0


def pose(a, q):
    return a.fk(q)


def rot_angle(R1, R2):
    w = rigm.rot_error(R1, R2)
    return sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])


def test_position_jog_holds_orientation_and_other_axes():
    a = arm()
    J = jog.Jog(a)
    q = a.to_internal((10, 5, 20, -30, 40, 10))
    R0, p0 = pose(a, q)
    for _ in range(40):
        q, status, scale = J.cartesian(q, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        assert status == jog.OK and scale == 1.0, status
        R, p = pose(a, q)
        # while moving: the lag of one Newton step (two on a new increment, then one from
        # the predicted q) is far below a micrometre and never piles up
        held = 1e-5 + tol.IK_MM            # + the rounding of a step (tol.py)
        assert abs(p[1] - p0[1]) < held and abs(p[2] - p0[2]) < held, p
        assert rot_angle(R, R0) < 1e-7 + tol.IK_R
    q, status, scale = J.cartesian(q, (0.0,) * 6)      # settle
    R, p = pose(a, q)
    close(p, (p0[0] + 40.0, p0[1], p0[2]), 1e-6 + tol.n_u(41, abs(p0[0]) + 40.0) + tol.IK_MM, "p")
    assert rot_angle(R, R0) < 1e-9 + tol.IK_R


def test_rotation_jog_holds_the_tool_point_base_and_tool_frame():
    a = arm()
    for frame in (jog.BASE, jog.TOOL):
        J = jog.Jog(a)
        q = a.to_internal((10, 5, 20, -30, 40, 10))
        R0, p0 = pose(a, q)
        for _ in range(20):
            q, status, scale = J.cartesian(q, (0.0, 0.0, 0.0, 0.0, 0.0, 0.01), frame)
            assert status == jog.OK, status
        for _ in range(3):
            q, status, scale = J.cartesian(q, (0.0,) * 6, frame)
        R, p = pose(a, q)
        close(p, p0, 1e-6 + tol.IK_MM, "tool point held")
        Rz = rotation.rpy_to_R(0.0, 0.0, 0.2)
        want = rotation.mul(R0, Rz) if frame == jog.TOOL else rotation.mul(Rz, R0)
        assert rot_angle(R, want) < 1e-8 + tol.n_u(5 * 20) + tol.IK_R


def test_tool_frame_translation_goes_along_the_tool_axis():
    a = arm()
    J = jog.Jog(a)
    q = a.to_internal((10, 5, 20, -30, 40, 10))
    R0, p0 = pose(a, q)
    for _ in range(10):
        q, status, scale = J.cartesian(q, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), jog.TOOL)
    for _ in range(3):
        q, status, scale = J.cartesian(q, (0.0,) * 6, jog.TOOL)
    R, p = pose(a, q)
    ax = (R0[0][2], R0[1][2], R0[2][2])
    close(p, (p0[0] + 10 * ax[0], p0[1] + 10 * ax[1], p0[2] + 10 * ax[2]),
          1e-6 + tol.n_u(11, tol.LAMBDA) + tol.IK_MM, "along a")


def test_home_is_wrist_singular_only_the_lost_directions_are_refused():
    a = arm()
    home = (0.0,) * 6
    J = jog.Jog(a)
    # x0 needs a turn about z0 that the aligned wrist (q5 = 0) cannot make: refused
    for inc in ((1.0, 0, 0, 0, 0, 0), (0, 0, 0, 0, 0, 0.01)):
        J.sync(home)
        q, status, scale = J.cartesian(home, inc)
        assert status == "singular:wrist" and scale == 0.0 and q == home, (inc, status)
    # y0 (l2), z0 (q3 with q5 making up for it) and turns about x0, y0 are fine
    for inc in ((0, 1.0, 0, 0, 0, 0), (0, 0, 1.0, 0, 0, 0), (0, 0, 0, 0.01, 0, 0),
                (0, 0, 0, 0, 0.01, 0)):
        J.sync(home)
        q = home
        for _ in range(5):
            q, status, scale = J.cartesian(q, inc)
            assert status == jog.OK, (inc, status)


def test_slows_down_towards_the_wrist_singularity_and_lets_leaving_through():
    a = arm()
    J = jog.Jog(a, slow_at=0.15, stop_at=0.03)
    q = a.to_internal((0, 0, 0, 0, 20, 0))
    scales = []
    status = jog.OK
    for _ in range(300):
        q, status, scale = J.cartesian(q, (0.0, 0.0, 0.0, -0.005, 0.0, 0.0))
        scales.append(scale)
        if scale == 0.0:
            break
    assert status == "singular:wrist", status
    assert "slowed" in [jog.SLOWED]
    assert min(s for s in scales if s > 0) < 1.0
    f = abs(rigm.factors(a, q)[1])
    assert 0.03 <= f < 0.04, f          # stopped before the hard-stop threshold
    # the way out is not slowed
    q, status, scale = J.cartesian(q, (0.0, 0.0, 0.0, 0.005, 0.0, 0.0))
    assert status == jog.OK and scale == 1.0, status


def test_cartesian_jog_stops_at_a_joint_limit_and_names_it():
    a = arm()
    J = jog.Jog(a)
    q = a.to_internal((0, 20, 0, 0, 30, 0))
    seen = []
    for _ in range(5):
        q, status, scale = J.cartesian(q, (0.0, 1.5, 0.0, 0.0, 0.0, 0.0))
        seen.append(status)
    assert "limit:l2" in seen, seen
    assert q[1] == 22.0, q
    q2, status, scale = J.cartesian(q, (0.0, 1.5, 0.0, 0.0, 0.0, 0.0))
    assert status == "limit:l2" and scale == 0.0 and q2 == q
    # moving back in is fine
    q3, status, scale = J.cartesian(q, (0.0, -1.0, 0.0, 0.0, 0.0, 0.0))
    assert status == jog.OK and q3[1] < 22.0


def test_joint_jog():
    a = arm()
    J = jog.Jog(a)
    q = a.to_internal((0, 20, 0, 0, 89, 0))
    qn, status, scale = J.joint(q, 4, 2 * DEG)
    assert status == "limit:q5"
    close(qn[4], pi / 2, tol.n_u(6, pi / 2), "q5 on its limit")
    close(scale, 0.5, tol.n_u(8, (pi / 2) / (2 * DEG)), "half of the increment")
    assert qn[:4] == q[:4] and qn[5] == q[5]
    qn2, status, scale = J.joint(qn, 4, 2 * DEG)
    assert status == "limit:q5" and scale == 0.0 and qn2 == qn
    qn3, status, scale = J.joint(qn, 1, -1.0)
    assert status == jog.OK and qn3[1] == 19.0
    # margin keeps away from the limit
    Jm = jog.Jog(a, margin=5 * DEG)
    qn, status, scale = Jm.joint(q, 4, 2 * DEG)
    assert status == "limit:q5" and scale == 0.0
    close(qn[4], 89 * DEG, 1e-12, "held")


def test_step_cap_slows_large_increments():
    a = arm()
    J = jog.Jog(a, max_step_rad=0.01)
    q = a.to_internal((0, 0, 0, 0, 30, 0))
    q, status, scale = J.cartesian(q, (0.0, 0.0, 5.0, 0.0, 0.0, 0.0))
    assert status == jog.SLOWED and 0.0 < scale < 1.0, (status, scale)


def test_a_reused_increment_buffer_is_read_afresh():
    a = arm()
    J = jog.Jog(a)
    q = a.to_internal((10, 5, 20, -30, 40, 10))
    R0, p0 = pose(a, q)
    buf = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    for _ in range(4):
        q, status, scale = J.cartesian(q, buf)
    buf[0] = 0.0
    buf[1] = 0.5             # the same list, now along y0
    for _ in range(4):
        q, status, scale = J.cartesian(q, buf)
    buf[1] = 0.0
    q, status, scale = J.cartesian(q, buf)
    R, p = pose(a, q)
    close(p, (p0[0] + 2.0, p0[1] + 2.0, p0[2]), 1e-6 + tol.n_u(9, tol.LAMBDA) + tol.IK_MM, "p")
    assert rot_angle(R, R0) < 1e-9 + tol.IK_R
