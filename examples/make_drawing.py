"""Write examples/drawing.gcode: a square and a circle drawn with a pen held vertically.

    python examples/make_drawing.py            # writes examples/drawing.gcode, checks it
    python examples/make_drawing.py --check    # only the reachability check (exit 1 if not)
    python examples/make_drawing.py -o FILE    # elsewhere
    python examples/make_drawing.py --work     # examples/drawing_work.gcode: work coordinates

--work (or --origin X Y Z) writes the same drawing relative to a work origin, as a CAM
program for a plotter is written: X Y Z are work coordinates, zero at the origin, which the
user sets by jogging the pen tip there and zeroing (a sender's "zero" buttons: G10 L20 P1
X0 Y0 Z0). The default origin, machine (0, 55, -30), is on the paper, half way between
the square and the circle and in the middle of the band the pen reaches at that height
(40 to 75 mm from the base axis): with the origin there the drawing lands exactly where
the absolute one does, inside the band. Z0 is the paper, the pen travels at Z8. A B C stay
machine angles (the zero buttons set only X Y Z), so the G0 still holds the pen vertical.
Zeroed elsewhere, the whole drawing moves by the difference; a move the offset puts out
of reach is refused by the firmware (check mode finds it first), and nothing moves.

The pen is the tool's z axis pointing straight down: the tool orientation is the constant
RPY (A B C) = (180, 0, 90) deg (R = Rz(90) Ry(0) Rx(180): z_tool = -z_base, x_tool = +y_base).
With the pen vertical the wrist has to point down, which this arm (q5 within +-90 deg) can
only do with the forearm level or lower, so the paper lies below the base frame's origin:
the drawing plane is z = -30 mm (an arm on a 30 mm+ pedestal, or clamped at a table's
edge). At that height and orientation the arm reaches a band of about 40 to 75 mm from
the base axis; the square (20 mm side, x -30..-10, y 45..65) and the circle (10 mm radius
around (20, 55)) lie well inside it. The pen is lifted 8 mm (z = -22) to travel.

Every G1 of the file is checked with the firmware's own kinematics (firmware/kinematics.py
Arm.ik for the G0's target, nearest to q = 0 as the firmware picks it, then
firmware/trajectory.py Line for each straight segment from where the previous one ended):
reach, joint limits, singularities and branch jumps, as the firmware's check mode ($C) does.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "drawing.gcode"
OUT_WORK = HERE / "drawing_work.gcode"
WORK_ORIGIN = (0.0, 55.0, -30.0)  # machine mm: the work zero of drawing_work.gcode (see above)

RPY_DEG = (180.0, 0.0, 90.0)     # pen (tool z) straight down
Z_DOWN = -30.0                   # the paper
Z_UP = -22.0                     # pen lifted
FEED = 900                       # mm/min while drawing (15 mm/s)
FEED_Z = 600                     # mm/min for pen up / down
SQUARE = (-30.0, 45.0, 20.0)     # x, y of a corner, side (mm)
CIRCLE = (20.0, 55.0, 10.0)      # centre x, y, radius (mm)
CIRCLE_SEGMENTS = 72             # 5 deg each: chord sagitta 0.04 mm


def _fmt(v: float) -> str:
    s = "%.3f" % v
    s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def square_points() -> list[tuple[float, float]]:
    x0, y0, a = SQUARE
    return [(x0, y0), (x0 + a, y0), (x0 + a, y0 + a), (x0, y0 + a), (x0, y0)]


def circle_points() -> list[tuple[float, float]]:
    cx, cy, r = CIRCLE
    pts = []
    for k in range(CIRCLE_SEGMENTS + 1):
        t = 2.0 * math.pi * (k % CIRCLE_SEGMENTS) / CIRCLE_SEGMENTS
        pts.append((cx + r * math.cos(t), cy + r * math.sin(t)))
    return pts


def moves() -> list[tuple[str, tuple[float, float, float], str]]:
    """The program as (kind, (x, y, z), comment): kind 'G0' (the first, joint move) or 'G1'."""
    out: list[tuple[str, tuple[float, float, float], str]] = []
    sq = square_points()
    ci = circle_points()
    out.append(("G0", (sq[0][0], sq[0][1], Z_UP), "above the square's first corner"))
    out.append(("G1", (sq[0][0], sq[0][1], Z_DOWN), "pen down"))
    for x, y in sq[1:]:
        out.append(("G1", (x, y, Z_DOWN), ""))
    out.append(("G1", (sq[-1][0], sq[-1][1], Z_UP), "pen up"))
    out.append(("G1", (ci[0][0], ci[0][1], Z_UP), "to the circle"))
    out.append(("G1", (ci[0][0], ci[0][1], Z_DOWN), "pen down"))
    for x, y in ci[1:]:
        out.append(("G1", (x, y, Z_DOWN), ""))
    out.append(("G1", (ci[-1][0], ci[-1][1], Z_UP), "pen up"))
    return out


def gcode_lines(origin: tuple[float, float, float] | None = None) -> list[str]:
    """The program; origin (machine mm): in work coordinates relative to it (None: absolute,
    machine coordinates)."""
    a, b, c = RPY_DEG
    ox, oy, oz = origin or (0.0, 0.0, 0.0)
    lines = ["(RobotWorks example: a square and a circle, pen held vertically)",
             "(made by examples/make_drawing.py; plane z = %s mm, A B C = %s %s %s deg)"
             % (_fmt(Z_DOWN), _fmt(a), _fmt(b), _fmt(c))]
    if origin is None:
        lines.append("G21 G90 ; mm, absolute")
    else:
        lines += ["(work coordinates: zero the pen tip at machine X%s Y%s Z%s first, G10 L20 P1 X0 Y0 Z0)"
                  % (_fmt(ox), _fmt(oy), _fmt(oz)), "G21 G90 G54 ; mm, absolute, work system 1"]
    feed = None
    for kind, (x, y, z), comment in moves():
        words = [kind, "X" + _fmt(x - ox), "Y" + _fmt(y - oy), "Z" + _fmt(z - oz)]
        if kind == "G0":
            words += ["A" + _fmt(a), "B" + _fmt(b), "C" + _fmt(c)]
        else:
            f = FEED_Z if comment.startswith("pen") else FEED
            if f != feed:
                words.append("F%d" % f)
                feed = f
        lines.append(" ".join(words) + ((" (" + comment + ")") if comment else ""))
    lines.append("M2")
    return lines


def polyline() -> list[tuple[float, float, float]]:
    """The drawn path: every G1 target from the G0's target on (what the pen tip follows)."""
    return [p for _, p, _ in moves()]


