# vboard_boot.py - the virtual board's power-up: a plant in real time behind the mock machine.
#
# host/vboard.py imports this before it runs main.py from the flash folder, so the firmware
# (unchanged) finds a simulated arm behind sim/machine.py: servos that follow their pulses,
# the l2 motor, lead screw, encoder and end stop, advanced to the wall clock whenever the
# firmware reads an input. The arm starts where the firmware left it: at the pose in
# pose.json (the last Idle pose) when there is one, so a reset does not teleport it.
# The plant steps 1 ms at a time (the motor's time constant is 20 ms; encoder edges are
# still placed one by one at their own instants), so it keeps real time on a busy PC.
import json
import sys

import plant as _plant

try:
    from os import getenv
except ImportError:   # the qemu board (boards/qemu): its settings come from QEMU's -append line
    from rwqemu import getenv

PLANT = None


def start(path="shared_params.json", board=None, h=1e-3):
    global PLANT
    board = board or getenv("VBOARD_CHIP") or "esp32"
    had = "params" in sys.modules
    try:
        import params     # the firmware's, from the flash folder
    except ImportError:
        return None          # not the RobotWorks firmware (a blank or other flash): no arm
    try:
        p = params.check_firmware(params.load(path), board)
    except params.ParamsError:
        return None          # main.py reports the bad file; no plant needed
    finally:
        if not had and "params" in sys.modules:
            del sys.modules["params"]     # as the firmware does after its boot: not held here
    q = None
    try:
        with open("pose.json") as f:
            q = json.loads(f.read()).get("q")
    except (OSError, ValueError, AttributeError):
        q = None
    l2 = 0.0
    if isinstance(q, list) and len(q) == 6:
        try:
            l2 = float(q[1])
        except (TypeError, ValueError):
            l2 = 0.0
    PLANT = _plant.Plant(p, board, l2=l2, h=h)
    if isinstance(q, list) and len(q) == 6:
        names = [j["name"] for j in p["joints"]]
        for i in range(6):
            s = PLANT.servos.get(names[i])
            if s is not None:
                try:
                    s.servo_deg = float(q[i]) + s.horn
                except (TypeError, ValueError):
                    pass
    PLANT.realtime(True)
    trace = getenv("VBOARD_TRACE")
    if trace:
        _trace(PLANT, p, trace)
    return PLANT


def _trace(plant, p, path, period_us=20000):
    """Append the arm's TRUE tool point (the plant's servo angles and l2 through the DGM) to
    `path` every `period_us` of plant time: 't x y z' lines (t in s), flushed every second.
    Tests read it to compare what the arm did with what the firmware believes."""
    import kinematics
    arm = kinematics.Arm(p)
    names = [j["name"] for j in p["joints"]]
    try:
        from hostfile import HostFile as opener   # the qemu board: a file on the PC
    except ImportError:
        opener = open
    f = opener(path, "a")
    state = {"next": 0, "flush": 1000000}     # plant time, integer us
    deg = kinematics.DEG
    sync = plant.sync

    def hook():
        sync()
        t = plant.t_us
        if t < state["next"]:
            return
        state["next"] = t + period_us
        q = []
        for i in range(6):
            s = plant.servos.get(names[i])
            q.append(plant.l2 if s is None else s.angle * deg)
        x, y, z = arm.fk(q)[1]
        f.write("%d.%06d %.4f %.4f %.4f\n" % (t // 1000000, t % 1000000, x, y, z))
        if t >= state["flush"]:
            state["flush"] = t + 1000000
            f.flush()

    plant.hw.hook = hook


start()
