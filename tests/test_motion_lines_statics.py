"""Lines, joint moves and static torques against the NumPy reference, with hypothesis."""
from __future__ import annotations

import json
import math

import kinematics
import numpy as np
import params as fw_params
import pytest
import rigm
import statics
import replay
import trajectory
from conftest import ROOT
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
ARM = kinematics.Arm(fw_params.validate(json.loads((ROOT / "shared_params.json").read_text())))
DEG = math.pi / 180.0
SPEEDS, ACCELS = trajectory.joint_limits(P)


def in_limits(margin_rad: float = 0.0, margin_mm: float = 0.0):
    return st.tuples(*[st.floats(ARM.lo[i] + (margin_mm if i == 1 else margin_rad),
                                 ARM.hi[i] - (margin_mm if i == 1 else margin_rad)) for i in range(6)])


def rodrigues(w: np.ndarray) -> np.ndarray:
    t = float(np.linalg.norm(w))
    if t < 1e-15:
        return np.eye(3)
    k = w / t
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def log_vec(R: np.ndarray) -> np.ndarray:
    t = ref.rot_angle(R)
    if t < 1e-12:
        return np.zeros(3)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return v * t / (2 * math.sin(t))


def same_branch(a, b) -> bool:
    """Same configuration, or at q5 = 0 (q4, q6 coupled) the same q4 + q6. Near it, splits
    of q4 + q6 that differ by d change the pose by about |sin q5| d: below 1e-4 rad of q5 a
    split 0.1 rad off is the same pose to 1e-5 rad, so it counts as the same branch."""
    a = np.array(a, dtype=float)
    b = np.array(b, dtype=float)
    if abs(math.sin(b[4])) < 1e-4 and abs(math.sin(a[4])) < 1e-4:
        a = np.array([a[0], a[1], a[2], a[3] + a[5], a[4]])
        b = np.array([b[0], b[1], b[2], b[3] + b[5], b[4]])
    d = a - b
    d[1] /= 64.0
    return float(np.abs(d).max()) < 1e-4


def check_points(line: trajectory.Line) -> np.ndarray:
    """Every point on the segment (reference DGM), orientation on the geodesic, in order;
    returns the joint path."""
    T0 = ref.fkine(P, line.q_start)
    p0 = T0[:3, 3]
    p1 = np.array(line.p_end)
    R0 = T0[:3, :3]
    w = log_vec(np.array(line.R_end) @ R0.T)
    d = p1 - p0
    L = float(np.linalg.norm(d))
    n = line.n - 1
    qs = []
    for k, q in replay.points(line):
        T = ref.fkine(P, q)
        p = T[:3, 3]
        s = k / n
        assert np.linalg.norm(p - (p0 + s * d)) <= 1.5e-3, (k, p, p0 + s * d)
        assert ref.rot_angle((rodrigues(s * w) @ R0).T @ T[:3, :3]) <= 1.5e-5, k
        qs.append(q)
    qs = np.array(qs)
    assert len(qs) == line.n
    # no branch switch: each point is the closed-form IGM solution nearest the point before
    for k in range(1, len(qs)):
        T = ref.fkine(P, qs[k])
        sols = ARM.ik(tuple(map(tuple, T[:3, :3])), tuple(T[:3, 3]), q_near=tuple(qs[k - 1]))
        assert sols, k
        assert same_branch(sols[0], qs[k]) or \
            ARM.distance(tuple(qs[k - 1]), tuple(qs[k])) <= ARM.distance(tuple(qs[k - 1]), sols[0]) + 1e-9, k
    if L > 0:
        steps = np.linalg.norm(np.diff([ref.fkine(P, q)[:3, 3] for q in qs], axis=0), axis=1)
        assert steps.max() <= L / n + 2e-3
    return qs


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(q0=in_limits(0.3, 5.0), dq=st.tuples(*[st.floats(-0.3, 0.3)] * 6))
def test_random_feasible_lines_lie_on_the_segment(q0, dq) -> None:
    assume(rigm.nearest_singularity(ARM, q0)[1] > 0.1)
    q1 = tuple(q0[i] + dq[i] * (20.0 if i == 1 else 1.0) for i in range(6))
    assume(ARM.within_limits(q1))
    T1 = ref.fkine(P, q1)
    line = trajectory.Line(ARM, q0, tuple(map(tuple, T1[:3, :3])), tuple(T1[:3, 3]))
    if not line.ok:
        # refused lines say where, and how far along
        assert line.reason.startswith("line refused: at ") and 0 <= line.at_mm <= line.length_mm
        assume(False)
    qs = check_points(line)
    # joint steps beyond max_dq only on smooth stretches away from the singularities
    big = (np.abs(np.diff(qs, axis=0))[:, [0, 2, 3, 4, 5]] > line.max_dq_rad).any(axis=1)
    for k in np.nonzero(big)[0]:
        assert rigm.nearest_singularity(ARM, tuple(qs[k + 1]))[1] >= 0.15


