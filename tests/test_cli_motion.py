"""The CLI's torque, line, rigm, workspace subcommands: JSON contracts, the report's golden
torque, infeasible lines (exit 1 with the reason), bad input (one line on stderr, exit 2)."""
from __future__ import annotations

import json

import pytest

from host.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:   # argparse errors
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- torque
def test_torque_golden_report_case(capsys):
    code, out, _ = run(capsys, "torque", "--json", "0", "22", "0", "0", "0", "0", "--load-kg", "0.2")
    assert code == 0
    res = json.loads(out)
    assert set(res) >= {"torque_Nm", "torque_kgfcm", "margin"}
    assert len(res["torque_Nm"]) == len(res["torque_kgfcm"]) == len(res["margin"]) == 6
    assert round(res["torque_kgfcm"][2], 2) == 2.59
    assert res["torque_Nm"][2] == pytest.approx(0.2543, abs=1e-4)
    assert res["margin"][2] == pytest.approx(3.1 - 2.5926, abs=1e-3)
    assert res["margin"][1] is None and res["holds"] is True


def test_torque_force_equals_load(capsys):
    _, a, _ = run(capsys, "torque", "--json", "10", "5", "20", "-30", "40", "10", "--load-kg", "0.2")
    _, b, _ = run(capsys, "torque", "--json", "10", "5", "20", "-30", "40", "10",
                  "--force", "0", "0", "-1.962")
    assert json.loads(a)["torque_Nm"] == pytest.approx(json.loads(b)["torque_Nm"], abs=1e-6)
    code, c, _ = run(capsys, "torque", "--json", "10", "5", "20", "-30", "40", "10",
                     "--force", "0", "0", "0", "0", "0", "-0.1")
    assert code == 0
    # a pure moment about -z0 at the tool: joint 1 (axis z0) pushes back with +0.1 N m
    assert json.loads(c)["torque_Nm"][0] == pytest.approx(0.1, abs=1e-9)


def test_torque_text(capsys):
    code, out, _ = run(capsys, "torque", "0", "22", "0", "0", "0", "0", "--load-kg", "0.2")
    assert code == 0 and "q3" in out and "2.5926" in out and "all servos hold" in out


@pytest.mark.parametrize("argv", [
    ["torque", "0", "22", "0", "0", "0"],
    ["torque", "0", "22", "0", "0", "0", "0", "--force", "1", "2"],
    ["torque", "0", "22", "0", "0", "0", "0", "--force", "1", "2", "3", "4"],
    ["torque", "0", "22", "0", "0", "0", "0", "--load-kg", "-1"],
    ["torque", "0", "22", "0", "0", "0", "0", "--load-kg", "nan"],
    ["torque", "0", "22", "0", "0", "0", "x"],
    ["torque", "0", "22", "0", "0", "0", "0", "--load-kg", "0.2", "--force", "0", "0", "1"],
    ["line", "--start", "0", "0", "0", "0", "30", "--to", "0", "0", "0", "0", "0", "0"],
    ["line", "--start", "0", "0", "0", "0", "30", "0", "--to", "1", "2", "3"],
    ["line", "--start", "0", "0", "0", "0", "30", "0", "--to", "0", "118", "48", "0", "0", "0",
     "--step-mm", "0"],
    ["line", "--start", "0", "0", "0", "0", "30", "0", "--to", "0", "118", "48", "0", "0", "0",
     "--points", "1"],
    ["rigm", "--start", "0", "0", "0", "0", "30", "0", "--to", "1", "2", "3"],
    ["rigm", "--start", "0", "0", "0", "0", "30", "0", "--to", "1", "2", "3", "4", "--position-only"],
    ["rigm", "--start", "0", "0", "0", "0", "30", "0", "--to", "1", "2", "inf"],
    ["workspace", "--samples", "0"],
    ["workspace", "--samples", "-5"],
    ["torque", "--params", "/nonexistent.json", "0", "0", "0", "0", "0", "0"],
])
def test_bad_input_is_one_line_on_stderr_and_exit_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2, (argv, out, err)
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and "error" in err, err


# ---------------------------------------------------------------- line
def test_line_json_contract(capsys):
    # from q = (0, 0, 0, 0, 30, 0), tool at (0, 110.765, 75), rpy (0, -60, -90): 20 mm along x
    code, out, _ = run(capsys, "line", "--json", "--start", "0", "0", "0", "0", "30", "0",
                       "--to", "20", "110.765372", "75", "0", "-60", "-90")
    assert code == 0, out
    res = json.loads(out)
    assert len(res["q"]) == len(res["p"]) == 21
    assert all(len(q) == 6 for q in res["q"]) and all(len(p) == 3 for p in res["p"])
    assert res["p"][0] == pytest.approx([0.0, 110.765372, 75.0], abs=1e-3)
    assert res["p"][-1] == pytest.approx([20.0, 110.765372, 75.0], abs=1e-3)
    for p in res["p"]:
        assert p[1] == pytest.approx(110.765372, abs=1e-3) and p[2] == pytest.approx(75.0, abs=1e-3)
    code, out, _ = run(capsys, "line", "--json", "--start", "0", "0", "0", "0", "30", "0",
                       "--to", "20", "110.765372", "75", "0", "-60", "-90", "--step-mm", "5")
    assert len(json.loads(out)["q"]) == 5


