"""CLI subcommands torque, line, rigm, workspace: the motion math in degrees, mm, N and kg."""
from __future__ import annotations

import argparse
import copy
import math
import sys
from typing import Any

import kinematics
import reach
import rigm
import rotation
import statics
import replay
import trajectory
from host.cliutil import (UsageError, bounded, emit, finite, joint_value, load_params, output_path,
                          positive, positive_int, r, rpy_pose)

DEG = math.pi / 180.0
MAX_LOAD_KG = 1000.0          # far past any servo; beyond it the torques overflow nothing
MAX_WRENCH = 1e6              # N, N m
MAX_SAMPLES = 1_000_000       # workspace: a few minutes (100 000 take 10-35 s on 2 cores)


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("torque", parents=[common], help="static joint torques and servo margins",
                       description="Torques the joints must supply to hold the arm still "
                                   "(report's IDM, Gamma = Q(q) + J^T f_e): N m (N for l2), "
                                   "kgf cm (kgf for l2), margin = stall - |torque| in kgf cm.")
    p.add_argument("q", nargs="*", type=joint_value, metavar="Q1 L2 Q3 Q4 Q5 Q6",
                   help="joint values: degrees, l2 in mm")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--load-kg", type=bounded(0.0, MAX_LOAD_KG, "kg"), metavar="M",
                   help="point mass at the tool, kg (default: payload_kg of the parameters)")
    g.add_argument("--force", nargs="+", type=bounded(-MAX_WRENCH, MAX_WRENCH), metavar="F",
                   help="FX FY FZ [MX MY MZ]: force (N) and moment (N m) applied to the tool "
                        "by the environment, base frame (a hanging 0.2 kg is 0 0 -1.962)")
    p.set_defaults(func=cmd_torque)

    p = sub.add_parser("line", parents=[common], help="plan a straight tool line (RIGM per point)",
                       description="Straight line of the tool point from a start configuration "
                                   "to a pose, orientation slerped, every point solved and "
                                   "checked before anything moves. Exit 1 when refused.")
    p.add_argument("--start", nargs=6, type=joint_value, metavar="Q", required=True,
                   help="start configuration (deg, l2 mm)")
    p.add_argument("--to", nargs=6, type=finite, metavar="V", required=True,
                   help="X Y Z (mm) ROLL PITCH YAW (deg) of the end pose")
    p.add_argument("--step-mm", type=positive, default=1.0, metavar="S",
                   help="largest distance between points (default 1 mm)")
    p.add_argument("--step-deg", type=positive, default=1.0, metavar="A",
                   help="largest rotation between points (default 1 deg)")
    p.add_argument("--points", type=positive_int, metavar="N",
                   help="number of points instead (start and end included, >= 2)")
    p.set_defaults(func=cmd_line)

    p = sub.add_parser("rigm", parents=[common], help="iterative IGM from a start configuration",
                       description="Damped least squares from --start to the nearest "
                                   "configuration reaching --to. Exit 1 unless it converges.")
    p.add_argument("--start", nargs=6, type=joint_value, metavar="Q", required=True,
                   help="start configuration (deg, l2 mm)")
    p.add_argument("--to", nargs="+", type=finite, metavar="V", required=True,
                   help="X Y Z (mm) ROLL PITCH YAW (deg); X Y Z alone with --position-only")
    p.add_argument("--position-only", action="store_true",
                   help="reach the point only (the report's RIGM), orientation free")
    p.add_argument("--tol-mm", type=positive, default=1e-3, help="position tolerance (mm)")
    p.add_argument("--tol-deg", type=positive, default=1e-5 / DEG,
                   help="orientation tolerance (deg, default 1e-5 rad)")
    p.add_argument("--max-iter", type=positive_int, default=50, help="iteration cap")
    p.set_defaults(func=cmd_rigm)

    p = sub.add_parser("workspace", parents=[common], help="Monte-Carlo workspace volume",
                       description="Volume of the tool positions reachable within the joint "
                                   "limits (hit-or-miss Monte Carlo, 95 %% CI), with a picture.")
    p.add_argument("--samples", type=positive_int, default=20000, metavar="N",
                   help=f"sample points (default 20000, at most {MAX_SAMPLES})")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--plot", metavar="FILE.png", help="save a picture of the workspace")
    p.add_argument("--plot-step", type=bounded(0.5, 100.0, "mm"), default=2.0, metavar="MM",
                   help="grid step of the picture's two slices (default 2 mm)")
    p.add_argument("--report-limits", action="store_true",
                   help="the report's limits instead: l2 as in the parameters, revolute joints "
                        "free in [-180, 180] deg")
    p.set_defaults(func=cmd_workspace)


# ---------------------------------------------------------------- helpers
def _arm(args: argparse.Namespace) -> tuple[dict, kinematics.Arm]:
    p = load_params(args.params)
    return p, kinematics.Arm(p)


