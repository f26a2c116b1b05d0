"""Run every firmware-side test module (tests/fw/test_*.py) under CPython and every MicroPython.

The same files run unchanged everywhere:
- CPython: each test function is a pytest item.
- The MicroPython unix port (PyPI, double precision): each module in a fresh `micropython`.
- The single-precision builds (tools/boards.mk, built by `make test` or here): the unix port
  built with MICROPY_FLOAT_IMPL_FLOAT, and the qemu board (MicroPython's bare-metal build for
  ARMv6-M under QEMU, host/vboard_qemu.py), where each module runs through the board's UART
  and raw REPL, loaded as .mpy files from its flash, as tests/run-tests.py does on a board.
A missing `micropython` or a build that cannot be made is a failure, not a skip.

The micropython runs go through one pool of two workers, submitted in the order pytest asks for
them, so the two cores stay busy. A module that needs far more CPU than under double precision
(2x, 40x on QEMU, plus some seconds) is stopped as hung: a loop that rounding stalls in
single precision fails rather than running for ever. run.py is told the interpreter it
should find (--impl micropython) and fails when it finds another.
"""
from __future__ import annotations

import importlib
import os
import re
import select
import shutil
import subprocess
import tempfile
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import FIRMWARE, FWTESTS, ROOT

MODULES = sorted(p.stem for p in FWTESTS.glob("test_*.py"))
UNIX_F32 = ROOT / "build" / "unix-f32" / "micropython"
QEMU_HEAP = 1024 * 1024    # the suite checks arithmetic; the board's heap: test_qemu_memory.py
CPU_FACTOR = {"f32": 2.0, "qemu": 40.0}   # CPU allowed per module, x its double-precision CPU
CPU_SLACK = {"f32": 5.0, "qemu": 30.0}    # + seconds (measured: f32 ~1x, QEMU ~17x)
WALL_LIMIT = 1800.0


def _cases():
    for m in MODULES:
        mod = importlib.import_module(m)
        for name in sorted(dir(mod)):
            if name.startswith("test_"):
                yield m, name


@pytest.mark.parametrize("module,name", list(_cases()))
def test_cpython(module, name):
    getattr(importlib.import_module(module), name)()


# ---------------------------------------------------------------------------- the runs
@dataclass
class Outcome:
    """One module's run: tests passed / failed (name -> message), hung, CPU seconds, output."""
    passed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    hung: bool = False
    cpu: float = 0.0
    output: str = ""
    summary: str = ""
    wall: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.hung and not self.failed and bool(self.passed) and \
            self.summary.endswith(" 0 failed")

    def why(self) -> str:
        if self.hung:
            return f"stopped as hung after {self.cpu:.0f} s CPU; tail: {self.output[-1500:]}"
        return self.output[-4000:]


def parse(text: str) -> Outcome:
    o = Outcome(output=text)
    for line in text.splitlines():
        m = re.match(r"(PASS|FAIL) \w+\.(\w+)(?:: (.*))?$", line.strip())
        if m and m.group(1) == "PASS":
            o.passed.append(m.group(2))
        elif m:
            o.failed[m.group(2)] = m.group(3) or ""
        elif re.match(r"\d+ passed, \d+ failed$", line.strip()):
            o.summary = line.strip()
    return o


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Hung(Exception):
    pass


def run_unix(binary: str, module: str, cpu_limit: float | None) -> Outcome:
    """tests/fw/run.py MODULE under a unix-port binary; stopped past cpu_limit CPU seconds.
    It runs in a folder of its own (the rigs' flash folders go there, not into tests/fw, and
    two runs of one module at the same time do not meet)."""
    env = dict(os.environ, MICROPYPATH=f"{FIRMWARE}:{FWTESTS}:{ROOT / 'sim'}")
    cwd = Path(tempfile.mkdtemp(prefix="robotworks-fwu-"))
    (cwd / "tests" / "fw").mkdir(parents=True)
    shutil.copyfile(ROOT / "shared_params.json", cwd / "shared_params.json")
    try:
        return _run_unix(binary, module, cpu_limit, env, cwd)
    finally:
        shutil.rmtree(cwd, ignore_errors=True)


