"""When the MicroPython unix port may take input on its terminal, and how a Ctrl-C reaches it.

On a board, a Ctrl-C on the serial line interrupts whatever code runs and is a character at
the REPL; bytes sent while the board resets are simply not there. The unix port on a
pseudo-terminal differs in three ways, and the virtual board hides them:

- code started from the raw REPL's paste mode (mpremote's exec, fs cp, reset) runs with the
  terminal still raw (no ISIG), so a Ctrl-C byte was a plain character and never
  interrupted it: `mpremote reset` then `mpremote exec` lost its Ctrl-C that way;
- while it compiles what it is about to run, after the code ends and while it exits after
  SystemExit (a reset), SIGINT has its default action, so a Ctrl-C that the terminal turned
  into SIGINT killed MicroPython ("exited (status -2)");
- input written in those moments went to a process about to exit.

So the supervisor looks at the child before writing (its SIGINT disposition and what it is
blocked in, from /proc; its terminal modes, through the pty master):

  CODE  code runs (SIGINT handler in place): bytes are written, and a Ctrl-C is sent as
        SIGINT by the supervisor itself, with the child stopped while the handler is checked
        (so it cannot go away in between); the input behind it waits until the interrupt
        took effect (the code ended), however long compiling what runs delays that (the
        KeyboardInterrupt is raised at the next bytecode; 250 ms were too few on a busy PC),
        or INTR_WAIT s (code that caught KeyboardInterrupt and went on);
  REPL  the REPL (or code) is blocked reading the raw-mode terminal: everything is written,
        a Ctrl-C as the character the REPL wants;
  BUSY  neither (compiling, ending, exiting): input waits, at most BUSY_MAX s.

After main.py is typed at the REPL, input also waits until it runs, so an early Ctrl-C
interrupts main.py instead of reaching the REPL. Linux only.
"""
from __future__ import annotations

import os
import re
import signal
import termios
import time

INTR_WAIT = 5.0          # s: input behind a Ctrl-C the code caught (it went on) goes after this
BUSY_MAX = 2.0           # s: a child neither running code nor reading this long gets its input
CTRL_C = 0x03
# what MicroPython prints when its REPL reads again (friendly, continuation, raw)
PROMPT = re.compile(rb">>> |\.\.\. |\r\n>|\x04>")
# the read(2) system call's number, for /proc/PID/syscall
_READ = {"x86_64": 0, "aarch64": 63, "i686": 3, "i386": 3, "armv7l": 3, "armv6l": 3}.get(os.uname().machine)

REPL, CODE, BUSY, GONE = "repl", "code", "busy", "gone"


def _status_mask(pid: int, key: bytes) -> int | None:
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(key):
                    return int(line.split()[1], 16)
    except (OSError, ValueError):
        return None
    return None


def sigint_caught(pid: int) -> bool | None:
    """Whether process pid has a handler for SIGINT (None: it is gone)."""
    m = _status_mask(pid, b"SigCgt:")
    return None if m is None else bool(m >> (signal.SIGINT - 1) & 1)


def reading_stdin(pid: int) -> bool:
    """Whether process pid is blocked in read() of its fd 0 (True where that cannot be told)."""
    if _READ is None:
        return True
    try:
        with open(f"/proc/{pid}/syscall", "rb") as f:
            words = f.read().split()
    except OSError:
        return False
    return len(words) > 1 and words[0] == str(_READ).encode() and int(words[1], 16) == 0


def _lflag(fd: int) -> int | None:
    try:
        return termios.tcgetattr(fd)[3]
    except (termios.error, OSError):
        return None


def _stopped(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return True            # gone: nothing left to wait for
    return stat[stat.rfind(b")") + 2:][:1] in (b"T", b"t", b"Z", b"X")


class InputGate:
    """What of the pending input the child (pid, its pty master fd) may have now.

    n = gate.take(pending, now): 0 to wait, else write pending[:n] with gate.write();
    gate.output(data) is told what the child prints; gate.hold_until_running(now) after
    typing a command at its REPL.
    """

    def __init__(self, pid: int, fd: int) -> None:
        self.pid = pid
        self.fd = fd
        self.prompts = 0
        self._tail = b""
        self._boot: tuple[int, float] | None = None    # (prompts then, until)
        self._after_intr = 0.0                           # input waits behind a Ctrl-C until
        self._busy_since = 0.0

    def state(self) -> str:
        lflag = _lflag(self.fd)
        caught = sigint_caught(self.pid)
        if lflag is None or caught is None:
            return GONE
        reading = reading_stdin(self.pid)
        if reading and not lflag & termios.ISIG:
            return REPL               # (a fresh process reads with its handler still set)
        return CODE if caught else BUSY

    def output(self, data: bytes) -> None:
        scan = self._tail + data
        self.prompts += sum(1 for m in PROMPT.finditer(scan) if m.end() > len(self._tail))
        self._tail = scan[-3:]

    def hold_until_running(self, now: float, limit: float = 5.0) -> None:
        """Input waits until the code just typed runs, or the REPL prompts again (it ended
        at once), or limit s pass."""
        self._boot = (self.prompts, now + limit)

    def take(self, pending: bytes | bytearray, now: float) -> int:
        if not pending:
            return 0
        st = self.state()
        if self._boot is not None:
            prompts, until = self._boot
            if st != CODE and self.prompts == prompts and now < until:
                return 0
            self._boot = None
        if self._after_intr:
            if st == CODE and now < self._after_intr:
                return 0
            self._after_intr = 0.0
        if st == BUSY:
            if not self._busy_since:
                self._busy_since = now
            if now - self._busy_since < BUSY_MAX:
                return 0
            st = REPL                       # it has been so too long: as it comes
        self._busy_since = 0.0
        if st == GONE:
            return 0
        if st == CODE:
            i = pending.find(CTRL_C)
            return len(pending) if i < 0 else (i or 1)
        return len(pending)

    def write(self, data: bytes, now: float | None = None) -> int:
        """Write what take() allowed; the bytes taken (the fd is non-blocking). A lone Ctrl-C
        for running code is sent as SIGINT (see the module)."""
        if data[:1] == bytes([CTRL_C]) and len(data) == 1 and self.state() == CODE:
            if self._interrupt():
                self._after_intr = (time.monotonic() if now is None else now) + INTR_WAIT
                return 1
            return 0
        return os.write(self.fd, data)

    def _interrupt(self) -> bool:
        """SIGINT to the child if its handler is in place, checked with the child stopped."""
        try:
            os.kill(self.pid, signal.SIGSTOP)
        except ProcessLookupError:
            return False
        try:
            end = time.monotonic() + 0.5
            while not _stopped(self.pid) and time.monotonic() < end:
                time.sleep(0.0002)
            if not sigint_caught(self.pid):
                return False
            os.kill(self.pid, signal.SIGINT)
            return True
        finally:
            try:
                os.kill(self.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
