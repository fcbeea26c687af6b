"""A scene is untrusted input: the attacks that once worked are refused, and
nothing in a scene reaches LAMMPS as a command, a data-file section or a path."""
import copy
import json
import os
from pathlib import Path
import subprocess
import sys
import tomllib

import pytest

import commands
from scenes import toml_text
from workflow import SceneError
from rundir.exits import ExitStatus
from workflow.lammps_text import comment
from workflow.rundir import check_out, generate, settings_text
from rundir.state import RunLock
from workflow.scene import parse_scene

REPO = Path(__file__).resolve().parent.parent
SMALL = REPO / "inputs" / "small_test.toml"
with open(SMALL, "rb") as _fh:
    BASE = tomllib.load(_fh)


def scene_with(**top):
    d = copy.deepcopy(BASE)
    d.update(top)
    return d


def renamed_body(old, new):
    d = copy.deepcopy(BASE)
    d["bodies"][new] = d["bodies"].pop(old)
    for role in ("projectile", "target"):
        if d["impact"][role] == old:
            d["impact"][role] = new
    return d


ATTACKS = [
    (scene_with(title="ok\nshell id > /tmp/pwned"), r"^title = .*: must be printable single-line text"),
    (scene_with(title="x\ninclude /etc/passwd"), r"^title = .*single-line"),
    (scene_with(title="x\nvariable dt index 1e-3"), r"^title = .*single-line"),
    (scene_with(title="x\rvariable dt index 1e-3"), r"^title = .*single-line"),
    (scene_with(title="x\u2028shell id"), r"^title = .*single-line"),
    (scene_with(title="y" * 201), r"^title = .*at most 200 characters"),
    (renamed_body("target", "t\n\nMasses\n\n1 99"), r"^bodies: table name = .* must be a name of 1-32 letters"),
    (renamed_body("projectile", "p # x"), r"^bodies: table name = .*must be a name"),
    (renamed_body("projectile", "1p"), r"^bodies: table name = .*starting with a letter"),
]


@pytest.mark.parametrize("data, message", ATTACKS, ids=[f"attack{i}" for i in range(len(ATTACKS))])
def test_attacks_are_refused(data, message):
    with pytest.raises(SceneError, match=message) as err:
        parse_scene(data)
    assert "\n" not in str(err.value)


def test_material_name_is_an_identifier():
    d = copy.deepcopy(BASE)
    d["materials"]["al\nMasses"] = d["materials"].pop("aluminium")
    for b in d["bodies"].values():
        b["material"] = "al\nMasses"
    with pytest.raises(SceneError, match=r"^materials: table name = .*must be a name"):
        parse_scene(d)


def test_a_title_is_a_comment_that_cannot_end_early():
    # A trailing & would join the next line to the comment in LAMMPS; $ and
    # quotes must not be interpreted either: the title is a JSON string.
    text = comment('run $dt "quoted" ${x} &')
    assert text.startswith('"') and text.endswith('"')
    assert comment("é\u00e9") == '"\\u00e9\\u00e9"'


@pytest.mark.lammps
def test_tricky_title_runs_with_the_workflow_time_step(tmp_path):
    title = "a title $dt ${dt} $(v_x) # ; ' \" &"
    scene = tmp_path / "s.toml"
    scene.write_text(toml_text(scene_with(title=title)))
    out = tmp_path / "run"
    gen = generate(scene, out)
    settings = (out / "settings.in").read_text()
    assert settings.splitlines()[0].endswith(json.dumps(title))
    assert f"variable dt              index {gen.numerics.dt!r}" in settings
    first_line = (out / "system.data").read_text().splitlines()[0]
    assert first_line.endswith(json.dumps(title))
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    from workflow.runner import find_driver
    res = subprocess.run([str(find_driver()), "-in", str(out / "impact.in"), "-var", "run_dir",
                          str(out), "-var", "nsteps", "20", "-log", str(out / "log.lammps"),
                          "-nocite"], capture_output=True, text=True, timeout=60, env=env)
    assert res.returncode == 0, res.stdout[-2000:]
    log = (out / "log.lammps").read_text()
    assert f"timestep        {gen.numerics.dt!r}" in log


def test_settings_values_come_from_the_workflow_only():
    scene = parse_scene(scene_with(title="x"))
    from workflow.rundir import plan
    num = plan(scene)[3]
    lines = [ln for ln in settings_text(scene, num).splitlines() if ln and not ln.startswith("#")]
    assert all(ln.startswith("variable ") for ln in lines)
    assert len({ln.split()[1] for ln in lines}) == len(lines)


# ---------------------------------------------------------------- --out
@pytest.mark.parametrize("out, message", [
    ("/", "filesystem root"),
    (str(REPO / "inputs"), "inside the source tree"),
    (str(REPO), "inside the source tree"),
    (str(REPO / "workflow" / "x"), "inside the source tree"),
    ("/tmp/new\nline/run", "newline, tab or other control character"),
    ("/tmp/tab\tx", "newline, tab or other control character"),
])
def test_bad_output_directories_are_refused(out, message):
    with pytest.raises(SceneError, match=message):
        check_out(out)


@pytest.mark.lammps
def test_a_run_under_any_printable_path(tmp_path):
    """A space, quotes, $, #, & and non-ASCII letters in --out: LAMMPS runs
    in the directory and sees only names relative to it; the analysis
    follows."""
    out = tmp_path / "my runs 'läuft' \"x\" $HOME #1 & ;" / "run"
    res = commands.workflow("run", SMALL, "--out", out, "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert json.loads((out / "run.json").read_text())["state"] == "complete"
    assert json.loads((out / "summary.json").read_text())["n_fragments"] > 0
    assert str(out) not in (out / "log.lammps").read_text()


def test_results_inside_the_repository_are_allowed():
    assert check_out(REPO / "results" / "x") == REPO / "results" / "x"


def test_force_into_the_source_tree_deletes_nothing():
    before = (REPO / "inputs" / "impact.in").read_bytes()
    res = commands.workflow("generate", SMALL, "--out", REPO / "inputs", "--force")
    assert res.returncode == ExitStatus.INVALID_INPUT
    assert "inside the source tree" in res.stderr and len(res.stderr.splitlines()) == 1
    assert (REPO / "inputs" / "impact.in").read_bytes() == before


def test_force_removes_every_earlier_output_and_nothing_else(tmp_path):
    out = tmp_path / "run"
    generate(SMALL, out)
    stale = ["fragments.csv", "summary.json", "checks.json", "sheet.png", "run.json",
             "final.restart", "checkpoint.100.restart", "checkpoint.200.restart.part",
             ".derived.json.abc.tmp"]
    for name in stale:
        (out / name).write_text("old")
    (out / "partial").mkdir()
    (out / "partial" / "summary.json").write_text("old")
    (out / "my_notes.txt").write_text("mine")
    with pytest.raises(SceneError, match="already holds a run"):
        generate(SMALL, out)
    generate(SMALL, out, force=True)
    for name in stale + ["partial"]:
        assert not (out / name).exists(), name
    assert (out / "my_notes.txt").read_text() == "mine"
    assert (out / "system.data").exists()


def test_a_locked_directory_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    with RunLock(out):
        res = subprocess.run([sys.executable, "-m", "workflow", "generate", str(SMALL),
                              "--out", str(out)], cwd=REPO, capture_output=True, text=True,
                             timeout=60)
    assert res.returncode == ExitStatus.BUSY, res.stderr
    assert "another run is writing this directory" in res.stderr
    assert not (out / "system.data").exists()