@pytest.mark.parametrize("d", [(30.0, 0, 0), (-30.0, 0, 0), (0, 0, 35.0), (0, 0, -35.0),
                               (0, 10.0, 0), (0, -15.0, 0)])
def test_pure_axis_lines(d) -> None:
    """The report's StraightLine3D divides by dx and fails for dx = 0: ours does not."""
    q0 = ARM.to_internal((0, 0, 0, 0, 30, 0))
    T0 = ref.fkine(P, q0)
    line = trajectory.Line(ARM, q0, tuple(map(tuple, T0[:3, :3])), tuple(T0[:3, 3] + np.array(d)))
    assert line.ok, line.reason
    check_points(line)


@settings(max_examples=25, deadline=None)
@given(a4=st.floats(10.0, 85.0), q5=st.floats(-8.0, 8.0), q6=st.floats(-60, 60), q1=st.floats(-20, 20))
def test_lines_through_the_wrist_singular_region_are_refused_or_never_jump(a4, q5, q6, q1) -> None:
    qa = ARM.to_internal((q1, 0, 0, a4, q5, q6))
    qb = ARM.to_internal((-q1, 0, 0, -a4, q5, -q6))
    Tb = ref.fkine(P, qb)
    line = trajectory.Line(ARM, qa, tuple(map(tuple, Tb[:3, :3])), tuple(Tb[:3, 3]))
    if not line.ok:
        assert line.status.startswith(("singular:", "jump:", "limit:", "unreachable")), line.status
        assert "line refused: at " in line.reason
        return
    qs = check_points(line)
    big = (np.abs(np.diff(qs, axis=0))[:, [0, 2, 3, 4, 5]] > line.max_dq_rad).any(axis=1)
    for k in np.nonzero(big)[0]:
        assert rigm.nearest_singularity(ARM, tuple(qs[k + 1]))[1] >= 0.15


@settings(max_examples=40, deadline=None)
@given(q0=in_limits(), q1=in_limits(), profile=st.sampled_from([trajectory.TRAPEZOID, trajectory.QUINTIC]),
       scale=st.floats(0.2, 1.0))
# a 5e-324 rad move lasted 5e-324 s, which no time grid resolves: it takes no time now
@example(q0=(0.0,) * 6, q1=(0.0, 0.0, 0.0, 0.0, 0.0, 5e-324), profile="trapezoid", scale=0.21875)
def test_joint_moves_respect_max_speeds_and_arrive_together(q0, q1, profile, scale) -> None:
    mv = trajectory.JointMove(ARM, SPEEDS, ACCELS, q0, q1, profile, speed_scale=scale)
    # the servo speeds of the report: MG92B 0.13 s / 60 deg, MG995 0.2 s / 60 deg
    assert SPEEDS[0] == pytest.approx(math.radians(60) / 0.2)
    assert SPEEDS[3] == pytest.approx(math.radians(60) / 0.13)
    T = mv.duration
    if T == 0.0:
        assert np.allclose(q0, q1)
        return
    t = np.linspace(0.0, T, 801)
    Q = np.array([mv.at(x) for x in t])
    V = np.abs(np.diff(Q, axis=0)) / (t[1] - t[0])
    limit = np.array(SPEEDS) * scale
    assert (V <= limit * (1 + 1e-6) + 1e-12).all()
    # the joint with the least slack is at its top speed: T is the shortest possible
    assert (V.max(axis=0) / limit).max() > 0.97 or ACCELS[1] is not None
    np.testing.assert_array_equal(Q[-1], q1)
    np.testing.assert_array_equal(Q[0], q0)
    moving = np.abs(np.array(q1) - np.array(q0)) > 1e-9
    frac = (Q[:, moving] - np.array(q0)[moving]) / (np.array(q1) - np.array(q0))[moving]
    assert np.allclose(frac, frac[:, :1], atol=1e-9)       # one time law for all joints


# ---------------------------------------------------------------- statics
ST = statics.Statics(ARM, P)


def test_golden_report_case_against_the_reference() -> None:
    q = ARM.to_internal((0, 22, 0, 0, 0, 0))
    ours = np.array(ST.torques(q, load_kg=0.2))
    theirs = ref.static_torques(P, q, 0.2)
    np.testing.assert_allclose(ours, theirs, atol=1e-9)
    kg = statics.to_kgfcm(ours)
    assert round(kg[2], 2) == 2.59 and kg[2] < 3.1
    assert theirs[2] / ref.KGFCM == pytest.approx(kg[2], abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(q=st.tuples(*[st.floats(-math.pi, math.pi)] * 6), l2=st.floats(-22, 22),
       load=st.floats(0.0, 0.5), w=st.tuples(*[st.floats(-3.0, 3.0)] * 6),
       method=st.sampled_from(["jacobian", "fd"]))
def test_torques_against_the_reference(q, l2, load, w, method) -> None:
    q = (q[0], l2) + q[2:]
    ours = np.array(ST.torques(q, load_kg=load, wrench=w))
    theirs = ref.static_torques(P, q, load, w, method=method)
    np.testing.assert_allclose(ours, theirs, atol=2e-6, rtol=1e-6)
