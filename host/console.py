"""The jog console: a GRBL-style sender for the arm over pyserial (interactive or batch).

Link keeps the serial connection: a reader thread splits what the board says into lines and
notices a disconnect; it reconnects by itself and re-sends nothing, but nothing typed while
the board was away is dropped (it waits and goes out when the link is back). Batch mode
(stdin not a terminal) sends each input line, prints the answers and exits with 1 if any
line was refused. The interactive mode is in host/tui.py.
"""
from __future__ import annotations

import json
import logging
import queue
import re
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, TextIO

import serial

log = logging.getLogger("robotworks.console")

REALTIME = {"?": b"?", "!": b"!", "~": b"~", "^X": b"\x18", "CTRL-X": b"\x18", "JOGCANCEL": b"\x85"}
FINAL_TIMEOUT = 30.0      # s: the longest a line may wait for its ok/error (a long LINE plans)
# what is left after the last line break when MicroPython's REPL waits (friendly prompt, maybe
# followed by the echo of '?'s a sender typed into it, or the raw REPL's '>'): main.py is not
# running, as mpremote leaves a board
REPL_TAIL = re.compile(rb"^(>>> [?]*|>)$")
# from either REPL: clear the line, to the friendly REPL, clear, Ctrl-D = soft reset (main.py runs)
RESTART = b"\x03\x02\x03\x04"
AT_REPL = ("the board is at its MicroPython REPL: the firmware is not running (mpremote leaves "
           "a board there)")


def is_final(line: str) -> bool:
    return line == "ok" or line.startswith("error:")


@dataclass
class Status:
    """A parsed '<State|MPos:...|Q:...|...>' report."""

    state: str = "?"
    raw: str = ""
    mpos: list[float] = field(default_factory=list)
    q: list[float] = field(default_factory=list)
    fields: dict[str, str] = field(default_factory=dict)

    @classmethod
    def parse(cls, line: str) -> "Status | None":
        if not (line.startswith("<") and line.endswith(">")):
            return None
        parts = line[1:-1].split("|")
        st = cls(state=parts[0], raw=line)
        for p in parts[1:]:
            if ":" not in p:
                continue
            k, v = p.split(":", 1)
            st.fields[k] = v
            try:
                nums = [float(x) for x in v.split(",")]
            except ValueError:
                continue
            if k == "MPos":
                st.mpos = nums
            elif k == "Q":
                st.q = nums
        return st


