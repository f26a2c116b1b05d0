# escape.py - a $J= jog that starts inside a singularity's slow zone: a joint move out of it.
#
# planner.Planner.singular_jog's body, imported on first use: only a jog from (or next to) a
# singular pose that its straight line cannot leave needs it.
from math import sqrt

import motion
import protocol as proto
import rigm
import trajectory
from kinematics import DEG


def jog(planner, line, feed):
    """A $J= jog whose straight line was refused, from a pose inside a singularity's
    slow zone (a factor below the jogger's slow_at: q5 within 8.6 deg of 0 at power-up
    or in any saved pose): no straight line holding the orientation leaves it (at q = 0
    a 1 mm step along x needs q4 and q6 to swing 90 deg), so the jog moves anyway,
    by a joint move, and says what it does not hold. A translation puts the tool point
    exactly on the step (position-only RIGM) and lets the orientation turn as the arm
    does; a rotation reaches the exact pose (the IGM's nearest solution) and the tool
    point leaves its place on the way. At most feed (mm/s; a turn at feed / MM_PER_RAD).
    True when queued and answered; False: not possible, the caller refuses the jog."""
    app = planner.app
    arm = app.arm
    q0 = line.q_start
    name, f = rigm.nearest_singularity(arm, q0)
    if f >= app.jogger.slow_at:
        return False
    if line.angle_rad <= 1e-9:
        q, status = rigm.solve(arm, None, line.p_end, q0, True)
        if status != rigm.CONVERGED:
            return False
        w = rigm.rot_error(arm.fk(q)[0], line.R0)
        what = "the orientation turned %.2f deg" % (sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) / DEG)
        t_min = line.length_mm / feed
    else:
        sols = arm.ik(line.R_end, line.p_end, q_near=q0)
        if not sols:
            return False
        q = sols[0]
        what = "the tool point left the line on the way"
        t_min = max(line.length_mm / feed, line.angle_rad * motion.MM_PER_RAD / feed)
    try:
        planner.check_target(q)
    except proto.ProtocolError:
        return False
    s = planner.speed_scale()
    mv = trajectory.JointMove(arm, planner.speeds, planner.accels, q0, q, speed_scale=s)
    if 0.0 < mv.duration < t_min:        # no faster than the feed asked
        mv = trajectory.JointMove(arm, planner.speeds, planner.accels, q0, q, speed_scale=s * mv.duration / t_min)
    planner.enqueue(motion.JointMotion(mv, "jog"), q)
    app.write("[MSG:jog from the %s singularity: a joint move; %s]" % (name, what))
    if app.gcode is not None:
        app.gcode.q_seen = app.q_plan
    app.write("ok")
    return True
