"""Stream a G-code file to the arm as a GRBL sender does (character counting), with a check pass.

    prog = load_program("drawing.gcode")          # cleaned lines; ProgramError on bad input
    s = Streamer(link)                             # link: host.console.Link or anything with
    check = s.check(prog)                          #   write(bytes) and next_line(timeout)
    if check.errors: ...                           # every refused line, nothing moved
    run = s.run(prog)                              # stops at the first error ('!' sent)
    final = s.wait_idle()                          # '?' at 5 Hz until Idle

The character-counting protocol (GRBL 1.1, interface.md): the firmware's receive buffer holds
RX_BUFFER = 128 bytes; the sender keeps the bytes of the lines it sent and has no answer for
yet (each line's length plus its newline) at most RX_BUFFER, sends the next line as soon as
it fits, and takes the oldest line off for each `ok` / `error:N` (the firmware answers every
line exactly once, in order). Realtime bytes (`?`, `!`) are not part of a line and are not
counted. Lines are cleaned first, as GRBL senders do: comments `( )` and `;` removed, white
space removed (`G1 X10 (move)` -> `G1X10`); native commands (`MOVEJ 1 2 3 4 5 6`, a word of
two or more letters first) keep one space between their words.
"""
from __future__ import annotations

import re
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol, TextIO

from host import cliutil  # noqa: F401  (puts firmware/ on sys.path)
from host.console import Status, is_final

import protocol as fw_protocol  # noqa: E402  (the firmware's own limits)

RX_BUFFER = fw_protocol.RX_BUFFER   # what may be in flight: the firmware's receive buffer
LINE_MAX = fw_protocol.LINE_MAX     # bytes of a line without its newline
ACK_TIMEOUT = 30.0         # s without any answer and without the arm moving: give up
BANNER_TIMEOUT = 10.0      # s for the start-up line after the check mode's soft reset
IDLE_POLL_HZ = 5.0         # '?' rate while waiting for Idle (GRBL recommends <= 5 Hz)
REALTIME_CHARS = "?!~"     # would be taken out of the line by the firmware


class LinkLike(Protocol):
    def write(self, data: bytes) -> None: ...

    def next_line(self, timeout: float) -> str | None: ...


class ProgramError(Exception):
    """The file cannot be streamed (missing, unreadable, a line too long or with bad bytes).

    problems: (file line, message) for each bad line; str(): one line for the user."""

    def __init__(self, message: str, problems: list[tuple[int, str]] | None = None) -> None:
        super().__init__(message)
        self.problems = problems or []


class StreamError(Exception):
    """The board did not answer as a GRBL controller does (no answer, no banner, ...)."""


@dataclass
class Item:
    lineno: int      # 1-based line of the file
    raw: str         # the file's line (without its line end)
    data: str        # what is sent (cleaned), without the newline

    @property
    def nbytes(self) -> int:
        return len(self.data) + 1


@dataclass
class Refusal:
    lineno: int
    raw: str
    data: str
    error: str                       # the firmware's final line: "error:53 unreachable pose: ..."
    messages: list[str] = field(default_factory=list)   # "[...]" lines that came with it

    @property
    def code(self) -> int:
        m = re.match(r"error:(\d+)", self.error)
        return int(m.group(1)) if m else 0

    def as_dict(self) -> dict:
        return {"line": self.lineno, "text": self.raw.strip(), "sent": self.data,
                "error": self.error, "code": self.code}

    def describe(self) -> str:
        return f"line {self.lineno}: {self.raw.strip()}: {self.error}"


