# ramp.py - discrete-time speed ramps: the speed from which a braked motion lands exactly.
from math import sqrt


def stop_speed(dist, adt, dt):
    """The fastest speed (units/s) for this cycle from which steps of one cycle (dt s) each,
    slowing by adt = accel * dt (units/s) per cycle, cover exactly dist (units, >= 0) and
    end at rest. adt rather than accel: the callers keep it per control period.

    The speeds are (m + f) adt, (m - 1 + f) adt, ..., f adt for a whole m >= 0 and f in
    (0, 1]; their steps, times dt, add up to dist. So the last step is at most adt * dt and
    the stop lands on dist, not past it and not short.
    stop_speed(1.0, 4.0, 0.02) -> 18.0 (200 mm/s^2 at 50 Hz: steps 0.36, 0.28, 0.20, 0.12,
    0.04 mm, which make 1 mm).
    """
    if dist <= 0.0 or adt <= 0.0:
        return 0.0
    D = dist / (adt * dt)
    m = int((sqrt(8.0 * D + 1.0) - 1.0) * 0.5)
    if (m + 1) * (m + 2) * 0.5 <= D:       # round-off in the square root
        m += 1
    elif m * (m + 1) * 0.5 > D:
        m -= 1
    return (m + (D - m * (m + 1) * 0.5) / (m + 1)) * adt

