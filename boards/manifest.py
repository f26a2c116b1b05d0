# manifest.py - freeze the RobotWorks firmware (firmware/*.py) into a MicroPython image, any port.
#
# A port's own manifest includes this one (boards/rp2/manifest.py does). Frozen modules are
# bytecode in flash: imports cost no RAM for the code and no filesystem.
freeze("../firmware")
