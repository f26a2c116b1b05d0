"""CLI subcommand plot: PNG pictures of a pose (links and frames in 3D) and of a straight line.

    python -m host plot Q1 L2 Q3 Q4 Q5 Q6 [-o pose.png]
    python -m host plot --line --start Q1 L2 Q3 Q4 Q5 Q6 --to X Y Z ROLL PITCH YAW [-o line.png]

Joint values in degrees (l2 in mm), the pose in mm and RPY degrees (R = Rz(yaw) Ry(pitch)
Rx(roll)). Exit 0 with the file written, 1 when the line is refused (the reason on stderr,
no file), 2 for bad input. matplotlib is imported only when the command runs.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from host.cliutil import (UsageError, emit, finite, joint_value, load_arm, output_path, positive,
                          positive_int, r, save)

DEFAULT_POSE_PNG = "pose.png"
DEFAULT_LINE_PNG = "line.png"


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "plot", parents=[common], help="PNG of the arm at a pose, or of a straight line",
        description="Draw the arm's links and frames at Q1 L2 Q3 Q4 Q5 Q6 (deg, l2 mm) into a "
                    "PNG, or with --line the joint curves and 3D tool path of a straight line "
                    "from --start (joint values) to --to (X Y Z mm, ROLL PITCH YAW deg). "
                    "Exit 1 when the line is refused.")
    p.add_argument("q", nargs="*", type=joint_value, metavar="Q1 L2 Q3 Q4 Q5 Q6",
                   help="joint values: degrees, l2 in mm")
    p.add_argument("-o", "--output", metavar="FILE",
                   help=f"PNG to write (default {DEFAULT_POSE_PNG}, {DEFAULT_LINE_PNG} with --line)")
    p.add_argument("--line", action="store_true", help="plot a straight tool line")
    p.add_argument("--start", nargs=6, type=joint_value, metavar="Q",
                   help="--line: start joint values Q1 L2 Q3 Q4 Q5 Q6 (deg, mm)")
    p.add_argument("--to", nargs=6, type=finite, metavar="P",
                   help="--line: target X Y Z (mm) ROLL PITCH YAW (deg)")
    p.add_argument("--step-mm", type=positive, default=1.0, metavar="S",
                   help="--line: largest distance between points (default 1 mm)")
    p.add_argument("--size", nargs=2, type=positive_int, metavar=("W", "H"),
                   help="image size in pixels (default 800 600; 1280 640 with --line)")
    p.add_argument("--dpi", type=positive_int, default=100, help="dots per inch (default 100)")
    p.add_argument("--no-frames", action="store_true", help="leave out the frame triads")
    p.add_argument("--show", action="store_true",
                   help="also open a window when a display exists (ignored otherwise)")
    p.set_defaults(func=cmd_plot)


def _check_args(args: argparse.Namespace) -> None:
    if args.line:
        if args.q:
            raise UsageError("--line takes its joint values from --start, not as arguments")
        if args.start is None or args.to is None:
            raise UsageError("--line needs --start Q1 L2 Q3 Q4 Q5 Q6 and --to X Y Z ROLL PITCH YAW")
    else:
        if args.start is not None or args.to is not None:
            raise UsageError("--start and --to need --line")
        if len(args.q) != 6:
            raise UsageError(f"expected 6 joint values Q1 L2 Q3 Q4 Q5 Q6 (deg, mm), got {len(args.q)}")
    if args.size is not None:
        w, h = args.size
        if not (50 <= w <= 10000 and 50 <= h <= 10000):
            raise UsageError(f"--size {w} {h}: each side must be 50 .. 10000 pixels")
    if not 10 <= args.dpi <= 1000:
        raise UsageError(f"--dpi {args.dpi}: must be 10 .. 1000")


def _output(args: argparse.Namespace) -> Path:
    return output_path(args.output or (DEFAULT_LINE_PNG if args.line else DEFAULT_POSE_PNG))


def _show(plot, fn, *a, **kw) -> None:
    if not plot.display_available():
        sys.stderr.write("robotworks plot: no display (DISPLAY is not set): --show ignored\n")
        return
    fn(*a, **kw)


def cmd_plot(args: argparse.Namespace) -> int:
    _check_args(args)
    arm = load_arm(args)
    out = _output(args)
    from host import plot    # matplotlib only for this command

    frames = not args.no_frames
    if not args.line:
        size = tuple(args.size) if args.size else plot.DEFAULT_POSE_SIZE
        q = tuple(args.q)
        save(lambda: plot.save_pose_png(arm, q, out, size=size, dpi=args.dpi, deg=True,
                                         frames=frames), out)
        p, rpy, _ = plot.tool_pose(arm, q, deg=True)
        j = arm.limit_violation(arm.to_internal(q))
        if args.json:
            res = {"output": str(out), "size": list(size), "p": [r(v) for v in p],
                   "rpy_deg": [r(v) for v in rpy], "within_limits": j < 0}
            if j >= 0:
                res["limit"] = arm.names[j]
            emit(res)
        else:
            print(f"wrote {out} ({size[0]} x {size[1]} px): tool at "
                  + "({:.3f}, {:.3f}, {:.3f}) mm".format(*p))
            if j >= 0:
                print(f"note: {arm.names[j]} is outside its joint limits")
        if args.show:
            _show(plot, plot.show_pose, arm, q, deg=True, frames=frames)
        return 0

    size = tuple(args.size) if args.size else plot.DEFAULT_LINE_SIZE
    j = arm.limit_violation(arm.to_internal(args.start))
    if j >= 0:    # said here in the user's units, before any planning
        unit = "mm" if arm.sigma[j] else "deg"
        lo, hi = arm.to_user(arm.lo)[j], arm.to_user(arm.hi)[j]
        reason = (f"line refused: the start is outside the limits of {arm.names[j]} "
                  f"({args.start[j]:g} {unit}, limits {lo:g} .. {hi:g})")
        if args.json:
            emit({"ok": False, "status": "limit:" + arm.names[j], "reason": reason,
                  "at_mm": 0.0})
        sys.stderr.write(f"robotworks plot: {reason}\n")
        return 1
    line, qs, ps = plot.plan_line(arm, tuple(args.start), tuple(args.to), step_mm=args.step_mm,
                                  deg=True)
    if not line.ok:
        if args.json:
            emit({"ok": False, "status": line.status, "reason": line.reason,
                  "at_mm": r(line.at_mm), "length_mm": r(line.length_mm)})
        sys.stderr.write(f"robotworks plot: {line.reason}\n")
        return 1
    save(lambda: plot.plot_line(arm, qs, ps, out, size=size, dpi=args.dpi), out)
    if args.json:
        emit({"ok": True, "output": str(out), "size": list(size), "points": line.n,
              "length_mm": r(line.length_mm), "angle_deg": r(line.angle_rad / plot.DEG),
              "q_end": [r(v) for v in arm.to_user(qs[-1])]})
    else:
        print(f"wrote {out} ({size[0]} x {size[1]} px): line of {line.length_mm:.3f} mm, "
              f"{line.n} points, q end = ("
              + ", ".join(f"{v:.3f}" for v in arm.to_user(qs[-1])) + ")")
    if args.show:
        _show(plot, plot.show_line, arm, qs, ps)
    return 0