@dataclass
class PassResult:
    """What one pass through the program gave."""

    total: int = 0                    # lines of the program
    sent: int = 0
    acked: int = 0
    errors: list[Refusal] = field(default_factory=list)
    max_in_flight: int = 0            # bytes: never more than RX_BUFFER
    aborted: str = ""                 # why the pass stopped early ("" = it did not)
    elapsed_s: float = 0.0
    statuses: list[tuple[float, Status]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors and not self.aborted


# ---------------------------------------------------------------------------- the file
_WS = re.compile(r"[ \t]+")


def strip_comments(text: str) -> str:
    """The line without its comments: `( ... )` (not nested, as GRBL) and `;` to the end.
    An unclosed `(` comments out the rest of the line."""
    out = []
    depth = False
    for c in text:
        if depth:
            if c == ")":
                depth = False
            continue
        if c == "(":
            depth = True
        elif c == ";":
            break
        else:
            out.append(c)
    return "".join(out)


def _native(text: str) -> bool:
    """A native command (MOVEJ, LINE, HOME, ...): two letters first; G-code words are one
    letter and a number, `$` lines are GRBL's system commands."""
    return len(text) >= 2 and text[0].isalpha() and text[1].isalpha()


def clean_line(text: str) -> str:
    """What a GRBL sender sends for one line of a file: no comments, no white space
    ('G1 X10 (move)' -> 'G1X10'); native commands keep single spaces ('MOVEJ 5 0 0 0 0 0').
    A lone '%' (program start/end marker) is dropped. '' means nothing to send."""
    s = strip_comments(text).strip().replace("\t", " ")
    if s == "%":
        return ""
    if _native(s):
        return _WS.sub(" ", s)
    return _WS.sub("", s)


def _problem(data: str) -> str:
    if len(data.encode("ascii", "replace")) > LINE_MAX:
        return (f"{len(data.encode('utf-8', 'surrogateescape'))} bytes after stripping comments "
                f"and spaces, the firmware takes at most {LINE_MAX}")
    for c in data:
        o = ord(c)
        if o < 0x20 or o > 0x7E:
            return f"byte {c!r} is not printable ASCII"
        if c in REALTIME_CHARS:
            return f"{c!r} is a realtime command byte, not allowed in a line"
    return ""


def parse_program(text: str) -> list[Item]:
    """Cleaned lines of a program (empty ones skipped); ProgramError lists every bad line."""
    items = []
    problems = []
    for n, raw in enumerate(text.splitlines(), 1):
        data = clean_line(raw)
        if not data:
            continue
        why = _problem(data)
        if why:
            problems.append((n, why))
            continue
        items.append(Item(n, raw, data))
    if problems:
        first = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ProgramError(f"line {first[0]}: {first[1]}{more}; nothing was sent", problems)
    return items


def load_program(path: str | Path) -> list[Item]:
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ProgramError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ProgramError(f"{p}: is a directory") from None
    except OSError as e:
        raise ProgramError(f"{p}: cannot read: {e.strerror or e}") from None
    # comments may hold any UTF-8 text; what is sent must be ASCII (checked after cleaning)
    items = parse_program(data.decode("utf-8", "surrogateescape"))
    return items


# ---------------------------------------------------------------------------- counting
class CharCounter:
    """Bytes of lines sent and not answered yet; never more than `capacity`.

    fits(n) -> may a line of n bytes (newline included) go now; push(n) when it is sent;
    pop() -> n of the oldest when its ok/error comes. max_seen: the most ever in flight."""

    def __init__(self, capacity: int = RX_BUFFER) -> None:
        self.capacity = capacity
        self.sizes: deque[int] = deque()
        self.in_flight = 0
        self.max_seen = 0

    def fits(self, n: int) -> bool:
        return self.in_flight + n <= self.capacity

    def push(self, n: int) -> None:
        if n > self.capacity:
            raise ValueError(f"a line of {n} bytes can never fit a {self.capacity}-byte buffer")
        if not self.fits(n):
            raise AssertionError(f"{self.in_flight} + {n} bytes would overflow the "
                                 f"{self.capacity}-byte receive buffer")
        self.sizes.append(n)
        self.in_flight += n
        self.max_seen = max(self.max_seen, self.in_flight)
        assert self.in_flight <= self.capacity

    def pop(self) -> int:
        n = self.sizes.popleft()
        self.in_flight -= n
        return n

    def __len__(self) -> int:
        return len(self.sizes)


# ---------------------------------------------------------------------------- progress
class Progress:
    """'[#######.......] 123/500 lines  Run' on one terminal line (stderr), at most 10 per s."""

    def __init__(self, total: int, label: str, out: TextIO | None = None, width: int = 30) -> None:
        self.total = max(1, total)
        self.label = label
        self.out = out or sys.stderr
        self.width = width
        self.last = 0.0
        self.shown = False

    def update(self, done: int, state: str = "", force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < 0.1:
            return
        self.last = now
        k = int(self.width * done / self.total)
        bar = "#" * k + "." * (self.width - k)
        self.out.write(f"\r{self.label} [{bar}] {done}/{self.total} lines  {state:<8}")
        self.out.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.out.write("\n")
            self.out.flush()
            self.shown = False


# ---------------------------------------------------------------------------- streaming
class Streamer:
    """A GRBL-style sender over `link` (write(bytes), next_line(timeout) -> str | None).

    progress: a factory (total, label) -> Progress or None; on_status(t, status) is called
    for every status report; status_hz: '?' rate while streaming (0: none)."""

    def __init__(self, link: LinkLike, progress: Callable[[int, str], Progress] | None = None,
                 on_status: Callable[[float, Status], None] | None = None,
                 status_hz: float = 5.0, ack_timeout: float = ACK_TIMEOUT,
                 capacity: int = RX_BUFFER, keep_statuses: bool = False) -> None:
        self.link = link
        self.progress = progress
        self.on_status = on_status
        self.status_hz = status_hz
        self.ack_timeout = ack_timeout
        self.capacity = capacity
        self.keep_statuses = keep_statuses
        self.last_status: Status | None = None
        self.last_status_line = ""
        self.messages: list[str] = []      # push messages seen ([MSG:...], ALARM:..., banner)
        self.max_in_flight = 0

    # -------------------------------------------------------------- lines from the board
    def _status(self, line: str, t0: float, res: PassResult | None) -> Status | None:
        st = Status.parse(line)
        if st is None:
            return None
        self.last_status = st
        self.last_status_line = line
        t = time.monotonic() - t0
        if res is not None and self.keep_statuses:
            res.statuses.append((t, st))
        if self.on_status is not None:
            self.on_status(t, st)
        return st

    def query(self, timeout: float = 2.0) -> Status:
        """Send '?' and wait for the report (other lines seen meanwhile are kept as messages)."""
        self.link.write(b"?")
        end = time.monotonic() + timeout
        t0 = time.monotonic()
        while time.monotonic() < end:
            line = self.link.next_line(0.05)
            if line is None:
                continue
            st = self._status(line, t0, None)
            if st is not None:
                return st
            self.messages.append(line)
        raise StreamError(f"no status report within {timeout:g} s (is this the RobotWorks firmware?)")

    def command(self, text: str, timeout: float = 10.0) -> tuple[list[str], str]:
        """Send one line alone; (its data/push lines, its final line)."""
        self.link.write(text.encode("ascii") + b"\n")
        other = []
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            line = self.link.next_line(0.05)
            if line is None:
                continue
            if Status.parse(line) is not None:
                continue
            if is_final(line):
                return other, line
            other.append(line)
        raise StreamError(f"no answer to {text!r} within {timeout:g} s")

    # -------------------------------------------------------------- one pass
    def stream(self, items: list[Item], stop_on_error: bool = True, label: str = "stream",
               poll: bool = True) -> PassResult:
        """Send every item with character counting; collect the answers in order.

        stop_on_error: at the first error send nothing more and a feed hold ('!'), and
        return (aborted names the line). Otherwise every line is sent and each refusal kept.
        An ALARM or a reset of the board always stops the pass."""
        res = PassResult(total=len(items))
        counter = CharCounter(self.capacity)
        pending: deque[int] = deque()        # indexes of items sent and not answered
        data_lines: list[str] = []           # "[...]" lines since the last answer
        bar = self.progress(len(items), label) if self.progress else None
        t0 = time.monotonic()
        period = 1.0 / self.status_hz if poll and self.status_hz > 0 else 0.0
        next_poll = t0
        last_progress = t0
        last_mpos: list[float] | None = None
        state = ""
        nxt = 0
        drain_until = 0.0
        try:
            while res.acked < len(items):
                while (nxt < len(items) and not res.aborted
                       and counter.fits(items[nxt].nbytes)):
                    it = items[nxt]
                    counter.push(it.nbytes)
                    assert counter.in_flight <= self.capacity
                    self.link.write(it.data.encode("ascii") + b"\n")
                    pending.append(nxt)
                    nxt += 1
                    res.sent += 1
                res.max_in_flight = counter.max_seen
                if res.aborted and (not pending or time.monotonic() > drain_until):
                    break
                now = time.monotonic()
                if period and now >= next_poll:
                    self.link.write(b"?")
                    next_poll = now + period
                wait = 0.05 if not period else max(0.0, min(0.05, next_poll - now))
                line = self.link.next_line(wait)
                now = time.monotonic()
                if line is None:
                    if now - last_progress > self.ack_timeout:
                        res.aborted = (f"no answer within {self.ack_timeout:g} s "
                                       f"({len(pending)} lines unanswered)")
                        break
                    continue
                st = self._status(line, t0, res)
                if st is not None:
                    state = st.state
                    if st.mpos != last_mpos:
                        last_mpos = st.mpos
                        last_progress = now
                    if bar:
                        bar.update(res.acked, state)
                    continue
                if is_final(line):
                    if not pending:          # an answer to nothing we sent: not ours
                        self.messages.append(line)
                        continue
                    idx = pending.popleft()
                    counter.pop()
                    res.acked += 1
                    last_progress = now
                    if line.startswith("error:"):
                        it = items[idx]
                        res.errors.append(Refusal(it.lineno, it.raw, it.data, line, data_lines))
                        if stop_on_error and not res.aborted:
                            self.link.write(b"!")
                            res.aborted = f"line {it.lineno} refused"
                            # the answers of the lines still in flight, if they come soon
                            # (held motions may keep a full queue from taking more)
                            drain_until = time.monotonic() + 0.5
                    data_lines = []
                    if bar:
                        bar.update(res.acked, state, force=res.acked == len(items))
                    continue
                if line.startswith("ALARM:"):
                    self.messages.append(line)
                    res.aborted = line + self._alarm_text()
                    break
                if line.startswith("Grbl "):
                    self.messages.append(line)
                    res.aborted = "the board reset during the stream"
                    break
                if line.startswith("["):
                    data_lines.append(line)
                    if line.startswith("[MSG:"):
                        self.messages.append(line)
                    continue
                self.messages.append(line)   # anything else: kept, not an answer
        finally:
            res.elapsed_s = time.monotonic() - t0
            self.max_in_flight = max(self.max_in_flight, counter.max_seen)
            res.max_in_flight = counter.max_seen
            if bar:
                bar.close()
        return res

    def _alarm_text(self) -> str:
        line = self.link.next_line(0.5)
        if line and line.startswith("[MSG:"):
            self.messages.append(line)
            return " " + line
        return ""

    # -------------------------------------------------------------- check mode
    def check(self, items: list[Item]) -> PassResult:
        """$C on, every line parsed and verified without moving, $C off (the firmware soft
        resets and prints its banner: waited for). Every refused line is in .errors."""
        other, final = self.command("$C")
        if final != "ok":
            raise StreamError(f"the board refused check mode ($C): {final}")
        if not any("Enabled" in m for m in other):
            self.messages.extend(other)
        res = self.stream(items, stop_on_error=False, label="check", poll=False)
        # a reset or an alarm during the pass may have left check mode already: $C would
        # turn it on again
        if not res.aborted or self.query().state == "Check":
            self._check_off()
        return res

    def _check_off(self) -> None:
        """$C again: [MSG:Disabled], a soft reset, the 'Grbl 1.1' banner and the final line
        (in either order); wait for both (the final at most 1 s after the banner)."""
        self.link.write(b"$C\n")
        final = ""
        banner_at = None
        end = time.monotonic() + BANNER_TIMEOUT
        while time.monotonic() < end:
            if banner_at is not None and (final or time.monotonic() - banner_at > 1.0):
                break
            line = self.link.next_line(0.05)
            if line is None:
                continue
            if line.startswith("Grbl "):
                banner_at = time.monotonic()
            elif is_final(line) and not final:
                final = line
                if final != "ok":
                    raise StreamError(f"the board refused to leave check mode ($C): {final}")
        if banner_at is None:
            raise StreamError(f"leaving check mode: no 'Grbl 1.1' start-up line within "
                              f"{BANNER_TIMEOUT:g} s")
        # the banner's [MSG:...] lines follow it at once
        while True:
            line = self.link.next_line(0.3)
            if line is None:
                break
            self.messages.append(line)

    # -------------------------------------------------------------- the end
    def wait_idle(self, timeout: float = ACK_TIMEOUT, hz: float = IDLE_POLL_HZ,
                  settle: float = 3.0) -> Status:
        """Poll '?' (5 Hz) until the state is Idle (or Alarm); StreamError if the arm neither
        gets there nor moves for `timeout` s. The firmware says Idle when the last motion's
        command ends; the l2 axis may still be closing its following error (Ax:), so after
        Idle the polling goes on (up to `settle` s) until two reports in a row show the
        same MPos: the final pose is where the arm came to rest."""
        last_move = time.monotonic()
        last_mpos = None
        idle_at = None
        period = 1.0 / hz
        while True:
            now = time.monotonic()
            st = self.query()
            if st.state == "Alarm":
                return st
            if st.state == "Idle":
                if idle_at is None:
                    idle_at = now
                elif st.mpos == last_mpos or now - idle_at > settle:
                    return st
                period = min(period, 0.1)
            else:
                idle_at = None
            if st.mpos != last_mpos:
                last_mpos = st.mpos
                last_move = now
            elif idle_at is None and now - last_move > timeout:
                raise StreamError(f"the arm is {st.state} and has not moved for {timeout:g} s")
            time.sleep(max(0.0, period - (time.monotonic() - now)))
