"""CLI subcommands fk, ik, jac (and demo): the arm's kinematics in degrees and mm."""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import kinematics
import rotation
from host.cliutil import (UsageError, emit, finite, joint_value, load_arm, numbers, r,
                          rpy_pose)

DEG = math.pi / 180.0
Q_NAMES = ("Q1", "L2", "Q3", "Q4", "Q5", "Q6")


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("fk", parents=[common], help="DGM: tool pose of a joint configuration",
                       description="Tool pose for joint values in degrees (l2 in mm).")
    add_q(p)
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("ik", parents=[common], help="closed-form IGM: every valid solution",
                       description="All valid joint solutions of a tool pose, nearest first "
                                   "when --near is given. Exit 1 when there is none.")
    p.add_argument("pose", nargs="*", type=finite, metavar="X Y Z ROLL PITCH YAW",
                   help="position mm and RPY degrees (R = Rz(yaw) Ry(pitch) Rx(roll))")
    p.add_argument("--matrix", nargs=12, type=finite, metavar="M",
                   help="r11 r12 r13 px r21 r22 r23 py r31 r32 r33 pz (the report's T06 rows)")
    p.add_argument("--near", nargs=6, type=joint_value, metavar="Q",
                   help="sort solutions by distance to this configuration (deg, mm)")
    p.add_argument("--batch", action="store_true",
                   help="read JSON lines of 12 matrix numbers from stdin; one result per line")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("jac", parents=[common], help="Jacobian, determinant, singularity case")
    add_q(p)
    p.set_defaults(func=cmd_jac)

    p = sub.add_parser("demo", parents=[common], help="a short fk/ik tour of the arm")
    p.set_defaults(func=cmd_demo)


def add_q(p: argparse.ArgumentParser) -> None:
    p.add_argument("q", nargs="*", type=joint_value, metavar="Q1 L2 Q3 Q4 Q5 Q6",
                   help="joint values: degrees, l2 in mm")


def six_q(args: argparse.Namespace) -> list[float]:
    if len(args.q) != 6:
        raise UsageError(f"expected 6 joint values Q1 L2 Q3 Q4 Q5 Q6 (deg, mm), got {len(args.q)}")
    return args.q


def pose_json(arm: kinematics.Arm, q: tuple) -> dict[str, Any]:
    R, p = arm.fk(q)
    T = [[r(R[i][0]), r(R[i][1]), r(R[i][2]), r(p[i])] for i in range(3)] + [[0.0, 0.0, 0.0, 1.0]]
    rpy = rotation.R_to_rpy(R)
    return {"q": [r(v) for v in arm.to_user(q)], "T": T, "p": [r(v) for v in p],
            "rpy_deg": [r(a / DEG) for a in rpy]}


