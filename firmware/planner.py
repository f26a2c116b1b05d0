# planner.py - what may be queued, from where the queue ends: targets checked, poses solved, lines checked whole.
#
# Everything queued starts at app.q_plan (the end of the queue) and moves it on. A target is
# checked against the joint limits, the servos' calibrated pulse ranges and their stall
# torque with the payload; a pose gets the closed-form IGM's nearest valid solution or the
# reason there is none; a straight line is checked point by point before anything moves, a
# few points per control cycle (plan_step), and its answer ('ok' or where it fails) is sent
# when the check ends. Refusals raise protocol.ProtocolError: nothing has been queued.
# A $J= jog whose line is refused because it starts at (or next to) a singularity moves
# anyway, by a joint move that says what it cannot hold (singular_jog, escape.py).
import motion
import protocol as proto
import trajectory

QUEUE_MAX = 16             # planner blocks a sender may have queued
BOOT_SPEED = 0.25          # speed scale of the first move after power-up (servos unhomed)
PLAN_POINTS = 8            # line points checked per control cycle while a LINE plans, at most
PLAN_BUDGET_US = 5000      # and, with a clock (main.py), no more of a cycle than this

# how to leave the singularity a jog stops at or a jog's line runs into
_HINTS = {
    "wrist": " (q5 = 0: jog J5 a little to leave it)",
    "elbow": " (q3 = +-90: jog J3 to leave it)",
    "shoulder": " (wrist centre on z0: jog J2 or J3 to leave it)",
}


def hint(status):
    """' (how to leave it)' for a "singular:<name>" status, else ''."""
    if status.startswith(trajectory.SINGULAR):
        return _HINTS.get(status[len(trajectory.SINGULAR):], "")
    return ""


def reach(arm):
    """How far the tool point can get from the shoulder (mm): L3 + L4 plus l2's travel."""
    return arm.L3 + arm.L4 + max(abs(arm.lo[1]), abs(arm.hi[1]))


def _line_error(status):
    # the error number of a refused line's status
    if status.startswith(trajectory.SINGULAR) or status.startswith(trajectory.JUMP):
        return proto.E_SINGULAR
    if status.startswith(trajectory.LIMIT):
        return proto.E_JOINT_LIMIT
    return proto.E_UNREACHABLE


