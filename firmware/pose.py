# pose.py - the last Idle pose on the board's flash (pose.json): the servos start there at power-up.
#
# Saved atomically (persist.py) whenever the arm comes to rest Idle; at boot startup.py
# (restore_pose) enables every servo at its saved angle and sets the l2 axis to its saved
# position.
import persist

POSE_FILE = "pose.json"


def save(app):
    """Write the estimated pose to flash (atomic); a failure is reported, not raised."""
    try:
        persist.save_json(POSE_FILE, {"q": [round(v, 4) for v in app.arm.to_user(app.estimate())]}, app.fs)
    except OSError as e:
        app.write("[MSG:pose not saved: %s]" % e)