def _six(values: list[float], what: str) -> list[float]:
    if len(values) != 6:
        raise UsageError(f"expected 6 joint values Q1 L2 Q3 Q4 Q5 Q6 (deg, mm) for {what}, "
                         f"got {len(values)}")
    return values


def _user(arm: kinematics.Arm, q: tuple) -> list[float]:
    return [r(v) for v in arm.to_user(q)]


def _start_problem(arm: kinematics.Arm, q0: tuple) -> str:
    """'' when the start configuration is inside the limits, else why not."""
    j = arm.limit_violation(q0)
    if j < 0:
        return ""
    v = arm.to_user(q0)[j]
    unit = "mm" if j == 1 else "deg"
    return (f"the start is outside the limits: {arm.names[j]} = {v:g} {unit}, limits "
            f"[{arm.to_user(arm.lo)[j]:g}, {arm.to_user(arm.hi)[j]:g}] {unit}")


def _refuse(args: argparse.Namespace, status: str, reason: str, **extra: Any) -> int:
    """A plan refused before anything is computed along it: exit 1 with the reason."""
    reason = f"{args.command} refused: {reason}"
    if args.json:
        emit({"ok": False, "converged": False, "status": status, "reason": reason, **extra})
    else:
        print(reason)
    return 1


# ---------------------------------------------------------------- torque
def cmd_torque(args: argparse.Namespace) -> int:
    params, arm = _arm(args)
    q = arm.to_internal(_six(args.q, "torque"))
    wrench = None
    load = args.load_kg
    if args.force is not None:
        if len(args.force) not in (3, 6):
            raise UsageError(f"--force takes FX FY FZ or FX FY FZ MX MY MZ, got {len(args.force)} numbers")
        wrench = tuple(args.force)
        load = 0.0
    st = statics.Statics(arm, params)
    tau = st.torques(q, load_kg=load, wrench=wrench)
    kg = statics.to_kgfcm(tau)
    margin = st.margins(tau)
    out: dict[str, Any] = {
        "torque_Nm": [r(v) for v in tau],
        "torque_kgfcm": [r(v) for v in kg],
        "margin": [None if m is None else r(m) for m in margin],
        "stall_kgfcm": list(st.stall_kgfcm),
        "holds": all(m is None or m >= 0 for m in margin),
        "load_kg": st.payload_kg if load is None else load,
        "wrench": list(wrench) if wrench is not None else None,
        "within_limits": arm.within_limits(q),
    }
    if args.json:
        emit(out)
        return 0
    print("joint   torque (N m | N)   torque (kgf cm | kgf)   stall (kgf cm)   margin (kgf cm)")
    for i in range(6):
        unit = " N " if i == 1 else "N m"
        s = st.stall_kgfcm[i]
        m = margin[i]
        print(f"{arm.names[i]:>5} {tau[i]:14.5f} {unit} {kg[i]:16.4f}      "
              f"{'-' if s is None else f'{s:8.2f}':>10}       {'-' if m is None else f'{m:+8.3f}':>10}")
    print("all servos hold" if out["holds"] else "some servo is beyond its stall torque")
    if not out["within_limits"]:
        print("note: the configuration is outside the joint limits")
    return 0


# ---------------------------------------------------------------- line
def cmd_line(args: argparse.Namespace) -> int:
    params, arm = _arm(args)
    q0 = arm.to_internal(args.start)
    R, p = rpy_pose(args.to)
    if args.points is not None and args.points < 2:
        raise UsageError("--points must be at least 2 (start and end)")
    # refused at once, as ik refuses, before a single point is planned towards it
    problem = _start_problem(arm, q0)
    if problem:
        return _refuse(args, "limit:" + arm.names[arm.limit_violation(q0)], problem,
                       at_mm=0.0, at_point=0)
    if not arm.ik(R, p):
        return _refuse(args, "unreachable", "the end pose is " + arm.why(R, p), at_mm=0.0,
                       at_point=0)
    line = trajectory.Line(arm, q0, R, p, step_mm=args.step_mm, step_rad=args.step_deg * DEG,
                           points=args.points or 0)
    if not line.ok:
        if args.json:
            emit({"ok": False, "status": line.status, "at_mm": r(line.at_mm, 3),
                  "at_point": line.at_point, "length_mm": r(line.length_mm, 3),
                  "reason": line.reason})
        else:
            print(line.reason)
        return 1
    qs = []
    ps = []
    for _, q in replay.points(line):
        qs.append(_user(arm, q))
        ps.append([r(v) for v in arm.fk(q)[1]])
    if args.json:
        emit({"q": qs, "p": ps, "ok": True, "n": line.n, "length_mm": r(line.length_mm, 3),
              "angle_deg": r(line.angle_rad / DEG, 3)})
        return 0
    print(f"line of {line.length_mm:.3f} mm, {line.angle_rad / DEG:.3f} deg turned, "
          f"{line.n} points (deg, l2 mm | tool mm):")
    for k in range(len(qs)):
        print(f"{k:4d}" + "".join(f"{v:10.3f}" for v in qs[k]) + "  |"
              + "".join(f"{v:10.3f}" for v in ps[k]))
    return 0


