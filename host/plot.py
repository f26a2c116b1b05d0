"""Pictures of the arm: its links and frames in 3D (as the report's GUI draws them) and lines.

Pure plotting functions on matplotlib Figure objects (no pyplot, no global state, no display
needed); only show_*() and LiveView open a window, and only when a display exists.

Joint values: by default q is in the firmware's internal units (rad, l2 in mm), as
kinematics.Arm takes them; pass deg=True to give user units (degrees, l2 in mm).

    >>> from host.plot import save_pose_png, pose_png_bytes
    >>> save_pose_png(arm, (0, 0, 0, 0, 0, 0), "pose.png")           # 800 x 600 px
    >>> png = pose_png_bytes(arm, (10, 5, -20, 30, 40, -50), deg=True)  # a console snapshot

What a pose picture shows: segments between the frame origins 0..6 (0-1 the column L1,
1-2 the prismatic joint's extension l2 along z1 drawn thick in amber over a grey rail that
spans its range, 3-4 the link L3 along z3, 5-6 the link L4 along z5; origins 1, 2, 3 coincide
at l2 = 0 and so do 4 and 5), an RGB triad (x red, y green, z blue) at each frame, the base
disc, the tool point, equal scaling on the three axes and a title with q, the tool position
and its roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
"""
from __future__ import annotations

import io
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

_FIRMWARE = Path(__file__).resolve().parent.parent / "firmware"
if str(_FIRMWARE) not in sys.path:
    sys.path.insert(0, str(_FIRMWARE))

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

import rotation  # noqa: E402  (firmware module)

DEG = math.pi / 180.0

# colours (tests look for LINK_COLOR and PRISMATIC_COLOR in the pixels)
LINK_COLOR = "#1f3f8f"        # the links between frame origins
PRISMATIC_COLOR = "#f0a000"   # l2's extension along z1
RAIL_COLOR = "#c8c8c8"        # l2's range along z1
BASE_COLOR = "#7a7a7a"
JOINT_COLOR = "#202020"
TOOL_COLOR = "#d01c8b"        # the tool point
PATH_COLOR = "#e0218a"        # a line's tool path
GHOST_ALPHA = 0.35            # the arm at a line's start
AXIS_COLORS = ("#e41a1c", "#2ca02c", "#1f77ff")   # x, y, z triads
TRIAD_MM = 15.0

DEFAULT_POSE_SIZE = (800, 600)
DEFAULT_LINE_SIZE = (1280, 640)
DEFAULT_DPI = 100

Q_LABELS = ("q1", "l2", "q3", "q4", "q5", "q6")


# ---------------------------------------------------------------------- geometry
def _internal(arm, q, deg: bool) -> tuple:
    q = tuple(float(v) for v in q)
    if len(q) != 6:
        raise ValueError(f"expected 6 joint values, got {len(q)}")
    return arm.to_internal(q) if deg else q


def origins(arm, q, deg: bool = False) -> np.ndarray:
    """The frame origins 0..6 (7 x 3 array, mm, base frame)."""
    return np.array([p for _, p in arm.frames(_internal(arm, q, deg))], dtype=float)


def tool_pose(arm, q, deg: bool = False) -> tuple[tuple, tuple, tuple]:
    """(p mm, rpy degrees, q in user units) of the tool frame."""
    qi = _internal(arm, q, deg)
    R, p = arm.fk(qi)
    rpy = tuple(a / DEG for a in rotation.R_to_rpy(R))
    return tuple(p), rpy, tuple(arm.to_user(qi))


def _fmt(v: float, nd: int = 1) -> str:
    s = f"{v:.{nd}f}"
    return "0." + "0" * nd if s in ("-0." + "0" * nd,) else s


def pose_title(arm, q, deg: bool = False) -> str:
    """Two lines: q (deg, l2 mm) and the tool position (mm) and RPY (deg)."""
    p, rpy, qu = tool_pose(arm, q, deg)
    qs = ", ".join(_fmt(v) + (" mm" if arm.sigma[i] else "\u00b0") for i, v in enumerate(qu))
    text = (f"q = ({qs})\n"
            f"tool p = ({', '.join(_fmt(v) for v in p)}) mm   "
            f"RPY = ({', '.join(_fmt(v) for v in rpy)})\u00b0")
    j = arm.limit_violation(_internal(arm, q, deg))
    if j >= 0:
        text += f"   [{arm.names[j]} outside its limits]"
    return text


