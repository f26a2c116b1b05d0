# compat.py - what MicroPython has and CPython lacks, in one place: const().
#
# `from compat import const` then `_X = const(5)`: MicroPython's compiler folds const() by
# its name wherever it was imported from (an _underscored name takes no RAM at all); on
# CPython const is the identity.
try:
    from micropython import const
except ImportError:  # CPython
    def const(x):
        return x
