# The qemu board's frozen modules: its start (_boot.py, _plant.py) and sim/, the simulated arm
# that stands in for a Pico's PWM, PIO and pins. The firmware itself is on the flash (.mpy).
freeze(".", ("_boot.py", "_plant.py", "hostfile.py"))
freeze("../../sim", ("machine.py", "plant.py", "rp2.py", "vboard_boot.py"))