def _groups(P: np.ndarray, tol: float = 0.5) -> list[list[int]]:
    """Frame indices grouped by coincident origins (within tol mm), in order."""
    out: list[list[int]] = []
    for k in range(len(P)):
        for g in out:
            if np.linalg.norm(P[g[0]] - P[k]) < tol:
                g.append(k)
                break
        else:
            out.append([k])
    return out


# ---------------------------------------------------------------------- drawing
def _fit_limits(ax, pts: np.ndarray, margin: float = 8.0, min_span: float = 70.0,
                zoom: float | None = None) -> None:
    """Limits around pts with the same scale on x, y and z (the box takes the data's
    proportions, each side at least min_span mm). zoom None: larger for a flat box (which
    leaves room above and below) than for a tall one (which would be clipped)."""
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    c = 0.5 * (lo + hi)
    half = np.maximum(0.5 * (hi - lo), 0.5 * min_span)
    ax.set_xlim(c[0] - half[0], c[0] + half[0])
    ax.set_ylim(c[1] - half[1], c[1] + half[1])
    ax.set_zlim(c[2] - half[2], c[2] + half[2])
    if zoom is None:
        zoom = 1.15 if half[2] <= max(half[0], half[1]) else 1.0
    ax.set_box_aspect(tuple(half), zoom=zoom)


def _seg(ax, a, b, **kw):
    return ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], **kw)


def _base(ax, radius: float = 22.0, alpha: float = 1.0) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * math.pi, 40)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)], axis=1)
    poly = Poly3DCollection([ring], facecolor=BASE_COLOR, edgecolor="#404040",
                            alpha=0.45 * alpha, linewidths=0.8)
    ax.add_collection3d(poly)
    return ring


def draw_arm(ax, arm, q, deg: bool = False, frames: Any = True, triad_mm: float = TRIAD_MM,
             alpha: float = 1.0, labels: bool = True, base: bool = True,
             link_color: str = LINK_COLOR, linewidth: float = 4.0) -> np.ndarray:
    """Draw the arm at q into a 3D axes without touching limits or title.

    frames: True (a triad at every frame), "tool" (only frame 6) or False.
    Returns every point drawn (N x 3, mm) so callers can fit the view.
    """
    qi = _internal(arm, q, deg)
    F = arm.frames(qi)
    P = np.array([p for _, p in F], dtype=float)
    drawn = [P]
    if base:
        drawn.append(_base(ax, alpha=alpha))
    # the prismatic joint: its rail (range of l2 along z1) and its extension from origin 1
    R1 = F[1][0]
    z1 = np.array([R1[0][2], R1[1][2], R1[2][2]])
    lo = arm.lo[1] + arm.d2
    hi = arm.hi[1] + arm.d2
    rail = (P[1] + lo * z1, P[1] + hi * z1)
    _seg(ax, rail[0], rail[1], color=RAIL_COLOR, linewidth=linewidth + 5.0, alpha=alpha,
         solid_capstyle="butt", zorder=1)
    drawn.append(np.array(rail))
    # links between origins; 1-2 is the prismatic extension
    for k in range(6):
        a, b = P[k], P[k + 1]
        if np.linalg.norm(b - a) < 1e-9:
            continue
        if k == 1:
            _seg(ax, a, b, color=PRISMATIC_COLOR, linewidth=linewidth + 3.0, alpha=alpha,
                 solid_capstyle="butt", zorder=3)
        else:
            _seg(ax, a, b, color=link_color, linewidth=linewidth, alpha=alpha,
                 solid_capstyle="round", zorder=3)
    ax.scatter(P[:6, 0], P[:6, 1], P[:6, 2], s=22, color=JOINT_COLOR, alpha=alpha,
               depthshade=False, zorder=4)
    ax.scatter([P[6, 0]], [P[6, 1]], [P[6, 2]], s=70, marker="*", color=TOOL_COLOR,
               alpha=alpha, depthshade=False, zorder=5)
    # frame triads; coincident frames get successively shorter triads so each is visible
    if frames:
        which = range(7) if frames is True else (6,)
        for g in _groups(P):
            for rank, k in enumerate(g):
                if k not in which:
                    continue
                R = F[k][0]
                L = triad_mm * (1.0 - 0.22 * min(rank, 3))
                for c in range(3):
                    e = np.array([R[0][c], R[1][c], R[2][c]]) * L
                    _seg(ax, P[k], P[k] + e, color=AXIS_COLORS[c], linewidth=1.6,
                         alpha=alpha, zorder=6)
                    drawn.append((P[k] + e)[None, :])
    if labels:   # one label for origins closer than the text is wide
        for g in _groups(P, tol=4.0):
            shown = [k for k in g]
            off = np.array([2.5, 2.5, 3.5])
            ax.text(*(P[g[0]] + off), ",".join(str(k) for k in shown), fontsize=8,
                    color="#000000", alpha=alpha, zorder=7)
    return np.vstack(drawn)


