# app.py - the firmware application: arm state, motion queue, realtime commands, status, flash files.
#
# No I/O of its own: main.py feeds it bytes and calls step(dt) once per control cycle;
# replies go through the write(line) function it is given. Commands are in commands.py
# (native) and gcode.py (GRBL senders). States: Idle, Run, Jog, Hold, Alarm, Home.
import commands
import kinematics
import motion
import persist
import protocol as P
import rotation
import statics
import tasks as _tasks
import trajectory

try:
    import jog as _jog
except ImportError:  # pragma: no cover
    _jog = None

IDLE = "Idle"
RUN = "Run"
JOG = "Jog"
HOLD = "Hold"
ALARM = "Alarm"
HOMING = "Home"
CHECK = "Check"

DEG = kinematics.DEG
_RAD = kinematics._RAD      # rad -> deg, the factor Arm.to_user uses
POSE_FILE = "pose.json"
QUEUE_MAX = 16             # planner blocks a sender may have queued
DEADMAN_MS = 500           # a continuous jog stops without a new JOGV within this time
HOLD_CYCLES = 2            # '!' brings the motion time to a stop within this many cycles
BOOT_SPEED = 0.25          # speed scale of the first move after power-up (servos unhomed)
PLAN_POINTS = 8            # line points checked per control cycle while a LINE plans, at most
PLAN_BUDGET_US = 5000      # and, with a clock (main.py), no more of a cycle than this
RX_HOLD = 512              # bytes held while a line is pending (a sender has <= 128 in flight)

SERVO_JOINTS = (0, 2, 3, 4, 5)


# what to do when a Cartesian jog stops at a singularity
_HINTS = {
    "wrist": " (q5 = 0: jog J5 a little to leave it)",
    "elbow": " (q3 = +-90: jog J3 to leave it)",
    "shoulder": " (wrist centre on z0: jog J2 or J3 to leave it)",
}


class _Homing:
    kind = "home"
    done = False


def _is_gcode(s):
    """A G-code block starts with a word letter and a number (G1, N10, X.5), a comment, % or
    anything else that is not a letter (a native command starts with a letter and a letter)."""
    c = s[0]
    if not ("A" <= c <= "Z" or "a" <= c <= "z"):
        return True          # native words start with a letter: the G-code parser says why not
    if len(s) < 2:
        return False
    d = s[1]
    return "0" <= d <= "9" or d == "." or d == "-" or d == "+"


def _check_pose_file(obj):
    q = obj.get("q")
    if not isinstance(q, list) or len(q) != 6:
        raise ValueError("expected {\"q\": [6 numbers]}")
    for v in q:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or not -1e6 < v < 1e6:
            raise ValueError("not a joint value: %r" % (v,))


