"""The firmware's Arm (firmware/kinematics.py) against the independent NumPy reference
(host/reference.py) on random configurations inside the joint limits."""
from __future__ import annotations

import json
import math

import kinematics
import numpy as np
import pytest
from conftest import ROOT
from fwtest import report_params
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
REPORT_P = report_params(P)
L1, L3, L4 = 48.0, 64.0, 54.0
GUI_R = ((0.2960, -0.5000, 0.8140), (-0.1710, -0.8660, -0.4700), (0.9400, 0.0, -0.3420))
GUI_P = (104.939, -60.587, 61.544)
LIMIT_TOL = 1e-5   # rad / mm a solution may pass a limit by (rounding at a limit; far below servo resolution)
GUI_T = np.vstack([np.column_stack([GUI_R, GUI_P]), [0, 0, 0, 1]])

SETTINGS = settings(max_examples=200, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])


def limits(params: dict, margin: float = 0.0) -> list[tuple[float, float]]:
    """(lo, hi) per joint in rad / mm, shrunk by margin (rad or mm)."""
    out = []
    for j in params["joints"]:
        k = 1.0 if j["type"] == "prismatic" else math.pi / 180.0
        out.append((j["min"] * k + margin, j["max"] * k - margin))
    return out


def q_in(params: dict, margin: float = 0.0) -> st.SearchStrategy[tuple[float, ...]]:
    return st.tuples(*(st.floats(lo, hi) for lo, hi in limits(params, margin)))


def T_of(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=float)
    T[:3, 3] = p
    return T


def pose(q) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """The reference pose of q as the firmware's (R rows, p) tuples."""
    T = ref.fkine(P, q)
    return tuple(tuple(map(float, r)) for r in T[:3, :3]), tuple(map(float, T[:3, 3]))


def wrapped_diff(a, b) -> np.ndarray:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    for i in (0, 2, 3, 4, 5):
        d[i] = (d[i] + math.pi) % (2 * math.pi) - math.pi
    return d


def same_q(a, b, eps: float = 1e-6) -> bool:
    return bool(np.max(np.abs(wrapped_diff(a, b))) <= eps)


def generic(q, arm) -> bool:
    """Away from the report's three singular cases (and from the IGM's own thresholds)."""
    c3, s5, rho = arm.singularity_factors(q)
    return abs(c3) > 1e-3 and abs(s5) > 1e-3 and abs(rho) * (L3 + L4) > 1e-2


# ------------------------------------------------------------------ DGM, Jacobian
@SETTINGS
@given(q=q_in(P))
def test_fk_matches_reference(arm, q) -> None:
    R, p = arm.fk(q)
    T = ref.fkine(P, q)
    scale = max(1.0, float(np.linalg.norm(T[:3, 3])))
    assert np.max(np.abs(np.subtract(p, T[:3, 3]))) <= 1e-9 * scale
    assert np.max(np.abs(np.subtract(R, T[:3, :3]))) <= 1e-12


@SETTINGS
@given(q=q_in(REPORT_P))
def test_frames_match_reference(arm, q) -> None:
    fw = arm.frames(q)
    F = ref.frames(P, q)
    assert len(fw) == len(F) == 7
    for k, ((R, p), T) in enumerate(zip(fw, F)):
        assert np.max(np.abs(np.subtract(R, T[:3, :3]))) <= 1e-12, f"frame {k}"
        assert np.max(np.abs(np.subtract(p, T[:3, 3]))) <= 1e-9 * max(1.0, float(np.linalg.norm(T[:3, 3]))), f"frame {k}"
    R6, p6 = arm.fk(q)
    np.testing.assert_allclose(fw[6][0], R6, atol=1e-12)
    np.testing.assert_allclose(fw[6][1], p6, atol=1e-9)


@SETTINGS
@given(q=q_in(REPORT_P))
def test_jacobian_matches_both_reference_jacobians(arm, q) -> None:
    J = np.array(arm.jacobian(q))
    assert J.shape == (6, 6)
    np.testing.assert_allclose(J, ref.jacobian_sigma(P, q), atol=1e-10)
    np.testing.assert_allclose(J, ref.jacobian_fd(P, q, 1e-6), atol=1e-6)


