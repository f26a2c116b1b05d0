"""The interactive jog console on a terminal: keys jog the arm, a live status line, a command line.

Keys (also shown on screen):
  arrows            X-/X+ and Y+/Y-        PgUp/PgDn   Z+/Z-
  u/o  i/k  j/l     RX-/RX+, RY+/RY-, RZ+/RZ-
  1..6 then +/-     pick a joint, jog it
  Tab               step 0.1 / 1 / 5 / 10 (mm or degrees)
  f                 base / tool frame      c   step / continuous jogging (hold the key)
  h                 HOME                   space or !   STOP (hold + jog cancel), ~ resume
  :  or Enter       command line (any protocol command; Up/Down history)
  s / g / t / L     task save / go / line between two / list (the report's task record)
  p                 save a picture of the current pose (console --pictures DIR, default
                    ~/Pictures/robotworks)                  v   live 3D view on/off (needs a display)
  Q, q or Ctrl-C    quit (Ctrl-D too, but at the board's REPL it restarts the firmware)
In step mode a key's auto-repeat is ignored (one press, one step); in continuous mode the
repeat keeps a JOGV alive and the firmware's dead-man stops the arm 0.5 s after release.
"""
from __future__ import annotations

import os
import select
import sys
import termios
import time
import tty
from pathlib import Path

from host.console import RESTART, Link, Status

STEPS = (0.1, 1.0, 5.0, 10.0)
CONT_SPEED = {0.1: 1.0, 1.0: 5.0, 5.0: 15.0, 10.0: 30.0}   # mm/s or deg/s per step size
REPEAT_S = 0.12          # a key again within this is the terminal's auto-repeat
STATUS_PERIOD = 0.2      # s between '?' polls (GRBL senders poll at ~5 Hz)
VIEW_PERIOD = 0.2        # s between redraws of the live 3D view (a redraw takes ~50 ms)

KEYS = {
    "\x1b[D": ("X", -1), "\x1b[C": ("X", 1), "\x1b[A": ("Y", 1), "\x1b[B": ("Y", -1),
    "\x1b[5~": ("Z", 1), "\x1b[6~": ("Z", -1),
    "u": ("RX", -1), "o": ("RX", 1), "i": ("RY", 1), "k": ("RY", -1), "j": ("RZ", 1), "l": ("RZ", -1),
}
ESCAPES = ("\x1b[A", "\x1b[B", "\x1b[C", "\x1b[D", "\x1b[5~", "\x1b[6~", "\x1bOA", "\x1bOB",
           "\x1bOC", "\x1bOD")


def split_keys(data: str) -> list[str]:
    """Split raw terminal input into keys (escape sequences kept whole)."""
    keys = []
    i = 0
    while i < len(data):
        if data[i] == "\x1b":
            for e in ESCAPES:
                if data.startswith(e, i):
                    keys.append(e.replace("\x1bO", "\x1b["))
                    i += len(e)
                    break
            else:
                keys.append("\x1b")
                i += 1
        else:
            keys.append(data[i])
            i += 1
    return keys


