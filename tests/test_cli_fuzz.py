"""The CLI's promise under extreme numbers: exit 0, 1 (refused, with the reason) or 2 (bad
arguments: one line on stderr), never a traceback, and --json output that is strict JSON."""
from __future__ import annotations

import json

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host.cli import main

EXTREMES = ["1e308", "-1e308", "1e38", "-1e38", "3.4028235e38", "1e-320", "-0", "0",
            "123456789012345678901234567890", "22", "-22", "90", "30", "0.5", "-45"]
BAD = ["nan", "inf", "-inf", "1e400", "abc", ""]
# mostly numbers the parser takes, so the maths behind it is reached
number = st.one_of(st.sampled_from(EXTREMES), st.sampled_from(EXTREMES),
                   st.floats(allow_nan=False, allow_infinity=False).map(repr),
                   st.sampled_from(BAD))


def six(draw):
    return [draw(number) for _ in range(6)]


@st.composite
def command(draw):
    kind = draw(st.sampled_from(["fk", "ik", "jac", "torque", "torque-load", "torque-force",
                                 "line", "rigm", "rigm-pos", "ik-matrix"]))
    if kind in ("fk", "ik", "jac", "torque"):
        return [kind, *six(draw)]
    if kind == "torque-load":
        return ["torque", *six(draw), "--load-kg", draw(number)]
    if kind == "torque-force":
        return ["torque", *six(draw), "--force", *[draw(number) for _ in range(3)]]
    if kind == "ik-matrix":
        return ["ik", "--matrix", *[draw(number) for _ in range(12)]]
    if kind == "rigm-pos":
        return ["rigm", "--start", *six(draw), "--to", *six(draw)[:3], "--position-only",
                "--max-iter", "5"]
    return [kind, "--start", *six(draw), "--to", *six(draw)] + (["--max-iter", "5"] if kind == "rigm" else [])


def _no_constant(name: str) -> None:
    raise AssertionError(f"{name} in --json output (not JSON; a strict reader refuses it)")


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])   # capsys is read out each time
@given(argv=command(), as_json=st.booleans())
def test_extreme_numbers_never_break_the_cli(capsys, argv, as_json):
    argv = argv + (["--json"] if as_json else [])
    try:
        code = main(argv)
    except SystemExit as e:          # argparse: bad arguments
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert err.count("\n") == 1 and err.endswith("\n") and "error" in err, (argv, err)
    if as_json and code in (0, 1) and out.strip():
        for line in out.strip().splitlines():
            json.loads(line, parse_constant=_no_constant)


def _run(capsys, argv):
    try:
        code = main(argv)
    except SystemExit as e:
        code = int(e.code or 0)
    return (code, *capsys.readouterr())


def test_the_reported_breakages_are_one_line_errors(capsys, tmp_path):
    """Each of these printed a traceback (or nan with exit 0) before."""
    cases = [
        ["torque", "0", "22", "0", "0", "0", "0", "--load-kg", "1e308"],
        ["torque", "0", "22", "0", "0", "0", "0", "--force", "1e308", "0", "0"],
        ["tasks", "export", str(tmp_path / "nonexistent" / "x.json")],
        ["workspace", "--samples", "100000000"],
        ["workspace", "--plot-step", "1e-300", "--plot", str(tmp_path / "w.png")],
    ]
    for argv in cases:
        code, out, err = _run(capsys, argv)
        assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (argv, err)
        assert not out
    assert not (tmp_path / "w.png").exists()
