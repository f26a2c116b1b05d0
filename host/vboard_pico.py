"""`vboard --target pico`: build/robotworks-pico.uf2 on an emulated RP2040, the arm on its pins,
its USB CDC on a pseudo-terminal.

The supervisor (this module) owns the user's pseudo-terminal for its whole life, as
host/vboard.py does for the unix port, and relays bytes between it and the emulated USB CDC
(host/pico_sim.py). Emulated time follows the wall clock but never runs ahead of it (an idle
chip would otherwise race ahead and mpremote's timeouts would fire); when the host cannot keep
up, emulated time falls behind and stays there (no catching up in a burst). Resets (Ctrl-D,
machine.reset(), the watchdog) happen inside the emulated chip; the port stays. See
docs/board.md.
"""
from __future__ import annotations

import errno
import json
import logging
import os
import select
import shutil
import signal
import tempfile
import termios
import time
from pathlib import Path
from typing import IO

from host.pico_chip import UF2, ChipError
from host.vboard import (OUT_MAX, PARAMS, TMP_PREFIX, VBoardError, _raw_mode, sweep_stale)

log = logging.getLogger("robotworks.vboard.pico")

IMAGE = "flash.img"           # in the flash folder: the littlefs region of the Pico's flash
STATE = "plant.json"          # in the flash folder: where the arm stood when the board stopped
BEHIND = 0.1                  # s: emulated time this far behind the wall clock is let go