def cmd_fk(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = arm.to_internal(six_q(args))
    out = pose_json(arm, q)
    j = arm.limit_violation(q)
    out["within_limits"] = j < 0
    if j >= 0:
        out["limit"] = arm.names[j]
    if args.json:
        emit(out)
        return 0
    print("T06 =")
    for row in out["T"]:
        print("  " + " ".join(f"{v:11.4f}" for v in row))
    print("position (mm):   x={:.3f} y={:.3f} z={:.3f}".format(*out["p"]))
    print("RPY (deg):    roll={:.3f} pitch={:.3f} yaw={:.3f}".format(*out["rpy_deg"]))
    if j >= 0:
        print(f"note: {arm.names[j]} is outside its joint limits")
    return 0


def _pose_from_args(args: argparse.Namespace) -> tuple[tuple, tuple]:
    if args.matrix is not None:
        if args.pose:
            raise UsageError("give either X Y Z ROLL PITCH YAW or --matrix, not both")
        return matrix_pose(args.matrix)
    if len(args.pose) != 6:
        raise UsageError(f"expected X Y Z ROLL PITCH YAW (6 numbers) or --matrix, got {len(args.pose)} numbers")
    return rpy_pose(args.pose)


def matrix_pose(m: list[float]) -> tuple[tuple, tuple]:
    R = ((m[0], m[1], m[2]), (m[4], m[5], m[6]), (m[8], m[9], m[10]))
    return R, (m[3], m[7], m[11])


def ik_result(arm: kinematics.Arm, R: tuple, p: tuple, near: tuple | None) -> dict[str, Any]:
    sols = arm.ik(R, p, q_near=near)
    return {"reachable": bool(sols),
            "solutions": [[r(v) for v in arm.to_user(q)] for q in sols],
            "reason": "" if sols else arm.why(R, p)}


def cmd_ik(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    near = arm.to_internal(args.near) if args.near is not None else None
    if args.batch:
        if args.pose or args.matrix is not None:
            raise UsageError("--batch reads poses from stdin: give no pose arguments")
        return _ik_batch(arm, near)
    R, p = _pose_from_args(args)
    res = ik_result(arm, R, p, near)
    if args.json:
        emit(res)
    elif res["reachable"]:
        print(f"{len(res['solutions'])} solution(s) (deg, l2 mm):")
        print("   #" + "".join(f"{n:>10}" for n in ("q1", "l2", "q3", "q4", "q5", "q6")))
        for i, s in enumerate(res["solutions"], 1):
            print(f"{i:4d}" + "".join(f"{v:10.3f}" for v in s))
    else:
        print(f"unreachable: {res['reason']}")
    return 0 if res["reachable"] else 1


def _ik_batch(arm: kinematics.Arm, near: tuple | None) -> int:
    for n, line in enumerate(sys.stdin, 1):
        text = line.strip()
        if not text:
            continue
        try:
            try:
                values = json.loads(text)
            except ValueError as e:
                raise UsageError(f"line {n}: not valid JSON ({e})") from None
            m = numbers(values, 12, f"line {n}")
            R, p = matrix_pose(m)
            res = ik_result(arm, R, p, near)
        except UsageError as e:
            res = {"line": n, "error": str(e)}
            sys.stderr.write(f"robotworks ik: {e}\n")
        emit(res)
        sys.stdout.flush()
    return 0


def cmd_jac(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = arm.to_internal(six_q(args))
    J = arm.jacobian(q)
    out = {"J": [[r(v) for v in row] for row in J], "det": r(kinematics.det6(J)),
           "det_closed": r(arm.det_closed(q)), "singularities": list(arm.singularities(q)),
           "factors": dict(zip(("cos_q3", "sin_q5", "rho_ratio"), (r(v) for v in arm.singularity_factors(q))))}
    if args.json:
        emit(out)
        return 0
    print("J (rows vx vy vz [mm], wx wy wz [rad]; columns q1..q6, l2 column per mm):")
    for row in out["J"]:
        print("  " + " ".join(f"{v:10.4f}" for v in row))
    print(f"det J = {out['det']:.4f} (numeric), {out['det_closed']:.4f} (closed form L3 c3 s5 (l2 + L3 c3))")
    print("singularity: " + (", ".join(out["singularities"]) or "none"))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    home = pose_json(arm, (0.0,) * 6)
    qu = (20.0, 10.0, 15.0, -30.0, 45.0, 60.0)
    q = arm.to_internal(qu)
    R, p = arm.fk(q)
    res = ik_result(arm, R, p, q)
    if args.json:
        emit({"home": home, "pose": {"q": list(qu), "p": [round(v, 3) for v in p]}, "ik": res})
        return 0
    print("RobotWorks demo: q = 0 puts the tool at (0, 118, 48) mm")
    print("  fk 0 0 0 0 0 0 -> p =", home["p"], "rpy =", home["rpy_deg"])
    print("  fk 20 10 15 -30 45 60 -> p =", [round(v, 3) for v in p])
    print(f"  ik of that pose -> {len(res['solutions'])} valid solution(s), nearest first:")
    for s in res["solutions"]:
        print("    ", [round(v, 3) for v in s])
    return 0
