"""When the MicroPython unix port may take input on its terminal: never a Ctrl-C that kills it.

On a board, a Ctrl-C on the serial line is an interrupt while code runs and a character at the
REPL. The unix port on a pseudo-terminal gets its Ctrl-C as SIGINT (ISIG on while code runs),
and it has moments with ISIG on but no SIGINT handler: while it compiles what it is about to
run, after the code ends, while it exits after SystemExit. SIGINT then has its default action
and kills MicroPython ("exited (status -2)"); the input behind the Ctrl-C went to the dying
process. mpremote's Ctrl-C right after `mpremote reset` landed there 12 times in 15.

So input waits while the child is in such a moment (BUSY), and input holding a Ctrl-C is
written while the child is stopped (SIGSTOP), after checking the handler: the SIGINT the
terminal raises is delivered on SIGCONT to the handler seen, which cannot go away between the
check and the signal. And after main.py is typed at the REPL, input waits until it runs, so a
Ctrl-C cannot reach the REPL's raw-mode terminal as a plain byte for the firmware to read.
Linux only: the child's signal dispositions come from /proc, the pty's modes from its master.
"""
from __future__ import annotations

import os
import re
import signal
import termios
import time

BUSY_MAX = 2.0           # s: a child in such a moment this long takes its input anyway
CTRL_C = b"\x03"
# what MicroPython prints when its REPL reads again (friendly, continuation, raw)
PROMPT = re.compile(rb">>> |\.\.\. |\r\n>|\x04>")

REPL, CODE, BUSY, GONE = "repl", "code", "busy", "gone"


def sigint_caught(pid: int) -> bool | None:
    """Whether process pid has a handler for SIGINT (None: it is gone)."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(b"SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    except (OSError, ValueError):
        return None
    return None


def _lflag(fd: int) -> int | None:
    try:
        return termios.tcgetattr(fd)[3]
    except (termios.error, OSError):
        return None


def _sigint_pending(pid: int) -> bool:
    """Whether a SIGINT waits for process pid (its terminal raised one it has not taken yet)."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith((b"SigPnd:", b"ShdPnd:")) and \
                        int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1:
                    return True
    except (OSError, ValueError):
        pass
    return False


def _stopped(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return True            # gone: nothing left to wait for
    return stat[stat.rfind(b")") + 2:][:1] in (b"T", b"t", b"Z", b"X")


class InputGate:
    """Whether the child (pid, its pty master fd) may be given input now.

    gate.ready(now) -> bool; gate.write(data) writes (a Ctrl-C under a stop, see the module);
    gate.output(data) is told what the child prints; gate.hold_until_running(now, limit)
    after typing a command at its REPL.
    """

    def __init__(self, pid: int, fd: int) -> None:
        self.pid = pid
        self.fd = fd
        self.prompts = 0
        self._tail = b""
        self._hold: tuple[int, float] | None = None    # (prompts then, until)
        self._busy_since = 0.0

    def state(self) -> str:
        lflag = _lflag(self.fd)
        if lflag is None:
            return GONE
        if not lflag & termios.ISIG:
            return REPL
        caught = sigint_caught(self.pid)
        if caught is None:
            return GONE
        return CODE if caught else BUSY

    def output(self, data: bytes) -> None:
        scan = self._tail + data
        self.prompts += sum(1 for m in PROMPT.finditer(scan) if m.end() > len(self._tail))
        self._tail = scan[-3:]

    def hold_until_running(self, now: float, limit: float = 5.0) -> None:
        """Input waits until the code just typed runs (its SIGINT handler in place), or the
        REPL prompts again (it ended), or limit s pass."""
        self._hold = (self.prompts, now + limit)

    def ready(self, now: float) -> bool:
        st = self.state()
        if self._hold is not None:
            prompts, until = self._hold
            if st == REPL and self.prompts == prompts and now < until:
                return False
            self._hold = None
        if st == BUSY:
            if not self._busy_since:
                self._busy_since = now
            return now - self._busy_since >= BUSY_MAX
        self._busy_since = 0.0
        return st != GONE

    def write(self, data: bytes) -> int:
        """Write data; the bytes written (the fd is non-blocking). A child BUSY for BUSY_MAX
        (code that turned Ctrl-C off with micropython.kbd_intr(-1)) gets it as it comes."""
        if CTRL_C in data and not self._busy_since and self.state() != REPL:
            return self._write_interrupt(data)
        return os.write(self.fd, data)

    def _write_interrupt(self, data: bytes) -> int:
        """Write data holding a Ctrl-C with the child stopped, if its SIGINT handler is in
        place (else nothing: 0, it waits); see the module."""
        try:
            os.kill(self.pid, signal.SIGSTOP)
        except ProcessLookupError:
            return 0
        try:
            end = time.monotonic() + 0.5
            while not _stopped(self.pid) and time.monotonic() < end:
                time.sleep(0.0002)
            lflag = _lflag(self.fd)
            if lflag is not None and lflag & termios.ISIG and not sigint_caught(self.pid):
                return 0
            n = os.write(self.fd, data)
            if lflag is not None and lflag & termios.ISIG and CTRL_C in data[:n]:
                # the pty hands input to its line discipline from a kernel worker: resume
                # the child only once that has raised the SIGINT
                end = time.monotonic() + 0.2
                while not _sigint_pending(self.pid) and time.monotonic() < end:
                    time.sleep(0.0002)
            return n
        finally:
            try:
                os.kill(self.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
