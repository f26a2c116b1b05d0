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

import json
import logging
import os
import select
import time
from pathlib import Path

from host.pico_chip import UF2, ChipError
from host.userport import UserPort, VBoardError
from host.vboard import PARAMS

log = logging.getLogger("robotworks.vboard.pico")

IMAGE = "flash.img"           # in the flash folder: the littlefs region of the Pico's flash
STATE = "plant.json"          # in the flash folder: where the arm stood when the board stopped
BEHIND = 0.1                  # s: emulated time this far behind the wall clock is let go


class PicoBoard(UserPort):
    """Supervisor of one emulated Pico. open() -> port path; serve() until stop(); close().

    flash: a folder keeping the flash (flash.img) and the arm's pose across runs; None: a
    temporary one. blank: an empty filesystem (the image's frozen firmware still runs).
    params: the plant's parameters, and the board's too when not the default file (then
    copied onto the emulated flash as shared_params.json before the user connects).
    """

    KEEP = 0            # no client: MicroPython's USB CDC drops what it prints

    def __init__(self, flash: str | Path | None = None, blank: bool = False,
                 params: str | Path = PARAMS, uf2: str | Path = UF2, chip: str = "rp2",
                 heap: int | None = None) -> None:
        # chip: the unix board's choice of pin map; a Pico has its own (boards.rp2)
        if heap is not None:
            raise VBoardError("--heap: the pico target has its image's own heap (245 888 bytes)")
        super().__init__(flash, blank)
        self.params = Path(params)
        self.uf2 = Path(uf2)
        self.sim = None
        self._anchor = (0.0, 0.0)     # (wall, emulated) seconds when they were last in step

    # ------------------------------------------------------------------ life cycle
    def open(self) -> str:
        from host.pico_sim import PicoSim, load_state
        try:
            if not self.params.is_file():
                raise VBoardError(f"parameter file {self.params} not found")
            self._make_folders()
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
            self._open_port()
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
        self._close_port()

    def _announce(self) -> dict[str, object]:
        return {"flash": str(self.flash), "target": "pico"}

    # ------------------------------------------------------------------ the relay
    def _drain_user(self) -> None:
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
                        self._drain_user()
                    if ev & select.POLLOUT:
                        self._write_user()
            if self._lead() <= 0:
                try:
                    self.sim.step()
                except ChipError as e:
                    raise VBoardError(str(e)) from None
            if self._out and self.connected:
                self._write_user()
