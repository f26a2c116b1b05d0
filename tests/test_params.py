"""firmware/params.py: the shipped file validates; every mutation that breaks the schema is
refused with a ParamsError naming the key path, and nothing else ever escapes."""
from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterator
from typing import Any

import params
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

TEXT = (ROOT / "shared_params.json").read_text()
SHIPPED = json.loads(TEXT)
Path_ = tuple  # of str keys and int indices

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------ walking data and schema
def path_str(path: Path_) -> str:
    """The validator's spelling of a key path: joints[2].min, boards.rp2.motor.in1."""
    out = ""
    for k in path:
        if isinstance(k, int):
            out += "[%d]" % k
        else:
            out += ("." if out else "") + k
    return out


def nodes(v: Any, path: Path_ = ()) -> Iterator[tuple[Path_, Any]]:
    """Every node below v (not v itself), depth first."""
    if isinstance(v, dict):
        for k in v:
            yield (*path, k), v[k]
            yield from nodes(v[k], (*path, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield (*path, i), x
            yield from nodes(x, (*path, i))


ALL = [p for p, _ in nodes(SHIPPED)]


def spec_at(path: Path_) -> tuple[Any, bool]:
    """(schema spec of the node at path, True if that node may be absent); spec None: a key
    the schema does not know."""
    spec: Any = params.SCHEMA
    optional = False
    for k in path:
        if isinstance(spec, list):
            spec, optional = spec[0], spec[1] is None
        elif isinstance(spec, dict):
            if "*" in spec:
                spec, optional = spec["*"], True
            elif k in spec:
                spec, optional = spec[k], False
            elif "?" + k in spec:
                spec, optional = spec["?" + k], True
            else:
                return None, True
        else:
            return None, True
    return spec, optional


def get(d: Any, path: Path_) -> Any:
    for k in path:
        d = d[k]
    return d


def deleted(path: Path_) -> dict:
    d = copy.deepcopy(SHIPPED)
    parent = get(d, path[:-1])
    del parent[path[-1]]
    return d


def replaced(path: Path_, value: Any) -> dict:
    d = copy.deepcopy(SHIPPED)
    get(d, path[:-1])[path[-1]] = value
    return d


def _finite_num(v: Any) -> bool:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:     # an int beyond float range: not a usable number
        return False


def fits(value: Any, spec: Any) -> bool | None:
    """False: value can never pass spec; True: it passes the leaf check; None: a container
    of the right kind (its content decides)."""
    if isinstance(spec, dict):
        return None if isinstance(value, dict) else False
    if isinstance(spec, list):
        return None if isinstance(value, list) else False
    if isinstance(spec, tuple):
        return isinstance(value, str) and value in spec
    if spec == "str":
        return isinstance(value, str)
    if spec == "bool":
        return isinstance(value, bool)
    if spec == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if not _finite_num(value):
        return False
    if spec == "pos":
        return value > 0
    if spec == "nonneg":
        return value >= 0
    return True   # "num"


def outcome(d: Any) -> str | None:
    """None if validate accepts d, else the ParamsError message. Any other exception fails."""
    try:
        params.validate(d)
    except params.ParamsError as e:
        return str(e)
    return None


WRONG = [None, True, False, "bogus", "", float("nan"), float("inf"), float("-inf"), [], {},
         1.5, -1, 0, 10 ** 400, [1, 2, 3], {"x": 1}]


# ------------------------------------------------------------------ the shipped file
def test_shipped_file_validates() -> None:
    p = params.load(str(ROOT / "shared_params.json"))
    assert p == SHIPPED
    assert params.loads(TEXT) == SHIPPED
    assert params.validate(copy.deepcopy(SHIPPED)) == SHIPPED


def test_shipped_file_has_no_keys_the_schema_does_not_know() -> None:
    unknown = [path_str(p) for p in ALL if spec_at(p)[0] is None]
    assert not unknown, unknown


def test_error_type_is_a_value_error() -> None:
    assert issubclass(params.ParamsError, ValueError)


# ------------------------------------------------------------------ exhaustive single mutations
@pytest.mark.parametrize("path", ALL, ids=path_str)
def test_delete_any_key(path: Path_) -> None:
    """A required key or a fixed-length list item deleted: refused, the message naming it
    (its path, or for a list the list's path). An optional one: accepted, or refused by a
    rule that names the deleted key (a servo model a joint refers to, a motor pin the
    driver needs)."""
    spec, optional = spec_at(path)
    msg = outcome(deleted(path))
    if isinstance(path[-1], int):
        parent_spec, _ = spec_at(path[:-1])
        if parent_spec[1] is not None:           # a fixed-length list: dh, joints, com_mm
            assert msg is not None and path_str(path[:-1]) in msg, msg
        return
    if not optional:
        assert msg is not None and path_str(path) + ": missing" in msg, msg
    elif msg is not None:
        assert path[-1] in msg, msg


@pytest.mark.parametrize("path", ALL, ids=path_str)
def test_replace_any_node_by_a_wrong_value(path: Path_) -> None:
    """Every node replaced by null, bools, strings, NaN, +-inf, containers, a float for an
    integer, a negative for a positive, a too-large integer: a value the schema rules out
    is refused with the node's path in the message; never another exception type."""
    spec, _ = spec_at(path)
    for value in WRONG:
        msg = outcome(replaced(path, value))
        if fits(value, spec) is False:
            assert msg is not None, f"{path_str(path)} = {value!r} was accepted"
            assert path_str(path) in msg, f"{path_str(path)} = {value!r}: {msg}"


@pytest.mark.parametrize("i", range(6))
def test_joint_min_max_swapped_or_equal(i: int) -> None:
    j = SHIPPED["joints"][i]
    for lo, hi in ((j["max"], j["min"]), (j["min"], j["min"]), (j["max"], j["max"])):
        d = copy.deepcopy(SHIPPED)
        d["joints"][i]["min"], d["joints"][i]["max"] = lo, hi
        msg = outcome(d)
        assert msg is not None and "joints[%d].min" % i in msg, msg


def test_servo_calibration_min_max_pulse_swapped() -> None:
    cal = SHIPPED["servo_calibration"]
    assert sorted(cal) == ["q1", "q3", "q4", "q5", "q6"], sorted(cal)     # every servo calibrated
    for name in cal:
        d = copy.deepcopy(SHIPPED)
        c = d["servo_calibration"][name]
        c["min_pulse_us"], c["max_pulse_us"] = c["max_pulse_us"], c["min_pulse_us"]
        msg = outcome(d)
        assert msg is not None and "servo_calibration.%s" % name in msg, msg


@pytest.mark.parametrize("section", [k for k in SHIPPED if isinstance(SHIPPED[k], dict)])
def test_unknown_key_inside_a_section_is_harmless(section: str) -> None:
    """A key the schema does not know (a typo, a note) never crashes the validator."""
    for value in WRONG:
        d = copy.deepcopy(SHIPPED)
        d[section]["zz_unknown"] = value
        outcome(d)


# ------------------------------------------------------------------ random compound mutations
def _mutation() -> st.SearchStrategy:
    path = st.sampled_from(ALL)
    return st.one_of(
        st.tuples(st.just("del"), path, st.none()),
        st.tuples(st.just("set"), path, st.sampled_from(WRONG)),
        st.tuples(st.just("set"), path, st.one_of(st.integers(), st.floats(), st.text(max_size=5), st.booleans())),
        st.tuples(st.just("swap"), st.integers(0, 5), st.none()),
        st.tuples(st.just("equal"), st.integers(0, 5), st.none()),
    )


def problems(v: Any, spec: Any, path: Path_ = ()) -> list[str]:
    """Paths of the schema violations in v that no cross-check can excuse: a wrong-kind
    value, a required key missing, a list of the wrong length (an independent oracle)."""
    if spec is None:
        return []
    if fits(v, spec) is False:
        return [path_str(path)]
    out: list[str] = []
    if isinstance(spec, dict):
        if "*" in spec:
            if not v:
                return [path_str(path)]
            for k in v:
                out += problems(v[k], spec["*"], (*path, k))
            return out
        for key, sub in spec.items():
            name = key.lstrip("?")
            if name in v:
                out += problems(v[name], sub, (*path, name))
            elif not key.startswith("?"):
                out.append(path_str((*path, name)))
    elif isinstance(spec, list):
        if (spec[1] is None and not v) or (spec[1] is not None and len(v) != spec[1]):
            return [path_str(path)]
        for i, x in enumerate(v):
            out += problems(x, spec[0], (*path, i))
    return out


def min_max_problems(d: Any) -> list[str]:
    out = []
    joints = d.get("joints")
    if isinstance(joints, list):
        for i, j in enumerate(joints):
            if isinstance(j, dict) and _finite_num(j.get("min")) and _finite_num(j.get("max")) \
                    and not j["min"] < j["max"]:
                out.append("joints[%d].min" % i)
    return out


@FUZZ
@given(st.lists(_mutation(), min_size=1, max_size=3))
def test_random_mutations_raise_only_params_error(muts: list) -> None:
    """One to three mutations at once: validate raises ParamsError or accepts. If the result
    certainly breaks the schema it is refused, naming one of the broken paths; if only
    min >= max, it is refused. The mutated dict as JSON text through loads() agrees."""
    d = copy.deepcopy(SHIPPED)
    for kind, where, value in muts:
        if kind in ("swap", "equal"):
            joints = d.get("joints")
            j = joints[where] if isinstance(joints, list) and len(joints) > where else None
            if isinstance(j, dict) and "min" in j and "max" in j:
                if kind == "swap":
                    j["min"], j["max"] = j["max"], j["min"]
                else:
                    j["max"] = j["min"]
            continue
        try:
            parent = get(d, where[:-1])
            parent[where[-1]]
        except (KeyError, IndexError, TypeError):
            continue        # an earlier mutation removed or replaced the way there
        if kind == "del":
            del parent[where[-1]]
        else:
            parent[where[-1]] = value
    msg = outcome(d)
    broken = problems(d, params.SCHEMA)
    event("schema broken" if broken else "refused by a cross-check" if msg else "accepted")
    if broken:
        assert msg is not None, f"accepted although {broken} are broken, after {muts}"
        assert any(b in msg for b in broken), f"{msg!r} names none of {broken}"
    elif min_max_problems(d):
        assert msg is not None, f"accepted with {min_max_problems(d)}, after {muts}"
    text = json.dumps(d)
    try:
        params.loads(text, "fuzz")
    except params.ParamsError as e:
        assert msg is not None and str(e) == "fuzz: " + msg
    else:
        assert msg is None


def test_the_oracle_sees_the_shipped_file_as_clean() -> None:
    assert problems(SHIPPED, params.SCHEMA) == []
    assert min_max_problems(SHIPPED) == []


# ------------------------------------------------------------------ malformed JSON
@pytest.mark.parametrize("text", [
    "", " ", "{", "}", "[", "{\"schema\": 1,}", "{'schema': 1}", "nul", "tru", "\ufeff" + TEXT,
    TEXT[:-2], TEXT + "}", TEXT.replace(":", "=", 1), "[" * 100000, "{\"a\":" * 100000,
    "NaN", "[]", "1", "\"text\"", "null", "{\"schema\": NaN}", TEXT.replace("48.0", "Infinity", 1),
])
def test_malformed_or_wrong_json_text(text: str) -> None:
    with pytest.raises(params.ParamsError) as e:
        params.loads(text, "some.json")
    assert str(e.value).startswith("some.json: ")


@FUZZ
@given(st.integers(0, len(TEXT.rstrip()) - 1))
def test_truncated_file(n: int) -> None:
    with pytest.raises(params.ParamsError):
        params.loads(TEXT[:n])


@FUZZ
@given(st.text(max_size=40))
def test_random_text(text: str) -> None:
    with pytest.raises(params.ParamsError):
        params.loads(text)


@FUZZ
@given(st.integers(0, len(TEXT) - 1), st.characters())
def test_one_character_changed(i: int, ch: str) -> None:
    text = TEXT[:i] + ch + TEXT[i + 1:]
    try:
        params.loads(text)
    except params.ParamsError:
        pass


def test_load_errors_are_params_errors(tmp_path) -> None:
    with pytest.raises(params.ParamsError, match="cannot read"):
        params.load(str(tmp_path / "missing.json"))
    with pytest.raises(params.ParamsError, match="cannot read"):
        params.load(str(tmp_path))
    bad = tmp_path / "bad.json"
    bad.write_bytes(b"\xff\xfe{not json")
    with pytest.raises(params.ParamsError):
        params.load(str(bad))
    with pytest.raises(params.ParamsError, match="top level"):
        params.validate([1, 2])


def test_servo_dead_band_is_bounded() -> None:
    d = copy.deepcopy(SHIPPED)
    d["servo_models"]["MG92B"]["deadband_us"] = 60.0
    msg = outcome(d)
    assert msg is not None and "servo_models.MG92B.deadband_us" in msg and "60" in msg, msg
    d["servo_models"]["MG92B"]["deadband_us"] = -1.0
    msg = outcome(d)
    assert msg is not None and "servo_models.MG92B.deadband_us" in msg, msg
    del d["servo_models"]["MG92B"]["deadband_us"]     # optional: no lead
    assert outcome(d) is None
