# fw_motion.py - benchmark of the motion math: RIGM iterations, jog steps, a 100 mm line,
# static torques, joint-move samples (targets: MicroPython unix port, issue 3).
import benchkit
import jog
import kinematics
import params
import reach
import rigm
import statics
import replay
import trajectory

P = params.load("shared_params.json")
arm = kinematics.Arm(P)
rnd = benchkit.lcg(42)
N = benchkit.cases(300)


def rand_q(margin):
    return tuple(arm.lo[i] + margin + (arm.hi[i] - arm.lo[i] - 2 * margin) * rnd() for i in range(6))


# RIGM: one iteration (fk, errors, damped step, limits) from a start near the target
rigm_cases = []
for _ in range(N):
    q = rand_q(0.05)
    R, p = arm.fk(q)
    q0 = rigm.clip(arm, tuple(q[i] + (1.0 if i == 1 else 0.05) * (rnd() - 0.5) for i in range(6)))[0]
    rigm_cases.append((arm, q0, R, p))
benchkit.measure("rigm_iter6", reach.step, rigm_cases, target_us=30)
benchkit.measure("rigm_iter3", lambda a, q, R, p: reach.step(a, q, R, p, True), rigm_cases)
benchkit.measure("rigm_solve6", lambda a, q, R, p: rigm.solve(a, R, p, q), rigm_cases)

# jog: one steady-state Cartesian step (same increment as the cycle before), with its
# singularity and limit checks; the Jog's command pose is reset before each call
jog_t = []
jog_r = []
for n in range(benchkit.cases(200, benchkit.BOARD_JOGS)):   # each case keeps a Jog
    q = rand_q(0.1)
    for incs, out in (((0.5, 0.0, 0.0, 0.0, 0.0, 0.0), jog_t), ((0.0, 0.0, 0.0, 0.005, 0.0, 0.0), jog_r)):
        j = jog.Jog(arm)
        j.sync(q)
        j.cartesian(q, incs)          # primes the predictor as in steady jogging
        out.append((j, q, incs, j._R, j._p, j._dq))


def jog_step(j, q, inc, R, p, dq):
    j._q = q
    j._R = R
    j._p = p
    j._dq = dq
    return j.cartesian(q, inc)


benchkit.measure("jog_step", jog_step, jog_t, target_us=60, target_bytes=8192)
benchkit.measure("jog_step_rot", jog_step, jog_r, target_us=60, target_bytes=8192)
benchkit.measure("jog_joint", lambda j, q, inc, R, p, dq: j.joint(q, 2, 0.01), jog_t)

# a 100 mm straight line at 1 mm spacing, planned (every point solved and checked)
q0 = arm.to_internal((16.5, 15.6, 3.8, 36.4, 26.3, -43.9))
R0, p0 = arm.fk(q0)
pe = (p0[0] + 77.9, p0[1] - 62.3, p0[2] - 7.0)
benchkit.measure("line_100mm_plan", trajectory.Line, [(arm, q0, R0, pe)], inner=3, target_us=15000,
                 nogc=not benchkit.BOARD)
line = trajectory.Line(arm, q0, R0, pe)
assert line.ok and line.n == 101, line.reason
gen = [replay.points(line)]


def next_point():
    try:
        return next(gen[0])
    except StopIteration:
        gen[0] = replay.points(line)
        return next(gen[0])


benchkit.measure("line_point", next_point, [()] * 100, inner=1)

# static torques with a payload
st = statics.Statics(arm, P)
benchkit.measure("statics", lambda q: st.torques(q, 0.2), [(rand_q(0.0),) for _ in range(N)],
                 target_us=40)
benchkit.measure("statics_wrench", lambda q: st.torques(q, 0.0, (0.0, 0.0, -2.0, 0.0, 0.1, 0.0)),
                 [(rand_q(0.0),) for _ in range(N)])

# joint move: one sample
sp, ac = trajectory.joint_limits(P)
mv = trajectory.JointMove(arm, sp, ac, rand_q(0.0), rand_q(0.0))
benchkit.measure("jointmove_at", mv.at, [(mv.duration * k / N,) for k in range(N)])

# the line planner: the exit speed of the playing line behind 15 queued 2 mm G1 blocks that
# zig-zag by 30 deg (what App does each time a sender's block joins the queue)
import motion  # noqa: E402

zig = []
qz = q0
pz = p0
for k in range(16):
    s = 1.0 if k % 2 == 0 else -1.0
    pz = (pz[0] + 1.732, pz[1] + s * 1.0, pz[2])
    lz = trajectory.Line(arm, qz, R0, pz)
    assert lz.ok, lz.reason
    zig.append(motion.LineMotion(lz, 20.0, 0.4, sp, "run", 200.0))
    qz = lz.q_end
benchkit.measure("plan_exit_16", motion.plan_exit, [(zig[0], zig[1:], 200.0, 0.01)] * 50)
