"""Crash safety of the firmware's flash files on the simulated board (issue 5, sections 4 and 5).

A reset at every step of a save: the rig's file operations (tests/fw/rig.py DirFS, persist's
file-operations object) are wrapped so that the k-th operation of a TASK SAVE, a TASK DEL, a
CAL SAVE or the idle pose save (open, write, flush, close, sync, rename, remove) is the power
cut: it raises PowerCut (a BaseException, so no `except Exception` in the firmware can swallow
it; a cut write leaves a prefix of its text behind) and every later operation fails too. Then
the board boots again on the same flash with the plain DirFS, and everything saved before is
there and intact, the new record is there whole or not at all (and it is there exactly when
the cut came after the operation that commits it), nothing is reported corrupt, no temporary
or .bad file is left. Both kinds of file system: LittleFS (rename replaces a file) and FAT
(rename refuses an existing target: persist removes, then renames). A second cut during the
recovery at the next boot loses nothing either.

Also: a corrupt tasks.json / servo_cal.json / pose.json is reported at boot ("[MSG:...]"),
kept aside as *.bad, and the defaults are used; the other files still load.
"""
from __future__ import annotations

import errno
import json
import os

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import params as _params
import rig as rig_mod
from rig import Rig

P_A = (10.0, 5.0, -10.0, 15.0, 30.0, -20.0)     # task a (deg, l2 mm)
P_B = (-10.0, 5.0, 20.0, 0.0, 40.0, 0.0)        # task b
P_1 = (5.0, 5.0, 0.0, 10.0, 20.0, 30.0)         # the pose saved last
P_2 = (-5.0, 5.0, 10.0, -10.0, 35.0, 10.0)      # where the arm goes before the pose save that is cut
CAL_OLD = "CAL q3 -90 600 90 2400"
CAL_NEW = "CAL q3 -90 700 90 2400"
FILES = ("tasks.json", "servo_cal.json", "pose.json")
PARAMS = _params.load("shared_params.json")


def unique(name):
    """A flash folder name of this process: other test runs may share the checkout."""
    return "%s_%d" % (name, os.getpid())


class PowerCut(BaseException):
    """The board loses power during this file operation."""


class CrashFS(rig_mod.DirFS):
    """DirFS that logs its state-changing operations while armed and dies at the crash_at-th.

    fat: rename refuses an existing target (OSError EEXIST), as FAT does. partial: the part of
    its text a cut write leaves behind. Set the class attributes (a subclass per case) to arm
    it from the first operation of a boot."""

    armed = False
    crash_at = None
    fat = False
    partial = 0.5

    def __init__(self, base):
        super().__init__(base)
        self.ops = []
        self.dead = False

    def _op(self, what):
        if self.dead:
            raise PowerCut("no power: " + what)
        if not self.armed:
            return
        self.ops.append(what)
        if self.crash_at is not None and len(self.ops) == self.crash_at:
            self.dead = True
            e = PowerCut(what)
            e.here = True            # this operation is the one the cut interrupts
            raise e

    def open(self, path, mode):
        self._op("open %s %s" % (path, mode))
        return _File(self, super().open(path, mode), path)

    def rename(self, a, b):
        self._op("rename %s %s" % (a, b))
        if self.fat and super().exists(b):
            if self.armed:
                self.ops[-1] += " (refused)"
            raise OSError(errno.EEXIST, "FAT: %s exists" % b)
        super().rename(a, b)

    def remove(self, path):
        self._op("remove %s" % path)
        super().remove(path)

    def exists(self, path):
        if self.dead:
            raise PowerCut("no power: exists " + path)
        return super().exists(path)

    def sync(self):
        self._op("sync")


class _File:
    def __init__(self, fs, f, path):
        self.fs = fs
        self.f = f
        self.path = path

    def read(self, *a):
        if self.fs.dead:
            raise PowerCut("no power: read")
        return self.f.read(*a)

    def write(self, s):
        try:
            self.fs._op("write %s %d" % (self.path, len(s)))
        except PowerCut as e:
            if getattr(e, "here", False):
                self.f.write(s[:int(len(s) * self.fs.partial)])     # what reached the flash
            raise
        return self.f.write(s)

    def flush(self):
        self.fs._op("flush %s" % self.path)
        self.f.flush()

    def close(self):
        try:
            self.fs._op("close %s" % self.path)
        finally:
            self.f.close()           # the host file; what was written stays