class Tui:
    def __init__(self, link: Link, out=sys.stdout, fd_in: int | None = None, arm=None,
                 view_factory=None, pictures: Path | None = None) -> None:
        self.link = link
        self.out = out
        self.fd = sys.stdin.fileno() if fd_in is None else fd_in
        self.arm = arm
        self.step_i = 1
        self.frame_tool = False
        self.continuous = False
        self.joint = 1
        self.status: Status | None = None
        self.log: list[str] = []
        self.history: list[str] = []
        self.hist_i = 0
        self.prompt: str | None = None     # the command line being typed (None: jog keys)
        self.prompt_label = ":"
        self.prompt_then = None
        self.buffer = ""
        self.last_key = ""
        self.last_key_t = 0.0
        self.running = True
        self.next_poll = 0.0
        self.dirty = True
        self.shots = 0
        self.pictures = Path(pictures) if pictures else default_pictures()   # where p saves
        self.pending: list[bool] = []      # per sent line: show its "ok"? (jogs: no)
        self.view_factory = view_factory     # () -> a plot.LiveView-like object (tests)
        self.view = None
        self.view_t = 0.0
        self.view_q: tuple | None = None
        link.on_event = self.event

    # ------------------------------------------------------------------ output
    def event(self, msg: str) -> None:
        self.say("[console] " + msg)

    def say(self, line: str) -> None:
        self.log.append(line)
        del self.log[:-200]
        self.dirty = True

    def status_text(self) -> list[str]:
        st = self.status
        step = STEPS[self.step_i]
        mode = ("continuous %g/s" % CONT_SPEED[step]) if self.continuous else ("step %g" % step)
        head = "RobotWorks jog console  [%s, %s frame, joint J%d]   q quit, : command, Tab step, f frame, c mode" % (
            mode, "tool" if self.frame_tool else "base", self.joint)
        if self.link.at_repl:
            return [head, "(the board is at its MicroPython REPL: the firmware is not running; "
                          "Ctrl-D restarts it)", ""]
        if st is None:
            return [head, "(no status yet)", ""]
        q = " ".join("%8.2f" % v for v in st.q) if st.q else "?"
        xyz = " ".join("%8.2f" % v for v in st.mpos[:3]) if st.mpos else "?"
        rpy = " ".join("%7.2f" % v for v in st.mpos[3:6]) if len(st.mpos) >= 6 else "?"
        warn = []
        if "Sing" in st.fields:
            warn.append("SINGULARITY " + st.fields["Sing"])
        if "Lim" in st.fields:
            warn.append("LIMIT " + st.fields["Lim"])
        if "Tq" in st.fields:
            warn.append("torque margin %s kgf.cm" % st.fields["Tq"])
        if "A" in st.fields:
            warn.append("ALARM %s (h = HOME, :UNLOCK)" % st.fields["A"])
        return [head,
                "%-6s q [deg, l2 mm]: %s" % (st.state, q),
                "       xyz [mm]: %s   rpy [deg]: %s   %s" % (xyz, rpy, "  ".join(warn))]

    def render(self) -> None:
        rows, cols = _size()
        lines = self.status_text()
        lines.append("-" * min(cols, 100))
        room = max(1, rows - len(lines) - 2)
        lines += self.log[-room:]
        w = self.out.write
        w("\x1b[H")
        for ln in lines:
            w(ln[:cols] + "\x1b[K\r\n")
        w("\x1b[J")
        if self.prompt is not None:
            w("\r%s%s\x1b[K" % (self.prompt_label, self.prompt))
        self.out.flush()
        self.dirty = False

    # ------------------------------------------------------------------ input
    def handle_key(self, key: str, now: float) -> None:
        if self.prompt is not None:
            self._prompt_key(key)
            return
        repeat = key == self.last_key and now - self.last_key_t < REPEAT_S
        self.last_key_t = now
        self.last_key = key
        if key in KEYS:
            axis, sign = KEYS[key]
            self.jog(("T" + axis) if self.frame_tool else axis, sign, repeat)
        elif key in "123456":
            self.joint = int(key)
            self.dirty = True
        elif key in "+=-_":
            self.jog("J%d" % self.joint, 1 if key in "+=" else -1, repeat)
        elif key == "\t":
            self.step_i = (self.step_i + 1) % len(STEPS)
            self.dirty = True
        elif key == "f":
            self.frame_tool = not self.frame_tool
            self.dirty = True
        elif key == "c":
            self.continuous = not self.continuous
            self.dirty = True
        elif key in (" ", "!"):
            self.stop()
        elif key == "~":
            self.link.write(b"~")
        elif key == "h":
            self.send("HOME")
        elif key in (":", "\r", "\n"):
            self.ask(":", None)
        elif key == "s":
            self.ask("task name to save: ", lambda n: self.send("TASK SAVE " + n))
        elif key == "g":
            self.ask("task to go to: ", lambda n: self.send("TASK GO " + n))
        elif key == "t":
            self.ask("line between tasks (a b): ", lambda ab: self.send("TASK LINE " + ab))
        elif key == "L":
            self.send("TASK LIST")
        elif key == "p":
            self.snapshot()
        elif key == "v":
            self.toggle_view()
        elif key == "\x04" and self.link.at_repl:
            self.say("[console] restarting the firmware (soft reset)")
            self.link.write(RESTART)
        elif key in ("Q", "q", "\x03", "\x04"):
            self.running = False

    def ask(self, label: str, then) -> None:
        self.prompt = ""
        self.prompt_label = label
        self.prompt_then = then
        self.hist_i = len(self.history)
        self.dirty = True

    def _prompt_key(self, key: str) -> None:
        if key in ("\r", "\n"):
            text = self.prompt.strip()
            then = self.prompt_then
            self.prompt = None
            if text:
                if then is None:
                    self.history.append(text)
                    self.send(text)
                else:
                    then(text)
        elif key == "\x1b":
            self.prompt = None
        elif key in ("\x7f", "\x08"):
            self.prompt = self.prompt[:-1]
        elif key == "\x1b[A" and self.history:
            self.hist_i = max(0, self.hist_i - 1)
            self.prompt = self.history[self.hist_i]
        elif key == "\x1b[B" and self.history:
            self.hist_i = min(len(self.history), self.hist_i + 1)
            self.prompt = self.history[self.hist_i] if self.hist_i < len(self.history) else ""
        elif key == "!" and self.prompt == "":
            self.prompt = None
            self.stop()
        elif len(key) == 1 and " " <= key <= "~":
            self.prompt += key
        self.dirty = True

    # ------------------------------------------------------------------ actions
    def send(self, text: str) -> None:
        """Send a protocol line; its answers show in the log when they come."""
        rt = {"?": b"?", "!": b"!", "~": b"~"}.get(text)
        self.say("> " + text)
        try:
            if rt:
                self.link.write(rt)
            else:
                self.link.send_line(text)
                self.pending.append(True)
        except OSError as e:
            self.say("[console] not sent: %s" % e)

    def jog(self, axis: str, sign: int, repeat: bool) -> None:
        step = STEPS[self.step_i]
        try:
            if self.continuous:
                self.link.send_line("JOGV %s %g" % (axis, sign * CONT_SPEED[step]))
                self.pending.append(False)
            elif not repeat:
                self.link.send_line("JOG %s %g" % (axis, sign * step))
                self.pending.append(False)
        except OSError as e:
            self.say("[console] not sent: %s" % e)

    def stop(self) -> None:
        self.link.write(b"!")
        self.link.write(b"\x85")
        self.say("> STOP")

    def snapshot(self) -> None:
        st = self.status
        if st is None or len(st.q) != 6 or self.arm is None:
            self.say("[console] no pose to draw yet")
            return
        from host import plot
        self.shots += 1
        path = self.pictures / ("pose_%s_%d.png" % (time.strftime("%Y%m%d-%H%M%S"), self.shots))
        try:
            self.pictures.mkdir(parents=True, exist_ok=True)
            path.write_bytes(plot.pose_png_bytes(self.arm, st.q, deg=True))
        except OSError as e:
            self.say("[console] no picture: cannot write %s (%s; console --pictures DIR)"
                     % (path, e.strerror or e))
            return
        self.say("[console] picture saved: %s" % path.resolve())

    def toggle_view(self) -> None:
        """Open or close the live 3D view (a matplotlib window that follows the arm)."""
        if self.view is not None:
            self.close_view()
            self.say("[console] live view closed")
            return
        if self.arm is None:
            self.say("[console] no arm parameters for a live view")
            return
        factory = self.view_factory
        if factory is None:
            from host import plot
            if not plot.display_available():
                self.say("[console] no display for a live 3D view (p saves a picture)")
                return
            factory = lambda: plot.LiveView(self.arm, deg=True)   # noqa: E731
        try:
            self.view = factory()
        except (RuntimeError, ImportError) as e:
            self.say("[console] no live view: %s" % e)
            return
        self.view_q = None
        self.say("[console] live view open (v closes it)")
        self.update_view(time.monotonic())

    def update_view(self, now: float) -> None:
        """Redraw the live view with the last status' q, at most every VIEW_PERIOD s."""
        view = self.view
        st = self.status
        if view is None or st is None or len(st.q) != 6:
            return
        if not view.open():                   # the user closed the window
            self.view = None
            self.say("[console] live view window closed")
            return
        q = tuple(st.q)
        if q == self.view_q or now - self.view_t < VIEW_PERIOD:
            return
        self.view_t = now
        self.view_q = q
        view.update(q)

    def close_view(self) -> None:
        if self.view is not None:
            try:
                self.view.close()
            finally:
                self.view = None

    # ------------------------------------------------------------------ loop
    def pump_lines(self) -> None:
        while True:
            line = self.link.next_line(0)
            if line is None:
                return
            st = Status.parse(line)
            if st is not None:
                self.status = st
                self.dirty = True
                self.update_view(time.monotonic())
            elif line == "ok" or line.startswith("error:"):
                show = self.pending.pop(0) if self.pending else True
                if show or line != "ok":
                    self.say(line)
            else:
                self.say(line)

    def run(self) -> int:
        old = termios.tcgetattr(self.fd)
        try:
            tty.setraw(self.fd)
            self.out.write("\x1b[2J\x1b[?25l")
            while self.running:
                now = time.monotonic()
                if now >= self.next_poll and self.link.connected.is_set() and not self.link.at_repl:
                    self.next_poll = now + STATUS_PERIOD
                    try:
                        self.link.write(b"?", wait=0.1)
                    except OSError:
                        pass
                r, _, _ = select.select([self.fd], [], [], 0.03)
                if r:
                    data = os.read(self.fd, 256)
                    if not data:
                        break
                    for key in split_keys(data.decode("latin-1")):
                        self.handle_key(key, time.monotonic())
                self.pump_lines()
                if self.dirty:
                    self.render()
        finally:
            self.close_view()
            termios.tcsetattr(self.fd, termios.TCSADRAIN, old)
            self.out.write("\x1b[?25h\r\n")
            self.out.flush()
        return 0


def default_pictures() -> Path:
    """Where the p key saves: $XDG_PICTURES_DIR/robotworks, else ~/Pictures/robotworks (never
    the folder the console was started in, which is often the repository)."""
    base = os.environ.get("XDG_PICTURES_DIR") or str(Path.home() / "Pictures")
    return Path(base) / "robotworks"


def _size() -> tuple[int, int]:
    try:
        sz = os.get_terminal_size()
        rows, cols = sz.lines, sz.columns
    except OSError:
        rows, cols = 0, 0
    return rows or 24, cols or 100   # a pseudo-terminal nobody sized says 0 x 0
