# app.py - the arm behind the serial line: the wiring of its rooms, the machine state, stops and alarms.
#
# No I/O of its own: main.py feeds it bytes (feed) and calls axis_update(us) and step(dt) on time;
# replies go through the write(line) function it is given. The rooms, each in its module:
#   receiver.py  the receive ring and pump (bytes -> realtime bytes and lines)
#   commands.py  the native commands, gcode.py G-code and $ commands for GRBL senders
#   planner.py   what may be queued: targets checked, poses solved, lines checked whole
#   executor.py  the motion queue played one control cycle at a time, the outputs
#   homing.py    HOME; pose.py the last Idle pose on flash; status.py the '?' report
# App holds the state they share (docs/protocol.md): the state (Idle, Run, Jog, Hold,
# Alarm, Home), q_cmd (the commanded joints, rad and mm), q_plan (where the queue ends),
# the queue, the playing motion, the line being checked (job), the settings.
import json

import commands
import executor as _executor
import jog as _jog
import kinematics
import planner as _planner
import protocol as proto
import receiver as _receiver
import status as _status
from planner import QUEUE_MAX

DEG = kinematics.DEG
# the sections of the parameters the running firmware reads after boot (statics' mass model
# on first use, main.run's rates); the others (dh, pin maps, calibration defaults, the l2
# axis's settings, which its object holds) are used at boot only
KEEP = ("joints", "links", "gravity_m_s2", "payload_kg", "servo_models", "control")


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
        # KEEP, kept as its JSON text (a float is a 16-byte object on a board, its text 4-8
        # bytes), and of the joints and servo models only what statics reads, a joint's type
        # and actuator and its stall torque: 0.7 KB where the whole sections took 1.4 as text
        # and 2.3 as objects; params() parses it
        kept = dict((k, params[k]) for k in KEEP if k in params)
        models = params["servo_models"]
        kept["joints"] = [{"type": j["type"], "actuator": j.get("actuator", "")} for j in params["joints"]]
        kept["servo_models"] = dict((n, {"stall_torque_kgfcm": models[n]["stall_torque_kgfcm"]}) for n in models)
        self._kept = json.dumps(kept)
        self.arm = arm = kinematics.Arm(params)
        self._statics = None                # see statics
        self.jogger = _jog.Jog(arm)
        self.servos = servos
        # (joint index, servo) of the joints that have one, in joint order
        self.joint_servos = tuple((i, servos[arm.names[i]]) for i in range(6) if arm.names[i] in servos)
        self.axis = axis
        # what main.run calls every l2 period: the axis's own update, no layer between (a
        # method of App in the way costs ~1.8 k instructions an update on an RP2040)
        self.axis_update = axis.update_us if axis is not None else None
        self.write = write
        self.now_ms = now_ms
        self.estop = estop
        self.fs = fs
        self.clock_us = clock_us
        self.tasks = None                   # see task_store
        # settings
        c = params.get("control", {})
        self.payload_kg = float(params.get("payload_kg", 0.0))
        self.speed_pct = 100.0
        self.feed_override = 100.0
        self.accel_k = 1.0                  # 1 / override^2: see set_override()
        self.feed_mm_min = 1200.0           # G1 / LINE feed (mm/min)
        self.jog_mm_s = 10.0                # native JOG increments
        self.jog_deg_s = 30.0
        self.jog_accel_mm_s2 = float(c.get("jog_accel_mm_s2", 200.0))    # jog speed ramps
        self.jog_accel_deg_s2 = float(c.get("jog_accel_deg_s2", 720.0))
        self.line_accel_mm_s2 = float(c.get("line_accel_mm_s2", 200.0))  # lines' speed profile
        self.junction_mm = float(c.get("junction_deviation_mm", 0.01))   # GRBL's $11
        # the ready pose HOME ends in, away from every singularity (rad, mm)
        self.ready_q = arm.to_internal(params.get("ready_deg", (0.0,) * 6))
        # state
        self.state = proto.IDLE
        self.alarm = 0
        self.queue = []
        self.motion = None
        self.job = None                     # a line being checked between cycles (planner)
        self.scale = 1.0                    # motion-time scale ramped by hold / resume
        self.scale_target = 1.0
        self.deadman_at = 0
        self.sing = ""                      # what stopped the last jog, for the status
        self.lim = ""
        self.check_mode = False
        self.reset_after_reply = False      # $C off: GRBL resets after answering
        self.lines = 0
        self.bad_lines = 0
        self.messages = []                  # for the banner's [MSG:] lines
        self.gcode = None                   # gcode.Parser, attached by main.py when present
        # rooms
        self.receiver = _receiver.Receiver(self)
        self.planner = _planner.Planner(self, params)
        self.executor = _executor.Executor(self)
        if cal_problem:
            self.messages.append("calibration: " + cal_problem)
        self.q_cmd = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)   # the saved pose: startup.restore_pose
        self.q_plan = self.q_cmd

    def params(self):
        """The sections of the parameters the running firmware reads (KEEP), as a new dict;
        of "joints" and "servo_models" only what statics reads."""
        return json.loads(self._kept)

    def task_store(self):
        """The task list (tasks.Tasks), read from the flash on the first TASK command: a
        session without one holds neither its code nor its poses (the boot has checked the
        file: startup.py)."""
        t = self.tasks
        if t is None:
            import tasks
            t = tasks.Tasks(fs=self.fs)
            problem = t.load()
            if problem:
                self.write("[MSG:tasks: %s]" % problem)
            self.tasks = t
        return t

    def statics(self):
        """The static torque model (statics.Statics), made on first use: a session without a
        payload or a TORQUE query never needs it. (A method, not a property: a property on a
        class sends every attribute store on its instances through a class lookup first,
        which made each App store ~2000 instructions dearer on the qemu board.)"""
        st = self._statics
        if st is None:
            import statics
            st = self._statics = statics.Statics(self.arm, self.params())
        return st

    def banner(self):
        """Start-up lines (power-up and soft reset): GRBL senders wait for 'Grbl 1.1'."""
        self.write("Grbl 1.1h ['$' for help]")
        self.write("[MSG:RobotWorks arm firmware, 6 axes X Y Z A B C = tool x y z roll pitch yaw]")
        for m in self.messages:
            self.write("[MSG:%s]" % m)
        self.messages = []
        if self.state == proto.ALARM:
            self.write("ALARM:%d" % self.alarm)

    # ------------------------------------------------------------------ the loop's calls
    def feed(self, data):
        """Bytes from the serial line (receiver.py). An exception is a bug: see fault()."""
        try:
            self.receiver.feed(data)
        except Exception as e:
            self.fault(e)

    def fast_us(self, us):
        """The l2 axis position loop, us microseconds since the last (500 Hz by default),
        as main.run runs it: axis_update, and fault() on an exception. For tests and tools;
        main.run calls axis_update itself."""
        upd = self.axis_update
        if upd is not None:
            try:
                upd(us)
            except Exception as e:
                self.fault(e)

    def step(self, dt):
        """One control cycle of dt seconds (executor.py). An exception is a bug: see fault()."""
        try:
            self.executor.step(dt)
        except Exception as e:
            self.fault(e)

    def status(self):
        return _status.report(self)

    # ------------------------------------------------------------------ where the arm is
    def estimate(self):
        """Where the arm is believed to be (rad, mm): the servos' rate-limited estimates and
        the l2 encoder; the commanded value for an actuator that is missing."""
        q = list(self.q_cmd)
        for i, s in self.joint_servos:
            q[i] = s.angle * DEG
        if self.axis is not None:
            q[1] = self.axis.position
        return tuple(q)

    def idle(self):
        return self.motion is None and not self.queue and self.job is None

    def queue_full(self):
        return len(self.queue) >= QUEUE_MAX

    # ------------------------------------------------------------------ lines
    def handle_line(self, text):
        """One received line: its data lines, then exactly one 'ok' or 'error:N ...' (for a
        line that is checked first, LINE or JOG, the final line comes a few cycles later)."""
        self.lines += 1
        s = text.strip()
        if not s:
            self.write("ok")
            return
        try:
            if s[0] == "$" or _is_gcode(s):
                if self.gcode is None:
                    raise proto.ProtocolError(proto.E_UNSUPPORTED, "no G-code support in this build")
                result = self.gcode.line(self, s)
            else:
                result = commands.dispatch(self, s.split())
        except proto.ProtocolError as e:
            self.bad_lines += 1
            self.write(proto.error_line(e.code, e.text))
            return
        except Exception as e:     # a bug: this line's answer, then the arm holds (see fault)
            self.bad_lines += 1
            self.write(proto.error_line(proto.E_INTERNAL, "%s: %s" % (type(e).__name__, e)))
            self.fault(e)
            return
        if result != commands.PENDING:
            self.write("ok")
        if self.reset_after_reply:
            self.reset_after_reply = False
            self.soft_reset()

    def bad_framing(self, code, byte):
        """A line the framer refused (too long, or with a bad byte): one error, nothing moves."""
        self.lines += 1
        self.bad_lines += 1
        if code == proto.TOO_LONG:
            self.write(proto.error_line(proto.E_LINE_TOO_LONG, "more than %d bytes" % proto.LINE_MAX))
        else:
            self.write(proto.error_line(proto.E_BAD_BYTE, "byte 0x%02x" % byte))

    # ------------------------------------------------------------------ realtime bytes
    def realtime(self, b):
        if b == proto.RT_STATUS:
            self.write(self.status())
        elif b == proto.RT_HOLD:
            self.hold()
        elif b == proto.RT_RESUME:
            self.resume()
        elif b == proto.RT_JOG_CANCEL:
            self.jog_cancel()
        elif b == proto.RT_RESET:
            self.soft_reset()
        elif b == proto.RT_FEED_100:
            self.set_override(100.0)
        elif b == proto.RT_FEED_PLUS_10:
            self.set_override(self.feed_override + 10.0)
        elif b == proto.RT_FEED_MINUS_10:
            self.set_override(self.feed_override - 10.0)
        elif b == proto.RT_FEED_PLUS_1:
            self.set_override(self.feed_override + 1.0)
        elif b == proto.RT_FEED_MINUS_1:
            self.set_override(self.feed_override - 1.0)
        # other GRBL realtime bytes (door, rapid/spindle overrides, coolant): nothing to do

    def set_override(self, pct):
        """The feed override, 10 to 200 %. It scales the motion time of runs by k = pct / 100,
        so the accelerations planned in motion time are divided by k^2: the arm's real ones
        stay the configured ones. The playing line's exit is planned again."""
        self.feed_override = pct = min(200.0, max(10.0, pct))
        k = pct / 100.0
        self.accel_k = 1.0 / (k * k)
        self.executor.replan()

    def hold(self):
        """'!': stop every motion within executor.HOLD_CYCLES cycles; a jog is cancelled (GRBL)."""
        if self.motion is not None and self.motion.kind == "jog":
            self.jog_cancel()
            return
        if self.state == proto.RUN or (self.state == proto.IDLE and not self.idle()):
            self.state = proto.HOLD
            self.scale_target = 0.0
            if self.axis is not None:
                self.axis.stop()

    def resume(self):
        if self.state == proto.HOLD:
            self.state = proto.RUN
            self.scale_target = 1.0

    def jog_cancel(self):
        """0x85: end the jog now (it settles and stops) and drop queued jogs."""
        if self.motion is not None and self.motion.kind == "jog":
            self.motion.stop()
        self.queue = [m for m in self.queue if m.kind != "jog"]

    def soft_reset(self):
        """0x18: stop, clear queues and the pending input (the partial line too), keep
        calibration and the estimated position. During motion GRBL raises ALARM:3 (its
        steppers may have lost steps); here the arm stops where it is and no alarm follows:
        the servos hold the angles they are sent and the l2 encoder keeps counting, so
        nothing is lost (a homing cut short keeps l2's last zero). A message says so."""
        st = self.state
        moving = not self.idle() or st == proto.RUN or st == proto.JOG or st == proto.HOMING
        self.receiver.reset()
        self.stop_here(None)           # a line still planning is voided, as GRBL's are
        if st == proto.HOMING and self.axis is not None and self.axis.state != "fault":
            self.axis.set_position(self.axis.position)    # counts on from its last zero
        if moving and st != proto.ALARM:
            self.messages.append("Reset during motion: stopped where it was, position kept, no alarm")
        self.sing = ""
        self.lim = ""
        self.scale = 1.0
        self.scale_target = 1.0
        self.set_override(100.0)       # GRBL resets its overrides with the machine
        self.check_mode = False
        if self.state != proto.ALARM:
            self.state = proto.IDLE
        if self.gcode is not None:
            self.gcode.reset(self)
        self.banner()

    # ------------------------------------------------------------------ stops and alarms
    def home(self):
        import homing               # on first use: HOME is rare
        homing.start(self)

    def stop_here(self, refuse):
        """Drop every motion and hold the arm where it is now: the command becomes the
        estimate, each servo's target its present angle, the l2 axis brakes. A line still
        planning gets the error line refuse (None: it is voided, as by a soft reset)."""
        if self.job is not None:
            self.job = None
            if refuse is not None:
                self.bad_lines += 1
                self.write(refuse)
        self.motion = None
        self.queue = []
        q = self.estimate()
        self.q_cmd = q
        self.q_plan = q
        for i, s in self.joint_servos:
            if s.enabled:
                s.target = s.angle
        if self.axis is not None:
            self.axis.stop()

    def raise_alarm(self, code, why=""):
        """ALARM:code and its [MSG:...]: every motion stops where it is (stop_here); motion
        commands are refused until HOME or UNLOCK / $X."""
        self.stop_here(proto.error_line(proto.E_LOCKED, "alarm %d" % code))
        self.state = proto.ALARM
        self.alarm = code
        self.write("ALARM:%d" % code)
        self.write("[MSG:%s%s]" % (proto.alarm_text(code), (": " + why) if why else ""))

    def fault(self, e):
        """A firmware bug in one command or one cycle (any Exception; KeyboardInterrupt is
        none): hold where the arm is, ALARM:14 with the error named, and go on answering.
        A bug that repeats every cycle is reported once, until the alarm is left."""
        if self.state == proto.ALARM and self.alarm == proto.A_INTERNAL:
            return
        try:
            why = "%s: %s" % (type(e).__name__, e)
        except Exception:      # an exception whose str() fails
            why = "exception"
        try:
            self.raise_alarm(proto.A_INTERNAL, why)
        except Exception:      # the stop itself failed: at least no motion, and say so
            self.motion = None
            self.queue = []
            self.job = None
            self.state = proto.ALARM
            self.alarm = proto.A_INTERNAL
            self.write("ALARM:%d" % proto.A_INTERNAL)

    def unlock(self):
        if self.state == proto.ALARM:
            if self.axis is not None:
                self.axis.clear_fault()
            self.state = proto.IDLE
            self.alarm = 0
            self.write("[MSG:Caution: Unlocked]")
