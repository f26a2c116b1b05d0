# executor.py - plays the motion queue, one control cycle at a time, and drives the outputs.
#
# Each cycle: a slice of the line being checked (planner.py), the hold / resume ramp of the
# motion time, the playing motion advanced by its share of dt (SPEED, hold, feed override),
# the next block started in the same cycle with the time the last one left over (G1
# segments flow without a stop), the playing line's exit speed planned again whenever the
# queue behind it changes (motion.plan_exit), the servo and l2 outputs, and the pose saved
# once the arm has come to rest. Nothing here allocates per cycle beyond what the motions do.
import motion
import planner as _planner
import pose
import protocol as proto
from kinematics import _RAD

HOLD_CYCLES = 2            # '!' brings the motion time to a stop within this many cycles


class Executor:
    def __init__(self, app):
        self.app = app
        self.arm = app.arm
        self.axis = app.axis
        self.joint_servos = app.joint_servos
        self.pose_dirty = False             # came to rest: save the pose once settled
        self._planned_head = None           # the motion whose exit speed was planned, and
        self._planned_n = -1                # the queue length it was planned against

    def replan(self):
        """Plan the playing line's exit again next cycle (the feed override changed)."""
        self._planned_head = None

    def step(self, dt):
        """One control cycle of dt seconds."""
        app = self.app
        if app.estop is not None and app.estop() and app.state != proto.ALARM:
            app.raise_alarm(proto.A_ESTOP)
        if app.job is not None:
            app.planner.plan_step()
            if app.job is None:
                app.receiver.pump()
        # hold / resume ramps: the motion time slows to 0 within HOLD_CYCLES cycles
        if app.scale != app.scale_target:
            if app.scale_target < app.scale:
                app.scale = max(app.scale_target, app.scale - 1.0 / HOLD_CYCLES)
            else:
                app.scale = min(app.scale_target, app.scale + 0.2)
        m = app.motion
        if m is not None and m.kind == "home":
            import homing           # loaded by App.home
            homing.step(app)
            self.outputs(dt)
            return
        if m is None and app.queue:
            m = app.motion = app.queue.pop(0)
            if isinstance(m, motion.LineMotion):
                m.begin(app.q_cmd)     # a waiting line's record unpacked, to play from here
            app.sing = ""              # what stopped the last jog no longer holds
            app.lim = ""
            if m.kind == "jog":
                app.jogger.sync(app.q_cmd)
                app.deadman_at = app.now_ms() + motion.DEADMAN_MS
        if m is not None:
            self._play(app, m, dt)
        self.outputs(dt)
        ax = self.axis
        if ax is not None and ax.state == "fault" and app.state != proto.ALARM:
            app.raise_alarm(proto.A_STALL, ax.fault or "")
        if app.state == proto.HOLD and app.idle():
            app.state = proto.IDLE
        if self.pose_dirty and app.state == proto.IDLE and self.settled():
            self.pose_dirty = False
            pose.save(app)
        rc = app.receiver
        if rc.head < rc.tail:
            rc.pump()                  # a line held while the queue was full or a line planned

    def _play(self, app, m, dt):
        # advance the playing motion m by its share of dt; hand over to the next block
        if m is not self._planned_head or len(app.queue) != self._planned_n:
            self.plan_exit(m)
        jog = m.kind == "jog"
        if jog:
            app.state = proto.JOG
            if m.amount is None and app.now_ms() - app.deadman_at > 0:
                m.stop(soft=True)      # the dead-man: no JOGV renewal in time
            t = dt                     # a jog runs on wall time ('!' cancels it, App.hold)
        else:
            if app.state != proto.HOLD:
                app.state = proto.RUN
            t = dt * app.scale
            if m.kind == "run":
                t *= app.feed_override / 100.0
        if t > 0.0:
            q = m.next(app.q_cmd, t)
            if self.arm.inside(q):
                app.q_cmd = q
            else:
                m.done = True
                m.status = "limit"
        if jog:
            st = m.status
            if st:
                app.sing = st[len("singular:"):] if st.startswith("singular:") else ""
                app.lim = st[len("limit:"):] if st.startswith("limit:") else ""
            else:
                app.sing = app.lim = ""
        elif m.done and app.queue and m.kind == "run" and app.queue[0].kind == "run" \
                and app.state != proto.HOLD:
            # the next block starts in this same cycle with the time left: consecutive
            # G1 segments flow without a stop at each block end
            left = m.leftover
            prev = m
            m = app.motion = app.queue.pop(0)
            if isinstance(m, motion.LineMotion):
                m.begin(app.q_cmd)
                if isinstance(prev, motion.LineMotion) and m.a_sig:
                    # the path goes on at the speed it had: sigma is a fraction of each feed
                    s = prev.sigma * prev.feed / m.feed if m.feed > 0.0 else 0.0
                    m.sigma = s if s < 1.0 else 1.0
            self.plan_exit(m)
            if left > 0.0:
                q = m.next(app.q_cmd, left)
                if self.arm.inside(q):
                    app.q_cmd = q
        if m.done:
            self._finish(app, m)

    def _finish(self, app, m):
        # the motion m is over: say why a jog stopped early; Idle once the queue is empty
        app.motion = None
        self._planned_head = None      # (it would hold the motion, its Line and all, while Idle)
        if m.kind == "jog":
            app.jogger.forget()
            if app.gcode is not None and not app.queue:
                app.gcode.sync(app.q_cmd)   # GRBL re-syncs the parser after a jog
            if m.status and not m.status.startswith("slowed"):
                app.write("[MSG:jog stopped: %s%s]" % (m.status, _planner.hint(m.status)))
        if not app.queue:
            app.q_plan = app.q_cmd
            if app.state == proto.RUN or app.state == proto.JOG:
                app.state = proto.IDLE
                self.pose_dirty = True

    def plan_exit(self, m):
        """Plan how fast the playing line m may leave its end (motion.plan_exit), again each
        time the queue behind it changes."""
        app = self.app
        self._planned_head = m
        self._planned_n = len(app.queue)
        if isinstance(m, motion.LineMotion) and m.a_sig:
            m.accel_scale = app.accel_k
            m.sigma_exit = motion.plan_exit(m, app.queue, app.line_accel_mm_s2 * app.accel_k,
                                            app.junction_mm)

    def outputs(self, dt):
        """The commanded pose to the servos (slewed at their rated speed) and the l2 axis."""
        app = self.app
        q = app.q_cmd
        for i, s in self.joint_servos:
            if s.enabled:
                a = q[i] * _RAD          # deg, as Arm.to_user (no tuple every cycle)
                if s.target != a:
                    try:
                        s.move(a)
                    except ValueError as e:
                        # outside this servo's calibrated range (a jog can get here): stop
                        # where the servos are, say why, keep the loop running
                        self._refused(self.arm.names[i], str(e))
                        return self.outputs(dt)
            s.update(dt)
        ax = self.axis
        if ax is not None:
            if ax.state != "fault" and ax.state != "home" and ax.state != "off" and ax.homed:
                d = ax.target - q[1]
                if d > 1e-6 or d < -1e-6:
                    ax.move(q[1])

    def _refused(self, name, why):
        # a servo refused its target: everything stops where it is, the status names the joint
        app = self.app
        app.stop_here(proto.error_line(proto.E_JOINT_LIMIT, why))
        app.lim = name
        if app.state == proto.RUN or app.state == proto.JOG or app.state == proto.HOLD:
            app.state = proto.IDLE
        app.write("[MSG:motion stopped: %s]" % why)

    def settled(self):
        """True when no servo is slewing and the l2 axis is at rest."""
        for i, s in self.joint_servos:
            if s.moving():
                return False
        return self.axis is None or not self.axis.busy()
