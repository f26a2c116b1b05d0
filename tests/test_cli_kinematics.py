"""The CLI's fk, ik, jac subcommands: JSON contracts, golden numbers, bad input -> exit 2."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from conftest import ROOT
from fwtest import report_params as report_limits
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host.cli import main

GUI = "0.2960 -0.5000 0.8140 104.939 -0.1710 -0.8660 -0.4700 -60.587 0.9400 0 -0.3420 61.544".split()


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as e:   # argparse errors
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def report_params(tmp_path, params_dict):
    p = report_limits(params_dict)
    f = tmp_path / "report_limits.json"
    f.write_text(json.dumps(p))
    return str(f)


def test_fk_home_json(capsys):
    code, out, _ = run(capsys, "fk", "--json", "0", "0", "0", "0", "0", "0")
    assert code == 0
    res = json.loads(out)
    assert res["p"] == [0.0, 118.0, 48.0]
    assert res["T"][3] == [0.0, 0.0, 0.0, 1.0]
    assert res["within_limits"] is True


def test_fk_text_has_matrix_position_rpy(capsys):
    code, out, _ = run(capsys, "fk", "10", "5", "-20", "30", "40", "-50")
    assert code == 0
    assert "T06" in out and "position (mm)" in out and "RPY (deg)" in out


def test_ik_gui_matrix_default_limits_unreachable_with_reason(capsys):
    code, out, _ = run(capsys, "ik", "--json", "--matrix", *GUI)
    res = json.loads(out)
    assert code == 1 and res["reachable"] is False and res["solutions"] == []
    assert "joint limits" in res["reason"]


def test_ik_gui_matrix_report_limits_four_solutions(capsys, report_params):
    code, out, _ = run(capsys, "ik", "--json", "--params", report_params, "--matrix", *GUI)
    res = json.loads(out)
    assert code == 0 and res["reachable"] and res["reason"] == ""
    assert len(res["solutions"]) == 4
    assert all(abs(abs(s[1]) - 15.0) < 0.05 for s in res["solutions"])


def test_ik_rpy_round_trip_nearest_first(capsys):
    q = ["12", "-7.5", "20", "-35", "55", "10"]
    _, out, _ = run(capsys, "fk", "--json", *q)
    fk = json.loads(out)
    code, out, _ = run(capsys, "ik", "--json", "--near", *q, *map(str, fk["p"] + fk["rpy_deg"]))
    res = json.loads(out)
    assert code == 0
    assert res["solutions"][0] == pytest.approx([float(v) for v in q], abs=1e-3)


def test_ik_text_table(capsys):
    code, out, _ = run(capsys, "ik", "0", "118", "48", "-90", "-90", "0")
    assert code == 0 and "solution(s)" in out


def test_ik_batch_good_and_bad_lines(capsys, monkeypatch):
    import io
    lines = [json.dumps([0, 1, 0, 0, 0, 0, 1, 118, 1, 0, 0, 48]), "not json", "[1, 2]",
             '[0, 1, 0, 0, 0, 0, 1, 118, 1, 0, 0, NaN]', '[0, 1, 0, 0, 0, 0, 1, 118, 1, 0, 0, "x"]',
             json.dumps([float(v) for v in GUI]), ""]
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(lines) + "\n"))
    code, out, err = run(capsys, "ik", "--batch", "--json")
    rows = [json.loads(x) for x in out.splitlines()]
    assert code == 0 and len(rows) == 6
    assert rows[0]["reachable"] and rows[0]["solutions"] == [[0.0] * 6]
    assert rows[1]["line"] == 2 and "JSON" in rows[1]["error"]
    assert "expected 12 numbers, got 2" in rows[2]["error"]
    assert "finite" in rows[3]["error"]
    assert "not a number" in rows[4]["error"]
    assert rows[5]["reachable"] is False
    assert err.count("\n") == 4


def test_jac_json_det_matches_closed_form(capsys):
    code, out, _ = run(capsys, "jac", "--json", "0", "10", "0", "0", "90", "0")
    res = json.loads(out)
    assert code == 0
    assert res["det"] == pytest.approx(4736.0) and res["det_closed"] == pytest.approx(4736.0)
    assert res["singularities"] == [] and len(res["J"]) == 6
    code, out, _ = run(capsys, "jac", "--json", "0", "10", "0", "0", "0", "0")
    assert json.loads(out)["singularities"] == ["wrist"]


@pytest.mark.parametrize("argv,needle", [
    (["fk", "0", "0", "0", "0", "0"], "expected 6 joint values"),
    (["fk", "0", "0", "0", "0", "0", "0", "0"], "expected 6 joint values"),
    (["fk", "0", "0", "0", "0", "0", "abc"], "'abc' is not a number"),
    (["fk", "0", "0", "0", "nan", "0", "0"], "not a finite number"),
    (["fk", "0", "0", "0", "-inf", "0", "0"], "not a finite number"),
    (["ik", "1", "2", "3"], "expected X Y Z ROLL PITCH YAW"),
    (["ik", "--matrix", "1", "2"], "expected 12 arguments"),
    (["ik", "--matrix", *GUI, "1", "2", "3", "4", "5", "6"], "not both"),
    (["jac", "1e999", "0", "0", "0", "0", "0"], "not a finite number"),
    (["fk", "--params", "/nonexistent.json", "0", "0", "0", "0", "0", "0"], "cannot read"),
])
def test_bad_input_one_line_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert needle in err and err.count("\n") == 1, err


def test_bad_params_file_names_the_key(capsys, tmp_path, params_dict):
    p = json.loads(json.dumps(params_dict))
    p["joints"][2]["min"] = 100.0
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(p))
    code, _, err = run(capsys, "fk", "--params", str(f), "0", "0", "0", "0", "0", "0")
    assert code == 2 and "joints[2]" in err and "min" in err


def test_negative_exponent_numbers_are_values(capsys):
    code, out, _ = run(capsys, "fk", "--json", "-1e-3", "0", "0", "0", "0", "-.5")
    assert code == 0 and json.loads(out)["q"][0] == -0.001


token = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6),
                  st.integers(-1000, 1000).map(str))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cmd=st.sampled_from(["fk", "jac", "ik"]), args=st.lists(token, max_size=14))
def test_fuzzed_arguments_never_crash(capsys, cmd, args):
    code, out, err = run(capsys, cmd, *args)
    assert code in (0, 1, 2)
    if code == 2:
        assert err.count("\n") == 1 and "error" in err and "Traceback" not in err
    else:
        assert "Traceback" not in err


def test_python_m_host_and_console_script(tmp_path):
    r = subprocess.run([sys.executable, "-m", "host", "fk", "--json", "0", "0", "0", "0", "0", "0"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["p"] == [0.0, 118.0, 48.0]
    script = ROOT / ".venv" / "bin" / "robotworks"
    assert script.exists(), "the console script is installed into .venv by `make`"
    r = subprocess.run([str(script), "jac", "--json", "0", "0", "0", "0", "90", "0"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0 and math.isclose(json.loads(r.stdout)["det"], 64 * 64)


def test_demo_json(capsys):
    import json
    from host.cli import main
    assert main(["demo", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["home"]["p"] == [0.0, 118.0, 48.0] and res["ik"]["reachable"]
    assert [20.0, 10.0, 15.0, -30.0, 45.0, 60.0] in [[round(v, 3) for v in s] for s in res["ik"]["solutions"]]
