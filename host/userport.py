"""The user's side of a virtual board: the pseudo-terminal, kept for the board's whole life.

UserPort is what the three boards' supervisors (host/vboard.py: the unix port and, through
it, the qemu board; host/vboard_pico.py: the emulated Pico) share: the temporary folder and
the flash folder, the user's pty (its path never changes, across resets too), a client
coming and going (POLLHUP on our master end means nobody has the port open), the output
buffer toward that client, stop() from a signal handler, and run() for the CLI. A subclass
supplies _drain_user() (the client's bytes to the board) and serve().
"""
from __future__ import annotations

import errno
import json
import logging
import os
import re
import select
import shutil
import signal
import tempfile
import termios
from pathlib import Path
from typing import IO

OUT_MAX = 64 * 1024              # output held for a slow client; older bytes are dropped
KEPT_MAX = 4096                  # output kept while nobody is connected, for the first client
TMP_PREFIX = "robotworks-vboard-"

log = logging.getLogger("robotworks.vboard")


class VBoardError(Exception):
    """The virtual board cannot start (one line for the user)."""


def _raw_mode(fd: int, isig: bool) -> None:
    """Bytes through unchanged (no echo, no line editing, no CR/LF mapping, 8 bits). With isig,
    Ctrl-C (only it) raises SIGINT in the terminal's foreground process, input kept (NOFLSH)."""
    a = termios.tcgetattr(fd)
    a[0] = 0                                              # iflag: no ICRNL, IXON, ISTRIP
    a[1] = 0                                              # oflag: no OPOST/ONLCR
    a[2] = termios.CS8 | termios.CREAD | termios.CLOCAL
    a[3] = (termios.ISIG | termios.NOFLSH) if isig else 0
    cc = a[6]
    for i in range(len(cc)):
        cc[i] = 0                                         # every special character disabled...
    if isig:
        cc[termios.VINTR] = 3                             # ...but Ctrl-C
    cc[termios.VMIN] = 1
    cc[termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, a)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale(tmp: str | None = None) -> None:
    """Remove temp folders of virtual boards whose supervisor died without cleaning up (SIGKILL)."""
    base = Path(tmp or tempfile.gettempdir())
    for d in base.glob(TMP_PREFIX + "*"):
        m = re.match(re.escape(TMP_PREFIX) + r"(\d+)-", d.name)
        if m and not _pid_alive(int(m.group(1))):
            shutil.rmtree(d, ignore_errors=True)


class UserPort:
    """The user's pty and the folders of one virtual board (see the module docstring).

    flash: the folder playing the flash (kept); None: a temporary one, removed by close().
    """

    KEEP = KEPT_MAX     # output kept while nobody is connected (0: dropped, as a Pico's USB)

    def __init__(self, flash: str | Path | None, blank: bool) -> None:
        self.blank = blank
        self._flash_arg = Path(flash) if flash is not None else None
        self.flash: Path | None = None
        self.tmp: Path | None = None
        self.port = ""
        self.user_fd = -1
        self.connected = False
        self._stop = False
        self._wake_r = self._wake_w = -1
        self._out = bytearray()      # to the user
        self._kept = bytearray()     # said while nobody was connected (boot messages)

    # ------------------------------------------------------------------ life cycle
    def _make_folders(self) -> None:
        """The temporary folder, and the flash folder (--blank: it must be empty)."""
        sweep_stale()
        self.tmp = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-"))
        if self._flash_arg is None:
            self.flash = self.tmp / "flash"
            self.flash.mkdir()
        else:
            self.flash = self._flash_arg.resolve()
            self.flash.mkdir(parents=True, exist_ok=True)
            if self.blank and any(self.flash.iterdir()):
                raise VBoardError(f"--blank: the flash folder {self.flash} is not empty")

    def _open_port(self) -> None:
        """The user's pty (raw, nobody connected yet: POLLHUP on the master) and the wake pipe."""
        master, slave = os.openpty()
        self.port = os.ttyname(slave)
        _raw_mode(slave, isig=False)
        os.close(slave)
        os.set_blocking(master, False)
        self.user_fd = master
        self._wake_r, self._wake_w = os.pipe()
        for fd in (self._wake_r, self._wake_w):
            os.set_blocking(fd, False)

    def stop(self, *_: object) -> None:
        """Ask serve() to return (safe from a signal handler)."""
        self._stop = True
        if self._wake_w >= 0:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass

    def _close_port(self) -> None:
        """Close the pty and the wake pipe, remove the temporary folder."""
        for fd in (self.user_fd, self._wake_r, self._wake_w):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.user_fd = self._wake_r = self._wake_w = -1
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None

    def open(self) -> str:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def serve(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> "UserPort":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the client
    def _to_user(self, data: bytes) -> None:
        """Output for the client; while nobody is connected the last KEEP bytes are kept
        for the next one, as a board keeps its boot messages (ALARM:12, a traceback)."""
        buf, limit = (self._out, OUT_MAX) if self.connected else (self._kept, self.KEEP)
        buf += data
        if len(buf) > limit:
            del buf[:len(buf) - limit]

    def _drain_user(self) -> None:
        """The client's bytes, read from the pty, to the board."""
        raise NotImplementedError

    def _user_state(self) -> None:
        """Follow the client: POLLHUP on our master means nobody has the port open."""
        p = select.poll()
        p.register(self.user_fd, select.POLLIN)
        hup = any(ev & select.POLLHUP for _, ev in p.poll(0))
        if hup and self.connected:
            self._drain_user()
            log.info("client disconnected")
            self.connected = False
            self._out.clear()
            try:
                termios.tcflush(self.user_fd, termios.TCOFLUSH)   # what it did not read
                _raw_mode(self.user_fd, isig=False)              # for the next client
            except termios.error:
                pass
        elif not hup and not self.connected:
            log.info("client connected%s", f" ({len(self._kept)} bytes kept for it)" if self._kept else "")
            self.connected = True
            self._out += self._kept
            self._kept.clear()

    def _write_user(self) -> None:
        """As much of the output as the client's pty takes now."""
        while self._out:
            try:
                n = os.write(self.user_fd, bytes(self._out))
            except BlockingIOError:
                return
            except OSError as e:
                if e.errno != errno.EIO:
                    raise
                return
            del self._out[:n]

    # ------------------------------------------------------------------ the CLI
    def _announce(self) -> dict[str, object]:
        """What `vboard --json` prints about this board (besides the port)."""
        return {"flash": str(self.flash)}

    def run(self, announce: IO[str] | None = None, json_line: bool = False) -> None:
        """open(), print the port on `announce` (flushed), serve until SIGINT/SIGTERM/SIGHUP,
        close(). The CLI entry point."""
        old = {s: signal.signal(s, self.stop) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        try:
            self.open()
            if announce is not None:
                if json_line:
                    announce.write(json.dumps({"port": self.port, **self._announce(),
                                               "pid": os.getpid()}) + "\n")
                else:
                    announce.write(self.port + "\n")
                announce.flush()
            self.serve()
        finally:
            self.close()
            for s, h in old.items():
                signal.signal(s, h)