@SETTINGS
@given(q=q_in(REPORT_P))
def test_closed_form_det_matches_numpy_det(arm, q) -> None:
    d = np.linalg.det(ref.jacobian_sigma(P, q))
    assert arm.det_closed(q) == pytest.approx(d, rel=1e-9, abs=1e-8)
    assert arm.det_closed(q) == pytest.approx(ref.det_closed(P, q), rel=1e-12, abs=1e-12)
    assert kinematics.det6(arm.jacobian(q)) == pytest.approx(d, rel=1e-9, abs=1e-8)


# ------------------------------------------------------------------ IGM
def check_solutions(arm, sols, R, p, params, tol_mm=1e-6, tol_rot=1e-9) -> None:
    """Every solution within limits, no two alike, each reproducing (R, p) per the REFERENCE."""
    lims = limits(params)
    T = T_of(R, p)
    for i, s in enumerate(sols):
        assert len(s) == 6
        for j, (lo, hi) in enumerate(lims):
            assert lo - LIMIT_TOL <= s[j] <= hi + LIMIT_TOL, f"solution {i} joint {j}: {s[j]} outside [{lo}, {hi}]"
        Ts = ref.fkine(P, s)
        dp = float(np.linalg.norm(Ts[:3, 3] - T[:3, 3]))
        dr = float(np.max(np.abs(Ts[:3, :3] - T[:3, :3])))    # entrywise, as ik's tol_rot
        assert dp <= tol_mm and dr <= tol_rot, f"solution {i} {s}: {dp} mm, R entries {dr}"
        for o in sols[:i]:
            assert not same_q(s, o), f"duplicate solutions {s} and {o}"


@SETTINGS
@given(q=q_in(P))
def test_ik_of_fk_contains_q_generic(arm, q) -> None:
    assume(generic(q, arm))
    R, p = pose(q)
    sols = arm.ik(R, p)
    assert any(same_q(s, q) for s in sols), f"{q} not among {sols}"
    check_solutions(arm, sols, R, p, P)
    assert arm.why(R, p) == ""


@SETTINGS
@given(q=q_in(P, margin=1e-6))
# q5 = 0 next to the elbow: q3's rounding (dh / (L3 c3), c3 = 4.8e-4) turned W by 4.8e-13,
# 17x the fixed wrist band, so q4 came out arbitrary and q6 = 114.6 deg broke its limit
@example(q=(0.0, 0.0, 1.5703125, 1.0, 0.0, 1.0))
# q5 = 1e-12 with q4 1e-6 inside its limit: the wrist band's q4 + q6 split came out past
# q4's limit (found by hypothesis, CI profile)
@example(q=(0.0, 0.0, 0.0, 1.5707953267948964, 1e-12, 0.0))
def test_ik_of_fk_anywhere_in_limits(arm, q) -> None:
    """Also at and near singularities: ik(fk(q), q_near=q) finds q (the IGM keeps q_near's
    q1 / q4 where they are undetermined), fk(ik) = identity within ik's tolerances. (1e-6
    from the limits: at the elbow singularity q3 comes out ~2e-8 off, see the next test.)"""
    R, p = pose(q)
    sols = arm.ik(R, p, q_near=q)
    assert sols, arm.why(R, p)
    check_solutions(arm, sols, R, p, P, tol_mm=1e-3, tol_rot=2e-3)
    # the nearest solution reproduces the pose; where q is determined it is q itself
    assert same_q(sols[0], q, 1e-3) or not generic(q, arm)


@SETTINGS
@given(q=q_in(P, margin=1e-6), e5=st.floats(-14.0, -6.0), s5=st.sampled_from((-1.0, 1.0)),
       edge=st.sampled_from((0, -1, 1)))
def test_ik_next_to_the_wrist_singularity(arm, q, e5, s5, edge) -> None:
    """sin q5 just above the wrist band: q4 and q6 alone are ill-conditioned (the input's
    rounding / sin q5), so with q4 at a limit (edge) the computed q4 can land past it; ik
    still finds a solution inside the limits that reproduces the pose."""
    q = list(q)
    q[4] = s5 * 10.0 ** e5
    if edge:
        q[3] = edge * (math.pi / 2 - 1e-6)
    R, p = pose(q)
    sols = arm.ik(R, p, q_near=q)
    assert sols, arm.why(R, p)
    check_solutions(arm, sols, R, p, P, tol_mm=1e-3, tol_rot=2e-3)


def test_ik_at_elbow_singularity_and_limits(arm) -> None:
    q = (0.0, 0.0, 1.5707963267948963, 1.0, 1.1015625, 1.5707963267948963)   # 90 deg - 1 ulp
    R, p = pose(q)
    assert arm.ik(R, p, q_near=q), arm.why(R, p)


