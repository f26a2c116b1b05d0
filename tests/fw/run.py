# run.py - run firmware-side test modules under CPython or MicroPython.
#
#   micropython tests/fw/run.py [--impl micropython] [test_module[:test] ...]
#                                                       (MICROPYPATH=firmware:tests/fw:sim)
#   python3 tests/fw/run.py [--impl cpython] [test_module ...]   (PYTHONPATH the same)
# Prints one line per test and closes with "N passed, M failed"; exits 1 on any failure.
# --impl NAME: the interpreter the caller means to run (sys.implementation.name); any other
# is a failure (exit 2) before a test runs, so a runner cannot pass by running the wrong one.
import sys

try:
    import os
    _listdir = os.listdir
except ImportError:
    _listdir = None


def discover(folder):
    return sorted(n[:-3] for n in _listdir(folder) if n.startswith("test_") and n.endswith(".py"))


def _cleanup():
    # the rig's temporary flash folders go after every test, whether it passed or not
    rig = sys.modules.get("rig")
    if rig is not None:
        rig.cleanup()


def run_module(name, only=None):
    mod = __import__(name)
    passed = 0
    failed = 0
    for attr in sorted(dir(mod)):
        if not attr.startswith("test_"):
            continue
        if only and attr not in only:
            continue
        fn = getattr(mod, attr)
        try:
            fn()
            passed += 1
            print("PASS %s.%s" % (name, attr))
        except Exception as e:   # a failing test, never KeyboardInterrupt
            failed += 1
            print("FAIL %s.%s: %s: %s" % (name, attr, type(e).__name__, e))
            if hasattr(sys, "print_exception"):
                sys.print_exception(e)
            else:
                import traceback
                traceback.print_exc()
        finally:
            _cleanup()
    return passed, failed


def main(argv):
    args = argv[1:]
    if args[:1] == ["--impl"]:
        want = args[1] if len(args) > 1 else ""
        args = args[2:]
        got = sys.implementation.name
        if got != want:
            print("run.py: asked to run under %r, but this is %r" % (want, got))
            return 2
    names = args or discover("tests/fw")
    total_p = 0
    total_f = 0
    for n in names:
        only = None
        if ":" in n:
            n, t = n.split(":")
            only = (t,)
        p, f = run_module(n, only)
        total_p += p
        total_f += f
    print("%d passed, %d failed" % (total_p, total_f))
    return 1 if total_f or not total_p else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