def _legend(ax, prismatic: bool = True) -> None:
    from matplotlib.lines import Line2D
    h = [Line2D([], [], color=LINK_COLOR, lw=3, label="links"),
         Line2D([], [], color=PRISMATIC_COLOR, lw=5, label="l2 (prismatic)"),
         Line2D([], [], color=RAIL_COLOR, lw=6, label="l2 range"),
         Line2D([], [], color=TOOL_COLOR, marker="*", lw=0, ms=9, label="tool point"),
         Line2D([], [], color=AXIS_COLORS[0], lw=1.6, label="x"),
         Line2D([], [], color=AXIS_COLORS[1], lw=1.6, label="y"),
         Line2D([], [], color=AXIS_COLORS[2], lw=1.6, label="z")]
    if not prismatic:
        h = h[:1] + h[3:]
    ax.legend(handles=h, loc="upper left", fontsize=7, framealpha=0.8, ncol=1)


def _style3d(ax, elev: float, azim: float) -> None:
    ax.set_xlabel("x (mm)", fontsize=8, labelpad=-2)
    ax.set_ylabel("y (mm)", fontsize=8, labelpad=-2)
    ax.set_zlabel("z (mm)", fontsize=8, labelpad=-2)
    ax.tick_params(labelsize=7, pad=0)
    ax.view_init(elev=elev, azim=azim)


def plot_pose(arm, q, ax=None, frames: Any = True, deg: bool = False, triad_mm: float = TRIAD_MM,
              title: bool | str = True, legend: bool = True, elev: float = 22.0,
              azim: float = -50.0, limits: tuple | None = None):
    """Draw the arm at q (links, prismatic extension, frame triads, base, tool point) into a
    3D axes (a new Figure's when ax is None); equal scaling; title with q and the tool pose.

    frames: True / "tool" / False. limits: ((xmin, xmax), (ymin, ymax), (zmin, zmax)) to fix
    the view (else fitted to the arm). Returns the axes.
    """
    if ax is None:
        fig = Figure(figsize=(DEFAULT_POSE_SIZE[0] / DEFAULT_DPI, DEFAULT_POSE_SIZE[1] / DEFAULT_DPI),
                     dpi=DEFAULT_DPI)
        ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False    # triads over links, links over the base
    pts = draw_arm(ax, arm, q, deg=deg, frames=frames, triad_mm=triad_mm)
    if limits is None:
        _fit_limits(ax, pts)
    else:
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
        ax.set_zlim(*limits[2])
        ax.set_box_aspect(tuple(abs(b - a) for a, b in limits))
    _style3d(ax, elev, azim)
    if title:
        ax.set_title(title if isinstance(title, str) else pose_title(arm, q, deg), fontsize=9)
    if legend:
        _legend(ax)
    return ax


