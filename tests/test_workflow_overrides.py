"""--set KEY=VALUE: parsing, applying to the raw scene, validation as the
scene file's, and the errors (one line naming the key and the range)."""
import json
from pathlib import Path

import pytest

import commands
from workflow.errors import SceneError
from workflow.overrides import (apply_overrides, parse_key, parse_override, parse_overrides,
                                scene_data, scene_with_overrides)

REPO = Path(__file__).resolve().parent.parent
SMALL = REPO / "inputs" / "small_test.toml"


@pytest.mark.parametrize("text, key, value", [
    ("impact.speed=5000", ("impact", "speed"), 5000),
    ("impact.speed = 5e3", ("impact", "speed"), 5000.0),
    ("numerics.seed=3", ("numerics", "seed"), 3),
    ("bodies.target.elements=[10,10,10]", ("bodies", "target", "elements"), [10, 10, 10]),
    ("numerics.auto_stop=false", ("numerics", "auto_stop"), False),
    ("numerics.neighbor_style=nsq", ("numerics", "neighbor_style"), "nsq"),
    ('title="two words"', ("title",), "two words"),
    ("output={thermo_interval=1e-6}", ("output",), {"thermo_interval": 1e-6}),
])
def test_parse_every_kind(text, key, value):
    parts, v = parse_override(text)
    assert parts == key and v == value and type(v) is type(value)


@pytest.mark.parametrize("text, words", [
    ("impact.speed", "give KEY=VALUE"),
    ("impact.speed=", "no value"),
    ("impact..speed=1", "not a dotted scene key"),
    ("1impact.speed=1", "not a dotted scene key"),
    ("impact.sp eed=1", "not a dotted scene key"),
    ("a.b.c.d.e.f.g.h.i=1", "not a dotted scene key"),
    ("title=two words", "must be a TOML value"),
    ("impact.speed=[1, 2", "must be a TOML value"),
    ("title=a\tb", "printable"),
])
def test_parse_errors(text, words):
    with pytest.raises(SceneError) as err:
        parse_override(text)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_same_key_twice():
    with pytest.raises(SceneError, match="given twice"):
        parse_overrides(["impact.speed=1", "impact.speed=2"])


def test_apply_creates_tables_and_copies():
    data = {"impact": {"speed": 1.0}}
    out = apply_overrides(data, [(("impact", "speed"), 2.0), (("output", "thermo_interval"), 1e-6)])
    assert out == {"impact": {"speed": 2.0}, "output": {"thermo_interval": 1e-6}}
    assert data == {"impact": {"speed": 1.0}}          # the input is left alone
    with pytest.raises(SceneError, match="impact.speed is a value"):
        apply_overrides(data, [(("impact", "speed", "x"), 1)])
    with pytest.raises(SceneError, match="is a table"):
        apply_overrides(data, [(("impact",), 3)])


def test_overrides_validated_as_the_scene():
    data, text, scene = scene_data(SMALL)
    s = scene_with_overrides(data, parse_overrides([
        "impact.speed=5000", "numerics.seed=3", "bodies.target.elements=[10,10,10]",
        "numerics.neighbor_style=nsq"]), source=text)
    assert s.impact.speed == 5000 and s.numerics.seed == 3
    assert s.bodies["target"].elements == (10, 10, 10) and s.numerics.neighbor_style == "nsq"
    assert s.source.startswith("# with overrides: ") and "impact.speed=5000" in s.source
    unchanged = scene_with_overrides(data, [], source=text)
    assert unchanged.source == text == scene.source
    for sets, words in [
            (["impact.speed=-5"], "impact.speed = -5.0: must be in (0, 1e+06]"),
            (["numerics.seed=-1"], "numerics.seed = -1: must be an integer in [0, 2147483647]"),
            (["bodies.target.elements=[0,1,1]"], "bodies.target.elements[0] = 0: must be an integer >= 1"),
            (["numerics.sede=3"], "numerics: unknown key(s) sede"),
            (["numerics.neighbor_style=fast"], "numerics.neighbor_style = 'fast': must be one of"),
            (["impact.target=moon"], "impact.target = 'moon': must name a table under [bodies]"),
            (["numerics.auto_stop=1"], "numerics.auto_stop = 1: must be true or false"),
            (["impact.speed=inf"], "impact.speed = inf: must be finite")]:
        with pytest.raises(SceneError) as err:
            scene_with_overrides(data, parse_overrides(sets), source=text)
        assert words in str(err.value), str(err.value)


def _cli(*args):
    return commands.workflow(*args)


def test_generate_with_set(tmp_path):
    out = tmp_path / "run"
    res = _cli("generate", SMALL, "--out", out, "--set", "impact.speed=5000",
               "--set", "numerics.seed=3", "--set", "bodies.target.elements=[4,5,6]")
    assert res.returncode == 0, res.stderr
    derived = json.loads((out / "derived.json").read_text())
    assert derived["impact"]["speed"] == 5000 and derived["seed"] == 3
    assert derived["bodies"]["target"]["elements"] == [4, 5, 6]
    assert derived["bodies"]["target"]["count"] == 120
    text = (out / "scene.toml").read_text()
    assert text.startswith("# with overrides:")
    # the run directory's scene.toml is the scene that ran
    again = _cli("generate", out / "scene.toml", "--out", tmp_path / "again")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "again" / "system.data").read_text() == (out / "system.data").read_text()


@pytest.mark.parametrize("args, words", [
    (["--set", "impact.speed=-1"], "impact.speed = -1.0: must be in (0, 1e+06]"),
    (["--set", "impact.speed"], "give KEY=VALUE"),
    (["--set", "bodies.target.elements=[1,2]"], "bodies.target.elements = [1, 2]: must be a list of 3 integers"),
    (["--set", "output.checkpoint_wall_time=-1"], "output.checkpoint_wall_time = -1.0: must be in [0, 1e+06]"),
])
def test_cli_errors_one_line(tmp_path, args, words):
    res = _cli("generate", SMALL, "--out", tmp_path / "x", *args)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and words in res.stderr, res.stderr
    assert not (tmp_path / "x").exists()


def test_parse_key():
    assert parse_key("bodies.target.elements") == ("bodies", "target", "elements")
    with pytest.raises(SceneError, match="--axis"):
        parse_key("impact/speed", "--axis")