class App:
    """The arm behind the serial line.

    params: validated parameter dict; servos: dict joint name -> servo.Servo for q1, q3..q6;
    axis: axis.Axis for l2 (or None for an arm without the motor); write(text): sends one
    line; now_ms(): a millisecond clock (ticks_ms on the board, simulated in tests);
    estop(): True while the e-stop is pressed (or None); fs: persist's file operations;
    clock_us: (ticks_us, ticks_diff) to bound line planning by time per cycle (else by count).
    """

    def __init__(self, params, servos, axis, write, now_ms, estop=None, fs=None, cal_problem=None,
                 clock_us=None):
        self.params = params
        self.arm = kinematics.Arm(params)
        self.statics = statics.Statics(self.arm, params)
        self.jogger = _jog.Jog(self.arm)
        self.speeds, self.accels = trajectory.joint_limits(params)
        self.servos = servos
        self.axis = axis
        self.write = write
        self.now_ms = now_ms
        self.estop = estop
        self.fs = fs
        self.clock_us = clock_us            # (ticks_us, ticks_diff): bounds planning per cycle
        self.tasks = _tasks.Tasks(fs=fs)
        self.payload_kg = float(params.get("payload_kg", 0.0))
        self.speed_pct = 100.0
        self.feed_override = 100.0
        self.feed_mm_min = 1200.0           # G1 / LINE feed (mm/min)
        self.jog_mm_s = 10.0                # native JOG increments
        self.jog_deg_s = 30.0
        c = params.get("control", {})
        self.jog_accel_mm_s2 = float(c.get("jog_accel_mm_s2", 200.0))    # jog speed ramps
        self.jog_accel_deg_s2 = float(c.get("jog_accel_deg_s2", 720.0))
        self.line_accel_mm_s2 = float(c.get("line_accel_mm_s2", 200.0))  # lines' speed profile
        self.junction_mm = float(c.get("junction_deviation_mm", 0.01))   # GRBL's $11
        self._acc_k = 1.0                   # 1 / override^2: see set_override()
        self._planned_head = None           # the motion whose exit speed was planned, and
        self._planned_n = -1                # the queue length it was planned against
        self.state = IDLE
        self.alarm = 0
        self.queue = []
        self.motion = None
        self.scale = 1.0                    # motion-time scale ramped by hold / resume
        self.scale_target = 1.0
        self.boot_slow = True
        self.job = None                     # a line being planned between cycles
        self.deadman_at = 0
        self.sing = ""
        self.lim = ""
        self.lines = 0
        self.bad_lines = 0
        self.check_mode = False
        self.pose_dirty = False
        self.messages = []
        self.gcode = None                   # gcode.Parser, attached by main.py when present
        self.reset_after_reply = False      # $C off: GRBL resets after answering
        self._bad_byte = 0
        self.framer = P.Framer()
        self.rx = bytearray(RX_HOLD)        # received bytes not framed yet (a line is pending)
        self.rx_head = 0
        self.rx_tail = 0
        self.rx_dropped = 0
        problem = self.tasks.load()
        if problem:
            self.messages.append("tasks: " + problem)
        if cal_problem:
            self.messages.append("calibration: " + cal_problem)
        self.q_cmd = self._restore_pose()
        self.q_plan = self.q_cmd

    # ------------------------------------------------------------------ start-up
    def _restore_pose(self):
        """The last pose saved when Idle (defaults to q = 0); the servos start there."""
        obj, problem = persist.load_json(POSE_FILE, _check_pose_file, self.fs)
        q = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if problem:
            self.messages.append("pose: " + problem)
        elif obj is not None:
            qu = obj["q"]
            cand = self.arm.to_internal(qu)
            if self.arm.within_limits(cand, 1e-6):
                q = cand
            else:
                self.messages.append("pose: saved pose outside the limits, using q = 0")
        qu = list(self.arm.to_user(q))
        for i in SERVO_JOINTS:
            s = self.servos.get(self.arm.names[i])
            if s is None:
                continue
            try:
                s.enable(qu[i])
            except ValueError as e:
                lo, hi = s.range()
                qu[i] = min(max(qu[i], lo), hi) if lo <= hi else qu[i]
                self.messages.append("pose: %s; %s starts at %.2f deg" % (e, self.arm.names[i], qu[i]))
                try:
                    s.enable(qu[i])
                except ValueError as e2:
                    self.messages.append("pose: %s stays off: %s" % (self.arm.names[i], e2))
        q = self.arm.to_internal(qu)
        if self.axis is not None:
            self.axis.set_position(q[1])
            self.axis.enable()
        return q

    def banner(self):
        """Start-up lines (power-up and soft reset): GRBL senders wait for 'Grbl 1.1'."""
        self.write("Grbl 1.1h ['$' for help]")
        self.write("[MSG:RobotWorks arm firmware, 6 axes X Y Z A B C = tool x y z roll pitch yaw]")
        for m in self.messages:
            self.write("[MSG:%s]" % m)
        self.messages = []
        if self.state == ALARM:
            self.write("ALARM:%d" % self.alarm)

    # ------------------------------------------------------------------ estimates
    def estimate(self):
        """Where the arm is believed to be (rad, mm): the servos' rate-limited estimates and
        the l2 encoder; the commanded value for an actuator that is missing."""
        q = list(self.q_cmd)
        names = self.arm.names
        for i in SERVO_JOINTS:
            s = self.servos.get(names[i])
            if s is not None:
                q[i] = s.angle * DEG
        if self.axis is not None:
            q[1] = self.axis.position
        return tuple(q)

    def idle(self):
        return self.motion is None and not self.queue and self.job is None

    def busy(self):
        """True while a line is being planned: its reply is not sent yet, so the next line waits."""
        return self.job is not None

    def queue_full(self):
        return len(self.queue) >= QUEUE_MAX

    # ------------------------------------------------------------------ realtime
    def realtime(self, b):
        if b == P.RT_STATUS:
            self.write(self.status())
        elif b == P.RT_HOLD:
            self.hold()
        elif b == P.RT_RESUME:
            self.resume()
        elif b == P.RT_JOG_CANCEL:
            self.jog_cancel()
        elif b == P.RT_RESET:
            self.soft_reset()
        elif b == P.RT_FEED_100:
            self.set_override(100.0)
        elif b == P.RT_FEED_PLUS_10:
            self.set_override(self.feed_override + 10.0)
        elif b == P.RT_FEED_MINUS_10:
            self.set_override(self.feed_override - 10.0)
        elif b == P.RT_FEED_PLUS_1:
            self.set_override(self.feed_override + 1.0)
        elif b == P.RT_FEED_MINUS_1:
            self.set_override(self.feed_override - 1.0)
        # other GRBL realtime bytes (door, rapid/spindle overrides, coolant): nothing to do

    def set_override(self, pct):
        """The feed override, 10 to 200 %. It scales the motion time of runs by k = pct / 100,
        so the accelerations planned in motion time are divided by k^2: the arm's real ones
        stay the configured ones. The playing line's exit is planned again."""
        self.feed_override = pct = min(200.0, max(10.0, pct))
        k = pct / 100.0
        self._acc_k = 1.0 / (k * k)
        self._planned_head = None

    def hold(self):
        """'!': stop every motion within HOLD_CYCLES cycles; a jog is cancelled (GRBL)."""
        if self.motion is not None and self.motion.kind == "jog":
            self.jog_cancel()
            return
        if self.state == RUN or (self.state == IDLE and not self.idle()):
            self.state = HOLD
            self.scale_target = 0.0
            if self.axis is not None:
                self.axis.stop()

    def resume(self):
        if self.state == HOLD:
            self.state = RUN
            self.scale_target = 1.0

    def jog_cancel(self):
        """0x85: end the jog now (it settles and stops) and drop queued jogs."""
        if self.motion is not None and self.motion.kind == "jog":
            self.motion.stop()
        self.queue = [m for m in self.queue if m.kind != "jog"]

    def soft_reset(self):
        """0x18: stop, clear queues and the pending input (the partial line too), keep
        calibration and the estimated position."""
        self.rx_head = 0
        self.rx_tail = 0
        self.framer.reset()
        q = self.estimate()
        self.motion = None
        self.queue = []
        self.job = None
        self.q_cmd = q
        self.q_plan = q
        self.scale = 1.0
        self.scale_target = 1.0
        self.set_override(100.0)       # GRBL resets its overrides with the machine
        self.check_mode = False
        for i in SERVO_JOINTS:
            s = self.servos.get(self.arm.names[i])
            if s is not None and s.enabled:
                s.move(s.angle)
        if self.axis is not None:
            self.axis.stop()
        if self.state != ALARM:
            self.state = IDLE
        if self.gcode is not None:
            self.gcode.reset(self)
        self.jogger.sync(q)
        self.banner()

    # ------------------------------------------------------------------ alarms
    def raise_alarm(self, code, why=""):
        self.motion = None
        self.queue = []
        self.job = None
        q = self.estimate()
        self.q_cmd = q
        self.q_plan = q
        for i in SERVO_JOINTS:
            s = self.servos.get(self.arm.names[i])
            if s is not None and s.enabled:
                s.move(s.angle)
        self.state = ALARM
        self.alarm = code
        self.write("ALARM:%d" % code)
        self.write("[MSG:%s%s]" % (P.ALARMS.get(code, "alarm"), (": " + why) if why else ""))

    def unlock(self):
        if self.state == ALARM:
            if self.axis is not None:
                self.axis.clear_fault()
            self.state = IDLE
            self.alarm = 0
            self.write("[MSG:Caution: Unlocked]")

    # ------------------------------------------------------------------ planning
    def require_motion_ok(self):
        """Raise unless new motion may be queued (not in Alarm)."""
        if self.state == ALARM:
            raise P.ProtocolError(P.E_LOCKED, "alarm %d: HOME or $X first" % self.alarm)

    def check_target(self, q):
        """Refuse a target outside the limits, outside a servo's calibrated pulse range, or
        beyond a servo's stall torque."""
        j = self.arm.limit_violation(q, 1e-6)
        u = self.arm.to_user(q)
        if j >= 0:
            raise P.ProtocolError(P.E_JOINT_LIMIT, "%s = %.3f is outside [%g, %g]"
                                  % (self.arm.names[j], u[j], self.arm.to_user(self.arm.lo)[j],
                                     self.arm.to_user(self.arm.hi)[j]))
        names = self.arm.names
        for i in SERVO_JOINTS:
            s = self.servos.get(names[i])
            if s is not None:
                try:
                    s.check(u[i])
                except ValueError as e:
                    raise P.ProtocolError(P.E_JOINT_LIMIT, str(e))
        if self.payload_kg > 0.0:
            tau = self.statics.torques(q, self.payload_kg)
            m = self.statics.margins(tau)
            for i in range(6):
                if m[i] is not None and m[i] < 0.0:
                    raise P.ProtocolError(P.E_TORQUE, "%s needs %.2f kgf.cm with %.3f kg, its servo gives %.2f"
                                          % (self.arm.names[i], self.statics.stall_kgfcm[i] - m[i],
                                             self.payload_kg, self.statics.stall_kgfcm[i]))

    def speed_scale(self):
        s = self.speed_pct / 100.0
        if self.boot_slow:
            s *= BOOT_SPEED
        return max(0.01, min(1.0, s))

    def queue_joint_move(self, q_end):
        """Append a joint move from the end of the queue to q_end (checked first)."""
        self.require_motion_ok()
        self.check_target(q_end)
        mv = trajectory.JointMove(self.arm, self.speeds, self.accels, self.q_plan, q_end,
                                  speed_scale=self.speed_scale())
        self.enqueue(motion.JointMotion(mv), q_end)

    def enqueue(self, m, q_end):
        if self.check_mode:
            self.q_plan = q_end if q_end is not None else self.q_plan
            return
        self.queue.append(m)
        if m.kind == "run":
            self.boot_slow = False       # only the first move after power-up is slow
        if q_end is not None:
            self.q_plan = q_end
        if self.state == IDLE:
            self.state = RUN if m.kind == "run" else JOG
            self.scale = 1.0
            self.scale_target = 1.0

    def start_line(self, R, p, feed_mm_min=None, jog=False):
        """Plan a straight line to (R, p) from the end of the queue, a few points per cycle.

        The line is checked whole before anything moves; then it is queued and the line's
        reply ('ok', or the error naming where the line fails) is sent. jog=True: a GRBL
        $J= jog (refusals are error 15, the motion is a jog that 0x85 cancels)."""
        self.require_motion_ok()
        d = p[0] * p[0] + p[1] * p[1] + (p[2] - self.arm.L1) * (p[2] - self.arm.L1)
        reach = self.arm.L3 + self.arm.L4 + max(abs(self.arm.lo[1]), abs(self.arm.hi[1]))
        if not d <= reach * reach * 4.0:   # also refuses nan and coordinates that overflow
            raise P.ProtocolError(P.E_TRAVEL if jog else P.E_UNREACHABLE,
                                  "the target is %s mm from the shoulder; the arm reaches %.0f mm"
                                  % ("%.0f" % (d ** 0.5) if d < 1e30 else "far more than 1e15", reach))
        line = trajectory.Line(self.arm, self.q_plan, R, p, defer=True)
        feed = (feed_mm_min or self.feed_mm_min) / 60.0
        self.job = (line, feed, jog)

    def _plan_step(self):
        line, feed, jog = self.job
        clock = self.clock_us
        if clock is None:
            done = line.plan(PLAN_POINTS)
        else:
            # on a board: at most PLAN_POINTS points and PLAN_BUDGET_US of this cycle
            now, diff = clock
            t0 = now()
            done = False
            for _ in range(PLAN_POINTS):
                if line.plan(1):
                    done = True
                    break
                if diff(now(), t0) > PLAN_BUDGET_US:
                    break
        if not done:
            return
        self.job = None
        code = 0
        text = ""
        if not line.ok:
            st = line.status
            code = P.E_SINGULAR if st.startswith(trajectory.SINGULAR) or st.startswith(trajectory.JUMP) else (
                P.E_JOINT_LIMIT if st.startswith(trajectory.LIMIT) else P.E_UNREACHABLE)
            text = line.reason
        else:
            try:
                self.check_target(line.q_end)
            except P.ProtocolError as e:
                code = e.code
                text = e.text
        if code:
            self.bad_lines += 1
            self.write(P.error_line(P.E_TRAVEL if jog else code, text))
            if self.gcode is not None:
                self.gcode.sync(self.q_plan)     # the refused target is not the program position
            return
        # the feed override acts on a run while it plays (App.step scales its time), so it
        # follows the sender's override bytes at once; a $J= jog is not scaled there
        s = self.feed_override / 100.0 if jog else self.speed_scale()
        self.enqueue(motion.LineMotion(line, feed * s, feed * s / 50.0, self.speeds,
                                       "jog" if jog else "run", self.line_accel_mm_s2), line.q_end)
        if self.gcode is not None and self.gcode.q_seen is None:
            self.gcode.q_seen = self.q_plan      # the G1 target stays the program position
        self.write("ok")

    # ------------------------------------------------------------------ bytes in
    def feed(self, data):
        """Bytes from the serial line. Realtime bytes act at once, mid-line too; the others
        are held (bounded) and framed into lines as soon as no line is pending."""
        rx = self.rx
        n = len(rx)
        for b in data:
            if P.is_realtime(b):
                self.realtime(b)
                continue
            if self.rx_tail >= n:
                self.pump()          # make room: frame what is held (if nothing is pending)
            if self.rx_tail < n:
                rx[self.rx_tail] = b
                self.rx_tail += 1
            else:
                self.rx_dropped += 1  # a sender past flow control (GRBL drops too)
        self.pump()

    def pump(self):
        """Frame held bytes into lines while no line is pending and the queue has room."""
        fr = self.framer
        rx = self.rx
        while self.rx_head < self.rx_tail and self.job is None and not self.queue_full():
            r = fr.push(rx[self.rx_head])
            self.rx_head += 1
            if r == P.LINE:
                self.handle_line(fr.line())
            elif r != P.NOTHING:
                self._bad_byte = fr.last_bad
                self.bad_framing(r)
        if self.rx_head == self.rx_tail:
            self.rx_head = 0
            self.rx_tail = 0
        elif self.rx_head > len(rx) // 2:
            k = self.rx_tail - self.rx_head
            rx[0:k] = rx[self.rx_head:self.rx_tail]
            self.rx_head = 0
            self.rx_tail = k

    # ------------------------------------------------------------------ lines
    def handle_line(self, text):
        """One received line: its data lines, then exactly one 'ok' or 'error:N ...' (for a
        LINE the final line comes when its planning ends, a few cycles later)."""
        self.lines += 1
        s = text.strip()
        if not s:
            self.write("ok")
            return
        try:
            if s[0] == "$" or _is_gcode(s):
                if self.gcode is None:
                    raise P.ProtocolError(P.E_UNSUPPORTED, "no G-code support in this build")
                result = self.gcode.line(self, s)
            else:
                result = commands.dispatch(self, s.split())
        except P.ProtocolError as e:
            self.bad_lines += 1
            self.write(P.error_line(e.code, e.text))
            return
        except Exception as e:     # a bug must not stop the loop (KeyboardInterrupt is not an Exception)
            self.bad_lines += 1
            self.write(P.error_line(P.E_INTERNAL, "%s: %s" % (type(e).__name__, e)))
            return
        if result != commands.PENDING:
            self.write("ok")
        if self.reset_after_reply:
            self.reset_after_reply = False
            self.soft_reset()

    def bad_framing(self, code):
        """A line the framer refused (too long, or with a bad byte): one error, nothing moves."""
        self.lines += 1
        self.bad_lines += 1
        if code == P.TOO_LONG:
            self.write(P.error_line(P.E_LINE_TOO_LONG, "more than %d bytes" % P.LINE_MAX))
        else:
            self.write(P.error_line(P.E_BAD_BYTE, "byte 0x%02x" % self._bad_byte))

    # ------------------------------------------------------------------ homing
    def home(self):
        """HOME: the l2 axis finds its end stop and zeroes, then every joint goes to 0."""
        if self.state == ALARM:
            self.unlock()
        if self.axis is None:
            self.boot_slow = False
            self.queue_joint_move((0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            return
        if self.axis.state == "fault":
            self.axis.clear_fault()
        self.axis.home()
        self.state = HOMING
        self.motion = _Homing()

    def fast(self, dt):
        """The axis position loop: called faster than step() (1 kHz by default)."""
        if self.axis is not None:
            self.axis.update(dt)

    # ------------------------------------------------------------------ the control cycle
    def step(self, dt):
        """One control cycle of dt seconds: planning slice, motion, outputs, housekeeping."""
        if self.estop is not None and self.estop() and self.state != ALARM:
            self.raise_alarm(P.A_ESTOP)
        if self.job is not None:
            self._plan_step()
            if self.job is None:
                self.pump()
        # hold / resume ramps: the motion time slows to 0 within HOLD_CYCLES cycles
        if self.scale != self.scale_target:
            if self.scale_target < self.scale:
                self.scale = max(self.scale_target, self.scale - 1.0 / HOLD_CYCLES)
            else:
                self.scale = min(self.scale_target, self.scale + 0.2)
        m = self.motion
        if m is not None and m.kind == "home":
            ax = self.axis
            if ax.state == "fault":
                self.motion = None
                self.raise_alarm(P.A_HOMING_FAIL, ax.fault or "")
            elif ax.state != "home":
                self.motion = None
                self.state = IDLE
                self.boot_slow = False
                q = list(self.estimate())
                # the carriage parks next to its end stop: start the move from inside the limits
                q[1] = min(max(q[1], self.arm.lo[1]), self.arm.hi[1])
                self.q_cmd = tuple(q)
                self.q_plan = self.q_cmd
                self.queue_joint_move((0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            self._outputs(dt)
            return
        if m is None and self.queue:
            m = self.motion = self.queue.pop(0)
            if m.kind == "jog":
                self.jogger.sync(self.q_cmd)
                self.deadman_at = self.now_ms() + DEADMAN_MS
        if m is not None and (m is not self._planned_head or len(self.queue) != self._planned_n):
            self._plan_exit(m)
        if m is not None:
            if m.kind == "jog":
                self.state = JOG
                if m.amount is None and self.now_ms() - self.deadman_at > 0:
                    m.stop(soft=True)  # the dead-man: no JOGV renewal in time
            elif self.state != HOLD:
                self.state = RUN
            if m.kind == "jog":
                t = dt                 # a jog runs on wall time ('!' cancels it, see hold())
            elif m.kind == "run":
                t = dt * self.scale * (self.feed_override / 100.0)
            else:
                t = dt * self.scale
            if t > 0.0:
                q = m.next(self.q_cmd, t)
                if self.arm.inside(q):
                    self.q_cmd = q
                else:
                    m.done = True
                    m.status = "limit"
            if m.kind == "jog":
                self.sing = m.status[len("singular:"):] if m.status.startswith("singular:") else ""
                self.lim = m.status[len("limit:"):] if m.status.startswith("limit:") else ""
            if m.done and self.queue and m.kind == "run" and self.queue[0].kind == "run" \
                    and self.state != HOLD:
                # the next block starts in this same cycle with the time left: consecutive
                # G1 segments flow without a stop at each block end
                left = m.leftover
                prev = m
                m = self.motion = self.queue.pop(0)
                if isinstance(m, motion.LineMotion) and isinstance(prev, motion.LineMotion) and m.a_sig:
                    # the path goes on at the speed it had: sigma is a fraction of each feed
                    s = prev.sigma * prev.feed / m.feed if m.feed > 0.0 else 0.0
                    m.sigma = s if s < 1.0 else 1.0
                self._plan_exit(m)
                if left > 0.0:
                    q = m.next(self.q_cmd, left)
                    if self.arm.inside(q):
                        self.q_cmd = q
            if m.done:
                self.motion = None
                if m.kind == "jog" and self.gcode is not None and not self.queue:
                    self.gcode.sync(self.q_cmd)   # GRBL re-syncs the parser after a jog
                if m.kind == "jog" and m.status and not m.status.startswith("slowed"):
                    hint = _HINTS.get(m.status[len("singular:"):], "") if m.status.startswith("singular:") else ""
                    self.write("[MSG:jog stopped: %s%s]" % (m.status, hint))
                if not self.queue:
                    self.q_plan = self.q_cmd
                    if self.state in (RUN, JOG):
                        self.state = IDLE
                        self.pose_dirty = True
        self._outputs(dt)
        if self.axis is not None and self.axis.state == "fault" and self.state != ALARM:
            self.raise_alarm(P.A_STALL, self.axis.fault or "")
        if self.state == HOLD and self.idle():
            self.state = IDLE
        if self.pose_dirty and self.state == IDLE and self._settled():
            self.pose_dirty = False
            self.save_pose()
        if self.rx_head < self.rx_tail:
            self.pump()              # a line held while the queue was full or a line planned

    def _plan_exit(self, m):
        """Plan how fast the playing line may leave its end (motion.plan_exit), again each
        time the queue behind it changes."""
        self._planned_head = m
        self._planned_n = len(self.queue)
        if isinstance(m, motion.LineMotion) and m.a_sig:
            m.accel_scale = self._acc_k
            m.sigma_exit = motion.plan_exit(m, self.queue, self.line_accel_mm_s2 * self._acc_k,
                                            self.junction_mm)

    def _outputs(self, dt):
        q = self.q_cmd
        names = self.arm.names
        for i in SERVO_JOINTS:
            s = self.servos.get(names[i])
            if s is None:
                continue
            if s.enabled:
                a = q[i] * _RAD          # deg, as Arm.to_user (no tuple every cycle)
                if s.target != a:
                    try:
                        s.move(a)
                    except ValueError as e:
                        # outside this servo's calibrated range (a jog can get here): stop
                        # where the servos are, say why, keep the loop running
                        self._stop_here("limit:" + names[i], str(e))
                        return self._outputs(dt)
            s.update(dt)
        ax = self.axis
        if ax is not None:
            if ax.state != "fault" and ax.state != "home" and ax.state != "off" and ax.homed:
                d = ax.target - q[1]
                if d > 1e-6 or d < -1e-6:
                    ax.move(q[1])

    def _stop_here(self, lim, why):
        self.motion = None
        self.queue = []
        q = self.estimate()
        self.q_cmd = q
        self.q_plan = q
        self.lim = lim[len("limit:"):]
        for i in SERVO_JOINTS:
            s = self.servos.get(self.arm.names[i])
            if s is not None and s.enabled:
                s.target = s.angle
        if self.state in (RUN, JOG, HOLD):
            self.state = IDLE
        self.write("[MSG:motion stopped: %s]" % why)

    def _settled(self):
        for s in self.servos.values():
            if s.moving():
                return False
        return self.axis is None or not self.axis.busy()

    def save_pose(self):
        """Write the estimated pose to flash (atomic); a failure is reported, not raised."""
        try:
            persist.save_json(POSE_FILE, {"q": [round(v, 4) for v in self.arm.to_user(self.estimate())]},
                              self.fs)
        except OSError as e:
            self.write("[MSG:pose not saved: %s]" % e)

    # ------------------------------------------------------------------ status
    def status(self):
        """'<Idle|MPos:x,y,z,roll,pitch,yaw|Q:q1,l2,q3,q4,q5,q6|FS:feed,0|Bf:blocks,rx|...>'"""
        q = self.estimate()
        R, p = self.arm.fk(q)
        rpy = rotation.R_to_rpy(R)
        qu = self.arm.to_user(q)
        st = self.state
        if st == HOLD:
            st = "Hold:0" if self.scale <= 0.0 else "Hold:1"
        elif st == ALARM:
            st = ALARM
        elif self.check_mode:
            st = CHECK
        feed = 0.0
        if self.state == RUN:
            m = self.motion
            if isinstance(m, motion.LineMotion):     # the speed now, as GRBL's FS shows it
                feed = m.feed * m.sigma * 60.0 * self.feed_override / 100.0
            else:
                feed = self.feed_mm_min * self.feed_override / 100.0
        parts = [st,
                 "MPos:" + P.fmt3((p[0], p[1], p[2], rpy[0] / DEG, rpy[1] / DEG, rpy[2] / DEG)),
                 "Q:" + P.fmt3(qu),
                 "FS:%d,0" % int(feed + 0.5),
                 "Bf:%d,%d" % (QUEUE_MAX - len(self.queue), P.RX_BUFFER),
                 "Ov:%d,100,100" % int(self.feed_override + 0.5),
                 "Sp:%d" % int(self.speed_pct + 0.5)]
        sing = self.sing or ",".join(self.arm.singularities(q, 0.02))
        if sing:
            parts.append("Sing:" + sing)
        if self.lim:
            parts.append("Lim:" + self.lim)
        if self.axis is not None:
            parts.append("Ax:%.3f" % (self.axis.position - self.axis.setpoint))
        if self.payload_kg > 0.0:
            m = self.statics.margins(self.statics.torques(q, self.payload_kg))
            worst = min(v for v in m if v is not None)
            parts.append("Tq:%.2f" % worst)
        if self.state == ALARM:
            parts.append("A:%d" % self.alarm)
        return "<" + "|".join(parts) + ">"