def pose_figure(arm, q, size: tuple[int, int] = DEFAULT_POSE_SIZE, dpi: int = DEFAULT_DPI,
                fig=None, **kw) -> Figure:
    """A Figure of size pixels (w, h) at dpi holding plot_pose(arm, q, **kw)."""
    fig = _figure(size, dpi, fig)
    ax = fig.add_subplot(projection="3d")
    plot_pose(arm, q, ax=ax, **kw)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.05, top=0.9)
    return fig


def _check_size(size, dpi) -> tuple[int, int, int]:
    w, h = (int(v) for v in size)
    dpi = int(dpi)
    if w < 50 or h < 50 or w > 10000 or h > 10000:
        raise ValueError(f"image size {w} x {h} px out of range (50 .. 10000)")
    if not 10 <= dpi <= 1000:
        raise ValueError(f"dpi {dpi} out of range (10 .. 1000)")
    return w, h, dpi


def _figure(size, dpi, fig=None) -> Figure:
    w, h, dpi = _check_size(size, dpi)
    if fig is None:
        fig = Figure(dpi=dpi)
    fig.set_dpi(dpi)
    fig.set_size_inches(w / dpi, h / dpi)
    return fig


def _png(fig: Figure, target, size) -> None:
    """Render fig with Agg and write an opaque (RGB) PNG of exactly size pixels to target
    (a path or a binary file object)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    w, h, _ = _check_size(size, fig.dpi)
    # (w / dpi) * dpi can land a hair under w: nudge so the canvas is exactly w x h
    fig.set_size_inches((w + 1e-3) / fig.dpi, (h + 1e-3) / fig.dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    if rgba.shape[:2] != (h, w):   # never seen; keep the promise anyway
        raise RuntimeError(f"rendered {rgba.shape[1]} x {rgba.shape[0]} px, wanted {w} x {h}")
    Image.fromarray(rgba, "RGBA").convert("RGB").save(target, format="PNG")


def save_pose_png(arm, q, path, size: tuple[int, int] = DEFAULT_POSE_SIZE,
                  dpi: int = DEFAULT_DPI, **kw) -> Path:
    """Write the pose picture of q to path as a PNG of exactly size = (w, h) pixels.
    kw: as plot_pose (deg, frames, triad_mm, title, elev, azim, limits). Returns the path."""
    fig = pose_figure(arm, q, size=size, dpi=dpi, **kw)
    _png(fig, path, size)
    return Path(path)


def pose_png_bytes(arm, q, size: tuple[int, int] = DEFAULT_POSE_SIZE, dpi: int = DEFAULT_DPI,
                   **kw) -> bytes:
    """The pose picture of q as PNG bytes (for a console snapshot: open(f, "wb").write(...)).
    Pass deg=True when q is in degrees (l2 mm), as the firmware's status reports give it."""
    buf = io.BytesIO()
    _png(pose_figure(arm, q, size=size, dpi=dpi, **kw), buf, size)
    return buf.getvalue()


# ---------------------------------------------------------------------- lines
def plan_line(arm, q_start, pose_end, step_mm: float = 1.0, deg: bool = False, **kw):
    """Plan a straight tool line with firmware/trajectory.Line and solve its points.

    q_start: the start configuration; pose_end: (x, y, z, roll, pitch, yaw) in mm and
    degrees (R = Rz(yaw) Ry(pitch) Rx(roll)). kw go to trajectory.Line (step_rad, points...).
    Returns (line, qs, ps): qs the joint values (internal units) and ps the planned tool
    positions (mm) of every point, both None when line.ok is False (line.reason says why).
    """
    import replay
    import trajectory
    x, y, z, roll, pitch, yaw = (float(v) for v in pose_end)
    R = rotation.rpy_to_R(roll * DEG, pitch * DEG, yaw * DEG)
    q0 = _internal(arm, q_start, deg)
    line = trajectory.Line(arm, q0, R, (x, y, z), step_mm=step_mm, **kw)
    if not line.ok:
        return line, None, None
    qs = [q for _, q in replay.points(line)]
    ps = [line.pose(k)[1] for k in range(line.n)]
    return line, qs, ps


def _arc_length(ps: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(np.diff(ps, axis=0), axis=1) if len(ps) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(d)])


