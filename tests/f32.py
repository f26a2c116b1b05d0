"""The firmware in single precision on CPython: private copies of firmware modules whose
every float is a numpy.float32 scalar, as on the boards' single-precision MicroPython.

`load("kinematics", "rigm", ...)` execs fresh copies of the named modules (and the firmware
modules they import) with a `math` whose cos, sin, atan2, sqrt and pi are float32, and
with igm's float resolution set to float32's; `arm(mods, params)` builds a kinematics.Arm
whose lengths and limits are float32. Under NumPy >= 2 a Python float literal in the
firmware's arithmetic is "weak" and does not promote, so nothing silently goes float64
(the tests check that every result is np.float32). tests/test_float32.py and
tests/test_motion_float32.py use it; the real single-precision interpreter runs tests/fw.
"""
from __future__ import annotations

import importlib.util
import math
import sys
import types

import numpy as np
from conftest import FIRMWARE

F32 = np.float32
# the firmware modules the loaded ones import (loaded first, as float32 copies)
# (kinematics imports igm on first use, in Arm.ik / Arm.why: arm() wires those to the copy)
_DEPS = {"rotation": (), "igm": ("rotation", "kinematics"), "kinematics": ("rotation",),
         "rigm": ("rotation",), "jog": ("rigm", "rotation"), "statics": (),
         "ramp": (), "trajectory": ("rigm", "rotation")}


def cos(x):
    return F32(np.cos(F32(x)))


def sin(x):
    return F32(np.sin(F32(x)))


def atan2(y, x):
    return F32(np.arctan2(F32(y), F32(x)))


def sqrt(x):
    x = F32(x)
    if x < 0:
        raise ValueError("math domain error")   # like math.sqrt, not numpy's nan
    return F32(np.sqrt(x))


def to32(v):
    """A float, or a tuple of floats, as float32 (anything else unchanged)."""
    if isinstance(v, (float, np.floating)):
        return F32(v)
    if isinstance(v, tuple) and v and all(isinstance(x, (float, np.floating)) for x in v):
        return tuple(F32(x) for x in v)
    return v


def _math32() -> types.ModuleType:
    m = types.ModuleType("math")
    for n in dir(math):
        if not n.startswith("_"):
            setattr(m, n, getattr(math, n))
    m.cos, m.sin, m.atan2, m.sqrt, m.pi = cos, sin, atan2, sqrt, F32(math.pi)
    return m


def load(*names: str) -> types.SimpleNamespace:
    """Float32 copies of the named firmware modules, wired to float32 copies of the firmware
    modules they import: SimpleNamespace(rotation=..., kinematics=..., ...)."""
    done: dict[str, types.ModuleType] = {}

    def one(name: str) -> types.ModuleType:
        if name in done:
            return done[name]
        for d in _DEPS[name]:
            one(d)
        spec = importlib.util.spec_from_file_location(f"{name}_f32", FIRMWARE / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        saved = {n: sys.modules.get(n) for n in ("math", *_DEPS[name])}
        sys.modules["math"] = _math32()
        for d in _DEPS[name]:
            sys.modules[d] = done[d]
        try:
            spec.loader.exec_module(mod)
        finally:
            for n, m in saved.items():
                if m is None:
                    sys.modules.pop(n, None)
                else:
                    sys.modules[n] = m
        if name == "kinematics":  # the IGM's float resolution: float32's, not the host's
            mod.EPS = mod.float_eps(F32(1.0))       # double (igm imports these from here)
            mod.WRIST_EPS, mod.ELBOW_EPS, mod.SHOULDER_REL = mod.thresholds(mod.EPS)
        done[name] = mod
        return mod

    for n in names:
        one(n)
        if n == "kinematics":
            one("igm")
    return types.SimpleNamespace(**done)


def arm(mods: types.SimpleNamespace, params: dict):
    """mods.kinematics.Arm(params) with every float attribute float32."""
    a = mods.kinematics.Arm(params)
    for k, v in list(vars(a).items()):
        setattr(a, k, to32(v))
    igm = mods.igm         # Arm.ik / why would import the host's float64 igm: the copy's

    def ik(R, p, q_near=None, limits=True, tol_mm=1e-3, tol_rot=1e-3, verify=False):
        return igm.solve(a, R, p, q_near, limits, tol_mm, tol_rot, verify)

    def why(R, p, tol_mm=1e-3, tol_rot=1e-3):
        return igm.why(a, R, p, tol_mm, tol_rot)
    a.ik, a.why = ik, why
    return a