def test_line_infeasible_exit_1_with_the_reason(capsys):
    # a reachable end pose the straight line cannot get to: q4 leaves its limits on the way
    to = ("--to", "-55.949", "66.493", "9.689", "-125.099", "-3.010", "50.689")
    code, out, _ = run(capsys, "line", "--json", "--start", "0", "0", "0", "0", "30", "0", *to)
    assert code == 1
    res = json.loads(out)
    assert res["ok"] is False and res["reason"].startswith("line refused: at ")
    assert res["status"] == "limit:q4" and 0 < res["at_mm"] < res["length_mm"]
    code, out, _ = run(capsys, "line", "--start", "0", "0", "0", "0", "30", "0", *to)
    assert code == 1 and out.startswith("line refused: at ")


@pytest.mark.parametrize("x", ["-1e308", "1e38", "400"])
def test_line_and_rigm_refuse_an_unreachable_target_at_once(capsys, x):
    """As ik does: no point is planned towards a pose no configuration reaches (1e38 planned
    58 points first, 1e308 overflowed the point count, rigm divided by zero)."""
    start = ("--start", "0", "0", "0", "0", "30", "0")
    for cmd in ("line", "rigm"):
        code, out, err = run(capsys, cmd, "--json", *start, "--to", x, "100", "90", "0", "-60", "-90")
        res = json.loads(out)
        assert code == 1 and not err and res["status"] == "unreachable" and not res["ok"]
        assert res["reason"].startswith(cmd + " refused: the end pose is out of reach")
    code, out, err = run(capsys, "rigm", *start, "--to", x, "100", "90", "--position-only")
    assert code == 1 and not err and out.startswith("rigm refused: the target point")


def test_line_and_rigm_refuse_a_start_outside_the_limits(capsys):
    for cmd in ("line", "rigm"):
        code, out, _ = run(capsys, cmd, "--start", "0", "100", "0", "0", "30", "0",
                           "--to", "10", "100", "90", "0", "-60", "-90")
        assert code == 1 and out.startswith(cmd + " refused: the start is outside the limits: l2")


# ---------------------------------------------------------------- rigm
def test_rigm_json(capsys):
    code, out, _ = run(capsys, "rigm", "--json", "--start", "0", "0", "0", "0", "30", "0",
                       "--to", "10", "105", "70", "0", "-60", "-90")
    res = json.loads(out)
    assert code == 0 and res["status"] == "converged" and res["converged"] is True
    assert res["error_mm"] <= 1e-3 and res["error_deg"] <= 1e-5 / 0.0174 and len(res["q"]) == 6
    assert res["p"] == pytest.approx([10, 105, 70], abs=1e-3)
    code, out, _ = run(capsys, "rigm", "--json", "--start", "0", "0", "0", "0", "30", "0",
                       "--to", "20", "100", "70", "--position-only")
    res = json.loads(out)
    assert code == 0 and res["converged"] and res["p"] == pytest.approx([20, 100, 70], abs=1e-3)


def test_rigm_not_converged_exit_1(capsys):
    # a reachable target, one iteration allowed
    args = ("--start", "0", "0", "0", "0", "30", "0", "--to", "10", "100", "90", "0", "-60", "-90",
            "--max-iter", "1")
    code, out, _ = run(capsys, "rigm", "--json", *args)
    res = json.loads(out)
    assert code == 1 and res["converged"] is False and res["status"] != "converged"
    assert res["iterations"] == 1
    code, out, _ = run(capsys, "rigm", *args)
    assert code == 1 and "iterations" in out


# ---------------------------------------------------------------- workspace
def test_workspace_json_seeded_and_plot(capsys, tmp_path):
    png = tmp_path / "w.png"
    code, out, _ = run(capsys, "workspace", "--json", "--samples", "600", "--seed", "3",
                       "--plot", str(png), "--plot-step", "12")
    assert code == 0
    a = json.loads(out)
    assert set(a) >= {"volume_cm3", "ci95_cm3", "samples", "hits", "seed", "report_ellipsoid_cm3"}
    assert a["samples"] == 600 and a["seed"] == 3 and a["limits"] == "params"
    assert a["ci95_cm3"][0] < a["volume_cm3"] < a["ci95_cm3"][1]
    assert round(a["report_ellipsoid_cm3"]) == 9688
    assert png.read_bytes()[:4] == b"\x89PNG"
    code, out, _ = run(capsys, "workspace", "--json", "--samples", "600", "--seed", "3")
    b = json.loads(out)
    assert b["volume_cm3"] == a["volume_cm3"] and b["hits"] == a["hits"]
    code, out, _ = run(capsys, "workspace", "--json", "--samples", "600", "--seed", "3",
                       "--report-limits")
    c = json.loads(out)
    assert c["limits"] == "report" and c["volume_cm3"] > a["volume_cm3"]


def test_workspace_bad_plot_path(capsys):
    code, out, err = run(capsys, "workspace", "--samples", "50", "--plot", "/nonexistent/dir/x.png")
    assert code == 2 and len(err.strip().splitlines()) == 1
