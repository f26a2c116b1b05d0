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
(3x, 40x on QEMU) is stopped as hung: the sim's float time stops advancing in single
precision (issue 10).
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
F32_WORK = ("single precision: tolerances, degenerate IGM branches, the sim's float time "
            "(the f32 branch, issue 10 section 2)")
# Modules that fail on both single-precision builds until the f32 work lands (strict: a module
# that passes turns its test red, so this list is kept true). Since the f32 work merged, every
# module passes on the float32 unix port (2026-12-16): none left.
F32_XFAIL: dict[str, str] = {}
QEMU_HEAP = 1024 * 1024    # the suite checks arithmetic; the board's heap: test_qemu_memory.py
CPU_FACTOR = {"f32": 2.0, "qemu": 40.0}   # CPU allowed per module, x its double-precision CPU
CPU_SLACK = {"f32": 5.0, "qemu": 30.0}    # + seconds (measured: f32 ~1x, QEMU ~17x)
TOLERANCE = re.compile(r"AssertionError: .*\(tol [-+.e0-9]+\)$")   # fwtest.close's message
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
    p = subprocess.Popen([binary, "-X", "heapsize=4M", str(FWTESTS / "run.py"), module], cwd=cwd,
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
run.main(['run', %r])
"""


def suite_image() -> Path:
    """A flash image for the qemu board: the firmware as .mpy in /lib, tests/fw as .mpy,
    shared_params.json at the root (cached in build/qemu/images/ per content)."""
    from host import vboard_qemu as vq
    fw = [p for p in sorted(FIRMWARE.glob("*.py")) if p.name not in ("main.py", "boot.py")]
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
        key = (kind, module)
        if key not in self.jobs:
            if kind != "double" and self.built is None:
                self.built = self.pool.submit(self._build)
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


def _f32_param(m: str):
    if m in F32_XFAIL:
        return pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=f"{F32_XFAIL[m]}: {F32_WORK}"))
    return m


@pytest.mark.parametrize("module", [_f32_param(m) for m in MODULES])
def test_micropython_f32(module, runs):
    """The unix port built with single-precision floats."""
    o = runs.get("f32", module)
    assert o.ok, o.why()


@pytest.mark.parametrize("module", MODULES)
def test_qemu(module, runs):
    """The qemu board. A module that fails on the float32 unix port is an expected failure here
    only when it fails there too, in the same tests or in single-precision tolerances (hung
    there: not run here)."""
    f32 = runs.get("f32", module)
    if not f32.ok and f32.hung:
        pytest.xfail(f"hangs on the float32 unix port too: {F32_WORK}")
    o = runs.get("qemu", module)
    if f32.ok:
        assert o.ok, o.why()
        return
    # the two builds round differently (libm, float parsing): a tolerance that one of them
    # misses by an ulp the other may miss too; anything else failing only here is a failure
    extra = sorted(n for n in set(o.failed) - set(f32.failed) if not TOLERANCE.search(o.failed[n]))
    assert not o.hung and not extra, \
        f"fails on the qemu board only: {', '.join(extra) or 'hung'}\n{o.why()}"
    pytest.xfail(f"fails as on the float32 unix port ({', '.join(sorted(o.failed))}): {F32_WORK}")


def test_every_firmware_module_compiles_with_mpy_cross(mpy_cross, tmp_path):
    sources = sorted(FIRMWARE.glob("*.py"))
    assert sources, "no firmware modules found"
    for src in sources:
        out = tmp_path / (src.stem + ".mpy")
        r = subprocess.run([mpy_cross, "-o", str(out), str(src)], capture_output=True, text=True)
        assert r.returncode == 0, f"{src.name}: {r.stderr}"
        assert out.stat().st_size > 0


def test_firmware_imports_nothing_micropython_lacks():
    banned = {"numpy", "scipy", "typing", "dataclasses", "pathlib", "abc", "enum", "functools",
              "itertools", "logging", "threading", "subprocess", "argparse", "re"}
    for src in FIRMWARE.glob("*.py"):
        for n, line in enumerate(src.read_text().splitlines(), 1):
            words = line.strip().split()
            if len(words) >= 2 and words[0] in ("import", "from"):
                top = words[1].split(".")[0].rstrip(",")
                assert top not in banned, f"{src.name}:{n} imports {top}"