def fs_class(**kw):
    return type("CrashFS_", (CrashFS,), kw)


def boot(name, fs_cls=None, l2=5.0):
    """Rig(name, keep=True) with fs_cls as its file operations (the plain DirFS by default)."""
    if fs_cls is None:
        return Rig(name, keep=True, l2=l2)
    orig = rig_mod.DirFS
    rig_mod.DirFS = fs_cls
    try:
        return Rig(name, keep=True, l2=l2)
    finally:
        rig_mod.DirFS = orig


def folder_of(name):
    return rig_mod.folder_of(name)


def write_files(name, files):
    folder = folder_of(name)
    rig_mod.wipe(folder)
    os.mkdir(folder)
    for n, data in files.items():
        with open(folder + "/" + n, "wb") as f:
            f.write(data)


def read_files(name):
    folder = folder_of(name)
    out = {}
    for n in sorted(os.listdir(folder)):
        with open(folder + "/" + n, "rb") as f:
            out[n] = f.read()
    return out


# ---------------------------------------------------------------------- the flash before the save
_IMAGES: dict = {}


def image(which):
    """'full': tasks a and b, q3's calibration, the pose P_1, saved by the firmware. 'empty': nothing."""
    if which == "empty":
        return {}
    if not _IMAGES:
        name = unique("cr_image")
        r = Rig(name)
        try:
            for q, task in ((P_A, "a"), (P_B, "b")):
                assert r.cmd("MOVEJ %g %g %g %g %g %g" % q) == ["ok"]
                r.wait_idle(10)
                assert r.cmd("TASK SAVE " + task) == ["ok"]
            assert r.cmd(CAL_OLD) == ["ok"] and r.cmd("CAL SAVE") == ["ok"]
            assert r.cmd("MOVEJ %g %g %g %g %g %g" % P_1) == ["ok"]
            r.wait_idle(10)
            r.cycles(5)
            _IMAGES.update(read_files(name))
        finally:
            r.close()
        assert sorted(_IMAGES) == sorted(FILES), sorted(_IMAGES)
        pose = json.loads(_IMAGES["pose.json"])["q"]
        assert all(abs(a - b) < 0.02 for a, b in zip(pose, P_1)), pose
    return dict(_IMAGES)


def default_cal():
    return {n: dict((k, float(v)) for k, v in c.items()) for n, c in PARAMS["servo_calibration"].items()}


def expected_before(files):
    """(tasks, cal, pose) that the flash files stand for (the defaults where a file is missing)."""
    tasks = json.loads(files["tasks.json"])["tasks"] if "tasks.json" in files else {}
    cal = default_cal()
    if "servo_cal.json" in files:
        for n, c in json.loads(files["servo_cal.json"]).items():
            cal[n] = dict((k, float(v)) for k, v in c.items())
    pose = tuple(json.loads(files["pose.json"])["q"]) if "pose.json" in files else (0.0,) * 6
    return tasks, cal, pose


def near(a, b, tol=0.02):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def state_of(r):
    """(tasks, cal, pose) as the booted firmware has them."""
    tasks = dict((n, list(r.app.task_store().get(n))) for n in r.app.task_store().names())
    cal = dict((n, dict(s.cal)) for n, s in r.app.servos.items())
    return tasks, cal, tuple(r.app.arm.to_user(r.app.q_cmd))


def assert_clean_boot(r):
    out = r.take()
    for s in out:
        assert not (s.startswith("[MSG:tasks") or s.startswith("[MSG:calibration") or s.startswith("[MSG:pose")), out
        assert "kept as" not in s and not s.startswith("ALARM"), out
    names = r.fs.listdir()
    assert not [n for n in names if n.endswith(".bad") or n.endswith(".tmp")], names
    return out


