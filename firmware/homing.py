# homing.py - HOME on the app's side: the l2 axis seeks its end stop, then the arm goes to its ready pose.
#
# axis.py does the seeking and zeroing; here HOME starts it (leaving an alarm), the control
# cycle watches it (Homing is the motion that plays meanwhile), and when the carriage is
# parked the joint move to the ready pose (shared_params.json ready_deg, app.ready_q: away
# from every singularity, so every Cartesian jog works from there) is queued. An axis
# fault while homing is ALARM:9.
import protocol as proto


class Homing:
    """The motion played while the l2 axis homes: nothing moves but the carriage."""

    kind = "home"
    done = False


def start(app):
    """HOME / $H: leave an alarm, home the l2 axis (none: the joint move to ready at once)."""
    if app.state == proto.ALARM:
        app.unlock()
    ax = app.axis
    if ax is None:
        app.planner.boot_slow = False
        app.planner.joint_move(app.ready_q)
        return
    if ax.state == "fault":
        ax.clear_fault()
    ax.home()
    app.state = proto.HOMING
    app.motion = Homing()


def step(app):
    """One control cycle while homing: a fault raises ALARM:9; once the axis has homed,
    the joint move to the ready pose is queued from where the carriage parked."""
    ax = app.axis
    if ax.state == "fault":
        app.motion = None
        app.raise_alarm(proto.A_HOMING_FAIL, ax.fault or "")
    elif ax.state != "home":
        app.motion = None
        app.state = proto.IDLE
        app.planner.boot_slow = False
        arm = app.arm
        q = list(app.estimate())
        # the carriage parks next to its end stop: start the move from inside the limits
        q[1] = min(max(q[1], arm.lo[1]), arm.hi[1])
        app.q_cmd = tuple(q)
        app.q_plan = app.q_cmd
        app.planner.joint_move(app.ready_q)
