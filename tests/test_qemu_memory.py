"""The firmware's heap on the qemu board: 32-bit objects, single precision, a Pico's 192 KB heap.

Issue 10 section 4. The board (host/vboard_qemu.py) has the firmware on its flash as .mpy files,
as `python -m host flash` leaves a stock Pico; the simulated arm and the test rig are frozen
into the build, and the heap is 192 KB plus the simulated arm's measured share. Figures are
gc.mem_alloc() after gc.collect(), from bench/board_memory.py; "the firmware's own" is what
its imports and main.boot() add to the heap, and what it holds on top while it works.
Measured 2026-12-16 (docs/performance.md has the breakdown per module and object).
"""
from __future__ import annotations

import os
import re

import pytest
from conftest import ROOT

from host import vboard_qemu as vq

LIMIT = 96 * 1024
BLOCK = 16                    # bytes in a block of the heap (4 words of a 32-bit board)
LEAST_BLOCK = 8 * 1024        # the soak's smallest "largest free block" may not go below this
FULL = os.environ.get("ROBOTWORKS_TEST_BOARD") == "all"
SOAK_CYCLES = 20000 if FULL else 2000     # make test-board: the issue's 20 000


@pytest.fixture(scope="session", autouse=True)
def qemu_build():
    import subprocess
    r = subprocess.run(["make", "-s", "qemu"], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, "make qemu failed:\n" + (r.stdout + r.stderr)[-3000:]


def measure(elf=vq.ELF, chip="esp32", breakdown=False, preload=False) -> dict[str, int]:
    """bench/board_memory.py's figures (and "mods:<step>": the firmware modules loaded then, a
    space-separated string). Live bytes do not depend on the heap's size, so they are taken on
    a 1 MB heap."""
    out = vq.run_script(f"import board_memory\nboard_memory.measure({chip!r}, {breakdown!r}, {preload!r})",
                        elf=elf, heap=vq.MAX_HEAP // 2, timeout=600)
    mem = {}
    for line in out.splitlines():
        m = re.fullmatch(r"MEM (\S+) (-?\d+)", line.strip())
        if m:
            mem[m.group(1)] = int(m.group(2))
        m = re.fullmatch(r"MODS (\S+) (.*)", line.strip())
        if m:
            mem["mods:" + m.group(1)] = m.group(2)
    assert "done" in mem, out[-2000:]
    return mem


def own(mem: dict[str, int]) -> dict[str, int]:
    """The firmware's own live bytes: its imports and main.boot(), then what it adds."""
    booted = (mem["import:main"] - mem["sim"]) + (mem["boot"] - mem["plant"])
    return {"boot": booted, "jog": booted + mem["jog"] - mem["boot"],
            "queued16": booted + mem["queued16"] - mem["boot"]}


@pytest.fixture(scope="module")
def mpy():
    return measure()


@pytest.fixture(scope="module")
def frozen():
    return measure(vq.FROZEN_ELF)


def test_the_board_has_the_heap_the_issue_gives():
    """192 KB for the firmware plus the simulated arm's share (measured below)."""
    assert vq.DEFAULT_HEAP == 192 * 1024 + vq.SIM_SHARE
    heap = int(vq.run_script("import gc\nprint(gc.mem_free() + gc.mem_alloc())").strip())
    assert 0.97 * vq.DEFAULT_HEAP <= heap <= vq.DEFAULT_HEAP     # less the GC's own tables


def test_the_simulated_arm_takes_the_share_added_to_the_heap():
    """What sim/vboard_boot.py (plant, mock machine, their parameters) holds live, on either
    board's pins, fits the share added to the 192 KB and is most of it."""
    code = ("import gc, sys\n"
            "def live():\n gc.collect()\n return gc.mem_alloc()\n"
            "del sys.modules['machine']\nimport params\na = live()\nimport vboard_boot\n"
            "print('SHARE', live() - a)\n")
    for chip in ("esp32", "rp2"):
        out = vq.run_script(code, settings={"VBOARD_CHIP": chip})
        share = int(re.search(r"SHARE (\d+)", out).group(1))
        assert vq.SIM_SHARE - 2048 <= share <= vq.SIM_SHARE, (chip, share)


def test_firmware_live_heap_after_boot_within_96k(mpy):
    """92.1 KB measured 2026-12-17 (docs/performance.md)."""
    assert own(mpy)["boot"] <= LIMIT, own(mpy)


def test_firmware_live_heap_while_jogging_within_96k(mpy):
    """93.8 KB measured 2026-12-17."""
    assert own(mpy)["jog"] <= LIMIT, own(mpy)


def test_firmware_live_heap_with_16_blocks_queued_within_96k(mpy):
    """95.8 KB measured 2026-12-17, 0.13 KB a waiting block: the tightest of the three."""
    assert own(mpy)["queued16"] <= LIMIT, own(mpy)


def test_a_queued_gcode_block_holds_little(mpy):
    """A waiting G1 block is one record of floats (its two points, direction and times) and
    a few attributes, not the planned line's frame or points, and the state a jog or a line
    left behind is let go when it ends: 16 blocks add 3.7 KB to the booted heap, measured
    2026-12-16 (a waiting block alone 0.13 KB; 0.34 KB as an object of attributes, 1.07 KB
    each in all the session before)."""
    per_block = (mpy["queued16"] - mpy["boot"]) / 16
    assert per_block <= 300, per_block


def test_frozen_firmware_keeps_its_bytecode_out_of_the_heap(mpy, frozen, tmp_path):
    """The same firmware frozen into the build (boards/manifest.py): within 96 KB in each state,
    and less than the .mpy firmware by most of its .mpy files' size (the bytecode)."""
    f, m = own(frozen), own(mpy)
    for state in ("boot", "jog", "queued16"):
        assert f[state] <= LIMIT, (state, f)
    loaded = mpy["mods:boot"].split()
    assert loaded == frozen["mods:boot"].split()
    modules = [ROOT / "firmware" / f"{n}.py" for n in loaded if n != "main"]
    mpy_bytes = sum(p.stat().st_size for p, _ in vq.compile_mpy(modules, tmp_path))
    assert m["boot"] - f["boot"] >= 0.75 * mpy_bytes, (m, f, mpy_bytes)


def test_the_boot_leaves_the_seldom_used_modules_unloaded(mpy):
    """What boot imports and forgets (params.py, startup.py, the calibration's, the task list's
    and the l2 axis's settings code) or imports on first use (service.py, statics, homing, coords, the closed-form
    IGM, the $ commands in settings.py, the error texts, the singular jog's escape, the position
    RIGM, the Jacobian) is not on the heap after boot, nor while jogging or streaming."""
    for state in ("boot", "jog", "queued16"):
        loaded = mpy["mods:" + state].split()
        assert "app" in loaded and "gcode" in loaded, (state, loaded)
        for lazy in ("params", "startup", "calibration", "tasks", "arm_setup", "board_pins", "axis_config",
                     "service", "statics", "homing", "coords", "igm", "settings", "errors", "escape", "reach",
                     "jacobian", "replay"):
            assert lazy not in loaded, (state, lazy, loaded)


def test_the_memory_bench_knows_every_firmware_module():
    """bench/board_memory.ORDER (preload=True, the per-module figures) lists every module."""
    text = (ROOT / "bench" / "board_memory.py").read_text()
    order = re.search(r"ORDER = \((.*?)\)", text, re.S).group(1)
    names = set(re.findall(r'"(\w+)"', order))
    assert names == {p.stem for p in (ROOT / "firmware").glob("*.py")}


def test_the_breakdown_adds_up_to_the_boot():
    """main.boot()'s objects made one by one cost what main.boot() costs (within 1 KB)."""
    b = measure(breakdown=True)
    m = measure(preload=True)
    steps = ["plant", "part:params", "part:board", "part:servos", "part:axis", "part:app", "part:gcode",
             "part:kept"]
    parts = sum(b[k] - b[prev] for prev, k in zip(steps, steps[1:]))
    assert abs(parts - (m["boot"] - m["plant"])) <= 1024, (parts, m["boot"] - m["plant"])


def soak(elf, cycles: int) -> dict:
    """bench/board_soak.py on the board's heap; its SOAK figures and "blocks", the largest
    free block (bytes) after each of its collections."""
    out = vq.run_script(f"import board_soak\nboard_soak.soak({cycles}, 'esp32')", elf=elf, timeout=3600)
    res = dict(re.findall(r"SOAK (\w+) (.*)", out))
    assert "cycles" in res, out[-2000:]
    res["blocks"] = [int(n) * BLOCK for n in re.findall(r"max free sz: (\d+)", out)]
    return res


def _soak_ok(res: dict[str, str], cycles: int) -> None:
    assert res["memory_error"] == "0" and "raised" not in res, res
    assert res["internal"] == "0", res
    assert int(res["cycles"]) == cycles and int(res["ok"]) > cycles // 40, res
    assert int(res["most_live"]) < int(res["heap"]), res
    # the heap stays in large pieces (main.RESERVE): a file open needs 1148 B in one, the
    # largest qstr pool an import may add 4.5 KB; collected only when full, the largest free
    # block fell to 1.1 KB (measured 2026-12-17, 5000 cycles, seeds 3 and 7)
    assert len(res["blocks"]) == cycles // 250, res
    assert min(res["blocks"]) >= LEAST_BLOCK, res


def test_soak_of_mixed_commands_without_memory_error():
    """On the board's heap (192 KB + the simulated arm's share), the firmware as .mpy files
    (20 000 cycles measured 2026-12-16: no MemoryError, at most 135 KB live with the sim)."""
    _soak_ok(soak(vq.ELF, SOAK_CYCLES), SOAK_CYCLES)


def test_soak_of_mixed_commands_frozen_firmware():
    """The same soak with the firmware frozen into the build."""
    _soak_ok(soak(vq.FROZEN_ELF, SOAK_CYCLES), SOAK_CYCLES)
