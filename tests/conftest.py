"""Shared fixtures: firmware/ and tests/fw/ on sys.path, the parameters, the MicroPython binary."""
from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "firmware"
FWTESTS = ROOT / "tests" / "fw"
for p in (str(FIRMWARE), str(FWTESTS), str(ROOT), str(ROOT / "sim")):
    if p not in sys.path:
        sys.path.insert(0, p)
os.chdir(ROOT)   # firmware tests open shared_params.json relative to the repository

# Hypothesis: on a developer's machine every run explores new examples (and replays the
# failures it found, from .hypothesis/); in CI (.ci/run sets CI=1) the examples are
# derived from each test's name, so a run on a clean clone is reproducible and a new
# counterexample turns up here first, not as a one-off red CI.
from hypothesis import settings as _hyp_settings  # noqa: E402

_hyp_settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    _hyp_settings.load_profile("ci")


def tool(name: str) -> str:
    """Path of a tool installed in the venv next to this interpreter (or on PATH)."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} is not installed: run `make test` (it installs requirements.txt)")
    return found


@pytest.fixture(scope="session")
def params_dict():
    return json.loads((ROOT / "shared_params.json").read_text())


@pytest.fixture(scope="session")
def arm(params_dict):
    import kinematics
    import params
    return kinematics.Arm(params.validate(params_dict))


@pytest.fixture(scope="session")
def report_arm(params_dict):
    """The arm with the report's limits: l2 in [-22, 22] mm, revolute joints free."""
    import fwtest
    import kinematics
    return kinematics.Arm(fwtest.report_params(params_dict))


@pytest.fixture(scope="session")
def micropython() -> str:
    return tool("micropython")


@pytest.fixture(scope="session")
def mpy_cross() -> str:
    return tool("mpy-cross")

# tests/fw/ modules run through tests/test_firmware_suite.py (both interpreters), not directly
collect_ignore_glob = ["fw/*"]