class Link:
    """A serial connection to the board that survives resets and unplugging.

    on_line(text) is called from the reader thread for every line the board sends; lines
    are also put on .lines for whoever waits for answers.
    """

    def __init__(self, port: str, baud: int = 115200, on_event: Callable[[str], None] | None = None,
                 opener: Callable[..., serial.Serial] = serial.Serial) -> None:
        self.port = port
        self.baud = baud
        self.opener = opener
        self.on_event = on_event or (lambda msg: log.info(msg))
        self.lines: "queue.Queue[str]" = queue.Queue()
        self.ser: serial.Serial | None = None
        self.connected = threading.Event()
        self.resets = 0
        self.at_repl = False      # the board's REPL prompt is waiting (see REPL_TAIL)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._reader, name="serial-reader", daemon=True)

    def open(self, timeout: float = 10.0) -> None:
        """Connect (retrying until timeout) and start the reader; raises OSError if it can't."""
        end = time.monotonic() + timeout
        last: Exception | None = None
        while time.monotonic() < end:
            try:
                self._connect()
                break
            except (OSError, serial.SerialException) as e:
                last = e
                time.sleep(0.2)
        else:
            raise OSError(f"cannot open {self.port}: {last}")
        self._thread.start()

    def _connect(self) -> None:
        ser = self.opener(self.port, self.baud, timeout=0.1, exclusive=True)
        with self._lock:
            self.ser = ser
        self.connected.set()

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            if self.ser is not None:
                try:
                    self.ser.close()
                except (OSError, serial.SerialException):
                    pass
        if self._thread.is_alive():
            self._thread.join(2.0)

    def write(self, data: bytes, wait: float = 30.0) -> None:
        """Send bytes; while disconnected wait (up to `wait` s) for the board to come back."""
        end = time.monotonic() + wait
        while True:
            if not self.connected.wait(max(0.0, end - time.monotonic())):
                raise OSError(f"{self.port}: the board is not connected")
            try:
                with self._lock:
                    assert self.ser is not None
                    self.ser.write(data)
                    self.ser.flush()
                return
            except (OSError, serial.SerialException):
                self._lost()
                if time.monotonic() > end:
                    raise

    def send_line(self, text: str) -> None:
        self.write(text.encode("ascii", "replace") + b"\n")

    def _lost(self) -> None:
        if self.connected.is_set():
            self.connected.clear()
            self.on_event(f"board disconnected ({self.port}); reconnecting...")
            with self._lock:
                if self.ser is not None:
                    try:
                        self.ser.close()
                    except (OSError, serial.SerialException):
                        pass
                    self.ser = None

    def _reader(self) -> None:
        buf = b""
        while not self._stop.is_set():
            if not self.connected.is_set():
                try:
                    self._connect()
                    self.on_event(f"board reconnected ({self.port})")
                except (OSError, serial.SerialException):
                    time.sleep(0.3)
                    continue
            try:
                ser = self.ser
                if ser is None:
                    continue
                chunk = ser.read(ser.in_waiting or 1)
            except (OSError, serial.SerialException, TypeError, AttributeError):
                if self._stop.is_set():
                    return
                self._lost()
                continue
            if not chunk:
                continue
            buf += chunk
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                line = raw.rstrip(b"\r").decode("ascii", "replace")
                if not line:
                    continue
                if line.startswith("Grbl "):
                    self.resets += 1
                    self.at_repl = False
                    if self.resets > 1:
                        self.on_event("board reset")
                elif line.startswith("<"):
                    self.at_repl = False
                self.lines.put(line)
            if not self.at_repl and REPL_TAIL.match(buf[-64:]):
                self.at_repl = True
                self.on_event(AT_REPL)

    def next_line(self, timeout: float) -> str | None:
        try:
            return self.lines.get(timeout=timeout)
        except queue.Empty:
            return None

    def drain(self) -> list[str]:
        out = []
        while True:
            try:
                out.append(self.lines.get_nowait())
            except queue.Empty:
                return out

    def probe(self, timeout: float = 2.0) -> str:
        """What is on the other end: 'firmware' (it answers '?'), 'repl' (MicroPython's REPL
        prompt: main.py is not running) or 'silent'. An empty line makes a REPL show its
        prompt; the firmware answers it 'ok', which is drained."""
        self.write(b"\r?")
        end = time.monotonic() + timeout
        status = answered = False
        while time.monotonic() < end:
            line = self.next_line(0.05)
            if line is not None:
                if Status.parse(line) is not None:
                    status = True
                elif is_final(line):
                    answered = True
            # the empty line's "ok" may come after the report (a slow board or USB): it is
            # waited for, else the next command would take it for its own answer
            if status and answered:
                self.drain()
                return "firmware"
            if not status and self.at_repl:
                return "repl"
        if status:
            self.drain()
            return "firmware"
        return "silent"

    def restart_firmware(self, timeout: float = 15.0) -> bool:
        """Soft-reset a board at its REPL, so main.py runs again; True once its banner came."""
        self.write(RESTART)
        return self.wait_banner(timeout)

    def wait_banner(self, timeout: float = 10.0) -> bool:
        """Wait for the start-up banner (after connecting to a board that just booted)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.next_line(0.1)
            if line is not None and line.startswith("Grbl "):
                return True
        return False

    def query_status(self, timeout: float = 2.0) -> tuple[Status | None, list[str]]:
        """Send '?' and return the report and any other lines that came meanwhile."""
        self.write(b"?")
        other = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.next_line(0.05)
            if line is None:
                continue
            st = Status.parse(line)
            if st is not None:
                return st, other
            other.append(line)
        return None, other

    def command(self, text: str, timeout: float = FINAL_TIMEOUT) -> list[str]:
        """Send one line and return everything up to and including its final line."""
        self.send_line(text)
        out = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.next_line(0.05)
            if line is None:
                continue
            out.append(line)
            if is_final(line):
                return out
        out.append("error:0 console: no answer within %g s" % timeout)
        return out


def realtime_of(text: str) -> bytes | None:
    """The realtime byte an input line stands for: '?', '!', '~', '^X'/'ctrl-x', 'jogcancel'."""
    return REALTIME.get(text.strip().upper() if len(text.strip()) > 1 else text.strip())


def wait_idle(link: Link, said: list[str], limit: float = 120.0) -> Status | None:
    """Poll '?' until the arm is Idle (or in Alarm, which waiting cannot end); the last report
    (None if none came within limit s). Other lines that come meanwhile go to said."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        st, other = link.query_status()
        said += other
        if st is not None and (st.state == "Idle" or st.state.startswith("Alarm")):
            return st
        time.sleep(0.1)
    return None