@SETTINGS
@given(q=q_in(REPORT_P))
def test_ik_of_fk_report_limits(report_arm, q) -> None:
    assume(generic(q, report_arm))
    R, p = pose(q)
    sols = report_arm.ik(R, p)
    assert any(same_q(s, q) for s in sols), f"{q} not among {sols}"
    check_solutions(report_arm, sols, R, p, REPORT_P)
    assert len(sols) <= 8


def rounded_pose(q):
    """The pose of q as a user types it: R to 4 decimals, p to 3."""
    R, p = pose(q)
    return tuple(tuple(round(x, 4) for x in row) for row in R), tuple(round(x, 3) for x in p)


@SETTINGS
@given(q=q_in(P, margin=0.05))
def test_matrix_rounded_to_4_decimals_still_solves(arm, q) -> None:
    """Typed to 4 decimals, R is a rotation within ~1e-4: ik still solves, every solution
    reproduces the typed matrix within ik's tol_rot (1e-3, entrywise) and p exactly (the
    wrist centre uses the normalised approach vector). Away from the wrist singularity:
    see the next test for |sin q5| < 0.3."""
    c3, s5, rho = arm.singularity_factors(q)
    # well away from the singular cases: rounding moves the wrist centre by ~4e-3 mm, which
    # turns q1 by 4e-3 / rho (shoulder) and q3 by 6e-5 / cos q3 (elbow)
    assume(abs(c3) > 0.1 and abs(s5) > 0.3 and abs(rho) * (L3 + L4) > 5.0)
    Rr, pr = rounded_pose(q)
    sols = arm.ik(Rr, pr)
    assert sols, arm.why(Rr, pr)
    # the generating q moves by at most ~1e-4 rad / (cos q3 or sin q5) and l2 by tan q3 x 3e-3 mm
    assert min(np.max(np.abs(wrapped_diff(s, q))) for s in sols) < 0.1, (q, sols)
    check_solutions(arm, sols, Rr, pr, P, tol_mm=1e-6, tol_rot=1e-3)


def seeded_q(params: dict, n: int, seed: int, margin: float = 0.0) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    lims = np.array(limits(params, margin))
    return [tuple(map(float, rng.uniform(lims[:, 0], lims[:, 1]))) for _ in range(n)]


def test_matrix_rounded_to_4_decimals_near_wrist_singularity(arm) -> None:
    worst = 0.0
    for i, q in enumerate(seeded_q(P, 300, 5, margin=0.05)):
        q = (*q[:4], (-1) ** i * 10.0 ** -(1 + 2 * (i % 100) / 100), q[5])   # |q5| in [1e-3, 0.1]
        Rr, pr = rounded_pose(q)
        for s in arm.ik(Rr, pr):
            worst = max(worst, float(np.max(np.abs(ref.fkine(P, s)[:3, :3] - np.array(Rr)))))
    assert worst <= 1e-3, f"typed matrix near q5 = 0: worst R entry error {worst:.3g}"


def test_ik_without_q_near_solves_in_limit_poses_at_singularities(arm) -> None:
    lost = []
    for i, q in enumerate(seeded_q(P, 300, 6)):
        q = list(q)
        if i % 2:
            q[4] = 0.0                                    # wrist: q5 = 0
        elif abs(L3 * math.cos(q[2])) <= 22.0:
            q[1] = -L3 * math.cos(q[2])                   # shoulder: wrist centre on z0
        else:
            continue
        R, p = pose(q)
        if not arm.ik(R, p):
            lost.append(q)
    assert not lost, f"{len(lost)} reachable in-limit poses without a solution, e.g. {lost[0]}"


@SETTINGS
@given(q=q_in(REPORT_P))
def test_why_explains_every_empty_result(arm, q) -> None:
    """Poses the arm reaches with free revolute joints: either solutions and why() == '',
    or none and a reason naming the joint limits."""
    R, p = pose(q)
    sols = arm.ik(R, p)
    why = arm.why(R, p)
    event("solved" if sols else "empty")
    if sols:
        assert why == ""
        check_solutions(arm, sols, R, p, P, tol_mm=1e-3, tol_rot=2e-3)
    else:
        assert why.startswith("in reach but outside the joint limits: "), why
        assert "outside [" in why


@SETTINGS
@given(rpy=st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi)),
       xy=st.tuples(st.floats(-200, 200), st.floats(-200, 200)),
       dz=st.floats(0.01, 300.0), up=st.booleans())
