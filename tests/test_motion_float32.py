"""The motion math in single precision, as the boards run it (rp2 / esp32 floats are float32).

As tests/test_float32.py does for the kinematics: private float32 copies of rotation.py,
kinematics.py, igm.py, rigm.py, jog.py and statics.py (tests/f32.py), inputs fed in as
float32. Results are checked with the float64
reference. Seen: RIGM converges as in double (same iterations) to the same 1e-3 mm /
1e-5 rad; a jog holds the untouched coordinates within 1e-4 mm / 2e-6 rad; the report's
torque comes out at 2.593 kgf cm.
"""
from __future__ import annotations

import json
import warnings

import f32
import kinematics as K64
import numpy as np
import pytest
import rigm as R64
from conftest import ROOT

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
F32 = np.float32


@pytest.fixture(scope="module")
def m32():
    """Float32 copies of rotation, kinematics, igm, rigm, jog and statics (tests/f32.py)."""
    mods = f32.load("kinematics", "rigm", "jog", "statics")
    mods.arm = f32.arm(mods, P)
    return mods


def _pose32(q):
    T = ref.fkine(P, q)
    return tuple(tuple(F32(x) for x in row) for row in T[:3, :3]), tuple(F32(x) for x in T[:3, 3]), T


def test_rigm_converges_in_single_precision(m32):
    a64 = K64.Arm(P)
    rng = np.random.default_rng(5)
    done = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)      # no float32 overflow anywhere
        while done < 120:
            q = tuple(rng.uniform(a64.lo[i], a64.hi[i]) for i in range(6))
            if R64.nearest_singularity(a64, q)[1] < 0.1:
                continue
            done += 1
            R, p, T = _pose32(q)
            q0 = tuple(F32(q[i] + rng.uniform(-1, 1) * (3.0 if i == 1 else 0.1)) for i in range(6))
            for po in (False, True):
                qs, status = m32.rigm.solve(m32.arm, None if po else R, p, q0, position_only=po)
                assert status == "converged", (q, status)
                assert all(type(x) is F32 or x == 0.0 for x in qs)
                q64 = [float(x) for x in qs]
                assert a64.within_limits(q64, 1e-5)
                dp, dr = ref.pose_error(ref.fkine(P, q64), T)
                assert dp <= 1.5e-3, dp
                if not po:
                    assert dr <= 1.5e-5, dr


def test_jog_holds_coordinates_in_single_precision(m32):
    J = m32.jog.Jog(m32.arm)
    q = tuple(F32(v) for v in K64.Arm(P).to_internal((10, 5, 20, -30, 40, 10)))
    T0 = ref.fkine(P, [float(x) for x in q])
    inc = (F32(0.5), F32(0.0), F32(0.0), F32(0.0), F32(0.0), F32(0.0))
    for _ in range(40):
        q, status, scale = J.cartesian(q, inc)
        assert status == "ok"
        assert all(type(x) is F32 for x in q)
        T = ref.fkine(P, [float(x) for x in q])
        assert abs(T[1, 3] - T0[1, 3]) < 1e-4 and abs(T[2, 3] - T0[2, 3]) < 1e-4
        assert ref.rot_angle(T0[:3, :3].T @ T[:3, :3]) < 2e-6
    assert abs(T[0, 3] - T0[0, 3] - 20.0) < 1e-3


def test_golden_torque_in_single_precision(m32):
    st = m32.statics.Statics(m32.arm, P)
    q = tuple(F32(v) for v in (0.0, 22.0, 0.0, 0.0, 0.0, 0.0))
    tau = st.torques(q, load_kg=F32(0.2))
    kg = m32.statics.to_kgfcm(tau)
    # joint 3's figure is computed in float32; joints 1 and 2 are the literal 0.0 (gravity
    # has no moment about z0 and does not load the horizontal l2: the report's Q1 = Q2 = 0)
    assert type(tau[2]) is F32 and type(kg[2]) is F32, (type(tau[2]), type(kg[2]))
    assert all(type(t) is F32 for t in tau[2:]), [type(t) for t in tau]
    assert tau[0] == 0.0 and tau[1] == 0.0
    assert abs(float(kg[2]) - 2.5926) < 1e-3
