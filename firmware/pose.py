# pose.py - the last Idle pose on the board's flash (pose.json): the servos start there at power-up.
#
# Saved atomically (persist.py) whenever the arm comes to rest Idle; at boot every servo is
# enabled at its saved angle and the l2 axis set to its saved position. A corrupt file, a
# pose outside the limits or an angle a servo's calibration cannot reach is said in a boot
# message, and q = 0 (or the nearest angle the servo can take) is used instead.
import persist

POSE_FILE = "pose.json"


def _check(obj):
    q = obj.get("q")
    if not isinstance(q, list) or len(q) != 6:
        raise ValueError("expected {\"q\": [6 numbers]}")
    for v in q:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or not -1e6 < v < 1e6:
            raise ValueError("not a joint value: %r" % (v,))


def restore(app):
    """Enable the servos and the l2 axis at the saved pose; return it (rad, mm). What could
    not be used goes to app.messages (the banner's [MSG:] lines)."""
    arm = app.arm
    say = app.messages.append
    obj, problem = persist.load_json(POSE_FILE, _check, app.fs)
    q = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if problem:
        say("pose: " + problem)
    elif obj is not None:
        cand = arm.to_internal(obj["q"])
        if arm.within_limits(cand, 1e-6):
            q = cand
        else:
            say("pose: saved pose outside the limits, using q = 0")
    qu = list(arm.to_user(q))
    for i, s in app.joint_servos:
        try:
            s.enable(qu[i])
        except ValueError as e:
            lo, hi = s.range()
            qu[i] = min(max(qu[i], lo), hi) if lo <= hi else qu[i]
            say("pose: %s; %s starts at %.2f deg" % (e, arm.names[i], qu[i]))
            try:
                s.enable(qu[i])
            except ValueError as e2:
                say("pose: %s stays off: %s" % (arm.names[i], e2))
    q = arm.to_internal(qu)
    if app.axis is not None:
        app.axis.set_position(q[1])
        app.axis.enable()
    return q


def save(app):
    """Write the estimated pose to flash (atomic); a failure is reported, not raised."""
    try:
        persist.save_json(POSE_FILE, {"q": [round(v, 4) for v in app.arm.to_user(app.estimate())]}, app.fs)
    except OSError as e:
        app.write("[MSG:pose not saved: %s]" % e)