class BatchOutput:
    """What run_batch prints: the board's lines as they are, or (json) one object per input
    line: {"sent": text, "answers": [lines], "ok": bool} (+ "status" for '?', "final" at the
    end of --wait, with state, mpos, q and the report's fields)."""

    def __init__(self, out: TextIO, json_lines: bool) -> None:
        self.out = out
        self.json = json_lines

    def line(self, sent: str | None, answers: list[str], ok: bool, **extra: object) -> None:
        if self.json:
            obj = {"sent": sent, "answers": answers, "ok": ok, **extra}
            self.out.write(json.dumps(obj) + "\n")
        else:
            for a in answers:
                self.out.write(a + "\n")
        self.out.flush()


def _status_json(st: Status) -> dict:
    return {"state": st.state, "mpos": st.mpos, "q": st.q, "fields": st.fields}


def run_batch(link: Link, lines: Iterable[str], out: TextIO, settle: float = 0.3,
              wait: bool = False, json_lines: bool = False) -> int:
    """Send each line, print what the board answers; 1 if any line was refused, else 0.

    '?' prints the status report; '!', '~', '^X' and 'jogcancel' send their realtime byte.
    wait: after each accepted line, wait until the arm is Idle again (a script's MOVEJ, then
    TASK SAVE, works), and print the final pose at the end. json_lines: see BatchOutput."""
    refused = 0
    emit = BatchOutput(out, json_lines)
    for raw in lines:
        text = raw.rstrip("\r\n")
        if not text.strip():
            continue
        rt = realtime_of(text)
        if rt == b"?":
            st, other = link.query_status(3.0)
            if st is None:
                other.append("error:0 console: %s" % (AT_REPL if link.at_repl else "no status report"))
                refused += 1
                emit.line(text, other, False)
            else:
                emit.line(text, other + [st.raw], True, status=_status_json(st))
            continue
        if rt is not None:
            link.write(rt)
            time.sleep(0.05)
            emit.line(text, link.drain(), True)
            continue
        answer = link.command(text)
        ok = answer[-1] == "ok"
        if wait and ok and wait_idle(link, answer) is None:
            answer.append("error:0 console: the arm did not come to Idle")
            ok = False
        refused += sum(1 for a in answer if a.startswith("error:"))
        emit.line(text, answer, ok)
    if wait:
        said: list[str] = []
        st = wait_idle(link, said)
        if st is not None:
            pose = (f"<{st.state}|MPos:{','.join('%.3f' % v for v in st.mpos)}|"
                    f"Q:{','.join('%.3f' % v for v in st.q)}>")
            emit.line(None, said + [pose], True, final=_status_json(st))
    time.sleep(settle)
    left = link.drain()
    if left:
        emit.line(None, left, True)
    return 1 if refused else 0