# ---------------------------------------------------------------------- the saves that are cut
class Save:
    """One kind of save: prepare() (not armed), trigger() (armed: the file operations of the save)."""

    def __init__(self, kind):
        self.kind = kind

    def prepare(self, r):
        if self.kind == "cal_save":
            assert r.cmd(CAL_NEW) == ["ok"]
        elif self.kind == "pose":
            assert r.cmd("MOVEJ %g %g %g %g %g %g" % P_2) == ["ok"]
        else:
            r.app.task_store()     # the list read from flash (on a TASK command's first use): the cuts are the save's

    def trigger(self, r):
        """Run the save; returns normally (it finished) or raises PowerCut."""
        if self.kind == "task_save":
            return r.cmd("TASK SAVE c")
        if self.kind == "task_del":
            return r.cmd("TASK DEL a")
        if self.kind == "cal_save":
            return r.cmd("CAL SAVE")
        for _ in range(1000):                  # the pose is saved when the arm is Idle and settled
            r.cycles(1)
            if not r.app.executor.pose_dirty and r.app.state == "Idle":
                return ["saved"]
        raise AssertionError("the pose was never saved")

    def outcomes(self, before, saved_q):
        """(old, new): the (tasks, cal, pose) before and after a finished save."""
        tasks, cal, pose = before
        new_tasks, new_cal, new_pose = dict(tasks), dict(cal), pose
        if self.kind == "task_save":
            new_tasks["c"] = [round(v, 4) for v in saved_q]
        elif self.kind == "task_del":
            del new_tasks["a"]
        elif self.kind == "cal_save":
            c = dict(cal["q3"])
            v = [float(x) for x in CAL_NEW.split()[2:]]
            c["angle_a_deg"], c["pulse_a_us"], c["angle_b_deg"], c["pulse_b_us"] = v
            new_cal["q3"] = c
        else:
            new_pose = P_2
        return (tasks, cal, pose), (new_tasks, new_cal, new_pose)


def matches(state, expect):
    tasks, cal, pose = state
    e_tasks, e_cal, e_pose = expect
    if sorted(tasks) != sorted(e_tasks):
        return False
    for n in tasks:
        if not near(tasks[n], e_tasks[n], 1e-9):
            return False
    if cal != e_cal:
        return False
    return near(pose, e_pose)


def committed_at(ops, files):
    """Index (1-based) of the operation after which a cut leaves the new file: the rename of
    the temporary file over the old one; on FAT the remove of the old file (load_json then
    takes the complete temporary file); with no old file at all, the write of the temporary
    file (a complete one is taken at boot: the gap that FAT's remove + rename leaves)."""
    if not ops or not ops[0].startswith("open ") or not ops[0].split()[1].endswith(".tmp"):
        return None                    # not temp file + rename: the cut tests below tell
    target = ops[0].split()[1][:-len(".tmp")]
    for i, op in enumerate(ops):
        if target not in files and op.startswith("write "):
            return i + 1
        if op == "rename %s.tmp %s" % (target, target):
            return i + 1
        if op == "remove " + target and "rename %s.tmp %s (refused)" % (target, target) in ops[:i]:
            return i + 1
    return None


def run_save(name, save, files, fs_cls):
    """Boot on files with fs_cls (not armed), prepare, arm, trigger the save.
    Returns (rig, the pose when the save began, True after a power cut / the save's output)."""
    write_files(name, files)
    r = boot(name, fs_cls)
    r.cycles(30)
    r.take()
    save.prepare(r)
    saved_q = r.app.arm.to_user(r.app.estimate())
    r.fs.ops = []
    r.fs.armed = True
    try:
        out = save.trigger(r)
    except PowerCut:
        return r, saved_q, True
    return r, saved_q, out


CASES = [(kind, fat, which) for kind in ("task_save", "task_del", "cal_save", "pose")
         for fat in (False, True) for which in ("full", "empty") if not (kind == "task_del" and which == "empty")]


@pytest.mark.parametrize("kind,fat,which", CASES,
                         ids=["%s-%s-%s" % (k, "fat" if f else "lfs", w) for k, f, w in CASES])
