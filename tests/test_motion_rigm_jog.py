"""RIGM and jog steps against the independent NumPy reference (host/reference.py), with
hypothesis: convergence from nearby starts, limits never left, held coordinates held."""
from __future__ import annotations

import json
import math

import jog
import kinematics
import numpy as np
import params as fw_params
import rigm
from conftest import ROOT
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
ARM = kinematics.Arm(fw_params.validate(json.loads((ROOT / "shared_params.json").read_text())))
SET = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
DEG = math.pi / 180.0


def in_limits(margin_rad: float = 0.05, margin_mm: float = 1.0):
    parts = []
    for i in range(6):
        m = margin_mm if i == 1 else margin_rad
        parts.append(st.floats(ARM.lo[i] + m, ARM.hi[i] - m))
    return st.tuples(*parts)


def regular(q) -> bool:
    return rigm.nearest_singularity(ARM, q)[1] >= 0.1


def T_of(q) -> np.ndarray:
    return ref.fkine(P, q)


def R_p(T: np.ndarray) -> tuple[tuple, tuple]:
    return tuple(map(tuple, T[:3, :3])), tuple(T[:3, 3])


pert = st.tuples(*[st.floats(-1.0, 1.0)] * 6)


@SET
@given(q=in_limits(), d=pert)
def test_rigm_6d_converges_from_nearby_starts(q, d) -> None:
    assume(regular(q))
    T = T_of(q)
    R, p = R_p(T)
    q0 = tuple(q[i] + d[i] * (3.0 if i == 1 else 0.1) for i in range(6))
    qs, status = rigm.solve(ARM, R, p, q0)
    assert status == rigm.CONVERGED, (q, q0, status)
    dp, dr = ref.pose_error(T_of(qs), T)
    assert dp <= 1e-3 and dr <= 1e-5, (dp, dr)
    assert ARM.within_limits(qs, 0.0)


@SET
@given(q=in_limits(), d=pert)
def test_rigm_position_only_converges(q, d) -> None:
    assume(regular(q))
    T = T_of(q)
    q0 = tuple(q[i] + d[i] * (5.0 if i == 1 else 0.2) for i in range(6))
    qs, status = rigm.solve(ARM, None, tuple(T[:3, 3]), q0, position_only=True)
    assert status == rigm.CONVERGED, (q, q0, status)
    assert np.linalg.norm(T_of(qs)[:3, 3] - T[:3, 3]) <= 1e-3
    assert ARM.within_limits(qs, 0.0)


@settings(max_examples=40, deadline=None)
@given(q0=in_limits(0.0, 0.0), x=st.floats(-250, 250), y=st.floats(-250, 250),
       z=st.floats(-150, 250), rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
       po=st.booleans())
def test_rigm_never_leaves_the_limits(q0, x, y, z, rpy, po) -> None:
    R = tuple(map(tuple, ref.rpy_to_R(*rpy)))
    qs, status = rigm.solve(ARM, R, (x, y, z), q0, position_only=po, max_iter=25)
    assert ARM.within_limits(qs, 0.0), (qs, status)
    assert status in (rigm.CONVERGED, rigm.NOT_CONVERGED) or status.startswith(
        (rigm.LIMIT, rigm.SINGULAR)), status
    if status == rigm.CONVERGED:
        dp, dr = ref.pose_error(T_of(qs), np.vstack([np.column_stack([R, (x, y, z)]), [0, 0, 0, 1]]))
        assert dp <= 1e-3 and (po or dr <= 1e-5)


AXES = [(i, s) for i in range(6) for s in (1.0, -1.0)]
TOL_MM, TOL_RAD = 1e-6, 1e-8     # held and done coordinates after the settling step, limit cuts too


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(q=in_limits(0.3, 4.0), axis=st.sampled_from(AXES), frame=st.sampled_from([jog.BASE, jog.TOOL]),
       steps=st.integers(1, 12))
# counterexamples hypothesis found. A Z jog cut at the l2 limit: the cut step is straight in
# joint space and landed 16 um off the line (5 um off the held Y)
@example(q=(0.0, 18.0, 1.1875, 0.0, 1.0, 0.0), axis=(2, 1.0), frame=jog.BASE, steps=3)
# into the wrist's slow zone: the slowed step (a scaled chord) lagged 1.3e-4 mm and the
# settling step was slowed too
@example(q=(0.0, 0.0, -1.0, 0.0, 0.203125, 0.0), axis=(2, 1.0), frame=jog.BASE, steps=5)
# steps capped at 2 mm of l2 (9e-3 mm off the line), then cut at the l2 limit
@example(q=(0.0, 11.0, -1.25, 0.0, 1.0, 0.0), axis=(2, -1.0), frame=jog.BASE, steps=6)
def test_jog_keeps_the_untouched_coordinates(q, axis, frame, steps) -> None:
    assume(rigm.nearest_singularity(ARM, q)[1] >= 0.2)
    i, sign = axis
    inc = [0.0] * 6
    inc[i] = sign * (0.5 if i < 3 else 0.005)
    J = jog.Jog(ARM)
    T0 = T_of(q)
    qc = q
    done = 0.0
    for _ in range(steps):
        qc, status, scale = J.cartesian(qc, tuple(inc), frame)
        assert ARM.within_limits(qc, 1e-12)
        if scale == 0.0:
            break
        done += scale
    qc, _, _ = J.cartesian(qc, (0.0,) * 6, frame)          # settle
    T = T_of(qc)
    R0 = T0[:3, :3]
    if i < 3:
        # translation by done * inc (base, or tool axes at the start), orientation held
        d = np.zeros(3)
        d[i] = sign * 0.5 * done
        want = T0[:3, 3] + (R0 @ d if frame == jog.TOOL else d)
        assert np.linalg.norm(T[:3, 3] - want) <= TOL_MM
        assert ref.rot_angle(R0.T @ T[:3, :3]) <= TOL_RAD
    else:
        # rotation about the tool point, the tool point held
        assert np.linalg.norm(T[:3, 3] - T0[:3, 3]) <= TOL_MM
        w = np.zeros(3)
        w[i - 3] = sign * 0.005 * done
        Rw = ref.rot_x(w[0]) @ ref.rot_y(w[1]) @ ref.rot_z(w[2])      # one axis: order is moot
        want = R0 @ Rw if frame == jog.TOOL else Rw @ R0
        assert ref.rot_angle(want.T @ T[:3, :3]) <= TOL_RAD


@settings(max_examples=30, deadline=None)
@given(q5=st.floats(0.5, 20.0), d=st.floats(0.001, 0.01))
def test_jog_towards_the_wrist_singularity_stops_before_it(q5, d) -> None:
    J = jog.Jog(ARM)
    q = ARM.to_internal((0, 0, 0, 0, q5, 0))
    start = abs(math.sin(q[4]))
    # a turn about x0 is done by q5 alone at this pose: it drives q5 to 0
    statuses = []
    for _ in range(2000):
        q, status, scale = J.cartesian(q, (0.0, 0.0, 0.0, -d, 0.0, 0.0))
        statuses.append(status)
        if scale == 0.0:
            break
    assert statuses[-1] == "singular:wrist", statuses[-5:]
    # never closer than the hard stop (or than where it started, if that was closer)
    assert abs(math.sin(q[4])) >= min(J.stop_at, start) - 1e-12
