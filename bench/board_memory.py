# board_memory.py - the firmware's live heap on a board (gc.mem_alloc after gc.collect), step by step.
#
# Frozen into the qemu board's build with the simulated arm, so that only the firmware is on its
# heap: `import board_memory; board_memory.measure(chip)` (tests/test_qemu_memory.py), the
# firmware on the flash as .mpy files (or frozen in too). Prints 'MEM <step> <live bytes>'
# after each step; a step's cost is its difference to the one before:
#   start           the interpreter, the mounted flash, the mock machine module
#   sim             the rig's and the plant's module objects (sim/, not on a real board)
#   import:<name>   (preload=True) each firmware module, in dependency order (bytecode, tables,
#                   classes); else import:main alone: main.py and what it imports at once
#   plant           the simulated arm and its own copy of the parameters
#   boot            main.boot(): the modules it imports, parameters, board, servos, axis, App,
#                   G-code parser (what the boot imports and forgets, params.py, is not held)
#   part:<name>     (breakdown=True, instead of boot) the same objects made one by one; kept:
#                   the parameters let go (the App keeps the JSON text of app.KEEP)
#   idle, jog, queued16   after a move; the most during a continuous jog; 16 G-code blocks queued
# and 'MODS <step> <names>' after boot and each state: the firmware modules loaded then.
import gc
import sys

# every firmware module, each after those it imports
ORDER = ("compat", "rotation", "rigm", "jog", "kinematics", "arm_setup", "reach", "jacobian",
         "igm", "ramp", "motion", "protocol", "errors", "params", "persist", "wcs", "servo",
         "calibration", "statics", "commands", "service", "coords", "axis", "axis_config",
         "homing", "trajectory", "replay", "planner", "pose", "escape", "executor", "receiver",
         "status", "tasks", "app", "board", "board_pins", "board_pio", "board_irq",
         "board_pwmdir", "gcode", "settings", "startup", "main")


def live():
    gc.collect()
    return gc.mem_alloc()


def mark(step, value=None):
    print("MEM %s %d" % (step, live() if value is None else value))


def mods(step):
    print("MODS %s %s" % (step, " ".join(n for n in ORDER if n in sys.modules)))


def measure(chip="rp2", breakdown=False, preload=False):
    mark("start")
    print("MEM heap %d" % (gc.mem_free() + gc.mem_alloc()))
    import boardrig
    try:
        import rp2  # noqa: F401  the simulated chip's (sim/rp2.py); a Pico's is in its ROM
    except ImportError:
        pass
    mark("sim")
    if preload or breakdown:
        for name in ORDER:
            __import__(name)
            mark("import:" + name)
    else:
        import main  # noqa: F401
        mark("import:main")
    rig = boardrig.BoardRig(chip, boot=False)
    mark("plant")
    if breakdown:
        import app as _app
        import axis as _axis
        import board as _board
        import gcode as _gcode
        import params as _params
        import servo as _servo
        p = _params.check_firmware(_params.load("shared_params.json"), _board.detect())
        mark("part:params")
        b = _board.Board(p)
        mark("part:board")
        import calibration
        cal, problem = calibration.load_calibration(p)
        servos = {}
        for j in p["joints"]:
            if j["type"] == "revolute":
                servos[j["name"]] = _servo.from_params(b.servo_pwm[j["name"]], p, j["name"], cal[j["name"]])
        mark("part:servos")
        ax = _axis.from_params(b.motor, b.encoder, b.endstop, p)
        mark("part:axis")
        a = _app.App(p, servos, ax, print, rig.ticks_ms, estop=b.estop_pressed, cal_problem=problem)
        mark("part:app")
        a.gcode = _gcode.Parser(a)
        mark("part:gcode")
        p = None
        mark("part:kept")        # the parameters let go: the App keeps app.KEEP's JSON text
        del a, ax, servos, cal, b
    else:
        rig.boot()
        mark("boot")
        mods("boot")
        rig.send("MOVEJ 0 0 0 0 30 0")
        rig.run_until_idle()
        mark("idle")
        most = 0
        for k in range(150):
            if k % 10 == 0:
                rig.send("JOGV X %d" % (10 if (k // 50) % 2 == 0 else -10))
            rig.cycle()
            if k % 15 == 14:
                assert rig.app.state == "Jog", rig.app.status()
                most = max(most, live())
        mark("jog", most)
        mods("jog")
        rig.send(b"\x85")
        rig.run_until_idle()
        rig.answers()
        rig.send("G21 G91")
        for k in range(20):
            rig.send("G1 X%.1f Y%.1f F60" % (0.5, 0.3 if k % 2 else -0.3))
        n = 0
        while len(rig.app.queue) < 16 and n < 600:
            rig.cycle()
            n += 1
        assert len(rig.app.queue) == 16, (len(rig.app.queue), rig.out[-3:])
        mark("queued16")
        mods("queued16")
        print("MEM ok_lines %d" % len([s for s in rig.out if s == "ok"]))
    print("MEM done 0")