def line_figure(arm, qs: Sequence, ps: Sequence | None = None, deg: bool = False,
                size: tuple[int, int] = DEFAULT_LINE_SIZE, dpi: int = DEFAULT_DPI,
                title: str | None = None, fig=None, elev: float = 22.0,
                azim: float = -50.0) -> Figure:
    """Joint curves over a path (revolute joints in degrees, l2 in mm, against the tool's
    arc length, or point index when the tool does not move) beside the 3D path with the arm
    drawn at the start (faded) and at the end. qs: the joint values of every point; ps: the
    tool positions (mm) of every point (default: fk of qs)."""
    qi = [_internal(arm, q, deg) for q in qs]
    if not qi:
        raise ValueError("a line needs at least one point")
    Q = np.array([arm.to_user(q) for q in qi], dtype=float)
    P = np.array(ps if ps is not None else [arm.fk(q)[1] for q in qi], dtype=float)
    if P.shape != (len(qi), 3):
        raise ValueError(f"ps: expected {len(qi)} positions (x, y, z), got shape {P.shape}")
    s = _arc_length(P)
    if s[-1] > 1e-6:
        x, xlabel = s, "tool path length (mm)"
    else:
        x, xlabel = np.arange(len(qi), dtype=float), "point"
    fig = _figure(size, dpi, fig)
    gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.35), height_ratios=(1.6, 1.0),
                          left=0.06, right=1.0, bottom=0.08, top=0.88, wspace=0.02, hspace=0.3)
    axr = fig.add_subplot(gs[0, 0])
    axp = fig.add_subplot(gs[1, 0], sharex=axr)
    ax3 = fig.add_subplot(gs[:, 1], projection="3d")
    ax3.computed_zorder = False
    curve_colors = ("#1b9e77", None, "#d95f02", "#7570b3", "#e7298a", "#66a61e")
    for i in range(6):
        if arm.sigma[i]:
            continue
        axr.plot(x, Q[:, i], color=curve_colors[i], lw=1.6, label=f"{arm.names[i]} (deg)")
    axr.set_ylabel("angle (deg)", fontsize=9)
    axr.legend(fontsize=8, loc="best", ncol=3, framealpha=0.8)
    axr.grid(True, alpha=0.3)
    axr.tick_params(labelsize=8, labelbottom=False)
    axr.set_title("joint values along the line", fontsize=9)
    axp.plot(x, Q[:, 1], color=PRISMATIC_COLOR, lw=2.0, label=f"{arm.names[1]} (mm)")
    axp.axhline(arm.lo[1], color="#999999", lw=0.8, ls="--")
    axp.axhline(arm.hi[1], color="#999999", lw=0.8, ls="--")
    axp.set_ylabel("l2 (mm)", fontsize=9)
    axp.set_xlabel(xlabel, fontsize=9)
    axp.legend(fontsize=8, loc="best", framealpha=0.8)
    axp.grid(True, alpha=0.3)
    axp.tick_params(labelsize=8)
    # 3D: faded start arm, end arm with its frames, the tool path
    pts = [draw_arm(ax3, arm, qi[0], frames="tool", alpha=GHOST_ALPHA, labels=False)]
    pts.append(draw_arm(ax3, arm, qi[-1], frames=True, labels=True, base=False))
    ax3.plot(P[:, 0], P[:, 1], P[:, 2], color=PATH_COLOR, lw=2.2, zorder=8)
    ax3.scatter(P[[0, -1], 0], P[[0, -1], 1], P[[0, -1], 2], s=30, color=PATH_COLOR,
                depthshade=False, zorder=9)
    pts.append(P)
    _fit_limits(ax3, np.vstack(pts), zoom=1.12)
    _style3d(ax3, elev, azim)
    ax3.set_title("tool path (start faded, end solid)", fontsize=9)
    if title is None:
        p0, p1 = P[0], P[-1]
        u0, u1 = Q[0], Q[-1]

        def qtext(u):
            return ", ".join(_fmt(v) for v in u)
        title = (f"straight line: ({', '.join(_fmt(v) for v in p0)}) \u2192 "
                 f"({', '.join(_fmt(v) for v in p1)}) mm, {_fmt(s[-1])} mm, {len(qi)} points\n"
                 f"q start ({qtext(u0)})   q end ({qtext(u1)})   (deg, l2 mm)")
    fig.suptitle(title, fontsize=10)
    return fig


