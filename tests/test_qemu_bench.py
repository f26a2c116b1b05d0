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


PERIODS = ("PERIOD jogging 150 6757.7 6946.7 9344.0 2994.5 376.3 5528 0 0 3761.3\n"
           "PERIOD line 330 7551.9 6943.2 31777.0 3074.6 447.7 6165 52 1 3839.8\n")


def test_period_lines_parse_and_make_the_load():
    """bench/qemu_load.py's periods: the load is the mean period's share of 20 ms, the
    collections' share from the bytes a period allocates, the worst period with one
    collection in it."""
    periods = bench.parse_periods("noise\n" + PERIODS + "PERIOD short 1 2\n")
    assert set(periods) == {"jogging", "line"}
    jog = periods["jogging"]
    assert jog["periods"] == 150 and jog["mean_us"] == 6757.7 and jog["bytes"] == 5528
    assert periods["line"]["plan_periods"] == 52 and periods["line"]["worst_planned"] == 1
    rows = [{"name": "gc_collect", "us": 8000.0, "alloc": -1},
            {"name": "heap_free", "us": 0.0, "alloc": 138000},
            {"name": "heap_live", "us": 0.0, "alloc": 60000}]
    fig = bench.board_figures(rows, periods=periods)
    assert fig["load_at_125M_instructions_per_s"]["jogging"] == pytest.approx(6757.7 / 20000, abs=1e-4)
    # 5528 bytes 50 times a second: one 8 ms collection per 138 000 bytes
    assert fig["gc_load"]["jogging"] == pytest.approx(5528 * 50 / 138000 * 0.008, abs=1e-4)
    assert fig["worst_period_with_gc"]["line"] == pytest.approx((31777.0 + 8000) / 20000, abs=1e-4)
    table = bench.board_table(fig)
    assert "| jogging | 150 | 33.8 % |" in table and "| line | 330 | 37.8 % |" in table
    assert "no (1.08x)" in table and "| 199 % |" in table


def test_collections_come_as_often_as_main_boot_sets():
    """With main.boot's gc.threshold (bench/fw_app.py's heap_collect_every) a collection
    comes each time that much is allocated, not each time the free heap is."""
    periods = bench.parse_periods(PERIODS)
    rows = [{"name": "gc_collect", "us": 8000.0, "alloc": -1},
            {"name": "heap_free", "us": 0.0, "alloc": 138000},
            {"name": "heap_collect_every", "us": 0.0, "alloc": 106000},
            {"name": "heap_live", "us": 0.0, "alloc": 60000}]
    fig = bench.board_figures(rows, periods=periods)
    assert "heap_collect_every" not in fig["cases"] and fig["collect_every_bytes"] == 106000
    assert fig["gc_load"]["jogging"] == pytest.approx(5528 * 50 / 106000 * 0.008, abs=1e-4)
    assert "one collection per 106,000 bytes" in bench.board_table(fig)


DOC = """# Performance
<!-- bench:begin -->
Measured 2026-01-01 on a PC; medians.

| benchmark | interpreter | median µs | target µs | met | bytes/call | target bytes | met |
|---|---|---:|---:|---|---:|---:|---|
| fk | cpython | 2.85 |  |  |  |  |  |
| fk | micropython | 13.10 | 8.0 | no (1.6x) | 2912 |  |  |
| ik | micropython | 24.60 | 15.0 | no (1.6x) | 4384 | 6144 | yes |
<!-- bench:end -->
<!-- bench-board:begin -->
Measured 2026-01-02 on the qemu board.

| case | instructions/call | µs at 125 M instr/s | bytes/call |
|---|---:|---:|---:|
| fk | 84,969 | 679.8 | 1456 |
| axis_loop | 20,000 | 160.0 | 0 |

| firmware load (50 Hz cycle + 500 Hz axis loop) | periods | mean busy | + collecting | target | met | worst period + a collection | control cycle, instructions (mean) | axis update, instructions (mean) | bytes per period | a real Pico at 1.55 cycles per instruction |
|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|
| jogging | 150 | 33.8 % | 1.6 % | 35 % | yes | 87 % | 374,313 | 47,038 | 5528 | ~55 % |
<!-- bench-board:end -->
<!-- bench-pico:begin -->
Measured 2026-01-03: the emulated RP2040.

| benchmark | RP2040 cycles | µs at 125 MHz | bytes/call |
|---|---:|---:|---:|
| fk | 106 481 | 851.8 | 1456 |
| ik | 193 300 | 1 546.4 | 2448 |

| firmware load (main.run) | periods | mean busy | needed | worst period | target | met |
|---|---:|---:|---:|---:|---:|---|
| jogging | 150 | 41.2% | 41.5% | 102.5% | 60% | yes |
<!-- bench-pico:end -->
"""


def test_summary_puts_the_three_targets_side_by_side(tmp_path):
    """host/bench_table.py: one row per benchmark with the unix port's µs, the qemu board's
    instructions and the RP2040's cycles, their ratios, and the loads of both boards, from
    the blocks the tools wrote; a second update replaces the block, it does not add one."""
    from host import bench_table
    doc = tmp_path / "performance.md"
    doc.write_text(DOC)
    bench_table.update(doc)
    bench_table.update(doc)
    text = doc.read_text()
    assert text.count(bench_table.BEGIN) == 1 and text.startswith(DOC)
    rows = {r["benchmark"]: r for t in bench_table.tables(bench_table.summary(DOC)) for r in t
            if "benchmark" in r}
    assert rows["fk"]["unix port µs"] == "13.1" and rows["fk"]["qemu instructions"] == "84 969"
    assert rows["fk"]["RP2040 cycles"] == "106 481"
    assert rows["fk"]["RP2040 cycles per qemu instruction"] == f"{106481 / 84969:.2f}"
    assert rows["fk"]["RP2040 / unix port"] == f"{106481 / 125 / 13.1:.0f}×"
    assert rows["ik"]["qemu instructions"] == "" and rows["axis_loop"]["RP2040 cycles"] == ""
    loads = [r for t in bench_table.tables(bench_table.summary(DOC)) for r in t
             if "qemu board, mean" in r]
    assert loads == [{"firmware load (50 Hz cycle + 500 Hz axis loop)": "jogging",
                      "qemu board, mean": "33.8 %", "qemu board, + collecting": "1.6 %",
                      "qemu board, worst period + a collection": "87 %",
                      "RP2040, mean busy": "41.2%", "RP2040, needed": "41.5%",
                      "RP2040, worst period": "102.5%"}]
    assert "Measured 2026-01-03: the emulated RP2040." in text


def test_a_case_that_allocates_more_than_the_heap_is_timed_call_by_call(qemu_build):
    """benchkit on a board times `inner` calls with the collector off; a case whose 10 calls
    would fill the heap (a jog step landing on a joint limit: 40 KB a call on a Pico) is timed
    call by call, each after a collection: a figure, and its bytes, not a MemoryError."""
    from host import vboard_qemu as vq
    src = ("import benchkit\n"
           "def big(n):\n    return bytearray(n)\n"
           "benchkit.measure('big', big, [(60000,), (60000,), (1000,)], inner=10)\n")
    out = vq.run_script(src, heap=192 * 1024, icount=True, timeout=120)
    line = [x for x in out.splitlines() if x.startswith("BENCH big ")]
    assert line, out
    us, alloc = float(line[0].split()[2]), int(line[0].split()[3])
    assert us > 0 and 60000 <= alloc < 61000, line