def test_a_reset_at_every_step_of_a_save_loses_nothing(kind, fat, which):
    name = unique("cr_%s_%s_%s" % (kind, "fat" if fat else "lfs", which))
    save = Save(kind)
    files = image(which)
    before = expected_before(files)
    try:
        # the save without a cut: its file operations, in order, and the state it makes
        r, saved_q, out = run_save(name, save, files, fs_class(fat=fat))
        assert out == ["ok"] or out == ["saved"], out
        ops = list(r.fs.ops)
        commit = committed_at(ops, files)
        old, new = save.outcomes(before, saved_q)
        r2 = boot(name)
        assert_clean_boot(r2)
        assert matches(state_of(r2), new), (state_of(r2), new)
        seen = []
        for partial in (0.0, 0.5):
            for k in range(1, len(ops) + 1):
                r, saved_q, cut = run_save(name, save, files, fs_class(fat=fat, partial=partial, crash_at=k))
                assert cut is True, ("the save finished before its operation %d" % k, ops, cut)
                assert [o.replace(" (refused)", "") for o in r.fs.ops[:k]] == \
                    [o.replace(" (refused)", "") for o in ops[:k]], (r.fs.ops, ops)   # the same save
                after_cut = read_files(name)
                # power on again, the plain file operations: nothing reported, nothing lost
                r2 = boot(name)
                assert_clean_boot(r2)
                st_ = state_of(r2)
                assert matches(st_, old) or matches(st_, new), (k, ops[k - 1], st_, old, new)
                got = "new" if matches(st_, new) else "old"
                seen.append((k, ops[k - 1], got))
                if commit is not None:
                    assert got == ("new" if k > commit else "old"), (k, ops[k - 1], got, commit, ops)
                # the flash still works: the next save lands and survives the next boot
                assert r2.cmd("TASK SAVE zz") == ["ok"]
                r3 = boot(name)
                assert_clean_boot(r3)
                assert r3.app.task_store().names() == sorted(set(st_[0]) | {"zz"})
                # a second cut, during the recovery at the next boot, loses nothing either
                if partial == 0.5:
                    reboot_cut_everywhere(name, after_cut, new if got == "new" else old)
        # the save is a temporary file, then a rename (issue 5, section 4)
        assert commit is not None and any(o.startswith("rename ") for o in ops), ops
        outcomes = [s[2] for s in seen]
        assert outcomes.count("old") >= 2 and outcomes.count("new") >= 2, seen
    finally:
        rig_mod.wipe(folder_of(name))


def reboot_cut_everywhere(name, files, want):
    """Boot on `files` with a cut at every operation of the boot (recovery renames and removes),
    then boot plainly: the state is still `want`."""
    write_files(name, files)
    probe = boot(name, fs_class(armed=True))
    n = len(probe.fs.ops)
    for j in range(1, n + 1):
        write_files(name, files)
        with pytest.raises(PowerCut):
            boot(name, fs_class(armed=True, crash_at=j))
        r = boot(name)
        assert_clean_boot(r)
        assert matches(state_of(r), want), (j, state_of(r), want)


# ---------------------------------------------------------------------- corrupt files at boot
WHO = {"tasks.json": "tasks", "servo_cal.json": "calibration", "pose.json": "pose"}
_CAL_ENTRY = '{"angle_a_deg": -90, "pulse_a_us": 500, "angle_b_deg": 90, "pulse_b_us": 2500, ' \
             '"zero_offset_deg": 0, "min_pulse_us": 500, "max_pulse_us": 2500}'
