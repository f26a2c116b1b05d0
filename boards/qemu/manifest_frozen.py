# The qemu board with the firmware frozen in as well (MicroPython's way of keeping bytecode out
# of RAM): what the memory figures of a frozen build are measured on.
include("manifest.py")
include("../manifest.py")