class Planner:
    """The planning side of one App: what may be queued, checked before it is."""

    def __init__(self, app, params):
        """params: the whole validated parameters (the joints' speeds: servo models, axis)."""
        self.app = app
        self.speeds, self.accels = trajectory.joint_limits(params)
        self.boot_slow = True               # the first move after power-up runs at BOOT_SPEED

    def require_motion_ok(self):
        """Raise unless new motion may be queued (not in Alarm)."""
        app = self.app
        if app.state == proto.ALARM:
            raise proto.ProtocolError(proto.E_LOCKED, "alarm %d: HOME or $X first" % app.alarm)

    def check_target(self, q):
        """Refuse a target (rad, mm) outside the limits, outside a servo's calibrated pulse
        range, or beyond a servo's stall torque with the payload."""
        app = self.app
        arm = app.arm
        j = arm.limit_violation(q, 1e-6)
        u = arm.to_user(q)
        if j >= 0:
            raise proto.ProtocolError(proto.E_JOINT_LIMIT, "%s = %.6g is outside [%g, %g]"
                                      % (arm.names[j], u[j], arm.to_user(arm.lo)[j], arm.to_user(arm.hi)[j]))
        for i, s in app.joint_servos:
            try:
                s.check(u[i])
            except ValueError as e:
                raise proto.ProtocolError(proto.E_JOINT_LIMIT, str(e))
        if app.payload_kg > 0.0:
            st = app.statics()
            m = st.margins(st.torques(q, app.payload_kg))
            for i in range(6):
                if m[i] is not None and m[i] < 0.0:
                    raise proto.ProtocolError(proto.E_TORQUE, "%s needs %.2f kgf.cm with %.3f kg, its servo gives %.2f"
                                              % (arm.names[i], st.stall_kgfcm[i] - m[i], app.payload_kg,
                                                 st.stall_kgfcm[i]))

    def solve(self, R, p, q_near=None):
        """Every valid IGM solution of the pose (R, p), nearest to q_near (default: where the
        queue ends) first, or ProtocolError 204 (in reach, but the limits) / 203 (out of
        reach) with the reason."""
        arm = self.app.arm
        sols = arm.ik(R, p, q_near=self.app.q_plan if q_near is None else q_near)
        if not sols:
            why = arm.why(R, p)
            raise proto.ProtocolError(proto.E_JOINT_LIMIT if why.startswith("in reach") else proto.E_UNREACHABLE,
                                      why)
        return sols

    def speed_scale(self):
        """SPEED (and BOOT_SPEED for the first move after power-up) as a factor in [0.01, 1]."""
        s = self.app.speed_pct / 100.0
        if self.boot_slow:
            s *= BOOT_SPEED
        return max(0.01, min(1.0, s))

    def joint_move(self, q_end):
        """Queue a joint move from the end of the queue to q_end (rad, mm; checked first)."""
        self.require_motion_ok()
        self.check_target(q_end)
        mv = trajectory.JointMove(self.app.arm, self.speeds, self.accels, self.app.q_plan, q_end,
                                  speed_scale=self.speed_scale())
        self.enqueue(motion.JointMotion(mv), q_end)

    def enqueue(self, m, q_end):
        """Queue the motion m, which ends at q_end (None: where it started). Check mode
        ($C) only moves the plan on."""
        app = self.app
        if app.check_mode:
            if q_end is not None:
                app.q_plan = q_end
            return
        if (app.queue or app.motion is not None) and isinstance(m, motion.LineMotion):
            m.release()                  # it waits: keep only what replays it
        app.queue.append(m)
        if m.kind == "run":
            self.boot_slow = False       # only the first move after power-up is slow
        if q_end is not None:
            app.q_plan = q_end
        if app.state == proto.IDLE:
            app.state = proto.RUN if m.kind == "run" else proto.JOG
            app.scale = 1.0
            app.scale_target = 1.0

    def start_line(self, R, p, feed_mm_min=None, jog=False, then=None):
        """Plan a straight line to (R, p) from the end of the queue, a few points per cycle.

        The line is checked whole before anything moves; then it is queued and the line's
        reply ('ok', or the error naming where the line fails) is sent. jog=True: a jog
        (refusals are error 15, the motion is a jog that 0x85 cancels): a GRBL $J= jog
        plays the line; a native JOG passes its motion.JogMotion as then, queued instead."""
        self.require_motion_ok()
        arm = self.app.arm
        z = p[2] - arm.L1
        d = p[0] * p[0] + p[1] * p[1] + z * z
        r = reach(arm)
        if not d <= r * r * 4.0:           # also refuses nan and coordinates that overflow
            raise proto.ProtocolError(proto.E_TRAVEL if jog else proto.E_UNREACHABLE,
                                      "the target is %s mm from the shoulder; the arm reaches %.0f mm"
                                      % ("%.0f" % (d ** 0.5) if d < 1e30 else "far more than 1e15", r))
        line = trajectory.Line(arm, self.app.q_plan, R, p, defer=True)
        feed = (feed_mm_min or self.app.feed_mm_min) / 60.0
        self.app.job = (line, feed, jog, then)

    def plan_step(self):
        """One control cycle's slice of the line being checked (app.job): at most PLAN_POINTS
        points and, with a clock, PLAN_BUDGET_US; at the verdict, the line's answer."""
        app = self.app
        job = app.job
        line = job[0]
        if line is None:
            # a line that waits for the queued motion to end (G10, G28.1, G30.1 write the
            # flash only then, as GRBL's do): job[1] does it and answers
            if app.motion is None and not app.queue:
                app.job = None
                job[1]()
            return
        clock = app.clock_us
        if clock is None:
            done = line.plan(PLAN_POINTS)
        else:
            now, diff = clock
            t0 = now()
            done = False
            for _ in range(PLAN_POINTS):
                if line.plan(1):
                    done = True
                    break
                if diff(now(), t0) > PLAN_BUDGET_US:
                    break
        if done:
            app.job = None
            self._planned(*job)

    def _planned(self, line, feed, jog, then):
        # the verdict of a line's check: queue it and answer 'ok', or answer why not
        app = self.app
        code = 0
        text = ""
        if not line.ok:
            code = _line_error(line.status)
            text = line.reason + (hint(line.status) if jog else "")
        else:
            try:
                self.check_target(line.q_end)
            except proto.ProtocolError as e:
                code = e.code
                text = e.text
        if code and jog and then is None and self.singular_jog(line, feed):
            return
        if code:
            app.bad_lines += 1
            app.write(proto.error_line(proto.E_TRAVEL if jog else code, text))
            if app.gcode is not None:
                app.gcode.sync(app.q_plan)     # the refused target is not the program position
            return
        if then is not None:
            self.enqueue(then, line.q_end)
        else:
            # the feed override acts on a run while it plays (the executor scales its time),
            # so it follows the sender's override bytes at once; a $J= jog is not scaled there
            s = app.feed_override / 100.0 if jog else self.speed_scale()
            self.enqueue(motion.LineMotion(line, feed * s, feed * s / motion.MM_PER_RAD, self.speeds,
                                           "jog" if jog else "run", app.line_accel_mm_s2), line.q_end)
        if app.gcode is not None and app.gcode.q_seen is None:
            app.gcode.q_seen = app.q_plan      # the G1 target stays the program position
        app.write("ok")

    def singular_jog(self, line, feed):
        """escape.jog: a refused $J= jog from inside a singularity's slow zone, moved by a
        joint move anyway (True: queued and answered). In escape.py, imported on first use."""
        import escape
        return escape.jog(self, line, feed)