CORRUPT = {
    "tasks.json": [b"", b"{garbage", b"\xff\xfe\x00\x01", b"[1, 2]", b"null", b'"tasks"',
                   b'{"schema": 2, "tasks": {}}', b'{"tasks": {}}', b'{"schema": 1, "tasks": []}',
                   b'{"schema": 1, "tasks": {"a": [1, 2, 3]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, NaN]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, Infinity]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, 1e999]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, "0"]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, true]}}',
                   b'{"schema": 1, "tasks": {"a": {"q": 0}}}',
                   b'{"schema": 1, "tasks": {"bad name!": [0, 0, 0, 0, 0, 0]}}',
                   b'{"schema": 1, "tasks": {"": [0, 0, 0, 0, 0, 0]}}',
                   b'{"schema": 1, "tasks": {"a": [0, 0, 0, 0, 0, 0]}'],
    "servo_cal.json": [b"", b"{garbage", b"\x00\x00\x00", b"[]", b"null", b'{"q3": 5}', b'{"q3": []}',
                       b'{"q3": null}', b'{"q3": {}}', b'{"q3": {"angle_a_deg": "x"}}',
                       ('{"q3": %s}' % _CAL_ENTRY.replace('"pulse_b_us": 2500', '"pulse_b_us": 500')).encode(),
                       ('{"q3": %s}' % _CAL_ENTRY.replace('"pulse_a_us": 500', '"pulse_a_us": NaN')).encode(),
                       ('{"q3": %s}' % _CAL_ENTRY.replace('"zero_offset_deg": 0', '"zero_offset_deg": 120')).encode(),
                       ('{"q3": %s}' % _CAL_ENTRY.replace('"max_pulse_us": 2500', '"max_pulse_us": 9000')).encode(),
                       ('{"zz": {"angle_a_deg": 1}, "q3": %s}' % _CAL_ENTRY).encode(),
                       ('{"q3": %s' % _CAL_ENTRY).encode()],
    "pose.json": [b"", b"{garbage", b"\xc3\x28", b"[]", b"null", b"{}", b'{"q": [1, 2, 3]}',
                  b'{"q": [0, 0, 0, 0, 0, NaN]}', b'{"q": "abcdef"}', b'{"q": [0, 0, 0, 0, 0, true]}',
                  b'{"q": [0, 0, 0, 0, 0, null]}', b'{"q": {"0": 1}}', b'{"q": [0, 0, 0, 0, 0, 0, 0]}',
                  b'{"q": [0, 0, 0, 0, 0, 0]'],
}
CORRUPT_CASES = [(f, c) for f in FILES for c in CORRUPT[f]]


def defaults_for(fname, before):
    tasks, cal, pose = before
    if fname == "tasks.json":
        return {}, cal, pose
    if fname == "servo_cal.json":
        return tasks, default_cal(), pose
    return tasks, cal, (0.0,) * 6


def assert_reported_and_set_aside(r, fname, content, out):
    msgs = [s for s in out if s.startswith("[MSG:%s:" % WHO[fname])]
    assert len(msgs) == 1, out
    assert fname in msgs[0] and "kept as %s.bad" % fname in msgs[0], msgs
    names = r.fs.listdir()
    assert fname + ".bad" in names and fname not in names, names
    with open(r.folder + "/" + fname + ".bad", "rb") as f:
        assert f.read() == content
    assert not [n for n in names if n.endswith(".tmp")], names


@pytest.mark.parametrize("fname,content", CORRUPT_CASES,
                         ids=["%s-%d" % (f, CORRUPT[f].index(c)) for f, c in CORRUPT_CASES])
def test_a_corrupt_file_is_reported_kept_aside_and_defaults_used(fname, content):
    name = unique("cr_corrupt")
    files = image("full")
    before = expected_before(files)
    files[fname] = content
    try:
        write_files(name, files)
        r = boot(name)
        out = r.take()
        assert_reported_and_set_aside(r, fname, content, out)
        # the other files still load; the broken one's defaults are used
        assert matches(state_of(r), defaults_for(fname, before)), (state_of(r), defaults_for(fname, before))
        assert not [s for s in out if s.startswith("[MSG:") and WHO[fname] not in s and "RobotWorks" not in s], out
        assert r.cmd("FK 0 0 0 0 0 0")[-1] == "ok"
        # the next boot reads nothing corrupt: the .bad file is kept, never read again
        r.cycles(5)
        if fname == "tasks.json":
            assert r.cmd("TASK SAVE n") == ["ok"]
        elif fname == "servo_cal.json":
            assert r.cmd("CAL SAVE") == ["ok"]
        r2 = boot(name)
        out2 = r2.take()
        assert not [s for s in out2 if s.startswith("[MSG:%s:" % WHO[fname])], out2
        assert fname + ".bad" in r2.fs.listdir()
        if fname == "tasks.json":
            assert r2.app.task_store().names() == ["n"]
        # a second corrupt file replaces the first .bad
        files2 = read_files(name)
        files2[fname] = b"{second"
        write_files(name, files2)
        r3 = boot(name)
        out3 = r3.take()
        assert_reported_and_set_aside(r3, fname, b"{second", out3)
    finally:
        rig_mod.wipe(folder_of(name))


