"""Property-based tests of the scene reader: any input gives the tool's own
error (SceneError, one line) or a valid plan, never another exception."""
import copy
import math

from hypothesis import HealthCheck, given, settings, strategies as st
import pytest

import scenes
from workflow import SceneError
from workflow.limits import Limits
from workflow.rundir import plan, settings_text
from workflow.scene import _BODY, _DIRECT_MATERIAL, _IMPACT, _NUMERICS, _OUTPUT, \
    _TABLE_MATERIAL, load_scene, parse_scene

BASE = scenes.load()
LIMITS = Limits(max_elements=5000, max_steps=10**9)
FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

KEYS = ([("title",)]
        + [("materials", "aluminium", k) for k in list(_TABLE_MATERIAL) + list(_DIRECT_MATERIAL)]
        + [("bodies", b, k) for b in ("target", "projectile") for k in _BODY]
        + [("impact", k) for k in _IMPACT]
        + [("numerics", k) for k in _NUMERICS]
        + [("output", k) for k in _OUTPUT]
        + [("materials", "aluminium", "colour"), ("bodies", "b\nMasses"), ("extra",),
           ("materials", "x y"), ("bodies", "target")])

SCALARS = st.one_of(
    st.booleans(),
    st.integers(min_value=-2**63, max_value=2**63 - 1),
    st.integers(min_value=-3, max_value=40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-12, max_value=1e4),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 5e-324, 1.7e308, 0.5, 1.0, 2.0]),
    st.text(max_size=30),
    st.sampled_from(["Al", "basalt", "line_of_flight", "given", "nsq", "bin", "auto",
                     "target", "projectile", "aluminium", "ok\nshell id", "${dt}"]))
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4),
                   st.lists(st.integers(min_value=-2, max_value=30), min_size=3, max_size=3),
                   st.dictionaries(st.text(max_size=5), SCALARS, max_size=3))


def _set(data, path, value):
    t = data
    for k in path[:-1]:
        if not isinstance(t.get(k), dict):
            t[k] = {}
        t = t[k]
    t[path[-1]] = value


def _check(data):
    try:
        scene = parse_scene(data, limits=LIMITS)
        materials, placed, snap, num, derived = plan(scene, LIMITS)
    except SceneError as exc:
        text = str(exc)
        assert text and "\n" not in text and "\r" not in text
        return None
    # a valid plan: finite numbers LAMMPS can read, settings of variables only
    assert snap.N <= LIMITS.max_elements
    assert math.isfinite(num.dt) and num.dt > 0 and 1 <= num.nsteps <= LIMITS.max_steps
    lines = [ln for ln in settings_text(scene, num).splitlines() if ln and not ln.startswith("#")]
    assert all(ln.startswith("variable ") and len(ln.split()) >= 4 for ln in lines)
    for ln in lines:
        value = ln.split()[3]
        try:
            assert math.isfinite(float(value))
        except ValueError:
            assert value.isidentifier()
    return num


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=4))
def test_any_edit_of_a_scene_is_refused_or_planned(edits):
    data = copy.deepcopy(BASE)
    for path, value in edits:
        _set(data, path, value)
    _check(data)


@FUZZ
@given(st.lists(st.sampled_from(KEYS), min_size=1, max_size=5))
def test_any_deletion_is_refused_or_planned(paths):
    data = copy.deepcopy(BASE)
    for path in paths:
        t = data
        for k in path[:-1]:
            t = t.get(k, {}) if isinstance(t, dict) else {}
        if isinstance(t, dict):
            t.pop(path[-1], None)
    _check(data)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.one_of(st.binary(max_size=400),
                 st.text(max_size=400).map(lambda s: s.encode("utf-8", "surrogatepass")),
                 st.integers(min_value=0, max_value=2000).map(
                     lambda n: scenes.toml_text(BASE).encode()[:n])))
def test_any_file_is_refused_or_read(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("fuzz") / "scene.toml"
    path.write_bytes(raw)
    try:
        load_scene(path, LIMITS)
    except SceneError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("raw", [
    b"\xff\xfe title = 1", "title = 'x'\n".encode("utf-16"),
    b"a = " + b"[" * 5000 + b"]" * 5000, b"x" * 2_000_000,
    b"[materials.al]\ntable = 'Al'\n" * 3,
])
def test_hostile_files_give_one_line_errors(tmp_path, raw):
    path = tmp_path / "scene.toml"
    path.write_bytes(raw)
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert "\n" not in str(err.value)
