"""CLI subcommand `tasks`: the board's recorded poses on the PC, and replayed as straight lines.

    python -m host tasks list [--port PORT] [--json]
    python -m host tasks export FILE [--port PORT]
    python -m host tasks import FILE [--port PORT]
    python -m host tasks play A B [C ...] [--port PORT] [--json]

Tasks are what `TASK SAVE name` records on the board (the report's task menu): six joint
values in degrees and mm, in `tasks.json` on its flash. `export` writes them to a file of the
same form ({"schema": 1, "tasks": {...}}); `import` checks such a file whole (names, six
numbers each, inside the joint limits) before it sends anything, then `TASK SET`s each one.
`play` is teach-and-repeat: a joint move to the first task, then a straight line to each
next one, every leg planned first on the PC with the firmware's own trajectory code
(trajectory.Line, from the q the leg before ends at): a leg that cannot be drawn straight,
or that reaches its task in another arm configuration than the one recorded, is reported
(which leg, why, where along it) and nothing moves (exit 1). No --port: a virtual board.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

from host.cliutil import UsageError, board_port, emit, load_arm, open_link, output_path, save

log = logging.getLogger("robotworks.tasks")


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("tasks", parents=[common], help="recorded poses: list, export, import, play",
                       description="The board's recorded poses (TASK SAVE): list them, export or "
                                   "import them as a JSON file, or play a sequence as straight "
                                   "lines, planned whole before anything moves.")
    p.add_argument("action", choices=("list", "export", "import", "play"))
    p.add_argument("args", nargs="*", metavar="ARG", help="FILE (export, import) or task names (play)")
    p.add_argument("--port", help="serial port of the board (default: start a virtual board)")
    p.add_argument("--baud", type=int, default=115200)
    p.set_defaults(func=cmd_tasks)


# ---------------------------------------------------------------------- the board
def _command(link, text: str, timeout: float = 10.0) -> list[str]:
    out = link.command(text, timeout=timeout)
    if not out or out[-1] != "ok":
        raise BoardRefused(text, out[-1] if out else "no answer")
    return out


class BoardRefused(Exception):
    def __init__(self, line: str, answer: str) -> None:
        super().__init__(f"the board refused {line!r}: {answer}")


def board_tasks(link) -> dict[str, list[float]]:
    """name -> six joint values (deg, mm), from TASK LIST."""
    tasks = {}
    for line in _command(link, "TASK LIST"):
        if line.startswith("[TASK:") and line.endswith("]"):
            name, _, values = line[len("[TASK:"):-1].partition(":")
            tasks[name] = [float(v) for v in values.split(",")]
    return tasks


# ---------------------------------------------------------------------- files
def read_task_file(path: str, arm) -> dict[str, list[float]]:
    """The tasks of a file written by `export` (or by hand), checked whole: UsageError names
    the first problem (bad JSON, schema, name, count, number, joint limit)."""
    import tasks as fw_tasks
    try:
        obj = json.loads(Path(path).read_text())
    except OSError as e:
        raise UsageError(f"{path}: cannot read it: {e.strerror or e}") from None
    except ValueError as e:
        raise UsageError(f"{path}: not JSON: {e}") from None
    if not isinstance(obj, dict) or obj.get("schema") != 1 or not isinstance(obj.get("tasks"), dict):
        raise UsageError(f'{path}: expected {{"schema": 1, "tasks": {{"name": [q1, l2, q3, q4, q5, q6]}}}}')
    out = {}
    if len(obj["tasks"]) > fw_tasks.MAX_TASKS:
        raise UsageError(f"{path}: more than {fw_tasks.MAX_TASKS} tasks")
    for name, q in obj["tasks"].items():
        bad = fw_tasks.check_name(name)
        if bad:
            raise UsageError(f"{path}: task {name!r}: {bad}")
        if (not isinstance(q, list) or len(q) != 6
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in q)
                or not all(math.isfinite(v) for v in q)):
            raise UsageError(f"{path}: task {name!r}: expected six finite numbers (deg, mm), got {q!r}")
        j = arm.limit_violation(arm.to_internal(q), 1e-6)
        if j >= 0:
            lo, hi = arm.to_user(arm.lo)[j], arm.to_user(arm.hi)[j]
            raise UsageError(f"{path}: task {name!r}: {arm.names[j]} = {q[j]:g} is outside [{lo:g}, {hi:g}]")
        out[name] = [float(v) for v in q]
    return out


# ---------------------------------------------------------------------- planning
def plan_legs(arm, tasks: dict[str, list[float]], names: list[str]) -> list[dict]:
    """Plan the replay of names: a joint move to the first, then straight lines. One dict
    per line leg: from, to, length_mm, ok, reason (why not, with the mm along it)."""
    import trajectory
    legs = []
    q = arm.to_internal(tasks[names[0]])
    for a, b in zip(names, names[1:]):
        qb = arm.to_internal(tasks[b])
        R, p = arm.fk(qb)
        line = trajectory.Line(arm, q, R, p)
        leg = {"from": a, "to": b, "length_mm": round(line.length_mm, 3), "ok": bool(line.ok),
               "reason": "" if line.ok else line.reason}
        if line.ok and arm.distance(line.q_end, qb) > 1e-3:
            leg["ok"] = False
            leg["reason"] = (f"the line reaches {b}'s pose in another arm configuration than the "
                             f"recorded one (q = {', '.join('%.2f' % v for v in arm.to_user(line.q_end))})")
        legs.append(leg)
        if not leg["ok"]:
            break
        q = line.q_end
    return legs


# ---------------------------------------------------------------------- the command
def cmd_tasks(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    act = args.action
    want = {"list": (0, 0), "export": (1, 1), "import": (1, 1), "play": (2, 10 ** 6)}[act]
    if not want[0] <= len(args.args) <= want[1]:
        what = {"list": "no arguments", "export": "one FILE", "import": "one FILE",
                "play": "two or more task names"}[act]
        raise UsageError(f"tasks {act} takes {what}")
    new = read_task_file(args.args[0], arm) if act == "import" else None
    if act == "export":
        output_path(args.args[0])            # before the board is asked anything
    with board_port(args, "tasks") as (port, virtual):
        link = open_link(port, args.baud, virtual, lambda m: log.info("%s", m))
        try:
            return _run(args, act, arm, link, new)
        except BoardRefused as e:
            sys.stderr.write(f"robotworks tasks: {e}\n")
            return 1
        finally:
            link.close()


def _run(args, act: str, arm, link, new) -> int:
    from host.stream import Streamer
    if act == "import":
        for name, q in new.items():
            _command(link, "TASK SET %s %s" % (name, " ".join("%.4f" % v for v in q)))
        if args.json:
            emit({"imported": sorted(new)})
        else:
            print(f"{len(new)} task(s) imported: {', '.join(sorted(new))}")
        return 0
    tasks = board_tasks(link)
    if act == "list":
        if args.json:
            emit({"tasks": tasks})
        else:
            for name in sorted(tasks):
                print(f"{name:16s} " + " ".join("%9.3f" % v for v in tasks[name]))
            if not tasks:
                print("(no tasks: TASK SAVE name records the pose)")
        return 0
    if act == "export":
        path = Path(args.args[0])
        tmp = path.with_name(path.name + ".tmp")
        body = ",\n".join("  %s: %s" % (json.dumps(n), json.dumps(tasks[n])) for n in sorted(tasks))
        text = '{"schema": 1, "tasks": {\n%s\n}}\n' % body
        save(lambda: (tmp.write_text(text), tmp.replace(path)), path)   # whole or not at all
        if args.json:
            emit({"exported": sorted(tasks), "file": str(path)})
        else:
            print(f"{len(tasks)} task(s) written to {path}")
        return 0
    names = args.args
    missing = [n for n in names if n not in tasks]
    if missing:
        raise UsageError(f"no task {', '.join(repr(n) for n in missing)} on the board "
                         f"(it has: {', '.join(sorted(tasks)) or 'none'})")
    legs = plan_legs(arm, tasks, names)
    bad = [leg for leg in legs if not leg["ok"]]
    if bad:
        leg = bad[0]
        if args.json:
            emit({"ok": False, "legs": legs})
        sys.stderr.write(f"robotworks tasks: leg {leg['from']} -> {leg['to']} "
                         f"({leg['length_mm']:.1f} mm): {leg['reason']}; nothing moved\n")
        return 1
    import rotation
    _command(link, "TASK GO " + names[0])
    for leg in legs:
        R, p = arm.fk(arm.to_internal(tasks[leg["to"]]))
        rpy = [math.degrees(v) for v in rotation.R_to_rpy(R)]
        _command(link, "LINE %.4f %.4f %.4f %.4f %.4f %.4f" % (tuple(p) + tuple(rpy)), timeout=30.0)
    final = Streamer(link).wait_idle()
    end = tasks[names[-1]]
    err = max(abs(a - b) for a, b in zip(final.q, end)) if final.q else float("nan")
    if args.json:
        emit({"ok": True, "legs": legs, "final_q": final.q, "state": final.state})
    else:
        for leg in legs:
            print(f"{leg['from']} -> {leg['to']}: straight, {leg['length_mm']:.1f} mm")
        print(f"at {names[-1]}: q = {', '.join('%.3f' % v for v in final.q)} "
              f"(largest difference from the recorded {err:.3f})")
    return 0 if final.state == "Idle" else 1
