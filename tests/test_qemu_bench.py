"""`python -m host.bench --target qemu`: bench/ on the qemu board under -icount, and the bench's
exit status when a script fails (issue 13)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT

from host import bench


@pytest.fixture(scope="module")
def qemu_build():
    r = subprocess.run(["make", "-s", "qemu"], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, "make qemu failed:\n" + (r.stdout + r.stderr)[-3000:]


def test_json_has_instruction_counts_that_repeat(qemu_build):
    """Instruction counts: fk/ik/jacobian of an ARMv6-M MicroPython take tens of thousands of
    instructions, ik the most; a second run gives the same counts (-icount) to within 0.1 %."""
    runs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-m", "host.bench", "--target", "qemu", "--only",
                            "kinematics", "--json"], cwd=ROOT, capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout))
    fig = runs[0]
    assert fig["target"] == "qemu" and fig["instructions_per_us"] == 125
    cases = fig["cases"]
    assert set(cases) == {"fk", "ik", "jacobian"}
    for c in cases.values():
        assert 20_000 < c["instructions"] < 1_000_000 and c["bytes"] > 0
        assert c["instructions"] == pytest.approx(c["us_at_125mhz"] * 125, rel=1e-3)
    assert cases["ik"]["instructions"] > cases["fk"]["instructions"]
    for name, c in runs[1]["cases"].items():
        assert c["instructions"] == pytest.approx(cases[name]["instructions"], rel=1e-3), name


def test_load_follows_the_rates(monkeypatch):
    """The load: cycle at the control rate plus the axis loop at its rate, per 125 M/s."""
    rows = [{"name": "control_cycle_jogging", "us": 4000.0, "alloc": 5000},
            {"name": "axis_loop", "us": 500.0, "alloc": 300},
            {"name": "gc_collect", "us": 10000.0, "alloc": -1},
            {"name": "heap_free", "us": 0.0, "alloc": 50000},
            {"name": "heap_live", "us": 0.0, "alloc": 150000}]
    fig = bench.board_figures(rows)
    assert fig["load_at_125M_instructions_per_s"]["jogging"] == pytest.approx((4000 * 50 + 500 * 500) / 1e6)
    # 5000 * 50 + 300 * 500 = 400 000 bytes/s: 8 collections a second of 10 ms each
    assert fig["gc_load"]["jogging"] == pytest.approx(0.08)
    assert "heap_free" not in fig["cases"] and fig["heap_free_bytes"] == 50000
    assert fig["pico_load_estimate"]["jogging"] == pytest.approx((0.45 + 0.08) * bench.PICO_CPI)


def test_a_failing_bench_script_is_an_error_not_an_empty_table(tmp_path, monkeypatch, capsys):
    (tmp_path / "fw_bad.py").write_text("import benchkit\nraise RuntimeError('broken bench')\n")
    (tmp_path / "benchkit.py").write_text((ROOT / "bench" / "benchkit.py").read_text())
    monkeypatch.setattr(bench, "BENCH", tmp_path)
    assert bench.main(["--only", "bad"]) == 1
    err = capsys.readouterr().err
    assert "fw_bad.py failed" in err and "broken bench" in err


def test_a_failing_anchor_script_is_an_error(tmp_path, monkeypatch, capsys):
    (tmp_path / "fw_ok.py").write_text("import benchkit\nbenchkit.report('x', [1.0])\n")
    (tmp_path / "benchkit.py").write_text((ROOT / "bench" / "benchkit.py").read_text())
    (tmp_path / "anchors_bad.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.setattr(bench, "BENCH", tmp_path)
    assert bench.main(["--only", "ok", "--anchors"]) == 1
    assert "anchors_bad.py exited with 3" in capsys.readouterr().err