def test_unreachable_wrist_height_gives_empty_and_reason(arm, report_arm, rpy, xy, dz, up) -> None:
    R = ref.rpy_to_R(*rpy)
    wz = L1 + L3 + dz if up else L1 - L3 - dz
    w = np.array([xy[0], xy[1], wz])
    p = tuple(map(float, w + L4 * R[:, 2]))
    Rt = tuple(tuple(map(float, r)) for r in R)
    for a in (arm, report_arm):
        assert a.ik(Rt, p) == []
        assert a.ik(Rt, p, limits=False) == []
        assert a.why(Rt, p).startswith("out of reach"), a.why(Rt, p)


def test_gui_matrix_report_limits_four_solutions(report_arm) -> None:
    """'GUI Tests': the end-effector matrix the GUI printed has 4 suitable solutions
    (verifyIGM keeps 4 of 16) with free revolute joints; |l2| = 15 mm in all of them."""
    sols = report_arm.ik(GUI_R, GUI_P)
    assert len(sols) == 4, sols
    for s in sols:
        assert abs(abs(s[1]) - 15.0) < 0.05, s
        T = ref.fkine(P, s)
        np.testing.assert_allclose(T, GUI_T, atol=1e-3)
        assert ref.pose_error(T, GUI_T)[0] < 1e-3
    check_solutions(report_arm, sols, GUI_R, GUI_P, REPORT_P, tol_mm=1e-3, tol_rot=1e-3)


def test_gui_matrix_default_limits_none(arm) -> None:
    assert arm.ik(GUI_R, GUI_P) == []
    assert arm.why(GUI_R, GUI_P).startswith("in reach but outside the joint limits")


def test_the_firmware_tests_reference_poses_are_the_reference() -> None:
    """tests/fw/ref_poses.py: q exact in any float (multiples of 2^-8 rad, 2^-6 mm), away
    from the singularities, and every pose the NumPy reference's DGM at that q."""
    import rigm
    from ref_poses import POSES
    arm = kinematics.Arm(P)
    assert len(POSES) >= 8
    for q, p, r in POSES:
        for i, v in enumerate(q):
            scale = 64 if i == 1 else 256
            assert v * scale == int(v * scale), (q, i)
        assert rigm.nearest_singularity(arm, q)[1] >= 0.2, q
        assert arm.within_limits(q)
        T = ref.fkine(P, q)
        np.testing.assert_allclose(p, T[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.reshape(r, (3, 3)), T[:3, :3], rtol=0, atol=1e-15)


def _sci(x: float) -> str:
    return f"{x:.1e}".replace("e-0", "e-")


def test_docs_state_the_igm_bands_the_code_uses() -> None:
    """docs/kinematics.md's table of degenerate cases says what firmware/igm.py does, in
    single and double precision (it used to say 1e-9 and 'q6 from W's first column' while
    the code used 1e-5 and q6 from q4)."""
    import igm
    doc = (ROOT / "docs" / "kinematics.md").read_text()
    rows = [line for line in doc.splitlines() if line.startswith("| ") and "(singularity case" in line]
    shoulder, wrist, elbow = rows
    assert "singularity case 3" in shoulder and "singularity case 2" in wrist and "singularity case 1" in elbow
    assert "WRIST_EPS = 128 ε" in wrist and "q6 is derived from it" in wrist
    assert "first column" not in doc and "1e-9" not in wrist
    assert "ELBOW_EPS = √(64 ε)" in elbow and "16 ε (L3 + 2 L4 + 22 mm)" in shoulder
    e = igm.float_eps()
    assert igm.EPS == e == 2.0 ** -52
    assert igm.thresholds(e) == (128 * e, math.sqrt(64 * e), 16 * e) == \
        (igm.WRIST_EPS, igm.ELBOW_EPS, igm.SHOULDER_REL)
    arm = kinematics.Arm(P)
    assert arm._r_eps == 16 * e * (L3 + 2 * L4 + 22.0)
    assert kinematics.WRIST_EPS == igm.WRIST_EPS
    # the figures quoted for each precision
    for eps, name in ((2.0 ** -23, "single"), (2.0 ** -52, "double")):
        w, el, sh = igm.thresholds(eps)
        assert f"{_sci(w)} {name}" in wrist, (_sci(w), wrist)
        assert f"{_sci(el)} {name}" in elbow, (_sci(el), elbow)
        assert f"{_sci(sh * (L3 + 2 * L4 + 22.0))} mm {name}" in shoulder, shoulder
