# axis_config.py - the l2 axis's settings in the fixed point its loop works in: run when an Axis is made.
#
# Axis() calls configure() once (at boot); main.boot forgets this module afterwards, as it
# forgets params.py: a board's heap does not hold code that runs once. The units are
# axis.py's (its module comment): FINE, VEL, MEAS, ERR, ACC, INT and IDT are its shifts.
from math import ceil, floor

from axis import ACC, DUTY, ERR, FINE, IDT, INT, MEAS, VEL

_SMALL = 1 << 30           # a 32-bit port's small ints: |x| < 2^30


def fixed(g, xmax):
    """(G, s): the gain g as G / 2^s, as precise as an x up to xmax allows: |G| xmax < 2^30."""
    if g == 0.0:
        return 0, 0
    s = 0
    while s < 40 and abs(g) * (1 << (s + 1)) * xmax < _SMALL:
        s += 1
    return int(round(g * (1 << s))), s


def configure(ax, cfg):
    """Axis's settings from cfg (shared_params.json "axis"), and the loop's gains and limits
    in the fixed point update() works in (units: axis.py's module comment). Needs ax.lo, ax.hi."""
    cpm = cfg["counts_per_motor_rev"] * cfg["gear_ratio"] / cfg["lead_mm_per_rev"]
    ax.cpm = cpm
    ax.vmax = float(cfg["max_speed_mm_s"])
    ax.amax = float(cfg["max_accel_mm_s2"])
    ax.umax = float(cfg["max_effort"])
    ax.band = float(cfg["in_position_mm"])
    ax.stall_s = cfg["stall_time_ms"] / 1000.0
    ax.hdir = 1.0 if cfg["home_dir"] > 0 else -1.0
    ax.hfast = float(cfg["home_speed_mm_s"])
    ax.hslow = float(cfg["home_slow_mm_s"])
    ax.hback = float(cfg["home_backoff_mm"])
    ax.hpos = float(cfg["endstop_mm"])
    ax.htime = float(cfg["home_timeout_s"])
    ax._htime_us = int(ax.htime * 1000000.0 + 0.5)
    ax.htravel = float(cfg["home_travel_mm"])
    # the fixed-point forms
    ax._fpm = cpm * (1 << FINE)                    # fine units per mm
    ax._vpm = cpm * (1 << (FINE + VEL)) / 1e6     # speed units per mm/s
    ax._vm = int(ax.vmax * ax._vpm)                 # rounded down: never above vmax
    ax._acc = int(ax.amax * ax._vpm / 1e6 * (1 << ACC))
    ax._jfast = int(ax.hfast * ax._vpm)
    ax._jslow = int(ax.hslow * ax._vpm)
    ax._um = int(ax.umax * DUTY)
    ax._u0 = int(float(cfg["deadband_effort"]) * DUTY + 0.5)
    ax._ilim = int(float(cfg["i_limit"]) * DUTY * (1 << INT))
    ax._band = int(ax.band * cpm * (1 << ERR))
    ax._stall_u = int(float(cfg["stall_effort"]) * DUTY + 0.5)
    ax._stall_n = int(cfg["stall_counts"])
    ax._stall_us = int(cfg["stall_time_ms"]) * 1000
    emax = int(cpm * (1 << ERR)) + 1               # errors up to 1 mm
    vmeas = (ax._vm >> (FINE + VEL - MEAS)) * 2 + 1    # measured speeds
    e_mm = 1.0 / (cpm * (1 << ERR))                # mm per error unit
    m_mms = 1e6 / (cpm * (1 << MEAS))              # mm/s per measured speed unit
    ax._kp, ax._kp_s = fixed(float(cfg["kp"]) * DUTY * e_mm, emax)
    kd = float(cfg["kd"]) * DUTY * m_mms
    ax._kd, ax._kd_s = fixed(kd, vmeas)
    # feed-forward and the setpoint's side of the D term share their input
    ax._kw, ax._kw_s = fixed(float(cfg["kff"]) * DUTY * m_mms + kd, vmeas)
    # integ += ki e dt: ((e * us) >> IDT) duty * 2^INT per unit
    ax._ki, ax._ki_s = fixed(float(cfg["ki"]) * DUTY * (1 << INT) * e_mm
                              * (1 << IDT) / 1e6, emax * 2000 >> IDT)
    # beyond these the carriage is where no command sent it: an overrun fault
    # (in counts: p < ceil(x) is p < x for an integer p)
    ax._plo = ceil((min(ax.lo, ax.hpos) - 1.0) * cpm)
    ax._phi = floor((max(ax.hi, ax.hpos) + 1.0) * cpm)
