"""Single precision: the boards' MicroPython floats are float32. Does the tool point survive?

Two views of the same question:
  * the reference DH chain (host/reference.py) evaluated in np.float32;
  * the firmware's OWN fk/ik formulas (firmware/kinematics.py, igm.py, rotation.py)
    executed with every intermediate a numpy.float32 scalar (tests/f32.py), q and poses fed
    in as float32 (checked: every output is np.float32).
The real single-precision interpreter runs the firmware's own tests (tests/fw, tests/fw/tol.py
and docs/float32.md give the error analysis); this file adds the large seeded sweeps.

Worst values seen (seeded: 2000 uniform configurations inside the limits plus 1299 at the
singular cases and at the limits, 3299 in all; numpy's float32 libm; errors vs the float64
reference at the same float32-representable q):
  reference DH chain in float32   tool point 2.5e-05 mm, rotation 2.0e-07 rad
  firmware fk in float32          tool point 1.7e-05 mm, R entries 1.8e-07
  firmware ik in float32, fk64    tool point 1.9e-05 mm; orientation 4.6e-05 rad (uniform)
So the tool POINT stays ~400x inside the 0.01 mm budget everywhere, singular cases included
(the tool point depends on q1, l2, q3 and the approach vector only, all well-conditioned).
Two problems this file found in the first kinematics (fixed; their tests below stay):
  * wrist near q5 = 0: q4 from column 3 and q6 from row 3 of 3R6 independently gave errors
    ~ eps / sin q5 (2.6 rad at q5 = 0 in float32); now q6 comes from q4 (the report's Paul
    step) and sin q5 < 1e-5 is treated as the degenerate case;
  * exact joint limits: a 1e-9 limit tolerance is below float32 resolution (ulp(22 mm) =
    1.9e-6 mm) and refused 79 of 150 poses at the limits; now branches within 1e-5 rad /
    1e-4 mm of a limit are accepted and snapped onto it.
"""
from __future__ import annotations

import json
import math

import f32
import kinematics as K64
import numpy as np
import pytest
from conftest import ROOT

from host import reference as ref

P = json.loads((ROOT / "shared_params.json").read_text())
F32 = np.float32
N_UNIFORM = 2000
BUDGET_MM = 0.01


@pytest.fixture(scope="module")
def kin32():
    """Private float32 copies of firmware/kinematics.py, igm.py and rotation.py (tests/f32.py)."""
    return f32.load("kinematics")


@pytest.fixture(scope="module")
def arm32(kin32):
    return f32.arm(kin32, P)


@pytest.fixture(scope="module")
def arm64():
    return K64.Arm(P)


def _is32(x) -> bool:
    return type(x) is F32 or x == 0.0     # an exact 0.0 literal (e.g. t5 = 0.0) is harmless


# ------------------------------------------------------------------ configurations
def _sets(arm64) -> dict[str, list[np.ndarray]]:
    """Seeded configurations: uniform inside the limits, and the awkward places."""
    rng = np.random.default_rng(20210614)
    lo, hi = np.array(arm64.lo), np.array(arm64.hi)

    def uni(n):
        return [rng.uniform(lo, hi) for _ in range(n)]

    out = {"uniform": uni(N_UNIFORM)}
    for q5 in (0.0, 1e-6, 1e-4, 1e-2):
        qs = uni(150)
        for q in qs:
            q[4] = q5 * rng.choice([-1.0, 1.0])
        out[f"q5={q5:g}"] = qs
    for q3 in (math.pi / 2, math.pi / 2 - 1e-4, -math.pi / 2):
        qs = uni(150)
        for q in qs:
            q[2] = q3
        out[f"q3={q3:.5f}"] = qs
    qs = uni(400)      # shoulder: wrist centre on z0 (l2 = -L3 cos q3 where |L3 cos q3| <= 22)
    out["shoulder"] = [q for q in qs if abs(64.0 * math.cos(q[2])) <= 22.0]
    for q in out["shoulder"]:
        q[1] = -64.0 * math.cos(q[2])
    out["limits"] = [np.where(rng.random(6) < 0.5, lo, hi) for _ in range(150)]
    return out


@pytest.fixture(scope="module")
def sets(arm64):
    return _sets(arm64)


def _q32(q) -> tuple:
    return tuple(F32(v) for v in q)


def _pose32(T) -> tuple:
    return (tuple(tuple(F32(x) for x in r) for r in T[:3, :3]), tuple(F32(x) for x in T[:3, 3]))


def _wrapped_max(a, b) -> float:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    for i in (0, 2, 3, 4, 5):
        d[i] = (d[i] + math.pi) % (2 * math.pi) - math.pi
    return float(np.max(np.abs(d)))


