# replay.py - a checked line's points and a joint move's samples in order, for whoever plays them outside the control loop.
#
# The host's CLI and pictures, the tests and the benches take the points of a line or the
# samples of a joint move from here; the board's executor steps them itself, segment by
# segment (motion.py), so a board never imports this module.


def points(line):
    """Generator of (k, q) for k = 0 .. n - 1 of a trajectory.Line, each q solved when asked
    for (one RIGM per call; the last is q_end, which that solve gives again): what the check
    solved, so it holds only for an ok line (ValueError otherwise).
    A 20 mm line of 21 points: [k for k, _ in points(line)] -> [0, 1, ..., 20]."""
    if not line.ok:
        raise ValueError("Invalid line: " + line.reason)
    q = line.q_start
    prev2 = None
    yield 0, q
    n = line.segments
    for k in range(1, n):
        qn, status = line._next(q, prev2, k)
        prev2 = q
        q = qn
        yield k, q
    yield n, line.q_end      # the checked end: replaying its solve gives it exactly


def samples(move, dt):
    """Generator of the q of a trajectory.JointMove at t = dt, 2 dt, ... (one per control
    cycle of dt s), the last one exactly q_end. A 1 s move at 0.02 s: 50 samples."""
    if not dt > 0.0:
        raise ValueError("Invalid dt: must be > 0")
    k = 1
    while True:
        t = k * dt
        if t >= move.duration:
            yield move.q_end
            return
        yield move.at(t)
        k += 1
