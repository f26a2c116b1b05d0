# _plant.py - frozen: the simulated arm starts before main.py (sim/vboard_boot.py; nothing
# happens on a flash without the firmware's parameters).
import vboard_boot  # noqa: F401
