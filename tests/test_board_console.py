"""The console, streaming and teach-and-repeat tests that use a virtual board, on the qemu board.

The same test functions (tests/test_console.py, test_stream.py, test_cli_tasks.py) with
`vboard --target qemu` behind every VBoardProcess ($ROBOTWORKS_VBOARD_TARGET), on a 256 KB heap
(tests/test_board_vboard.py says why). `make test` runs SMOKE, `make test-board` all.
"""
from __future__ import annotations

import functools
import os

import pytest
import test_cli_tasks
import test_console
import test_stream
from conftest import ROOT
from test_stream import board  # noqa: F401  (the streaming tests' board, with the plant's trace)

FULL = os.environ.get("ROBOTWORKS_TEST_BOARD") == "all"
# the smoke set moves servos only: the l2 position loop needs the board in real time, which a
# busy PC may not give the qemu board (it needs ~3/4 of a core; docs/vboard.md)
SMOKE = {"test_batch_mode_prints_status_and_answers_exit_status",
         "test_check_pass_reports_the_unreachable_line_and_nothing_moves"}
BOARD_TESTS = {
    test_console: ("test_batch_mode_prints_status_and_answers_exit_status",
                   "test_interactive_mode_keys_in_screen_out"),
    test_stream: ("test_stream_500_lines_in_order_no_overflow_final_pose",
                  "test_check_pass_reports_the_unreachable_line_and_nothing_moves",
                  "test_cli_streams_a_program_then_stops_at_the_first_refused_line",
                  "test_stream_the_drawing_path_within_half_a_mm"),
    test_cli_tasks: ("test_import_list_play_export_on_a_virtual_board",),
}
# Streaming a long program in real time is more than the qemu board can do on a 2-core PC: its
# firmware's line planning and the simulated arm, interpreted on the emulated Cortex-M0+, need
# more CPU than the emulation gives, so status reports come up to 0.5 s apart and the path
# strays (docs/vboard.md). Expected to fail here (not strict: a faster PC may keep up).
BEHIND = {"test_stream_500_lines_in_order_no_overflow_final_pose",
          "test_stream_the_drawing_path_within_half_a_mm"}


def _behind(fn):
    @functools.wraps(fn)
    def test(*args, **kw):
        return fn(*args, **kw)
    return pytest.mark.xfail(strict=False, reason="the qemu board falls behind real time while "
                             "lines stream (its firmware and plant need more than one emulated "
                             "core; docs/vboard.md)")(test)


for _mod, _names in BOARD_TESTS.items():
    for _name in _names:
        if FULL or _name in SMOKE:
            fn = getattr(_mod, _name)
            globals()[_name] = _behind(fn) if _name in BEHIND else fn


@pytest.fixture(autouse=True)
def qemu_target(monkeypatch):
    monkeypatch.setenv("ROBOTWORKS_VBOARD_TARGET", "qemu")
    monkeypatch.setenv("ROBOTWORKS_VBOARD_HEAP", "256K")


@pytest.fixture(scope="module", autouse=True)
def qemu_build():
    import subprocess
    r = subprocess.run(["make", "-s", "qemu"], cwd=ROOT, capture_output=True, text=True, timeout=3600)
    assert r.returncode == 0, "make qemu failed:\n" + (r.stdout + r.stderr)[-3000:]
