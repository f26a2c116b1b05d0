# status.py - the status report that '?' asks for: <State|MPos:...|Q:...|FS:...|Bf:...|...>.
#
# docs/protocol.md lists the fields. Positions are the firmware's estimate (servo slew
# estimates, the l2 encoder), three decimals; MPos is the tool pose (x y z mm, roll pitch
# yaw deg), Q the joints (deg, l2 mm), WCO the work coordinate offset (wcs.py) now and then.
import motion
import protocol as proto
import rotation
from kinematics import DEG
from planner import QUEUE_MAX


def report(app):
    """'<Idle|MPos:x,y,z,roll,pitch,yaw|Q:q1,l2,q3,q4,q5,q6|FS:feed,0|Bf:blocks,rx|...>'"""
    arm = app.arm
    q = app.estimate()
    R, p = arm.fk(q)
    rpy = rotation.R_to_rpy(R)
    st = app.state
    if st == proto.HOLD:
        st = "Hold:0" if app.scale <= 0.0 else "Hold:1"
    elif st != proto.ALARM and app.check_mode:
        st = proto.CHECK
    ov = app.feed_override
    feed = 0.0
    if app.state == proto.RUN:
        m = app.motion
        if isinstance(m, motion.LineMotion):     # the speed now, as GRBL's FS shows it
            feed = m.feed * m.sigma * 60.0 * ov / 100.0
        else:
            feed = app.feed_mm_min * ov / 100.0
    parts = [st,
             "MPos:" + proto.fmt3((p[0], p[1], p[2], rpy[0] / DEG, rpy[1] / DEG, rpy[2] / DEG)),
             "Q:" + proto.fmt3(arm.to_user(q)),
             "FS:%d,0" % int(feed + 0.5),
             "Bf:%d,%d" % (max(0, QUEUE_MAX - len(app.queue)), proto.RX_BUFFER),
             "Ov:%d,100,100" % int(ov + 0.5),
             "Sp:%d" % int(app.speed_pct + 0.5)]
    g = app.gcode
    if g is not None:
        # WCO: as GRBL sends it: in the first report, after a change, then every 10th report
        # (30th while moving); senders show work positions as MPos - WCO
        w = g.wcs
        if w.sent > 0:
            w.sent -= 1
        else:
            w.sent = 29 if st != proto.IDLE and st != proto.ALARM and st != proto.CHECK else 9
            parts.append("WCO:" + proto.fmt3(w.wco()))
    sing = app.sing or ",".join(arm.singularities(q, 0.02))
    if sing:
        parts.append("Sing:" + sing)
    if app.lim:
        parts.append("Lim:" + app.lim)
    ax = app.axis
    if ax is not None:
        parts.append("Ax:%.3f" % (ax.position - ax.setpoint))
    if app.payload_kg > 0.0:
        m = app.statics().margins(app.statics().torques(q, app.payload_kg))
        parts.append("Tq:%.2f" % min(v for v in m if v is not None))
    if app.state == proto.ALARM:
        parts.append("A:%d" % app.alarm)
    return "<" + "|".join(parts) + ">"
