# _boot.py - the qemu board's start, frozen: littlefs on its flash at /, as a Pico's MicroPython has.
#
# Runs after every reset, before boot.py and main.py (boards/qemu/rwqemu.c). A flash that
# holds no filesystem yet (a new board) is formatted. Where sim/ is frozen in (the virtual
# board's build), its machine.reset() becomes the board's hard reset.
import vfs

import rwqemu


def _mount():
    bdev = rwqemu.Flash()
    try:
        fs = vfs.VfsLfs2(bdev, progsize=256)
    except OSError:
        vfs.VfsLfs2.mkfs(bdev, progsize=256)
        fs = vfs.VfsLfs2(bdev, progsize=256)
    vfs.mount(fs, "/")


_mount()
del _mount
try:
    import machine
    if hasattr(machine, "HW"):
        machine.reset = rwqemu.reset
    del machine
except ImportError:
    pass
del vfs, rwqemu