def _run_unix(binary: str, module: str, cpu_limit: float | None, env: dict, cwd: Path) -> Outcome:
    p = subprocess.Popen([binary, "-X", "heapsize=4M", str(FWTESTS / "run.py"), "--impl", "micropython",
                          module], cwd=cwd,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    out = b""
    cpu = 0.0
    hung = False
    end = time.monotonic() + WALL_LIMIT
    try:
        while True:
            r, _, _ = select.select([p.stdout], [], [], 0.5)
            if r:
                chunk = os.read(p.stdout.fileno(), 65536)
                if not chunk:
                    break
                out += chunk
            cpu = max(cpu, cpu_seconds(p.pid))
            if (cpu_limit is not None and cpu > cpu_limit) or time.monotonic() > end:
                hung = True
                break
    except BaseException:
        hung = True
        raise
    finally:
        if hung or time.monotonic() > end:
            p.kill()
        _, status, usage = os.wait4(p.pid, 0)     # (not p.wait(): the CPU time comes with it)
        p.returncode = os.waitstatus_to_exitcode(status)
        p.stdout.close()
    o = parse(out.decode(errors="replace"))
    o.hung = hung or p.returncode not in (0, 1)
    o.cpu = max(cpu, usage.ru_utime + usage.ru_stime)
    return o


BOARD_RUN = """\
import os, sys
try:
    os.mkdir('/tmp')
except OSError:
    pass
sys.path[:0] = ['/tests/fw', '/lib']
import run
run.main(['run', '--impl', 'micropython', %r])
"""


def suite_image() -> Path:
    """A flash image for the qemu board: the firmware as .mpy in /lib, tests/fw as .mpy,
    shared_params.json at the root (cached in build/qemu/images/ per content)."""
    from host import vboard_qemu as vq
    fw = [p for p in sorted(FIRMWARE.glob("*.py")) if p.name != "boot.py"]
    tests = sorted(FWTESTS.glob("*.py"))

    def items(tmp: Path) -> list[tuple[Path, str]]:
        out = [(p, "lib/" + n) for p, n in vq.compile_mpy(fw, tmp / "fw")]
        out += [(p, "tests/fw/" + n) for p, n in vq.compile_mpy(tests, tmp / "tests")]
        return out + [(ROOT / "shared_params.json", "shared_params.json")]
    return vq.cached_image("fwtests", items, fw + tests + [ROOT / "shared_params.json"])


def run_qemu(module: str, cpu_limit: float | None) -> Outcome:
    from host import vboard_qemu as vq
    tmp = Path(tempfile.mkdtemp(prefix="robotworks-fwq-"))
    try:
        image = tmp / "flash.img"
        shutil.copyfile(suite_image(), image)
        with vq.QemuProcess(heap=QEMU_HEAP, flash=image) as q:
            def watch() -> None:
                if cpu_limit is not None and cpu_seconds(q.proc.pid) > cpu_limit:
                    raise Hung()
            q.raw_repl()
            try:
                text = q.exec(BOARD_RUN % module, timeout=WALL_LIMIT, watch=watch)
                hung = False
            except Hung:
                text, hung = q.out.decode(errors="replace"), True
            except vq.QemuError as e:   # an exception the runner did not catch, or no answer
                text, hung = str(e), False
            cpu = cpu_seconds(q.proc.pid)
        o = parse(text.replace("\r\n", "\n"))
        o.hung = hung
        if not o.summary and not hung:
            o.failed.setdefault("(runner)", text[-500:])
        o.cpu = cpu
        return o
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class Runs:
    """Every micropython run of the session, two at a time, in the order they are asked for."""

    def __init__(self, micropython: str) -> None:
        self.micropython = micropython
        self.pool = ThreadPoolExecutor(max_workers=2)
        self.jobs: dict[tuple[str, str], Future] = {}
        self.built: Future | None = None

    def _build(self) -> None:
        r = subprocess.run(["make", "-s", "boards"], cwd=ROOT, capture_output=True, text=True,
                           timeout=3600)
        assert r.returncode == 0, "make boards failed (the single-precision builds):\n" + \
            (r.stdout + r.stderr)[-3000:]

    def _job(self, kind: str, module: str) -> Outcome:
        t0 = time.monotonic()
        o = self._run(kind, module)
        o.wall = time.monotonic() - t0
        return o

    def _run(self, kind: str, module: str) -> Outcome:
        if kind == "double":
            return run_unix(self.micropython, module, None)
        self.built.result()
        base = self.get("double", module).cpu
        limit = CPU_FACTOR[kind] * base + CPU_SLACK[kind]
        if kind == "f32":
            return run_unix(str(UNIX_F32), module, limit)
        f32 = self.get("f32", module)
        if f32.hung:                 # it would hang here too: not worth the CPU
            return Outcome(hung=True, output="not run: it hangs on the float32 unix port")
        return run_qemu(module, limit)

    def submit(self, kind: str, module: str) -> Future:
        """Queue a run after what it waits for (the build, the double and f32 runs of the module):
        the pool takes jobs in order, so whatever a running job waits on has been taken before
        it, and two jobs can never both wait on one still queued (that deadlocked a session
        that asked for qemu runs only)."""
        key = (kind, module)
        if key not in self.jobs:
            if kind != "double":
                if self.built is None:
                    self.built = self.pool.submit(self._build)
                self.submit("double" if kind == "f32" else "f32", module)
            self.jobs[key] = self.pool.submit(self._job, kind, module)
        return self.jobs[key]

    def get(self, kind: str, module: str) -> Outcome:
        return self.submit(kind, module).result()


KINDS = {"test_micropython": "double", "test_micropython_f32": "f32", "test_qemu": "qemu"}


@pytest.fixture(scope="session")
def runs(request, micropython):
    r = Runs(micropython)
    # queue every run this session will ask for, in pytest's order (f32 after double, etc.)
    for item in request.session.items:
        kind = KINDS.get(getattr(item, "originalname", ""))
        if kind and item.module.__name__ == __name__:
            r.submit(kind, item.callspec.params["module"])
    yield r
    r.pool.shutdown(wait=False, cancel_futures=True)
    if os.environ.get("ROBOTWORKS_SUITE_TIMES"):     # what each run cost, for docs/board.md
        with open(os.environ["ROBOTWORKS_SUITE_TIMES"], "a") as f:
            for (kind, module), fut in r.jobs.items():
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    o = fut.result()
                    f.write(f"{kind} {module} wall {o.wall:.1f} cpu {o.cpu:.1f} ok {o.ok} hung {o.hung} "
                            f"passed {len(o.passed)} failed {len(o.failed)}\n")


@pytest.mark.parametrize("module", MODULES)
def test_micropython(module, runs):
    o = runs.get("double", module)
    assert o.ok, o.why()


@pytest.mark.parametrize("module", MODULES)
def test_micropython_f32(module, runs):
    """The unix port built with single-precision floats."""
    o = runs.get("f32", module)
    assert o.ok, o.why()


@pytest.mark.parametrize("module", MODULES)
def test_qemu(module, runs):
    """The qemu board: single precision, 32 bits, the firmware and tests as .mpy on its flash."""
    o = runs.get("qemu", module)
    assert o.ok, o.why()


def test_every_firmware_module_compiles_with_mpy_cross(mpy_cross, tmp_path):
    sources = sorted(FIRMWARE.glob("*.py"))
    assert sources, "no firmware modules found"
    for src in sources:
        out = tmp_path / (src.stem + ".mpy")
        r = subprocess.run([mpy_cross, "-o", str(out), str(src)], capture_output=True, text=True)
        assert r.returncode == 0, f"{src.name}: {r.stderr}"
        assert out.stat().st_size > 0


BANNED = {"numpy", "scipy", "typing", "dataclasses", "pathlib", "abc", "enum", "functools",
          "itertools", "logging", "threading", "subprocess", "argparse", "re"}


def banned_imports(text: str, name: str = "<src>") -> list[str]:
    """'line: module' for every import of a module MicroPython lacks, each name of `import a, b`."""
    import ast
    out = []
    for node in ast.walk(ast.parse(text, name)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        out += [f"{node.lineno}: {n}" for n in names if n.split(".")[0] in BANNED]
    return out


def test_firmware_imports_nothing_micropython_lacks():
    sources = sorted(FIRMWARE.glob("*.py"))
    assert sources
    for src in sources:
        assert not banned_imports(src.read_text(), src.name), (src.name, banned_imports(src.read_text()))


def test_import_ban_sees_every_name():
    assert banned_imports("import math, numpy\nfrom itertools import chain\nimport os.path\n") == \
        ["1: numpy", "2: itertools"]
