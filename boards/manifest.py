# Freezes the firmware into a port's build (FROZEN_MANIFEST=/abs/path/boards/manifest.py, or
# include() it): firmware/*.py but main.py and boot.py, which stay files on the flash.
import os

freeze("../firmware", tuple(sorted(n for n in os.listdir("../firmware")
                                   if n.endswith(".py") and n not in ("main.py", "boot.py"))))