def check(params_path: str | Path = ROOT / "shared_params.json") -> list[str]:
    """Problems of the program with the firmware's kinematics ([] when every move is fine).
    The moves are machine coordinates: a work-coordinate program draws the same ones when
    its origin is zeroed at WORK_ORIGIN (or the --origin given)."""
    fw = str(ROOT / "firmware")
    if fw not in sys.path:
        sys.path.insert(0, fw)
    import kinematics
    import params
    import rotation
    import trajectory

    arm = kinematics.Arm(params.load(str(params_path)))
    d = math.pi / 180.0
    R = rotation.rpy_to_R(RPY_DEG[0] * d, RPY_DEG[1] * d, RPY_DEG[2] * d)
    problems = []
    q = None
    for i, (kind, p, _) in enumerate(moves()):
        if kind == "G0":
            sols = arm.ik(R, p, q_near=(0.0,) * 6)
            if not sols:
                problems.append("move %d %s %s: %s" % (i + 1, kind, p, arm.why(R, p)))
                return problems
            q = sols[0]
            continue
        line = trajectory.Line(arm, q, R, p)
        if not line.ok:
            problems.append("move %d %s %s: %s" % (i + 1, kind, p, line.reason))
            return problems
        q = line.q_end
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", help="G-code file to write (default examples/drawing.gcode,"
                    " with --work examples/drawing_work.gcode)")
    ap.add_argument("--check", action="store_true", help="only check reachability")
    ap.add_argument("--work", action="store_true",
                    help="work coordinates, zero at machine X%g Y%g Z%g" % WORK_ORIGIN)
    ap.add_argument("--origin", nargs=3, type=float, metavar=("X", "Y", "Z"),
                    help="work coordinates, zero at this machine point (mm)")
    args = ap.parse_args(argv)
    origin = tuple(args.origin) if args.origin else (WORK_ORIGIN if args.work else None)
    output = args.output or str(OUT_WORK if origin is not None else OUT)
    problems = check()
    for p in problems:
        sys.stderr.write("make_drawing: " + p + "\n")
    if problems:
        return 1
    if args.check:
        print("every move is reachable (%d moves)" % len(moves()))
        return 0
    lines = gcode_lines(origin)
    Path(output).write_text("\n".join(lines) + "\n")
    print("%s: %d lines" % (output, len(lines)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
