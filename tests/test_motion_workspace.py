"""host/workspace.py: reproducible Monte Carlo, membership checked independently."""
from __future__ import annotations

import json

import kinematics
import numpy as np
import params as fw_params
from conftest import ROOT
from fwtest import report_params

from host import reference as ref
from host import workspace as ws

P = fw_params.validate(json.loads((ROOT / "shared_params.json").read_text()))
ARM = kinematics.Arm(P)
REPORT_ARM = kinematics.Arm(report_params(P))


def test_reproducible_with_a_seed() -> None:
    a = ws.estimate(ARM, samples=1500, seed=7)
    b = ws.estimate(ARM, samples=1500, seed=7)
    c = ws.estimate(ARM, samples=1500, seed=8)
    assert a.as_json() == b.as_json()
    assert (a.points == b.points).all() and (a.reachable == b.reachable).all()
    assert c.as_json() != a.as_json()
    lo, hi = a.ci95_cm3
    assert lo < a.volume_cm3 < hi
    assert abs(a.bound_cm3 - np.pi * 14.0 ** 2 * 23.6) < 1e-6      # r 140 mm, z -70..166 mm


def test_fk_points_are_reachable_and_witnesses_reach_the_points() -> None:
    rng = np.random.default_rng(3)
    g = ws.Geometry(ARM)
    qs = np.column_stack([rng.uniform(ARM.lo[i], ARM.hi[i], 800) for i in range(6)])
    pts = np.array([ref.fkine(P, q)[:3, 3] for q in qs])
    assert ws.reachable(g, pts).all()
    x = ws.sample_cylinder(g, 1500, rng)
    ok, wq = ws.reachable(g, x, return_q=True)
    assert 0.2 < ok.mean() < 0.7
    for i in np.nonzero(ok)[0][:300]:
        assert ARM.within_limits(tuple(wq[i]), 1e-9)
        assert np.linalg.norm(ref.fkine(P, wq[i])[:3, 3] - x[i]) < 1e-6


def test_report_limits_match_an_independent_criterion() -> None:
    """With free revolute joints the tool reaches x iff some wrist centre W of the solid of
    revolution {(|l2 + L3 cos q3|, L1 + L3 sin q3)} lies at distance L4 from x, i.e. the
    nearest and farthest points of that circle about z0 bracket L4."""
    g = ws.Geometry(REPORT_ARM)
    x = ws.sample_cylinder(g, 1200, np.random.default_rng(11))
    ok = ws.reachable(g, x)
    l2 = np.linspace(-22, 22, 111)
    q3 = np.linspace(-np.pi, np.pi, 721)
    L2, Q3 = np.meshgrid(l2, q3)
    rho = np.abs(L2 + 64.0 * np.cos(Q3)).ravel()
    h = (48.0 + 64.0 * np.sin(Q3)).ravel()
    ind = np.zeros(len(x), dtype=bool)
    for i in range(0, len(x), 100):
        r = np.hypot(x[i:i + 100, 0], x[i:i + 100, 1])[:, None]
        dz2 = (x[i:i + 100, 2][:, None] - h) ** 2
        ind[i:i + 100] = (((r - rho) ** 2 + dz2 <= 54.0 ** 2)
                          & ((r + rho) ** 2 + dz2 >= 54.0 ** 2)).any(axis=1)
    # the independent grid may miss the thinnest slivers: allow 2 in 1200
    assert (ok != ind).sum() <= 2, (ok != ind).sum()
    assert (ind & ~ok).sum() <= 2


def test_default_limits_are_smaller_than_the_report_limits_and_wilson() -> None:
    a = ws.estimate(ARM, samples=1500, seed=1)
    b = ws.estimate(REPORT_ARM, samples=1500, seed=1)
    assert a.volume_cm3 < b.volume_cm3
    assert (a.reachable <= b.reachable).all()         # same points: a subset
    lo, hi = ws.wilson(50, 100)
    assert abs(lo - 0.4038) < 1e-3 and abs(hi - 0.5962) < 1e-3
    assert ws.wilson(0, 10)[0] == 0.0 and abs(ws.wilson(10, 10)[1] - 1.0) < 1e-12


def test_plot_writes_a_png(tmp_path) -> None:
    est = ws.estimate(ARM, samples=400, seed=0)
    f = tmp_path / "ws.png"
    ws.plot(est, str(f))
    assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
