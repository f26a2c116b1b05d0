# The qemu board's frozen modules: everything that is not the firmware, so that the heap holds
# the firmware and only the measured share of the simulated arm. Its start (_boot.py,
# _plant.py, hostfile.py); sim/, the simulated arm standing in for a Pico's PWM, PIO and pins;
# the rig of the memory and soak tests and of `make bench-board` (bench/). The firmware is on
# the flash (.mpy files).
freeze(".", ("_boot.py", "_plant.py", "hostfile.py"))
freeze("../../sim", ("machine.py", "plant.py", "rp2.py", "vboard_boot.py"))
freeze("../../bench", ("benchkit.py", "boardrig.py", "board_memory.py", "board_soak.py"))