class PicoBoard:
    """Supervisor of one emulated Pico. open() -> port path; serve() until stop(); close().

    flash: a folder keeping the flash (flash.img) and the arm's pose across runs; None: a
    temporary one. blank: an empty filesystem (the image's frozen firmware still runs).
    params: the plant's parameters, and the board's too when not the default file (then
    copied onto the emulated flash as shared_params.json before the user connects).
    """

    def __init__(self, flash: str | Path | None = None, blank: bool = False,
                 params: str | Path = PARAMS, uf2: str | Path = UF2, chip: str = "rp2",
                 heap: int | None = None) -> None:
        # chip: the unix board's choice of pin map; a Pico has its own (boards.rp2)
        if heap is not None:
            raise VBoardError("--heap: the pico target has its image's own heap (245 888 bytes)")
        self.blank = blank
        self.params = Path(params)
        self.uf2 = Path(uf2)
        self._flash_arg = Path(flash) if flash is not None else None
        self.flash: Path | None = None
        self.tmp: Path | None = None
        self.port = ""
        self.user_fd = -1
        self.connected = False
        self.sim = None
        self._stop = False
        self._wake_r = self._wake_w = -1
        self._out = bytearray()
        self._anchor = (0.0, 0.0)     # (wall, emulated) seconds when they were last in step

    # ------------------------------------------------------------------ life cycle
    def open(self) -> str:
        from host.pico_sim import PicoSim, load_state
        sweep_stale()
        self.tmp = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}-"))
        try:
            if not self.params.is_file():
                raise VBoardError(f"parameter file {self.params} not found")
            if self._flash_arg is None:
                self.flash = self.tmp / "flash"
                self.flash.mkdir()
            else:
                self.flash = self._flash_arg.resolve()
                self.flash.mkdir(parents=True, exist_ok=True)
                if self.blank and any(self.flash.iterdir()):
                    raise VBoardError(f"--blank: the flash folder {self.flash} is not empty")
            fresh = not (self.flash / IMAGE).exists()
            try:
                self.sim = PicoSim(params=self.params, uf2=self.uf2,
                                   flash_image=self.flash / IMAGE,
                                   pose=load_state(self.flash / STATE),
                                   trace=os.environ.get("VBOARD_TRACE") or None)
            except ChipError as e:
                raise VBoardError(str(e)) from None
            if fresh and not self.blank and self.params.resolve() != PARAMS.resolve():
                self._provision({"shared_params.json": self.params.read_bytes()})
            self.sim.on_serial = self._to_user
            master, slave = os.openpty()
            self.port = os.ttyname(slave)
            _raw_mode(slave, isig=False)
            os.close(slave)
            os.set_blocking(master, False)
            self.user_fd = master
            self._wake_r, self._wake_w = os.pipe()
            for fd in (self._wake_r, self._wake_w):
                os.set_blocking(fd, False)
            self._anchor = (time.monotonic(), self.sim.t)
        except BaseException:
            self.close()
            raise
        return self.port

    def _provision(self, files: dict[str, bytes]) -> None:
        """Write files onto the emulated flash at the raw REPL, then soft-reset (hidden)."""
        sim = self.sim
        sim.expect(rb"Grbl|>>> |ALARM", 20)
        lines = ["import os"]
        for name, data in files.items():
            lines.append(f"f=open({name!r},'wb');f.write({data!r});f.close()")
        sim.exec_raw("\n".join(lines), timeout=60)
        sim.write(b"\x02\x04")          # friendly REPL, soft reset: main.py runs again
        log.info("wrote %s onto the emulated flash", ", ".join(files))

    def stop(self, *_: object) -> None:
        self._stop = True
        if self._wake_w >= 0:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass

    def close(self) -> None:
        sim, self.sim = self.sim, None
        if sim is not None:
            try:
                if self.flash is not None and self._flash_arg is not None:
                    sim.chip.save_flash()
                    (self.flash / STATE).write_text(json.dumps(sim.state()))
            except (ChipError, OSError) as e:
                log.warning("could not keep the flash: %s", e)
            sim.close()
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

    def __enter__(self) -> "PicoBoard":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the relay
    def _to_user(self, data: bytes) -> None:
        if self.connected and data:
            self._out += data
            if len(self._out) > OUT_MAX:
                del self._out[:len(self._out) - OUT_MAX]

    def _user_state(self) -> None:
        p = select.poll()
        p.register(self.user_fd, select.POLLIN)
        hup = any(ev & select.POLLHUP for _, ev in p.poll(0))
        if hup and self.connected:
            self._read_user()
            log.info("client disconnected")
            self.connected = False
            self._out.clear()
            try:
                termios.tcflush(self.user_fd, termios.TCOFLUSH)
                _raw_mode(self.user_fd, isig=False)
            except termios.error:
                pass
        elif not hup and not self.connected:
            log.info("client connected")
            self.connected = True

    def _read_user(self) -> None:
        while True:
            try:
                data = os.read(self.user_fd, 4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if not data:
                return
            self.sim.write(data)

    def _write_user(self) -> None:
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

    def _lead(self) -> float:
        """How far emulated time is ahead of the wall clock (s); re-anchors when far behind."""
        wall0, emu0 = self._anchor
        now = time.monotonic()
        lead = (self.sim.t - emu0) - (now - wall0)
        if lead < -BEHIND:
            self._anchor = (now, self.sim.t)
            lead = 0.0
        return lead

    def serve(self) -> None:
        """Relay and run the chip until stop()."""
        while not self._stop:
            self._user_state()
            lead = self._lead()
            poll = select.poll()
            poll.register(self._wake_r, select.POLLIN)
            if self.connected:
                poll.register(self.user_fd, select.POLLIN | (select.POLLOUT if self._out else 0))
            timeout = int(lead * 1000) + 1 if lead > 0 else 0
            if not self.connected:
                timeout = min(timeout, 50)
            for fd, ev in poll.poll(timeout):
                if fd == self._wake_r:
                    try:
                        os.read(self._wake_r, 64)
                    except OSError:
                        pass
                elif fd == self.user_fd:
                    if ev & select.POLLIN:
                        self._read_user()
                    if ev & select.POLLOUT:
                        self._write_user()
            if self._lead() <= 0:
                try:
                    self.sim.step()
                except ChipError as e:
                    raise VBoardError(str(e)) from None
            if self._out and self.connected:
                self._write_user()

    def run(self, announce: IO[str] | None = None, json_line: bool = False) -> None:
        old = {s: signal.signal(s, self.stop) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        try:
            self.open()
            if announce is not None:
                if json_line:
                    announce.write(json.dumps({"port": self.port, "flash": str(self.flash),
                                               "target": "pico", "pid": os.getpid()}) + "\n")
                else:
                    announce.write(self.port + "\n")
                announce.flush()
            self.serve()
        finally:
            self.close()
            for s, h in old.items():
                signal.signal(s, h)
