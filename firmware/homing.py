# homing.py - HOME: the l2 axis seeks its end stop and zeroes on it, then the arm goes to its ready pose.
#
# The axis's side (seek, seek_step): Axis.home() starts the seek and Axis.update() steps it
# at the axis rate: fast toward the switch, back off, slowly toward it again (that edge is
# the reference: the count there reads endstop_mm), then park home_backoff_mm away. The
# app's side (start, step): HOME starts it (leaving an alarm), the control cycle watches it
# (Homing is the motion that plays meanwhile), and when the carriage is parked the joint
# move to the ready pose (shared_params.json ready_deg, app.ready_q: away from every
# singularity, so every Cartesian jog works from there) is queued. An axis fault while
# homing is ALARM:9. Loaded on first use: a session that never homes keeps it off the heap.
import protocol as proto
from axis import FAULT, HOME, MOVE
from compat import const

# the seek's phases (Axis._phase)
_H_CLEAR = const(0)    # the switch is already closed: get off it
_H_SEEK = const(1)     # fast toward the switch
_H_BACK = const(2)     # back off after the fast hit
_H_SLOW = const(3)     # slow toward the switch: this edge is the reference
_H_PARK = const(4)     # to the park position


def seek(ax):
    """Axis.home(): start the seek from where the carriage is (raises ValueError in FAULT)."""
    if ax.state == FAULT:
        raise ValueError("l2: fault (%s); clear_fault() first" % ax.fault)
    ax._hold_here()
    ax.homed = False
    ax._ht = 0
    ax._hstart = ax.position
    ax.state = HOME
    if ax.endstop.closed():
        ax._phase = _H_CLEAR
        ax._jog = ax._jslow if ax.hdir < 0 else -ax._jslow
    else:
        ax._phase = _H_SEEK
        ax._jog = ax._jfast if ax.hdir > 0 else -ax._jfast


def seek_step(ax, us):
    """One axis update of the seek, us microseconds after the last: the next phase when this
    one's condition holds, a fault on timeout or no switch within home_travel_mm."""
    ax._ht += us
    if ax._ht > ax._htime_us:
        ax._trip("homing timed out after %g s" % ax.htime)
        return
    closed = ax.endstop.closed()
    ph = ax._phase
    if ph == _H_CLEAR:
        if not closed and abs(ax.position - ax._hstart) >= ax.hback:
            ax._phase = _H_SLOW
            ax._jog = ax._jslow if ax.hdir > 0 else -ax._jslow
    elif ph == _H_SEEK:
        if closed:
            ax._phase = _H_BACK
            ax._jog = 0
            ax._aim(ax.position - ax.hdir * ax.hback)
            ax._hstart = ax.position
        elif abs(ax.position - ax._hstart) > ax.htravel:
            ax._trip("homing: no end stop within %g mm" % ax.htravel)
    elif ph == _H_BACK:
        if ax._v == 0 and ax._sp == ax._tg and not closed:
            ax._phase = _H_SLOW
            ax._jog = ax._jslow if ax.hdir > 0 else -ax._jslow
    elif ph == _H_SLOW:
        if closed:
            # this count is the end stop: re-zero so that it reads endstop_mm
            ax._rezero(int(round(ax.hpos * ax.cpm)))
            ax.homed = True
            ax._jog = 0
            ax._aim(min(ax.hi, max(ax.lo, ax.hpos - ax.hdir * ax.hback)))
            ax._phase = _H_PARK
        elif abs(ax.position - ax._hstart) > ax.htravel:
            ax._trip("homing: no end stop within %g mm" % ax.htravel)
    elif ph == _H_PARK:
        if ax._v == 0 and ax._sp == ax._tg:
            ax.state = MOVE       # settles in Axis.update() like any move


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
    if ax.state == FAULT:
        ax.clear_fault()
    ax.home()
    app.state = proto.HOMING
    app.motion = Homing()


def step(app):
    """One control cycle while homing: a fault raises ALARM:9; once the axis has homed,
    the joint move to the ready pose is queued from where the carriage parked."""
    ax = app.axis
    if ax.state == FAULT:
        app.motion = None
        app.raise_alarm(proto.A_HOMING_FAIL, ax.fault or "")
    elif ax.state != HOME:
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