# ------------------------------------------------------------------ tests
def test_reference_dh_chain_in_float32(sets) -> None:
    worst_p = worst_r = 0.0
    n = 0
    for qs in sets.values():
        for q in qs:
            q32 = np.asarray(q, dtype=F32)
            T32 = ref.fkine(P, q32, dtype=F32)
            assert T32.dtype == F32
            dp, dr = ref.pose_error(T32, ref.fkine(P, q32.astype(float)))
            worst_p, worst_r = max(worst_p, dp), max(worst_r, dr)
            n += 1
    assert n >= 1000
    assert worst_p <= BUDGET_MM, f"float32 DH chain: worst tool point {worst_p:.3g} mm over {n} poses"
    assert worst_r <= 1e-5, f"worst rotation {worst_r:.3g} rad"


def test_firmware_fk_in_float32(arm32, sets) -> None:
    """fk's own formulas in float32 vs the float64 reference at the same (float32) q."""
    worst_p = worst_r = 0.0
    where = ""
    n = 0
    for name, qs in sets.items():
        for q in qs:
            q32 = _q32(q)
            R, p = arm32.fk(q32)
            assert all(type(x) is F32 for x in p) and all(type(x) is F32 for r in R for x in r), \
                "fk leaked out of float32"
            T = ref.fkine(P, [float(v) for v in q32])
            dp = float(np.linalg.norm(np.array(p, dtype=float) - T[:3, 3]))
            dr = float(np.max(np.abs(np.array(R, dtype=float) - T[:3, :3])))
            if dp > worst_p:
                worst_p, where = dp, f"{name} q={[float(v) for v in q32]}"
            worst_r = max(worst_r, dr)
            n += 1
    assert n >= 1000
    assert worst_p <= BUDGET_MM, f"float32 fk: worst tool point {worst_p:.3g} mm at {where}"
    assert worst_r <= 1e-5, f"float32 fk: worst R entry {worst_r:.3g}"


def test_firmware_ik_in_float32_then_fk_in_float64(arm32, arm64, sets) -> None:
    """ik in float32 on the float32-rounded pose; each solution, taken to float64, put
    through the float64 reference DGM, lands the tool point within 0.01 mm. Away from the
    singular cases every pose float64 ik solves is solved in float32 too, and the
    generating q is among the solutions."""
    worst_p = 0.0
    where = ""
    n = 0
    unsolved = []
    for name, qs in sets.items():
        for q in qs:
            q32 = _q32(q)
            q64 = [float(v) for v in q32]
            T = ref.fkine(P, q64)
            R32, p32 = _pose32(T)
            sols = arm32.ik(R32, p32)
            for s in sols:
                assert all(_is32(x) for x in s), f"ik leaked out of float32: {s}"
                dp = ref.pose_error(ref.fkine(P, [float(x) for x in s]), T)[0]
                if dp > worst_p:
                    worst_p, where = dp, f"{name} q={q64}"
            n += 1
            if name == "uniform":
                c3, s5, rho = arm64.singularity_factors(q64)
                generic = abs(c3) > 1e-2 and abs(s5) > 1e-2 and abs(rho) > 1e-3
                if generic and not any(_wrapped_max(s, q64) < 1e-3 for s in sols):
                    unsolved.append((q64, sols))
    assert n >= 1000
    assert worst_p <= BUDGET_MM, f"float32 ik: worst tool point {worst_p:.3g} mm at {where}"
    assert not unsolved, f"{len(unsolved)} generic poses lost in float32, e.g. {unsolved[0]}"


def test_firmware_ik_float32_orientation_near_wrist_singularity(arm32, sets) -> None:
    worst = 0.0
    for name in ("q5=0", "q5=1e-06", "q5=0.0001"):
        for q in sets[name]:
            T = ref.fkine(P, [float(v) for v in _q32(q)])
            for s in arm32.ik(*_pose32(T)):
                worst = max(worst, ref.pose_error(ref.fkine(P, [float(x) for x in s]), T)[1])
    # measured with the firmware of 7e6a25f: 2.6 rad (q5 = 0), 0.091 (1e-6), 8.7e-4 (1e-4)
    assert worst <= 1e-3, f"float32 ik orientation error near q5 = 0: {worst:.3g} rad"


def test_firmware_ik_float32_solves_poses_at_the_joint_limits(arm32, sets) -> None:
    lost = 0
    for q in sets["limits"]:
        T = ref.fkine(P, [float(v) for v in _q32(q)])
        if not arm32.ik(*_pose32(T)):
            lost += 1
    # measured with the firmware of 7e6a25f: 79 of 150 lost (0 in float64)
    assert lost == 0, f"{lost} of {len(sets['limits'])} poses at the joint limits lost in float32"


def test_float64_solves_the_limit_poses(arm64, sets) -> None:
    """The float64 counterpart of the test above: the same poses all solve."""
    for q in sets["limits"]:
        T = ref.fkine(P, list(q))
        R = tuple(tuple(map(float, r)) for r in T[:3, :3])
        assert arm64.ik(R, tuple(map(float, T[:3, 3]))), list(q)
