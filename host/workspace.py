"""Workspace of the tool point: Monte-Carlo volume within the joint limits, and a picture.

Hit-or-miss Monte Carlo: points drawn uniformly in the cylinder that bounds every reach
(radius max|l2| + L3 + L4 about z0, heights L1 +- (L3 + L4)); each point is tested for
reachability exactly (to a grid-plus-zoom search, see below) and the volume is the
cylinder's times the hit fraction, with a 95 % Wilson confidence interval.

Reachability of a point x, using the arm's structure (joint 1 turns everything about z0,
the wrist is spherical): for a choice of q1 and q3, x fixes everything else in closed form.
In the arm's vertical plane at q1 (radial e_r = z1, tangential e_t = z2) x has components
(X_r, X_t, X_z); the tool sits L4 from the wrist centre W = rho e_r + (L1 + L3 sin q3) z0,
so X_t = L4 sin q4 sin q5, the in-plane offset d = (X_r - rho, X_z - L1 - L3 sin q3) has
length sqrt(L4^2 - X_t^2) (two signs for its radial part), which gives rho, hence l2 =
rho - L3 cos q3, and the tool direction in frame 3, (cos q4 sin q5, sin q4 sin q5, cos q5),
gives q4, q5 (two branches). x is reachable if some (q1, q3, branch) puts l2, q4, q5 within
their limits. The search over (q1, q3) is a grid over the windows where |X_t| <= L4 and
|d_z| <= L4, then a zoom around the best cell of the constraint violation (mm), so thin
slivers near the boundary are not missed.

The report estimated 9687 cm^3 from two half ellipsoids (a = b = 14 cm, c = 16.6 and 7 cm),
ignoring the joint limits. `python -m host workspace` prints ours.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

REPORT_ELLIPSOID_CM3 = 4.0 / 3.0 * math.pi * 14.0 * 14.0 * (16.6 + 7.0) / 2.0   # 9687 cm^3
Z95 = 1.959963984540054


@dataclass
class Estimate:
    volume_cm3: float
    ci95_cm3: tuple[float, float]
    samples: int
    hits: int
    bound_cm3: float
    seed: int | None
    points: np.ndarray          # the first sampled points (mm), at most estimate()'s keep, (n, 3)
    reachable: np.ndarray       # bool per point

    def as_json(self) -> dict[str, Any]:
        return {"volume_cm3": round(float(self.volume_cm3), 1),
                "ci95_cm3": [round(float(self.ci95_cm3[0]), 1), round(float(self.ci95_cm3[1]), 1)],
                "samples": self.samples, "hits": self.hits,
                "bound_cm3": round(float(self.bound_cm3), 1), "seed": self.seed,
                "report_ellipsoid_cm3": round(REPORT_ELLIPSOID_CM3, 1)}


class Geometry:
    """The numbers the test needs, from a kinematics.Arm (limits in rad and mm)."""

    def __init__(self, arm: Any) -> None:
        self.L1, self.L3, self.L4, self.d2 = arm.L1, arm.L3, arm.L4, arm.d2
        self.lo = np.array(arm.lo, dtype=float)
        self.hi = np.array(arm.hi, dtype=float)
        rho_max = max(abs(self.lo[1] + self.d2), abs(self.hi[1] + self.d2)) + self.L3
        self.r_max = rho_max + self.L4
        self.z_lo = self.L1 - self.L3 - self.L4
        self.z_hi = self.L1 + self.L3 + self.L4

    @property
    def bound_mm3(self) -> float:
        return math.pi * self.r_max ** 2 * (self.z_hi - self.z_lo)


def _excess(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """How far an angle (rad) is outside [lo, hi], wrapping by 2 pi where that helps."""
    best = np.maximum(lo - v, v - hi)
    for k in (-1.0, 1.0):
        w = v + 2.0 * math.pi * k
        best = np.minimum(best, np.maximum(lo - w, w - hi))
    return np.maximum(best, 0.0)


def violation(g: Geometry, x: np.ndarray, q1: np.ndarray, q3: np.ndarray,
              want_q: bool = False) -> Any:
    """Smallest constraint violation (mm; <= 0 means reachable) of the point(s) x with joint
    1 and 3 at q1, q3, over the two signs of the radial offset and the two wrist branches.
    x: (..., 3); q1, q3 broadcast against x[..., 0]. want_q: also return (l2, q4, q5) of the
    best branch, which with q1, q3 (and any q6) put the tool at x when the violation is 0."""
    L1, L3, L4 = g.L1, g.L3, g.L4
    c1, s1 = np.cos(q1), np.sin(q1)
    c3, s3 = np.cos(q3), np.sin(q3)
    X, Y, Z = x[..., 0], x[..., 1], x[..., 2]
    Xt = X * c1 + Y * s1                     # along z2 = (c1, s1, 0)
    Xr = -X * s1 + Y * c1                    # along z1 = (-s1, c1, 0)
    v1 = np.abs(Xt) - L4
    rp2 = np.maximum(L4 * L4 - Xt * Xt, 0.0)
    dz = Z - L1 - L3 * s3
    v2 = np.abs(dz) - np.sqrt(rp2)
    h = np.sqrt(np.maximum(rp2 - dz * dz, 0.0))
    t = np.clip(Xt / L4, -1.0, 1.0)
    e1 = np.maximum(g.lo[0] - q1, q1 - g.hi[0])
    e3 = np.maximum(g.lo[2] - q3, q3 - g.hi[2])
    best = None
    bq = None
    for b in (1.0, -1.0):
        dr = b * h
        l2 = Xr - dr - L3 * c3 - g.d2
        v3 = np.maximum(g.lo[1] - l2, l2 - g.hi[1])
        A = (-s3 * dr + c3 * dz) / L4
        C = np.clip((c3 * dr + s3 * dz) / L4, -1.0, 1.0)
        q5 = np.arccos(C)
        for sgn in (1.0, -1.0):
            q4 = np.arctan2(sgn * t, sgn * A)
            e = np.maximum(_excess(q4, g.lo[3], g.hi[3]), _excess(sgn * q5, g.lo[4], g.hi[4]))
            v = np.maximum(np.maximum(v1, v2), np.maximum(v3, L4 * e))
            if best is None:
                best = v
                if want_q:
                    bq = [np.broadcast_to(a, v.shape).copy() for a in (l2, q4, sgn * q5)]
            else:
                if want_q:
                    m = v < best
                    for a, new_ in zip(bq, (l2, q4, sgn * q5)):
                        np.copyto(a, np.broadcast_to(new_, v.shape), where=m)
                best = np.minimum(best, v)
    # q1 and q3 themselves (the zoom may step outside their ranges)
    best = np.maximum(best, L4 * np.maximum(np.maximum(e1, e3), 0.0))
    return (best, *bq) if want_q else best


def _windows(g: Geometry, x: np.ndarray, n1: int, n3: int) -> tuple[np.ndarray, np.ndarray]:
    """Grids of q1 (n, 2 n1) and q3 (n, 2 n3) over the windows where a solution can be."""
    n = x.shape[0]
    r = np.hypot(x[:, 0], x[:, 1])
    phi = np.arctan2(x[:, 1], x[:, 0])
    # |X_t| = r |cos(phi - q1)| <= L4: q1 = phi - (+-90 deg + [-delta, delta])
    delta = np.arcsin(np.clip(g.L4 / np.maximum(r, 1e-9), 0.0, 1.0))
    u = (np.arange(n1) + 0.5) / n1 * 2.0 - 1.0                 # (-1, 1)
    q1 = np.concatenate([phi[:, None] - math.pi / 2 + delta[:, None] * u,
                         phi[:, None] + math.pi / 2 + delta[:, None] * u], axis=1)
    q1 = (q1 + math.pi) % (2 * math.pi) - math.pi
    q1 = np.clip(q1, g.lo[0], g.hi[0])
    # |d_z| <= L4: sin q3 within [(z - L1 - L4) / L3, (z - L1 + L4) / L3]
    s_lo = np.clip((x[:, 2] - g.L1 - g.L4) / g.L3, -1.0, 1.0)
    s_hi = np.clip((x[:, 2] - g.L1 + g.L4) / g.L3, -1.0, 1.0)
    a_lo, a_hi = np.arcsin(s_lo), np.arcsin(s_hi)
    v = (np.arange(n3) + 0.5) / n3
    front = a_lo[:, None] + (a_hi - a_lo)[:, None] * v          # cos q3 >= 0
    back = math.pi - front                                      # the mirror, cos q3 <= 0
    back = (back + math.pi) % (2 * math.pi) - math.pi
    q3 = np.clip(np.concatenate([front, back], axis=1), g.lo[2], g.hi[2])
    assert q1.shape == (n, 2 * n1) and q3.shape == (n, 2 * n3)
    return q1, q3


def reachable(g: Geometry, x: np.ndarray, n1: int = 12, n3: int = 12, zoom: int = 5,
              tol_mm: float = 1e-6, return_q: bool = False) -> Any:
    """Boolean per point of x (n, 3), mm: can the tool point get there within the limits.
    return_q: also return an (n, 6) array of configurations (rad, mm; q6 = 0) that reach
    the reachable points (rows of the others are the best tried, not valid)."""
    x = np.asarray(x, dtype=float)
    q1g, q3g = _windows(g, x, n1, n3)
    xs = x[:, None, None, :]
    v = violation(g, xs, q1g[:, :, None], q3g[:, None, :])          # (n, 2 n1, 2 n3)
    flat = v.reshape(len(x), -1)
    k = np.argmin(flat, axis=1)
    best = flat[np.arange(len(x)), k]
    i1, i3 = np.unravel_index(k, v.shape[1:])
    c1 = q1g[np.arange(len(x)), i1]
    c3 = q3g[np.arange(len(x)), i3]
    # zoom on the best cell of every point still unresolved but close (within 5 mm)
    todo = (best > tol_mm) & (best < 5.0)
    r = np.hypot(x[:, 0], x[:, 1])
    # zoom half-widths: 1.5 grid cells to start with
    s1 = 3.0 * np.arcsin(np.clip(g.L4 / np.maximum(r, 1e-9), 0.0, 1.0)) / n1 + 1e-3
    s3 = np.full(len(x), 1.5 * math.pi / n3)
    if zoom and todo.any():
        idx = np.nonzero(todo)[0]
        c1z, c3z, b = c1[idx], c3[idx], best[idx]
        h1, h3 = s1[idx], s3[idx]
        xz = x[idx][:, None, None, :]
        off = np.linspace(-1.0, 1.0, 9)
        for _ in range(zoom):
            g1 = c1z[:, None] + h1[:, None] * off
            g3 = c3z[:, None] + h3[:, None] * off
            vz = violation(g, xz, g1[:, :, None], g3[:, None, :]).reshape(len(idx), -1)
            kz = np.argmin(vz, axis=1)
            bz = vz[np.arange(len(idx)), kz]
            j1, j3 = np.unravel_index(kz, (9, 9))
            better = bz < b
            c1z = np.where(better, g1[np.arange(len(idx)), j1], c1z)
            c3z = np.where(better, g3[np.arange(len(idx)), j3], c3z)
            b = np.minimum(b, bz)
            h1, h3 = h1 / 2.5, h3 / 2.5
        best[idx] = b
        c1[idx] = c1z
        c3[idx] = c3z
    ok = best <= tol_mm
    if not return_q:
        return ok
    _, l2, q4, q5 = violation(g, x, c1, c3, want_q=True)
    return ok, np.stack([c1, l2, c3, q4, q5, np.zeros(len(x))], axis=1)


def sample_cylinder(g: Geometry, n: int, rng: np.random.Generator) -> np.ndarray:
    r = g.r_max * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2.0 * math.pi
    z = g.z_lo + (g.z_hi - g.z_lo) * rng.random(n)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def estimate(arm: Any, samples: int = 20000, seed: int | None = 0, chunk: int = 400,
             keep: int = 100_000, **kw: Any) -> Estimate:
    """Monte-Carlo volume (cm^3) of the tool point's reachable set, 95 % CI; seedable.
    Memory stays bounded: points are drawn keep at a time and the first keep are kept
    (Estimate.points, for the picture)."""
    if samples <= 0:
        raise ValueError("samples must be > 0")
    g = Geometry(arm)
    rng = np.random.default_rng(seed)
    hits = 0
    kept: list[tuple[np.ndarray, np.ndarray]] = []
    for start in range(0, samples, keep):
        pts = sample_cylinder(g, min(keep, samples - start), rng)
        ok = np.zeros(len(pts), dtype=bool)
        for i in range(0, len(pts), chunk):
            ok[i:i + chunk] = reachable(g, pts[i:i + chunk], **kw)
        hits += int(ok.sum())
        if not kept:
            kept.append((pts, ok))
    bound = g.bound_mm3 / 1000.0
    lo, hi = wilson(hits, samples)
    return Estimate(float(bound * hits / samples), (float(bound * lo), float(bound * hi)), samples,
                    hits, float(bound), seed, kept[0][0], kept[0][1])


def slice_grid(g: Geometry, axis: int, value: float, step: float = 2.0) -> tuple[np.ndarray, ...]:
    """Reachability on a grid of the plane where coordinate `axis` (0 x, 2 z) = value (mm):
    (u, v, ok) with ok[j, i] for the point (u[i], v[j]) (u, v: y and z, or x and y)."""
    r = g.r_max
    u = np.arange(-r, r + 1e-9, step)
    v = np.arange(g.z_lo, g.z_hi + 1e-9, step) if axis == 0 else u.copy()
    U, V = np.meshgrid(u, v)
    if axis == 0:
        pts = np.stack([np.full(U.size, value), U.ravel(), V.ravel()], axis=1)
    else:
        pts = np.stack([U.ravel(), V.ravel(), np.full(U.size, value)], axis=1)
    ok = np.zeros(len(pts), dtype=bool)
    for i in range(0, len(pts), 400):
        ok[i:i + 400] = reachable(g, pts[i:i + 400])
    return u, v, ok.reshape(U.shape)


def plot(est: Estimate, path: str, title: str = "", arm: Any = None, step: float = 2.0) -> None:
    """Save a picture: the reachable sample points in 3-D and, given the arm, the vertical
    slice x0 = 0 and the horizontal slice z0 = L1 on a grid of step mm."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts, ok = est.points, est.reachable
    panels = 3 if arm is not None else 1
    fig = plt.figure(figsize=(5.2 * panels, 5))
    ax = fig.add_subplot(1, panels, 1, projection="3d")
    hit = pts[ok]
    if len(hit) > 6000:
        hit = hit[np.linspace(0, len(hit) - 1, 6000).astype(int)]
    ax.scatter(hit[:, 0], hit[:, 1], hit[:, 2], s=1, c=hit[:, 2], cmap="viridis")
    ax.set_xlabel("x0 (mm)")
    ax.set_ylabel("y0 (mm)")
    ax.set_zlabel("z0 (mm)")
    ax.set_title("reachable sample points")
    if arm is not None:
        g = Geometry(arm)
        for k, (axis, value, lab) in enumerate(((0, 0.0, ("y0", "z0", "slice x0 = 0")),
                                                (2, g.L1, ("x0", "y0", "slice z0 = L1 = %g" % g.L1)))):
            u, v, grid = slice_grid(g, axis, value, step)
            a2 = fig.add_subplot(1, panels, 2 + k)
            a2.imshow(grid, origin="lower", extent=(u[0], u[-1], v[0], v[-1]), cmap="Blues",
                      vmin=0, vmax=1.4, interpolation="nearest")
            a2.plot([0], [g.L1 if axis == 0 else 0.0], "k+", ms=10)
            a2.set_xlabel(lab[0] + " (mm)")
            a2.set_ylabel(lab[1] + " (mm)")
            a2.set_title(lab[2] + " (+: joint 1 axis / base)")
    fig.suptitle(title or ("workspace: %.0f cm^3 (95%% CI %.0f-%.0f), %d samples"
                           % (est.volume_cm3, est.ci95_cm3[0], est.ci95_cm3[1], est.samples)))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
