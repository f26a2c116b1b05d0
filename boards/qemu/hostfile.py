# hostfile.py - frozen: a file on the PC that the qemu board appends to (semihosting), for the
# simulated arm's trace (sim/vboard_boot.py). Each write goes out at once: nothing is held on
# the board's heap, which the firmware has nearly all of.
import rwqemu


class HostFile:
    def __init__(self, path, mode="a"):
        if mode != "a":
            raise ValueError("HostFile only appends")
        self.path = path

    def write(self, s):
        rwqemu.host_append(self.path, s)
        return len(s)

    def flush(self):
        pass

    def close(self):
        pass
