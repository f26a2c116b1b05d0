# receiver.py - the receive ring and pump: realtime bytes act at once, the rest wait their turn to be framed into lines.
#
# Bytes are held (RX_HOLD at most: a character-counting sender keeps <= 128 in flight) while
# a line is pending (a LINE being checked) or the motion queue is full, and framed into
# lines (protocol.Framer) as soon as neither is the case; each line goes to
# app.handle_line, each line the framer refuses to app.bad_framing. Realtime bytes go to
# app.realtime at once, mid-line too, and are never held; any other byte >= 0x80 is dropped
# here, as GRBL's serial driver drops it (UTF-8 senders write 0x91 as C2 91).
import protocol as proto

RX_HOLD = 512              # bytes held while a line is pending


class Receiver:
    def __init__(self, app):
        self.app = app
        self.framer = proto.Framer()
        self.rx = bytearray(RX_HOLD)        # received bytes not framed yet
        self.head = 0
        self.tail = 0
        self.dropped = 0                    # bytes past RX_HOLD (a sender ignoring flow control)

    def held(self):
        """Bytes received and not framed yet."""
        return self.tail - self.head

    def reset(self):
        """Forget the held bytes and the partial line (a soft reset)."""
        self.head = 0
        self.tail = 0
        self.framer.reset()

    def feed(self, data):
        """Bytes from the serial line: realtime bytes act now, the others are held and
        framed as soon as no line is pending."""
        app = self.app
        rx = self.rx
        n = len(rx)
        for b in data:
            if proto.is_realtime(b):
                app.realtime(b)
                continue
            if b >= 0x80:
                continue             # not a realtime byte: never part of a line (GRBL)
            if self.tail >= n:
                self.pump()          # make room: frame what is held (if nothing is pending)
            if self.tail < n:
                rx[self.tail] = b
                self.tail += 1
            else:
                self.dropped += 1    # as GRBL, which drops too
        self.pump()

    def pump(self):
        """Frame held bytes into lines while no line is pending and the queue has room."""
        app = self.app
        fr = self.framer
        rx = self.rx
        while self.head < self.tail and app.job is None and not app.queue_full():
            r = fr.push(rx[self.head])
            self.head += 1
            if r == proto.LINE:
                app.handle_line(fr.line())
            elif r != proto.NOTHING:
                app.bad_framing(r, fr.last_bad)
        if self.head == self.tail:
            self.head = 0
            self.tail = 0
        elif self.head > len(rx) // 2:
            k = self.tail - self.head
            rx[0:k] = rx[self.head:self.tail]
            self.head = 0
            self.tail = k