def test_a_torn_file_at_every_length_is_reported_and_defaults_used():
    """A file cut short (a write that the power cut ended, a sector lost) at every length."""
    name = unique("cr_torn")
    full = image("full")
    before = expected_before(full)
    try:
        for fname in FILES:
            data = full[fname]
            step = 1 if len(data) < 200 else 7
            for n in list(range(0, len(data), step)) + [len(data) - 1]:
                files = dict(full)
                files[fname] = data[:n]
                write_files(name, files)
                r = boot(name)
                out = r.take()
                assert_reported_and_set_aside(r, fname, data[:n], out)
                assert matches(state_of(r), defaults_for(fname, before)), (fname, n)
    finally:
        rig_mod.wipe(folder_of(name))


def test_a_pose_outside_the_limits_is_reported_and_q0_used():
    name = unique("cr_pose_lim")
    files = image("full")
    files["pose.json"] = b'{"q": [0, 40, 0, 0, 0, 0]}'          # l2 = 40 mm: beyond its 22 mm
    try:
        write_files(name, files)
        r = boot(name)
        out = r.take()
        assert [s for s in out if s.startswith("[MSG:pose:") and "outside the limits" in s], out
        assert r.app.q_cmd == (0.0,) * 6
    finally:
        rig_mod.wipe(folder_of(name))


def _paths(obj, path=()):
    yield path
    if isinstance(obj, dict):
        for k in obj:
            yield from _paths(obj[k], path + (k,))
    elif isinstance(obj, list):
        for i in range(len(obj)):
            yield from _paths(obj[i], path + (i,))


def _mutate(data, edits):
    b = bytearray(data)
    for pos, val in edits:
        if b:
            b[pos % len(b)] = val
    return bytes(b)


@st.composite
def file_contents(draw, fname):
    base = image("full")[fname]
    kind = draw(st.sampled_from(["bytes", "json", "edited", "edited", "mutated", "mutated"]))
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    leaf = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 6, 10 ** 6), st.integers(-10 ** 400, 10 ** 400),
                     st.floats(allow_nan=True, allow_infinity=True), st.floats(-3000, 3000), st.text(max_size=8))
    val = st.recursive(leaf, lambda ch: st.lists(ch, max_size=7) | st.dictionaries(
        st.sampled_from(["schema", "tasks", "q", "a", "q3", "q4", "pulse_a_us", "min_pulse_us"]) | st.text(max_size=4),
        ch, max_size=5), max_leaves=20)
    if kind == "json":
        return json.dumps(draw(val)).encode()
    if kind == "edited":                     # the real file with one value (or list, or object) replaced
        obj = json.loads(base)
        paths = list(_paths(obj))
        path = draw(st.sampled_from(paths))
        new = draw(st.one_of(leaf, val))
        if not path:
            return json.dumps(new).encode()
        node = obj
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = new
        return json.dumps(obj).encode()
    edits = draw(st.lists(st.tuples(st.integers(0, 10 ** 4),
                                    st.sampled_from(b'0123456789.-+eE",:{}[] naNtrufl\x00\xff')),
                          min_size=1, max_size=3))
    return _mutate(base, edits)


@pytest.mark.parametrize("fname", FILES)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_any_file_content_boots_reported_or_loaded(fname, data):
    content = data.draw(file_contents(fname))
    name = unique("cr_fuzz")
    files = image("full")
    before = expected_before(files)
    files[fname] = content
    try:
        write_files(name, files)
        r = boot(name)
        out = r.take()
        reported = [s for s in out if s.startswith("[MSG:%s:" % WHO[fname])]
        names = r.fs.listdir()
        event("reported and set aside" if reported and fname + ".bad" in names else
              "reported, kept" if reported else "accepted")
        if reported and fname + ".bad" in names:
            assert_reported_and_set_aside(r, fname, content, out)
            assert matches(state_of(r), defaults_for(fname, before))
        elif reported:           # a readable pose outside the limits: q = 0, the file stays
            assert fname == "pose.json" and "outside the limits" in reported[0], reported
            assert r.app.q_cmd == (0.0,) * 6 and fname in names
        else:                    # accepted: what the file says is what the firmware has
            obj = json.loads(content)
            tasks, cal, pose = state_of(r)
            if fname == "tasks.json":
                assert tasks == dict((n, [float(v) for v in q]) for n, q in obj["tasks"].items())
            elif fname == "servo_cal.json":
                for n in cal:
                    want = obj[n] if n in obj else default_cal()[n]    # the file over the params
                    assert cal[n] == dict((k, float(want[k])) for k in cal[n]), (n, cal[n], want)
            else:
                assert near(pose, obj["q"], 1e-9), (pose, obj)
        assert r.cmd("FK 0 0 0 0 0 0")[-1] == "ok"
    finally:
        rig_mod.wipe(folder_of(name))


