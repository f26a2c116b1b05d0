# manifest.py (rp2) - the Pico image: the rp2 port's own modules, RobotWorks, its default parameters.
#
# $(RW_GEN) is build/pico/gen (boards/rp2/build.sh passes it): params_default.py, the text of
# shared_params.json as one string, made at build time so the file stays the one source.
include("$(PORT_DIR)/boards/manifest.py")
include("../manifest.py")
module("params_default.py", base_path="$(RW_GEN)")
