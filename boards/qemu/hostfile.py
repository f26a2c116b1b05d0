# hostfile.py - frozen: a file on the PC that the qemu board appends to (semihosting), for the
# simulated arm's trace (sim/vboard_boot.py). Lines are held until flush(), as a buffered file.
import rwqemu


class HostFile:
    def __init__(self, path, mode="a"):
        if mode != "a":
            raise ValueError("HostFile only appends")
        self.path = path
        self._buf = []

    def write(self, s):
        self._buf.append(s)
        return len(s)

    def flush(self):
        if self._buf:
            rwqemu.host_append(self.path, "".join(self._buf))
            self._buf = []

    def close(self):
        self.flush()