# ---------------------------------------------------------------------- bugs this file found (fixed)
def test_a_saved_pose_the_saved_calibration_cannot_reach_does_not_break_the_boot():
    name = unique("cr_cal_pose")
    try:
        write_files(name, {})
        r = boot(name)
        assert r.cmd("CAL q4 -10 500 10 2500") == ["ok"]
        assert r.cmd("CAL SAVE") == ["ok"]
        assert r.cmd("CAL q4 -90 500 90 2500") == ["ok"]
        assert r.cmd("MOVEJ 10 5 0 30 20 0") == ["ok"]
        r.wait_idle(20)
        r.cycles(10)
        assert json.loads(read_files(name)["pose.json"])["q"][3] == 30.0
        r2 = boot(name)
        out = r2.take()
        assert [s for s in out if s.startswith("[MSG:pose") or s.startswith("[MSG:calibration")], out
        assert r2.cmd("FK 0 0 0 0 0 0")[-1] == "ok"
    finally:
        rig_mod.wipe(folder_of(name))


def test_a_pose_file_with_a_huge_integer_is_reported_not_a_crash():
    name = unique("cr_bigint_pose")
    files = image("full")
    files["pose.json"] = ('{"q": [1%s, 0, 0, 0, 0, 0]}' % ("0" * 400)).encode()
    try:
        write_files(name, files)
        r = boot(name)
        assert_reported_and_set_aside(r, "pose.json", files["pose.json"], r.take())
    finally:
        rig_mod.wipe(folder_of(name))


def test_a_task_file_with_a_huge_integer_is_reported_at_boot():
    name = unique("cr_bigint_task")
    files = image("full")
    files["tasks.json"] = ('{"schema": 1, "tasks": {"a": [1%s, 0, 0, 0, 0, 0]}}' % ("0" * 400)).encode()
    try:
        write_files(name, files)
        r = boot(name)
        out = r.take()
        assert r.cmd("TASK LIST")[-1] == "ok"
        assert_reported_and_set_aside(r, "tasks.json", files["tasks.json"], out)
    finally:
        rig_mod.wipe(folder_of(name))


# ---------------------------------------------------------------------- work offsets (wcs.json)
WCS_OLD = "G10 L2 P1 X1.25 Y-2 Z3 A4 B5 C6"
WCS_NEW = "G10 L2 P2 X-7.5 Y8"


def wcs_rows(r):
    """G54..G59, G28, G30 as the booted firmware has them."""
    return [r.app.gcode.wcs.row(k) for k in range(8)]


def wcs_image(which):
    """The flash with tasks, calibration and pose ('full'), plus wcs.json with WCS_OLD ('old')."""
    files = image("full")
    if which == "old":
        name = unique("cr_wcs_image")
        write_files(name, files)
        r = boot(name)
        try:
            assert r.cmd(WCS_OLD) == ["ok"]
            files = read_files(name)
        finally:
            r.close()
        assert "wcs.json" in files
    return files


def assert_wcs_clean(r):
    out = assert_clean_boot(r)
    assert not [s for s in out if s.startswith("[MSG:wcs")], out


@pytest.mark.parametrize("fat,which", [(False, "old"), (True, "old"), (False, "none"), (True, "none")],
                         ids=["lfs-old", "fat-old", "lfs-none", "fat-none"])
