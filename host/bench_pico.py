"""`make bench-pico`: the benchmarks on the Pico image, in RP2040 cycles, on the emulated chip.

bench/fw_kinematics.py and bench/fw_motion.py run at the raw REPL of build/robotworks-pico.uf2
(frozen firmware, the real rp2 port) with fewer random cases than on the PC (CASES), and
bench/pico_load.py measures the firmware's share of each 20 ms period in main.run while it
jogs and while it runs lines, with the arm's plant on the pins. time.ticks_us() on the
emulated chip counts its 125 MHz clock, so a figure in µs is cycles / 125 exactly (to the µs
of each reading); the host's speed does not enter. With --write the table replaces the
block between <!-- bench-pico:begin --> and <!-- bench-pico:end --> in docs/performance.md,
and the summary of the three targets (host/bench_table.py) is built again.
"""
from __future__ import annotations

import argparse
import datetime
import logging
import sys
import time
from pathlib import Path

from host import bench_table
from host.pico_chip import HZ

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
DOC = ROOT / "docs" / "performance.md"
BEGIN, END = "<!-- bench-pico:begin -->", "<!-- bench-pico:end -->"
SCRIPTS = ("fw_kinematics.py", "fw_motion.py")
CASES = 30                      # random cases per benchmark (1000 / 300 on the PC)
JOGS = 10                       # jog cases (200 on the PC: 400 Jog objects fill a Pico's heap)
TARGET_LOAD = 0.60              # of each period, mean, so a real Pico's flash stalls leave margin
RATE_HZ = 50                    # control.rate_hz and axis_rate_hz of shared_params.json, which
AXIS_PER_PERIOD = 10            # bench/pico_load.py runs main.run at
CYC_PER_US = HZ // 1_000_000
log = logging.getLogger("robotworks.bench_pico")


# Run before each script on the board: a call that allocates more than the whole heap (the
# 100 mm line planned at once: ~1 MB in total, most of it garbage at once) cannot be measured
# with the collector off, as benchkit measures allocation; it is timed only.
BOARD_PRELUDE = """
import benchkit
benchkit.BOARD_CASES = %d
benchkit.BOARD_JOGS = %d
_measure = benchkit.measure
def _board_measure(name, *a, **k):
    benchkit.MICROPYTHON = name not in %r
    try:
        _measure(name, *a, **k)
    finally:
        benchkit.MICROPYTHON = True
benchkit.measure = _board_measure
"""
TIMED_ONLY = ("line_100mm_plan",)


def board_source(name: str) -> str:
    """A bench script as the board runs it: at most CASES random cases and JOGS jog cases
    (benchkit.cases)."""
    src = (BENCH / name).read_text()
    return BOARD_PRELUDE % (CASES, JOGS, TIMED_ONLY) + src


def run(emulated_timeout: float = 900.0) -> dict:
    """Boot the image, run the scripts; {"rows": [...], "load": [...], "speed_mhz": float}."""
    from host.pico_sim import PicoSim
    rows: list[dict] = []
    load: list[dict] = []
    with PicoSim() as s:
        s.expect(rb"Grbl 1\.1h", 5.0)
        kit = (BENCH / "benchkit.py").read_text()
        s.exec_raw(f"f=open('benchkit.py','w');f.write({kit!r});f.close()")
        w0, c0 = time.monotonic(), s.cycle
        for name in SCRIPTS:
            t0, w = s.cycle, time.monotonic()
            out = s.exec_raw(board_source(name), timeout=emulated_timeout, fresh=True)
            rows += parse_bench(out)
            log.info("%s: %.1f s emulated, %.1f s wall", name, (s.cycle - t0) / HZ,
                     time.monotonic() - w)
        out = s.exec_raw((BENCH / "pico_load.py").read_text(), timeout=emulated_timeout,
                         fresh=True)
        rows += parse_bench(out)
        load = parse_load(out)
        speed = (s.cycle - c0) / (time.monotonic() - w0) / 1e6
    return {"rows": rows, "load": load, "speed_mhz": speed}


def parse_bench(out: str) -> list[dict]:
    rows = []
    for line in out.splitlines():
        p = line.split()
        if len(p) == 6 and p[0] == "BENCH":
            rows.append({"name": p[1], "cycles": round(float(p[2]) * CYC_PER_US),
                         "alloc": int(float(p[3]))})
    return rows