def plot_line(arm, qs: Sequence, ps: Sequence | None = None, path="line.png",
              size: tuple[int, int] = DEFAULT_LINE_SIZE, dpi: int = DEFAULT_DPI, **kw) -> Path:
    """Write line_figure(arm, qs, ps, **kw) to path as a PNG of exactly size pixels."""
    fig = line_figure(arm, qs, ps, size=size, dpi=dpi, **kw)
    _png(fig, path, size)
    return Path(path)


def line_png_bytes(arm, qs: Sequence, ps: Sequence | None = None,
                   size: tuple[int, int] = DEFAULT_LINE_SIZE, dpi: int = DEFAULT_DPI,
                   **kw) -> bytes:
    buf = io.BytesIO()
    _png(line_figure(arm, qs, ps, size=size, dpi=dpi, **kw), buf, size)
    return buf.getvalue()


# ---------------------------------------------------------------------- windows
def display_available() -> bool:
    """True when a window can be opened (X11/Wayland display, or macOS / Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _pyplot():
    import matplotlib.pyplot as plt
    return plt


def show_pose(arm, q, **kw) -> bool:
    """Open a window with the pose (blocks until closed). False when there is no display."""
    if not display_available():
        return False
    plt = _pyplot()
    pose_figure(arm, q, fig=plt.figure(), **kw)
    plt.show()
    return True


def show_line(arm, qs, ps=None, **kw) -> bool:
    """Open a window with the line picture (blocks until closed). False without a display."""
    if not display_available():
        return False
    plt = _pyplot()
    line_figure(arm, qs, ps, fig=plt.figure(), **kw)
    plt.show()
    return True


class LiveView:
    """A 3D window that follows the arm: view.update(q) redraws it (non-blocking).

    The view is fixed to the arm's reach so it does not jump between poses. Raises
    RuntimeError when there is no display (check display_available() first); with
    force=True it works on any backend (Agg in the tests: nothing is shown).
    """

    def __init__(self, arm, deg: bool = False, force: bool = False, **kw) -> None:
        if not force and not display_available():
            raise RuntimeError("no display: the live view needs a window")
        self.plt = _pyplot()
        self.arm = arm
        self.deg = deg
        self.kw = kw
        reach = arm.L1 + max(abs(arm.lo[1]), abs(arm.hi[1])) + arm.L3 + arm.L4 + 10.0
        self.limits = kw.pop("limits", None) or ((-reach, reach), (-reach, reach),
                                                 (arm.L1 - reach, arm.L1 + reach))
        self.plt.ion()
        self.fig = self.plt.figure(figsize=(8, 6))
        self.ax = self.fig.add_subplot(projection="3d")
        self.q = None

    def update(self, q) -> None:
        elev, azim = self.ax.elev, self.ax.azim   # keep what the user turned the view to
        self.ax.cla()
        kw = dict(self.kw)
        kw.setdefault("elev", elev)
        kw.setdefault("azim", azim)
        if self.q is None:
            kw["elev"] = self.kw.get("elev", 22.0)
            kw["azim"] = self.kw.get("azim", -50.0)
        plot_pose(self.arm, q, ax=self.ax, deg=self.deg, limits=self.limits, **kw)
        self.q = tuple(q)
        self.fig.canvas.draw_idle()
        self.fig.canvas.flush_events()

    def open(self) -> bool:
        return self.plt.fignum_exists(self.fig.number)

    def close(self) -> None:
        self.plt.close(self.fig)


__all__ = ["plot_pose", "draw_arm", "pose_figure", "save_pose_png", "pose_png_bytes",
           "plan_line", "line_figure", "plot_line", "line_png_bytes", "origins", "tool_pose",
           "pose_title", "display_available", "show_pose", "show_line", "LiveView",
           "LINK_COLOR", "PRISMATIC_COLOR", "PATH_COLOR", "TOOL_COLOR"]
