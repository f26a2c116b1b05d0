# manifest.py (rp2) - the Pico image: the rp2 port's own modules, RobotWorks, its default parameters.
#
# main.py is frozen too (boards/manifest.py leaves it out): on a blank filesystem the port
# runs the frozen main.py at boot, so the .uf2 alone is a working arm. MicroPython looks for a
# frozen main.py before the filesystem's, so it always runs; the modules it imports come from
# the filesystem first (sys.path is '', '.frozen', '/lib'), so `make flash` on top of this
# image replaces them (docs/board.md, "Which copy runs").
# $(RW_GEN) is build/pico/gen (boards/rp2/build.sh passes it): params_default.py holds the
# text of shared_params.json, made at build time so the file stays the one source.
include("$(PORT_DIR)/boards/manifest.py")
include("../manifest.py")
freeze("../../firmware", "main.py")
module("params_default.py", base_path="$(RW_GEN)")