def test_a_reset_at_every_step_of_an_offset_save_keeps_the_old_or_the_new(fat, which):
    """G10 writes wcs.json (temporary file + rename) before the offsets take effect: a power
    cut at any operation of that save leaves the old offsets or the new ones, whole."""
    name = unique("cr_wcs_%s_%s" % ("fat" if fat else "lfs", which))
    files = wcs_image(which)
    try:
        write_files(name, files)
        r = boot(name)
        old = wcs_rows(r)
        r.close()
        new = [list(row) for row in old]
        new[1][0], new[1][1] = -7.5, 8.0
        # the save without a cut: its operations
        write_files(name, files)
        r = boot(name, fs_class(fat=fat))
        r.take()
        r.fs.ops = []
        r.fs.armed = True
        assert r.cmd(WCS_NEW) == ["ok"]
        ops = list(r.fs.ops)
        commit = committed_at(ops, files)
        assert commit is not None and ops[0].startswith("open wcs.json.tmp"), ops
        r2 = boot(name)
        assert_wcs_clean(r2)
        assert wcs_rows(r2) == new
        seen = []
        for partial in (0.0, 0.5):
            for k in range(1, len(ops) + 1):
                write_files(name, files)
                r = boot(name, fs_class(fat=fat, partial=partial, crash_at=k))
                r.take()
                r.fs.ops = []
                r.fs.armed = True
                with pytest.raises(PowerCut):
                    r.cmd(WCS_NEW)
                after_cut = read_files(name)
                r2 = boot(name)
                assert_wcs_clean(r2)
                got = wcs_rows(r2)
                assert got == old or got == new, (k, ops[k - 1], got)
                seen.append("new" if got == new else "old")
                assert seen[-1] == ("new" if k > commit else "old"), (k, ops[k - 1], seen[-1], commit, ops)
                assert matches(state_of(r2), expected_before(files)), "the other files are untouched"
                # a second cut, during the recovery at the next boot, loses nothing either
                if partial == 0.5:
                    write_files(name, after_cut)
                    probe = boot(name, fs_class(armed=True))
                    for j in range(1, len(probe.fs.ops) + 1):
                        write_files(name, after_cut)
                        with pytest.raises(PowerCut):
                            boot(name, fs_class(armed=True, crash_at=j))
                        r3 = boot(name)
                        assert_wcs_clean(r3)
                        assert wcs_rows(r3) == (new if seen[-1] == "new" else old), j
        assert seen.count("old") >= 2 and seen.count("new") >= 2, seen
        print("\n%d operations, outcomes per cut: %s" % (len(ops), " ".join(seen)))
    finally:
        rig_mod.wipe(folder_of(name))


@pytest.mark.parametrize("content", [b"", b"{garbage", b"[]", b"null", b'{"G54": [1, 2, 3]}',
                                     b'{"G54": [0, 0, 0, 0, 0, NaN]}', b'{"G54": [0, 0, 0, 0, 0, 1e999]}',
                                     b'{"G54": [0, 0, 0, 0, 0, 2e6]}', b'{"G54": [0, 0, 0, 0, 0, true]}',
                                     b'{"G92": [0, 0, 0, 0, 0, 0]}', b'{"G54": {"x": 1}}', b'{"G54": [0, 0, 0, 0, 0, 0]'],
                         ids=lambda c: c.decode("latin-1")[:24])
def test_a_corrupt_offsets_file_is_reported_kept_aside_and_zeros_used(content):
    name = unique("cr_wcs_corrupt")
    files = wcs_image("old")
    files["wcs.json"] = content
    try:
        write_files(name, files)
        r = boot(name)
        out = r.take()
        msgs = [s for s in out if s.startswith("[MSG:wcs:")]
        assert len(msgs) == 1 and "kept as wcs.json.bad" in msgs[0], out
        assert "wcs.json.bad" in r.fs.listdir() and "wcs.json" not in r.fs.listdir()
        rows = wcs_rows(r)
        assert rows[:6] == [[0.0] * 6] * 6, rows
        assert matches(state_of(r), expected_before(files)), "the other files still load"
        assert r.cmd("G10 L2 P1 X1") == ["ok"]          # and the next save works
        assert wcs_rows(boot(name))[0][0] == 1.0
    finally:
        rig_mod.wipe(folder_of(name))