# ---------------------------------------------------------------- rigm
def cmd_rigm(args: argparse.Namespace) -> int:
    params, arm = _arm(args)
    q0 = arm.to_internal(args.start)
    n = len(args.to)
    if args.position_only:
        if n not in (3, 6):
            raise UsageError(f"--to takes X Y Z (or X Y Z ROLL PITCH YAW), got {n} numbers")
        R = None
        p = tuple(args.to[:3])
    else:
        if n != 6:
            raise UsageError(f"--to takes X Y Z ROLL PITCH YAW (6 numbers; X Y Z alone needs "
                             f"--position-only), got {n}")
        R, p = rpy_pose(args.to)
    problem = _start_problem(arm, q0)
    if problem:
        return _refuse(args, "limit:" + arm.names[arm.limit_violation(q0)], problem)
    if R is not None and not arm.ik(R, p):
        return _refuse(args, "unreachable", "the end pose is " + arm.why(R, p))
    if R is None and not _point_reachable(arm, p):
        return _refuse(args, "unreachable", "the target point (%g, %g, %g) mm is out of reach "
                       "within the joint limits" % p)
    stats: list = []
    q, status = rigm.solve(arm, R, p, q0, position_only=args.position_only,
                           tol_mm=args.tol_mm, tol_rad=args.tol_deg * DEG,
                           max_iter=args.max_iter, stats=stats)
    ep, er = reach.pose_error(arm, q, R, p)
    Rq, pq = arm.fk(q)
    out = {"q": _user(arm, q), "status": status, "converged": status == rigm.CONVERGED,
           "iterations": stats[0], "error_mm": float(f"{ep:.3g}"),
           "error_deg": float(f"{er / DEG:.3g}"), "p": [r(v) for v in pq],
           "rpy_deg": [r(a / DEG) for a in rotation.R_to_rpy(Rq)]}
    if args.json:
        emit(out)
    else:
        print(f"{status} after {stats[0]} iterations: error {ep:.3g} mm, {er / DEG:.3g} deg")
        print("q (deg, l2 mm):" + "".join(f"{v:10.4f}" for v in out["q"]))
    return 0 if out["converged"] else 1


def _point_reachable(arm: kinematics.Arm, p: tuple) -> bool:
    import numpy as np

    from host import workspace
    with np.errstate(all="ignore"):      # a point far out overflows on its way to "no"
        return bool(workspace.reachable(workspace.Geometry(arm), np.array([p], dtype=float))[0])


# ---------------------------------------------------------------- workspace
def cmd_workspace(args: argparse.Namespace) -> int:
    from host import workspace

    params, arm = _arm(args)
    if args.samples > MAX_SAMPLES:
        raise UsageError(f"--samples {args.samples} is more than {MAX_SAMPLES} (the 95 % interval "
                         f"is within 1 % of the volume from about 100000)")
    if args.plot:
        output_path(args.plot)
    limits = "params"
    if args.report_limits:
        p = copy.deepcopy(params)
        for j in p["joints"]:
            if j["type"] == "revolute":
                j["min"], j["max"] = -180.0, 180.0
        arm = kinematics.Arm(p)
        limits = "report"
    est = workspace.estimate(arm, samples=args.samples, seed=args.seed)
    out = est.as_json()
    out["limits"] = limits
    if args.plot:
        try:
            workspace.plot(est, args.plot, arm=arm, step=args.plot_step,
                           title="workspace, %s limits: %.0f cm^3 (95%% CI %.0f-%.0f), %d samples"
                           % (limits, est.volume_cm3, est.ci95_cm3[0], est.ci95_cm3[1], est.samples))
        except (OSError, ValueError) as e:
            raise UsageError(f"cannot write {args.plot}: {e}") from None
        out["plot"] = args.plot
    if args.json:
        emit(out)
        return 0
    lo, hi = out["ci95_cm3"]
    print(f"workspace ({limits} limits): {out['volume_cm3']:.0f} cm^3, 95% CI [{lo:.0f}, {hi:.0f}] "
          f"({out['hits']} of {out['samples']} samples in a {out['bound_cm3']:.0f} cm^3 cylinder, "
          f"seed {out['seed']})")
    print(f"the report's ellipsoid estimate, ignoring the limits: {out['report_ellipsoid_cm3']:.0f} cm^3")
    if args.plot:
        print(f"picture: {args.plot}")
    sys.stdout.flush()
    return 0
