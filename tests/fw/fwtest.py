# fwtest.py - a tiny test kit for firmware-side tests that run under CPython and MicroPython.
#
# A test module is plain Python: functions named test_* that raise AssertionError on failure.
# run.py runs them under either interpreter; tests/test_firmware_suite.py drives both from pytest.
import random

PARAMS_PATH = "shared_params.json"
_cache = {}


def params():
    """The repository's shared_params.json, validated (decoded afresh each call)."""
    import params as P
    return P.load(PARAMS_PATH)


def report_params(p=None):
    """The report's limits (its MATLAB model left the revolute joints free): revolute joints
    +-180 deg, l2 its [-22, 22] mm; from shared_params.json, or a copy of the dict p."""
    if p is None:
        p = params()
    else:
        import json
        p = json.loads(json.dumps(p))
    for j in p["joints"]:
        if j["type"] == "revolute":
            j["min"], j["max"] = -180.0, 180.0
    return p


def arm():
    if "arm" not in _cache:
        import kinematics
        _cache["arm"] = kinematics.Arm(params())
    return _cache["arm"]


def close(a, b, tol, what=""):
    """Assert |a - b| <= tol for numbers or (nested) sequences of numbers."""
    if isinstance(a, (tuple, list)):
        assert len(a) == len(b), "%s: length %d != %d" % (what, len(a), len(b))
        for i in range(len(a)):
            close(a[i], b[i], tol, "%s[%d]" % (what, i))
        return
    assert abs(a - b) <= tol, "%s: %r != %r (tol %g)" % (what, a, b, tol)


def raises(exc, fn, *args, **kw):
    """Assert fn(*args) raises exc; return the exception for further checks."""
    try:
        fn(*args, **kw)
    except exc as e:
        return e
    raise AssertionError("%s did not raise %s" % (getattr(fn, "__name__", fn), exc.__name__))


def rng(seed=1234):
    r = random.Random(seed) if hasattr(random, "Random") else None
    if r is None:          # MicroPython: one module-level generator
        random.seed(seed)
        return random
    return r


def uniform(r, a, b):
    return a + (b - a) * r.random()


def random_q(r, arm, margin=0.0):
    """A random configuration inside the joint limits (margin in rad / mm from each limit)."""
    return tuple(uniform(r, arm.lo[i] + margin, arm.hi[i] - margin) for i in range(6))