def parse_load(out: str) -> list[dict]:
    """The LOAD lines of bench/pico_load.py (µs on the board -> cycles)."""
    cases = []
    for line in out.splitlines():
        p = line.split()
        if len(p) == 15 and p[0] == "LOAD":
            cases.append({"case": p[1], "periods": int(p[2]), "mean": float(p[3]),
                          "max": float(p[4]), "step_cycles": int(p[5]) * CYC_PER_US,
                          "fast_cycles": int(p[6]) * CYC_PER_US,
                          "step_mean_cycles": int(p[7]) * CYC_PER_US,
                          "fast_mean_cycles": int(p[8]) * CYC_PER_US,
                          "plan_periods": int(p[9]), "gc_periods": int(p[10]),
                          "worst_step_cycles": int(p[11]) * CYC_PER_US,
                          "worst_gc": p[12] == "1", "worst_plan": p[13] == "1",
                          "fast_per_period": float(p[14])})
    return cases


def needed(case: dict, gc_cycles: int, updates: int = AXIS_PER_PERIOD) -> float:
    """The share of a period the firmware needs to keep both rates: the mean control cycle,
    `updates` axis updates at their mean and the collections' share. Above the measured
    busy when long control cycles delay axis updates (main.run does not catch up)."""
    period = HZ // RATE_HZ
    gc_share = case["gc_periods"] * gc_cycles / max(1, case["periods"])
    return (case["step_mean_cycles"] + updates * case["fast_mean_cycles"] + gc_share) / period


def _n(x: int) -> str:
    return f"{x:,}".replace(",", " ")


def table(result: dict) -> str:
    lines = ["| benchmark | RP2040 cycles | µs at 125 MHz | bytes/call |", "|---|---:|---:|---:|"]
    for r in result["rows"]:
        alloc = r["alloc"] if r["alloc"] >= 0 else ""
        lines.append(f"| {r['name']} | {r['cycles']:,} | {r['cycles'] / CYC_PER_US:,.1f} | {alloc} |"
                     .replace(",", " "))
    gc_cycles = next((r["cycles"] for r in result["rows"] if r["name"] == "gc_collect"), 0)
    lines += ["", "| firmware load (main.run) | periods | mean busy | needed | worst period | target | "
              "met | control cycle, cycles (median / mean) | axis update, cycles (median / mean) | "
              "axis updates per period | periods planning / collecting | worst period's control "
              "cycle |",
              "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|"]
    for c in result["load"]:
        need = needed(c, gc_cycles)
        met = "yes" if max(c["mean"], need) <= TARGET_LOAD else "no"
        what = [w for w, on in (("collected", c["worst_gc"]), ("planned", c["worst_plan"])) if on]
        lines.append(f"| {c['case']} | {c['periods']} | {c['mean']:.1%} | {need:.1%} | "
                     f"{c['max']:.1%} | {TARGET_LOAD:.0%} | {met} | "
                     f"{_n(c['step_cycles'])} / {_n(c['step_mean_cycles'])} | "
                     f"{_n(c['fast_cycles'])} / {_n(c['fast_mean_cycles'])} | "
                     f"{c['fast_per_period']:.1f} | {c['plan_periods']} / {c['gc_periods']} | "
                     f"{_n(c['worst_step_cycles'])}{' (' + ', '.join(what) + ')' if what else ''} |")
    return "\n".join(lines)


def met(result: dict) -> bool:
    """Both cases measured, each within TARGET_LOAD in mean busy and in what it needs."""
    gc_cycles = next((r["cycles"] for r in result["rows"] if r["name"] == "gc_collect"), 0)
    return bool(result["load"]) and all(max(c["mean"], needed(c, gc_cycles)) <= TARGET_LOAD
                                        for c in result["load"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m host.bench_pico", description=__doc__)
    ap.add_argument("--write", action="store_true", help="update docs/performance.md")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    result = run()
    stamp = (f"Measured {datetime.date.today().isoformat()}: build/robotworks-pico.uf2 on the "
             f"emulated RP2040 (rp2040js 1.4.3, no flash wait states; {CASES} cases per "
             f"benchmark); the emulator ran at {result['speed_mhz']:.0f} emulated MHz here.")
    text = stamp + "\n\n" + table(result)
    print(text)
    if args.write:
        write_doc(text)
    return 0 if met(result) else 1


def write_doc(text: str, doc: Path = DOC) -> None:
    """Put text between the bench-pico markers of doc (added at its end if missing), then
    build the three-target summary again (host/bench_table.py)."""
    doc.write_text(bench_table.replace_block(doc.read_text(), BEGIN, END, text))
    bench_table.update(doc)


if __name__ == "__main__":
    sys.exit(main())
