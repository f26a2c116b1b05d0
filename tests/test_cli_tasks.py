"""`python -m host tasks`: task files checked whole, legs planned before anything moves, and
import / list / play / export end to end on a virtual board."""
from __future__ import annotations

import json

import pytest

from host import cli_tasks
from host.cli import main
from host.cliutil import UsageError


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


GOOD = {"a": [0, 0, 0, 0, 30, 0], "b": [10, 5, 10, 0, 40, 0], "c": [-10, 0, 20, 10, 30, 0]}


@pytest.mark.parametrize("text, says", [
    ("{", "not JSON"),
    ('{"schema": 2, "tasks": {}}', '"schema": 1'),
    ('{"schema": 1, "tasks": []}', '"schema": 1'),
    ('{"schema": 1, "tasks": {"bad name": [0, 0, 0, 0, 0, 0]}}', "letters, digits"),
    ('{"schema": 1, "tasks": {"a": [0, 0, 0]}}', "six finite numbers"),
    ('{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, NaN]}}', "six finite numbers"),
    ('{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, true]}}', "six finite numbers"),
    ('{"schema": 1, "tasks": {"a": [0, 0, 0, "1", 0, 0]}}', "six finite numbers"),
    ('{"schema": 1, "tasks": {"a": [0, 30, 0, 0, 0, 0]}}', "l2 = 30 is outside [-22, 22]"),
    ('{"schema": 1, "tasks": {"a": [100, 0, 0, 0, 0, 0]}}', "q1 = 100 is outside [-90, 90]"),
])
def test_bad_task_files_are_refused_before_anything_is_sent(capsys, tmp_path, text, says):
    f = tmp_path / "t.json"
    f.write_text(text)
    # a port that does not exist: the file is refused first, no board is opened
    code, out, err = run(capsys, "tasks", "import", str(f), "--port", str(tmp_path / "no-such-port"))
    assert code == 2 and says in err and out == "", err
    assert err.count("\n") == 1


def test_wrong_arguments(capsys, tmp_path):
    for argv in (["tasks", "play", "a"], ["tasks", "export"], ["tasks", "list", "x"]):
        code, out, err = run(capsys, *argv, "--port", str(tmp_path / "none"))
        assert code == 2 and "takes" in err, (argv, err)
    code, out, err = run(capsys, "tasks", "fly")
    assert code == 2


def test_read_task_file_missing(tmp_path, arm):
    with pytest.raises(UsageError, match="cannot read"):
        cli_tasks.read_task_file(str(tmp_path / "none.json"), arm)


def test_legs_planned_and_refused_with_the_reason(arm, params_dict):
    import kinematics
    import params
    from fwtest import report_params
    legs = cli_tasks.plan_legs(arm, GOOD, ["a", "b", "c"])
    assert [leg["ok"] for leg in legs] == [True, True] and legs[0]["length_mm"] > 10
    # a straight line from a to d would pass the wrist singularity: refused, where it fails
    legs = cli_tasks.plan_legs(arm, dict(GOOD, d=[10, 5, 10, 0, -40, 0]), ["a", "d"])
    assert not legs[0]["ok"] and "wrist singularity" in legs[0]["reason"] and " mm" in legs[0]["reason"], legs
    # with free wrist joints the pose of b has a second configuration (q4 and q6 turned by
    # 180 deg, q5 negated): the line gets there in the first one, not the one recorded
    free = kinematics.Arm(params.validate(report_params(params_dict)))
    legs = cli_tasks.plan_legs(free, dict(GOOD, bf=[10, 5, 10, 180, -40, 180]), ["a", "bf"])
    assert not legs[0]["ok"] and "another arm configuration" in legs[0]["reason"], legs
    assert cli_tasks.plan_legs(free, GOOD, ["a", "b"])[0]["ok"]


def test_import_list_play_export_on_a_virtual_board(capsys, tmp_path):
    from host.console import Link
    from host.vboard import VBoardProcess
    src = tmp_path / "t.json"
    src.write_text(json.dumps({"schema": 1, "tasks": GOOD}))
    vb = VBoardProcess()
    try:
        code, out, err = run(capsys, "tasks", "import", str(src), "--port", vb.port)
        assert code == 0 and "3 task(s) imported" in out, (out, err)
        code, out, err = run(capsys, "tasks", "list", "--json", "--port", vb.port)
        assert code == 0 and json.loads(out)["tasks"] == {k: [float(v) for v in q] for k, q in GOOD.items()}
        code, out, err = run(capsys, "tasks", "play", "a", "b", "c", "--json", "--port", vb.port)
        res = json.loads(out)
        assert code == 0 and res["ok"] and res["state"] == "Idle", (out, err)
        assert max(abs(x - y) for x, y in zip(res["final_q"], GOOD["c"])) < 0.05, res["final_q"]
        # a leg through the wrist singularity: refused, nothing moves
        link = Link(vb.port)
        link.open(timeout=5.0)
        try:
            assert link.command("TASK SET d 10 5 10 0 -40 0")[-1] == "ok"
            before, _ = link.query_status()
        finally:
            link.close()
        code, out, err = run(capsys, "tasks", "play", "c", "d", "--port", vb.port)
        assert code == 1 and "leg c -> d" in err and "nothing moved" in err, err
        link = Link(vb.port)
        link.open(timeout=5.0)
        try:
            after, _ = link.query_status()
        finally:
            link.close()
        assert after.q == before.q
        dst = tmp_path / "out.json"
        code, out, err = run(capsys, "tasks", "export", str(dst), "--port", vb.port)
        assert code == 0
        got = json.loads(dst.read_text())
        assert got["schema"] == 1 and set(got["tasks"]) == {"a", "b", "c", "d"}
        assert got["tasks"]["b"] == [float(v) for v in GOOD["b"]]
    finally:
        vb.stop()


from hypothesis import given, settings, strategies as st  # noqa: E402

_JSON = st.recursive(st.none() | st.booleans() | st.integers(-10 ** 6, 10 ** 6)
                     | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20),
                     lambda kids: st.lists(kids, max_size=8) | st.dictionaries(st.text(max_size=18), kids, max_size=6),
                     max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(st.one_of(_JSON, st.builds(lambda t: {"schema": 1, "tasks": t},
                                  st.dictionaries(st.text(max_size=18), _JSON, max_size=5))))
def test_any_task_file_is_refused_cleanly_or_is_valid(tmp_path_factory, arm, obj):
    import math
    f = tmp_path_factory.mktemp("tf") / "t.json"
    try:
        f.write_text(json.dumps(obj))
    except (ValueError, OverflowError):
        return
    try:
        got = cli_tasks.read_task_file(str(f), arm)
    except UsageError as e:
        assert str(e).startswith(str(f)) and "\n" not in str(e)
        return
    # accepted: every task is a good name with six finite numbers inside the limits
    assert set(got) == set(obj["tasks"])
    for name, q in got.items():
        assert len(q) == 6 and all(math.isfinite(v) for v in q)
        assert arm.limit_violation(arm.to_internal(q), 1e-6) < 0
