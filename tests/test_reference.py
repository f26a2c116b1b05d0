"""host/reference.py against itself and against numbers and formulas printed in the report."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
L1, L3, L4 = 48.0, 64.0, 54.0

angle = st.floats(-np.pi, np.pi)
qs = st.tuples(angle, st.floats(-22.0, 22.0), angle, angle, angle, angle)
FAST = settings(max_examples=150, deadline=None)


def C(t: float) -> float:
    return float(np.cos(t))


def S(t: float) -> float:
    return float(np.sin(t))


# ------------------------------------------------------------------ DGM
def test_home_tool_at_0_118_48() -> None:
    T = ref.fkine(P, [0.0] * 6)
    np.testing.assert_allclose(T[:3, 3], [0.0, 118.0, 48.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-15)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


def test_home_frame_orientations_from_the_report() -> None:
    """'Measurements Adaptation': x3 = z0, y3 = x0, z3 = y0; x4 = z0, y4 = -y0, z4 = x0;
    x5 = z0, y5 = x0, z5 = y0; origins 4 and 5 coincide."""
    F = ref.frames(P, [0.0] * 6)
    x0, y0, z0 = np.eye(3)
    for k, (x, y, z) in {3: (z0, x0, y0), 4: (z0, -y0, x0), 5: (z0, x0, y0)}.items():
        np.testing.assert_allclose(F[k][:3, :3], np.column_stack([x, y, z]), atol=1e-15, err_msg=f"frame {k}")
    np.testing.assert_allclose(F[4][:3, 3], F[5][:3, 3], atol=1e-15)
    np.testing.assert_allclose(F[4][:3, 3], [0.0, 64.0, 48.0], atol=1e-12)


def test_frames_chain_and_table() -> None:
    q = [0.3, 7.0, -0.2, 0.5, 1.1, -2.0]
    F = ref.frames(P, q)
    assert len(F) == 7
    np.testing.assert_array_equal(F[0], np.eye(4))
    np.testing.assert_array_equal(F[6], ref.fkine(P, q))
    tab = ref.dh_table(P, q)
    assert tab.shape == (6, 4)
    np.testing.assert_allclose(tab[:, 0], [0.3, -np.pi / 2, -0.2, 0.5, 1.1, -2.0])   # theta
    np.testing.assert_allclose(tab[:, 1], [48.0, 7.0, 0.0, 64.0, 0.0, 54.0])         # d (l2 here)
    np.testing.assert_allclose(tab[:, 2], np.deg2rad([-90, -90, 90, -90, 90, 0]))
    np.testing.assert_array_equal(tab[:, 3], 0.0)
    for k in range(1, 7):
        A = np.linalg.inv(F[k - 1]) @ F[k]
        np.testing.assert_allclose(A, ref.dh(*tab[k - 1]), atol=1e-12)


@FAST
@given(st.floats(-10, 10), st.floats(-100, 100), st.floats(-10, 10), st.floats(-100, 100))
def test_dh_is_rz_tz_tx_rx_and_rigid(theta: float, d: float, alpha: float, a: float) -> None:
    A = ref.dh(theta, d, alpha, a)
    Rz = np.eye(4)
    Rz[:3, :3] = ref.rot_z(theta)
    Rx = np.eye(4)
    Rx[:3, :3] = ref.rot_x(alpha)
    Tz = np.eye(4)
    Tz[2, 3] = d
    Tx = np.eye(4)
    Tx[0, 3] = a
    np.testing.assert_allclose(A, Rz @ Tz @ Tx @ Rx, atol=1e-12)
    R = A[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14


@FAST
@given(qs)
def test_link_transforms_are_the_reports_matrices(q: tuple[float, ...]) -> None:
    """'DGM': the six i-1 T i printed in the report, and the annex's 0T2, 0T3."""
    t1, l2, t3, t4, t5, t6 = q
    c1, s1, c3, s3 = C(t1), S(t1), C(t3), S(t3)
    report = [
        [[c1, 0, -s1, 0], [s1, 0, c1, 0], [0, -1, 0, L1]],
        [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, l2]],
        [[c3, 0, s3, 0], [s3, 0, -c3, 0], [0, 1, 0, 0]],
        [[C(t4), 0, -S(t4), 0], [S(t4), 0, C(t4), 0], [0, -1, 0, L3]],
        [[C(t5), 0, S(t5), 0], [S(t5), 0, -C(t5), 0], [0, 1, 0, 0]],
        [[C(t6), -S(t6), 0, 0], [S(t6), C(t6), 0, 0], [0, 0, 1, L4]],
    ]
    F = ref.frames(P, q)
    for k in range(1, 7):
        A = np.linalg.inv(F[k - 1]) @ F[k]
        np.testing.assert_allclose(A[:3], report[k - 1], atol=1e-12, err_msg=f"{k - 1}T{k}")
    T02 = [[0, s1, c1, -l2 * s1], [0, -c1, s1, l2 * c1], [1, 0, 0, L1]]
    T03 = [[s1 * s3, c1, -c3 * s1, -l2 * s1], [-c1 * s3, s1, c1 * c3, l2 * c1], [c3, 0, s3, L1]]
    np.testing.assert_allclose(F[2][:3], T02, atol=1e-12)
    np.testing.assert_allclose(F[3][:3], T03, atol=1e-12)
    # Annex 1's 1T4 (used in decoupled problem 1)
    T14 = np.linalg.inv(F[1]) @ F[4]
    c4, s4 = C(t4), S(t4)
    np.testing.assert_allclose(T14[:3], [[s4, 0, c4, 0], [-c3 * c4, s3, c3 * s4, -L3 * s3],
                                         [-c4 * s3, -c3, s3 * s4, l2 + L3 * c3]], atol=1e-12)


