# settings.py - the G-code $ commands a sender sends once or never: $$ (the settings), $I, $N, $C, $.
#
# Imported by gcode.Parser.system on first use (gcode.py keeps $G $# $X $H and $J=): the
# settings table and these texts cost a board's heap nothing until a sender asks.
import gcode
import motion
import planner
import protocol as proto

DEG = gcode.DEG


def settings(parser, app):
    """The GRBL settings that mean something on this arm ($$), from the parameters:
    [(number, text)]."""
    ax = app.axis           # its homing settings (shared_params.json "axis"), if it has one
    arm = app.arm
    reach = planner.reach(arm)
    out = [(10, "1"), (11, "%.3f" % app.junction_mm), (13, "0"), (20, "1"), (21, "0"),
           (22, "1" if ax is not None else "0"),
           (23, "1" if ax is None or ax.hdir < 0 else "0"),
           (24, "%.3f" % ((ax.hslow if ax else 2.0) * 60.0)),
           (25, "%.3f" % ((ax.hfast if ax else 8.0) * 60.0)),
           (27, "%.3f" % (ax.hback if ax else 1.0)), (32, "0")]
    rates = (gcode.MAX_FEED_MM_MIN,) * 3 + (gcode.MAX_FEED_DEG_MIN,) * 3   # X Y Z mm/min, A B C deg/min
    travel = (2 * reach, 2 * reach, 2 * (arm.L3 + arm.L4), 360.0, 180.0, 360.0)
    for i in range(6):
        out.append((110 + i, "%.3f" % rates[i]))
    # accelerations: lines (mm/s^2) for X Y Z; a pure reorientation plays at feed /
    # MM_PER_RAD rad/s, so A B C get accel / MM_PER_RAD rad/s^2, in deg/s^2
    acc = (app.line_accel_mm_s2,) * 3 + (app.line_accel_mm_s2 / motion.MM_PER_RAD / DEG,) * 3
    for i in range(6):
        out.append((120 + i, "%.3f" % acc[i]))
    for i in range(6):
        out.append((130 + i, "%.3f" % travel[i]))
    return out


def _sys_help(parser, app):
    app.write("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]")


def _sys_settings(parser, app):
    for n, v in settings(parser, app):
        app.write("$%d=%s" % (n, v))


def _sys_info(parser, app):
    app.write("[VER:1.1h.%s:RobotWorks 6-DOF arm]" % gcode.BUILD)
    app.write("[OPT:V,%d,%d]" % (planner.QUEUE_MAX, proto.RX_BUFFER))


def _sys_startup_blocks(parser, app):
    app.write("$N0=")
    app.write("$N1=")


def _sys_check(parser, app):
    if app.check_mode:
        app.write("[MSG:Disabled]")
        app.reset_after_reply = True      # GRBL leaves check mode with a soft reset
    else:
        if not app.idle() or app.state != proto.IDLE:
            raise proto.ProtocolError(proto.E_NOT_IDLE, "$C needs the arm idle")
        app.check_mode = True
        parser.wcs.snap = list(parser.wcs.t)   # what the checked lines change is undone after
        app.write("[MSG:Enabled]")


# $ command -> handler(parser, app)
SYSTEM = {"$": _sys_help, "$$": _sys_settings, "$I": _sys_info, "$N": _sys_startup_blocks, "$C": _sys_check}
