# board_pins.py - the Board's drivers, made from the parameters' pin map: run once, when a Board is made.
#
# board.Board() calls wire() at boot; main.boot forgets this module afterwards (a board's heap
# does not hold code that runs once). The drivers are board.py's and its layer's modules';
# machine and rp2 are board.py's (the one module that imports them).
import board


def wire(bd, p, name):
    """Make the Board bd's drivers (servo PWMs, motor, encoder, switches) for the board kind
    `name` ('rp2', 'esp32') from validated params; ValueError when the parameters have no pin
    map for it."""
    boards = p.get("boards", {})
    if name not in boards:
        raise ValueError("boards.%s: no pin map for this board" % name)
    pins = boards[name]
    ax = p["axis"]
    bd.name = name
    bd.warnings = []
    bd.servo_pwm = {}
    for n in pins["servo_pins"]:
        bd.servo_pwm[n] = board.servo_pwm(pins["servo_pins"][n])
    m = pins["motor"]
    hz = ax["motor_pwm_hz"]
    if m["driver"] == "in_in":
        bd.motor = board.HBridge(m["in1"], m["in2"], hz, ax["motor_invert"])
    else:
        from board_pwmdir import PwmDir
        bd.motor = PwmDir(m["pwm"], m["dir"], hz, m.get("dir2"), ax["motor_invert"])
    e = pins["encoder"]
    inv = ax["encoder_invert"]
    if name == "rp2":
        if board.rp2 is None:
            raise ValueError("rp2 board without the rp2 module")
        from board_pio import QuadPIO
        bd.encoder = QuadPIO(e.get("pio_sm", 4), e["a"], e["b"], inv)
    elif getattr(board.machine, "Encoder", None) is not None:
        bd.encoder = board.QuadPCNT(e.get("unit", 0), e["a"], e["b"], inv)
    else:
        from board_irq import QuadIRQ
        bd.encoder = QuadIRQ(e["a"], e["b"], inv)
        bd.warnings.append("encoder: no machine.Encoder in this MicroPython; decoding in pin "
                           "IRQs, which drop counts at speed - use MicroPython >= 1.26")
    s = pins["endstop"]
    bd.endstop = board.Switch(s["pin"], s["active_low"], s.get("pull_up", True))
    s = pins.get("estop")
    bd.estop = board.Switch(s["pin"], s["active_low"], s.get("pull_up", True)) if s else None
    for w in bd.warnings:
        print("warning:", w)
