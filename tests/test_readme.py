"""The README's commands, run as a new user types them after `make test`: in a fresh shell
(no venv on PATH) with `. .venv/bin/activate` first, in a folder of their own. A command that
stops working, or a new one that is not run here nor listed as a template, fails."""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT

# shown in the README but not run: the test suite itself, the console on a terminal, a
# board that runs until stopped, and forms with placeholders (a real port, FILE, a | b)
NOT_RUN = {
    "make run", "make test",
    "python -m host vboard",
    "python -m host flash --port /dev/ttyACM0",
    "python -m host tasks list|export FILE|import FILE [--port PORT]",
    "python -m host tasks play a b c [--port PORT]",
}
EXIT = {  # what the README says they exit with, when not 0
    "python -m host ik --json --matrix": 1,     # the GUI matrix: no solution with the servo limits
}
ACTIVATE = ". .venv/bin/activate"


def readme_commands(text: str) -> list[str]:
    """Every command of the README's ```sh blocks: continuation lines joined, comments cut."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for cmd in block.replace("\\\n", " ").splitlines():
            cmd = re.sub(r"\s+#.*$", "", cmd).strip()
            cmd = re.sub(r"\s+", " ", cmd)
            if cmd:
                out.append(cmd)
    return out


def runnable(cmd: str) -> str:
    """The command without its optional [...] parts (no --port: a virtual board)."""
    return re.sub(r"\s*\[[^\]]*\]", "", cmd)


COMMANDS = readme_commands((ROOT / "README.md").read_text())


def test_the_readme_has_commands_and_activates_the_venv_first():
    assert len(COMMANDS) > 15 and ACTIVATE in COMMANDS
    first_host = next(i for i, c in enumerate(COMMANDS) if "python -m host" in c)
    assert COMMANDS.index(ACTIVATE) < first_host, "python -m host is shown before the venv is active"
    assert set(NOT_RUN) <= set(COMMANDS), set(NOT_RUN) - set(COMMANDS)


@pytest.fixture(scope="module")
def home(tmp_path_factory) -> Path:
    """A user's folder with the repository's .venv and examples in reach (as after cd)."""
    d = tmp_path_factory.mktemp("user")
    for name in (".venv", "examples"):
        (d / name).symlink_to(ROOT / name)
    return d


@pytest.mark.parametrize("cmd", [c for c in COMMANDS if c not in NOT_RUN and c != ACTIVATE])
def test_readme_command_works_as_written(cmd, home):
    env = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8"}
    if os.environ.get("CI"):
        env["CI"] = os.environ["CI"]
    r = subprocess.run(["bash", "-c", f"{ACTIVATE}\n{runnable(cmd)}"], cwd=home, env=env,
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    want = next((code for start, code in EXIT.items() if cmd.startswith(start)), 0)
    assert r.returncode == want, f"{cmd}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
