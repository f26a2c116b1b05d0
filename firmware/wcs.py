# wcs.py - GRBL's work coordinates on six axes: G54-G59, G92, the G28/G30 positions, on flash (wcs.json).
#
# As GRBL 1.1 has them (docs/protocol.md, "Work coordinates"): work position = machine
# position - WCO, WCO = the active G54..G59 offset + the G92 offset, axis by axis (X Y Z
# mm, A B C degrees: RPY angles are coordinates here, offsets add to them). One flat list
# holds nine rows of six: G54..G59 (rows 0-5), the G28 and G30 machine positions (6, 7;
# the ready pose until G28.1 / G30.1 store one) and G92 (8). Rows 0-7 are written
# atomically to wcs.json (persist.py) before a change takes effect; G92 lives in RAM and a
# reset clears it, as in GRBL. The G-code commands that set or use them (G10, G28, G30,
# G92, $#) are in coords.py, imported when the first of them comes. Nothing here runs per
# cycle.
import persist
import rotation
from kinematics import DEG

FILE = "wcs.json"
NAMES = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92")
G28 = 6
G30 = 7
G92 = 8
BIG = 1e6                  # |offset| at most (mm, deg): what the file holds in any precision


def _check(obj):
    # persist.load_json's check of wcs.json: {"G54": [6 numbers], ...}, rows 0-7 only
    for k in obj:
        if k not in NAMES[:G92]:
            raise ValueError("unknown row %r" % (k,))
        row = obj[k]
        if not isinstance(row, list) or len(row) != 6:
            raise ValueError("%s: expected 6 numbers" % k)
        for v in row:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not -BIG <= v <= BIG:
                raise ValueError("%s: not an offset: %r" % (k, v))


class Offsets:
    """The nine rows, the active system (0..5 = G54..G59) and the WCO report countdown.

    home: the G28/G30 position (6 machine coordinates) until one is stored."""

    def __init__(self, home):
        self.home = list(home)
        self.t = [0.0] * 54
        self.t[36:48] = self.home + self.home
        self.active = 0
        self.sent = 0              # status reports until WCO: goes out again (0: the next)
        self.snap = None           # the rows before check mode ($C), restored when it ends

    def row(self, r):
        return self.t[6 * r:6 * r + 6]

    def wco(self):
        """The work coordinate offset: the active system's row + G92 (6 values)."""
        t = self.t
        a = 6 * self.active
        return [t[a + i] + t[48 + i] for i in range(6)]

    def load(self, fs):
        """Rows 0-7 from wcs.json; the problem (a corrupt file, set aside) or ''."""
        obj, problem = persist.load_json(FILE, _check, fs)
        if obj is not None:
            for r in range(G92):
                v = obj.get(NAMES[r])
                if v is not None:
                    self.t[6 * r:6 * r + 6] = [float(x) for x in v]
        return problem or ""

    def save(self, t, fs):
        """Write rows 0-7 of t (those that differ from their default) atomically; OSError."""
        obj = {}
        for r in range(G92):
            row = t[6 * r:6 * r + 6]
            if row != (self.home if r >= G28 else [0.0] * 6):
                obj[NAMES[r]] = row
        persist.save_json(FILE, obj, fs)

    def reset(self):
        """A soft reset (GRBL's gc_init): G54, no G92; what check mode changed is undone."""
        if self.snap is not None:
            self.t = self.snap
            self.snap = None
        self.t[48:54] = [0.0] * 6
        self.active = 0
        self.sent = 0


def pose(t):
    """(R, p) of machine coordinates t = X Y Z (mm) A B C (roll pitch yaw, deg)."""
    return rotation.rpy_to_R(t[3] * DEG, t[4] * DEG, t[5] * DEG), (t[0], t[1], t[2])