def test_float32_chain_is_float32_and_close() -> None:
    q = [0.3, 7.0, -0.2, 0.5, 1.1, -2.0]
    T32 = ref.fkine(P, q, dtype=np.float32)
    assert T32.dtype == np.float32
    # six 4x4 link products (4 products + 4 sums per entry each) and two trig values per
    # link: 42 roundings at the arm's lengths (188 mm), docs/float32.md's model
    assert ref.pose_error(T32, ref.fkine(P, q))[0] < 42 * 2.0 ** -24 * 188.0


# ------------------------------------------------------------------ Jacobian
@settings(max_examples=200, deadline=None)
@given(qs)
def test_sigma_jacobian_matches_finite_differences(q: tuple[float, ...]) -> None:
    np.testing.assert_allclose(ref.jacobian_sigma(P, q), ref.jacobian_fd(P, q, 1e-6), atol=1e-6)


@FAST
@given(qs)
def test_jacobian_columns_from_the_report(q: tuple[float, ...]) -> None:
    """Columns 2, 3 and 6 as printed in 'Jacobian Matrix'; column 1 is z0 x p6."""
    t1, l2, t3, t4, t5, t6 = q
    c1, s1, c3, s3, c4, c5, s5 = C(t1), S(t1), C(t3), S(t3), C(t4), C(t5), S(t5)
    J = ref.jacobian_sigma(P, q)
    p6 = ref.fkine(P, q)[:3, 3]
    np.testing.assert_allclose(J[:, 0], [-p6[1], p6[0], 0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(J[:, 1], [-s1, c1, 0, 0, 0, 0], atol=1e-15)
    u = L3 * s3 + L4 * (c5 * s3 + c3 * c4 * s5)
    col3 = [s1 * u, -c1 * u, L3 * c3 + L4 * c3 * c5 - L4 * c4 * s3 * s5, c1, s1, 0]
    np.testing.assert_allclose(J[:, 2], col3, atol=1e-12)
    s4 = S(t4)
    col6 = [0, 0, 0,
            s5 * (c1 * s4 + c4 * s1 * s3) - c3 * c5 * s1,
            s5 * (s1 * s4 - c1 * c4 * s3) + c1 * c3 * c5,
            c5 * s3 + c3 * c4 * s5]
    np.testing.assert_allclose(J[:, 5], col6, atol=1e-12)


def test_jacobian_at_home() -> None:
    J = ref.jacobian_sigma(P, [0.0] * 6)
    np.testing.assert_allclose(J[:, 0], [-118, 0, 0, 0, 0, 1], atol=1e-12)
    assert J[2, 2] == pytest.approx(L3 + L4)


@settings(max_examples=200, deadline=None)
@given(qs)
def test_closed_form_det_matches_numpy(q: tuple[float, ...]) -> None:
    """det J = L3 cos q3 sin q5 (l2 + L3 cos q3) ('Jacobian Matrix', 'Robot Singularities')."""
    t1, l2, t3, t4, t5, t6 = q
    closed = L3 * C(t3) * S(t5) * (l2 + L3 * C(t3))
    assert ref.det_closed(P, q) == pytest.approx(closed, abs=1e-9)
    assert np.linalg.det(ref.jacobian_sigma(P, q)) == pytest.approx(closed, rel=1e-9, abs=1e-8)


# ------------------------------------------------------------------ rotations, errors
@FAST
@given(st.floats(-3.1, 3.1), st.floats(-1.55, 1.55), st.floats(-3.1, 3.1))
def test_rpy_round_trip(roll: float, pitch: float, yaw: float) -> None:
    R = ref.rpy_to_R(roll, pitch, yaw)
    np.testing.assert_allclose(R, ref.rot_z(yaw) @ ref.rot_y(pitch) @ ref.rot_x(roll), atol=1e-15)
    np.testing.assert_allclose(ref.R_to_rpy(R), (roll, pitch, yaw), atol=1e-9)


def test_rpy_convention_and_gimbal_lock() -> None:
    np.testing.assert_allclose(ref.rpy_to_R(0, 0, np.pi / 2), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(ref.rpy_to_R(np.pi / 2, 0, 0), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    R = ref.rpy_to_R(0.4, np.pi / 2, 0.0)
    roll, pitch, yaw = ref.R_to_rpy(R)
    assert yaw == 0.0 and pitch == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(ref.rpy_to_R(roll, pitch, yaw), R, atol=1e-12)


def test_pose_error() -> None:
    T = ref.fkine(P, [0.1, 2.0, 0.3, 0.4, 0.5, 0.6])
    assert ref.pose_error(T, T) == (0.0, 0.0)
    U = T.copy()
    U[:3, 3] += [3.0, 4.0, 0.0]
    U[:3, :3] = U[:3, :3] @ ref.rot_x(1e-7)
    dp, dr = ref.pose_error(T, U)
    assert dp == pytest.approx(5.0) and dr == pytest.approx(1e-7, rel=1e-6)
    V = T.copy()
    V[:3, :3] = V[:3, :3] @ ref.rot_y(np.pi - 1e-6)
    assert ref.pose_error(T, V)[1] == pytest.approx(np.pi - 1e-6, abs=1e-12)


# ------------------------------------------------------------------ static IDM
CRITICAL = [0.0, 22.0, 0.0, 0.0, 0.0, 0.0]


def test_static_torque_golden_2_59_kgfcm_at_joint_3() -> None:
    """'Required torque for the demanded load': 200 g at the tool, rotations 0, l2 = +22 mm:
    2.59 kgf cm at joint 3 (holding torque, positive: see static_torques' docstring)."""
    for method in ("jacobian", "fd"):
        G = ref.static_torques(P, CRITICAL, load_kg=0.2, method=method)
        assert G[2] / ref.KGFCM == pytest.approx(2.59, abs=0.01), method
        assert G[2] > 0
    G = ref.static_torques(P, CRITICAL, load_kg=0.2)
    # split: the links alone (m3, m4, m5 at 34.126, 62.631, 98.145 mm from the x0 axis) ...
    links = 9.81 * (0.0118 * 34.126 + 0.0116 * (64 - 1.369) + 0.0121 * (64 + 34.145)) * 1e-3
    assert ref.static_torques(P, CRITICAL)[2] == pytest.approx(links, rel=1e-6)
    # ... plus 0.2 kg at L3 + L4 = 118 mm
    assert G[2] == pytest.approx(links + 0.2 * 9.81 * 0.118, rel=1e-6)
    # the same load as an explicit wrench applied to the tool
    W = ref.static_torques(P, CRITICAL, wrench=[0, 0, -0.2 * 9.81, 0, 0, 0])
    np.testing.assert_allclose(W, G, atol=1e-9)


@FAST
@given(qs, st.floats(0.0, 1.0))
def test_static_torque_routes_agree_and_joints_1_2_carry_no_gravity(q: tuple[float, ...], load: float) -> None:
    """Jacobian route vs finite differences of the tool height; Q1 = Q2 = 0 (the report:
    P depends on neither q1 nor l2), and the load leaves joints 1 and 2 alone too."""
    a = ref.static_torques(P, q, load_kg=load)
    b = ref.static_torques(P, q, load_kg=load, method="fd")
    np.testing.assert_allclose(a, b, atol=1e-8)
    assert abs(a[0]) < 1e-9 and abs(a[1]) < 1e-9


@FAST
@given(qs, st.lists(st.floats(-5, 5), min_size=6, max_size=6))
def test_static_torque_wrench_routes_agree(q: tuple[float, ...], w: list[float]) -> None:
    a = ref.static_torques(P, q, wrench=w)
    b = ref.static_torques(P, q, wrench=w, method="fd")
    np.testing.assert_allclose(a, b, atol=1e-7)


@FAST
@given(qs)
def test_gravity_torques_are_minus_the_reports_Q(q: tuple[float, ...]) -> None:
    """The report's closed forms Q3, Q4, Q5 (N mm, P = sum m g^T r, no load) equal
    -Gamma: the report's sign convention is the opposite of the holding torque."""
    t1, l2, t3, t4, t5, t6 = q
    c3, s3, c4, s4, c5, s5 = C(t3), S(t3), C(t4), S(t4), C(t5), S(t5)
    links = {lk["link"]: lk for lk in P["links"]}
    assert links[6]["mass_kg"] == 0.0      # the report's m6 terms vanish with no gripper
    m3, m4, m5 = (links[k]["mass_kg"] for k in (3, 4, 5))
    x3, y3, z3 = links[3]["com_mm"]
    x4, y4, z4 = links[4]["com_mm"]
    x5, y5, z5 = links[5]["com_mm"]
    G = 9.81
    Q3 = (-m3 * G * (-s3 * x3 + c3 * z3)
          - m4 * G * (-s3 * c4 * x4 - c3 * y4 + s3 * s4 * z4 + L3 * c3)
          - m5 * G * (x5 * (-s3 * c4 * c5 - c3 * s5) + s3 * s4 * y5 + z5 * (c5 * c3 - s3 * c4 * s5) + L3 * c3))
    Q4 = (-m4 * G * (-c3 * s4 * x4 - c3 * c4 * z4)
          - m5 * G * (x5 * (-c3 * s4 * c5) - c3 * c4 * y5 + z5 * (-c3 * s4 * s5)))
    Q5 = -m5 * G * (x5 * (-c3 * c4 * s5 - s3 * c5) + z5 * (-s5 * s3 + c3 * c4 * c5))
    gam = ref.static_torques(P, q) * 1e3     # N mm
    np.testing.assert_allclose(gam, [0, 0, -Q3, -Q4, -Q5, 0], atol=1e-7)
