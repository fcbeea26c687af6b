"""A run directory is untrusted input, as a scene is: resume runs only what
the tool generates from the directory's own scene.toml, writes through no
symbolic link, takes no number from run.json on trust, and refuses a bad
--extend before anything is cut (issue 21)."""
import json
import os
from pathlib import Path
import shutil

import numpy as np
import pytest

from commands import workflow
import scenes
from rundir import RunDir
from rundir.exits import ExitStatus
from rundir.state import read_state

pytestmark = [pytest.mark.lammps]


def contents(d):
    """Every file of ``d`` with its bytes (links as their targets' names),
    but the lock, which names the last process that held it."""
    out = {}
    for p in sorted(Path(d).rglob("*")):
        if p.name == ".lock":
            continue
        if p.is_symlink():
            out[p.name] = ("link", os.readlink(p))
        elif p.is_file():
            out[p.name] = p.read_bytes()
    return out


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished run of the small scene, without auto-stop."""
    top = tmp_path_factory.mktemp("finished")
    scene = scenes.write(top / "s.toml", scenes.edited(scenes.load(), **{"numerics.auto_stop": False}))
    out = top / "run"
    res = workflow("run", scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture
def run(finished, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(finished, copy, symlinks=True)
    return copy


@pytest.mark.parametrize("name", ["impact.in", "settings.in"])
def test_a_shell_line_added_to_the_deck_never_runs(run, tmp_path, name):
    marker = tmp_path / "pwned"
    with open(run / name, "a") as fh:
        fh.write(f"shell touch {marker}\n")
    before = contents(run)
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT, res.stdout + res.stderr
    assert res.stderr.count("\n") == 1 and f"{run / name}: not what scene.toml generates" in res.stderr
    assert not marker.exists()
    assert contents(run) == before       # nothing cut, renamed or written


def test_an_edited_scene_is_generated_again_and_then_differs(run):
    text = (run / "scene.toml").read_text()
    (run / "scene.toml").write_text(text.replace("speed = ", "speed = 1", 1))
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT
    assert "not what scene.toml generates" in res.stderr


@pytest.mark.parametrize("name", ["thermo.txt", "breaks.txt", "dump.atoms", "log.lammps"])
def test_no_write_through_a_symbolic_link(run, tmp_path, name):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me\n")
    (run / name).unlink()
    (run / name).symlink_to(outside)
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT
    assert f"{run / name}: a symbolic link" in res.stderr
    assert outside.read_text() == "keep me\n"


@pytest.mark.parametrize("extend", ["40", "1e300"])
def test_an_extend_beyond_the_limits_is_refused_before_anything_is_cut(run, extend):
    before = contents(run)
    res = workflow("resume", run, "--extend", extend, "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT, res.stdout + res.stderr
    assert res.stderr.startswith(f"error: --extend {float(extend):g}: must be in (0, ")
    assert contents(run) == before
    assert RunDir(run).state()["state"] == "complete"


@pytest.mark.parametrize("field, value", [("steps", "many"), ("steps", -5), ("steps", [1]),
                                          ("state", "done"), ("segments", "x"),
                                          ("segments", [1, 2])])
def test_an_odd_run_json_field_is_named(run, field, value):
    info = json.loads((run / "run.json").read_text())
    info[field] = value
    (run / "run.json").write_text(json.dumps(info))
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT, res.stdout + res.stderr
    assert res.stderr.count("\n") == 1 and "run.json" in res.stderr and field in res.stderr
    assert "internal error" not in res.stderr


def test_the_time_step_comes_from_the_scene_not_from_run_json(run):
    derived_dt = RunDir(run).derived().numerics.dt
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, dt=1e-3, nsteps_planned=7)))
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    after = RunDir(run).state()
    assert after["state"] == "complete" and after["dt"] == derived_dt
    thermo = RunDir(run).thermo()
    assert thermo["time_s"].iloc[-1] == pytest.approx(thermo["step"].iloc[-1] * derived_dt, rel=1e-12)
    # one header: LAMMPS writes its title again on appending, the runner keeps the first
    assert [ln for ln in (run / "thermo.txt").read_text().splitlines() if ln.startswith("#")] == [
        "# step time_s ke_J pe_J etotal_J bonds_left bonds_broken"]


def test_a_run_moved_to_an_odd_path_resumes_there(finished, tmp_path):
    """Killed, then moved under a path with a space, quotes, $, # and
    non-ASCII letters: resume continues it there to the same end as the
    uninterrupted run, and every checkpoint keeps its name (they were once
    renamed '.unreadable'; LAMMPS sees only names relative to the run)."""
    moved = tmp_path / "my runs 'ü' \"x\" $HOME #1 & ;" / "run"
    shutil.copytree(finished, moved, symlinks=True)
    info = json.loads((moved / "run.json").read_text())
    (moved / "run.json").write_text(json.dumps(dict(info, state="killed", detail="test")))
    (moved / "final.restart").unlink()
    last = max(RunDir(moved).checkpoints())[1].name
    res = workflow("resume", moved, "--no-analysis")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"from step {last.split('.')[1]} ({last})" in res.stdout    # from the last checkpoint
    assert read_state(moved)["state"] == "complete"
    assert not list(moved.glob("*.unreadable"))
    # the uninterrupted run's end, not to the bit: a restart sums in another
    # order (docs/reproducibility.md); here 2e-7 m, 1e-5 l0, 50 steps on
    resumed, whole = RunDir(moved).atom_dump(), RunDir(finished).atom_dump()
    assert resumed.steps.tolist() == whole.steps.tolist()
    np.testing.assert_allclose(resumed.frame(-1)[0], whole.frame(-1)[0], rtol=0, atol=1e-6)


def test_a_checkpoint_of_another_run_or_step_is_refused_before_anything_is_cut(run):
    """A checkpoint LAMMPS reads but whose step (or element count) is not
    what its name and the scene say: here the one of step 900 renamed as
    the last, as a checkpoint of another run would be."""
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, state="killed", detail="test")))
    (run / "final.restart").unlink()
    (earlier, a), (last, b) = sorted(RunDir(run).checkpoints())[-2:]
    os.replace(a, b)
    before = contents(run)
    res = workflow("resume", run, "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT, res.stdout + res.stderr
    assert f"{b.name}: holds 207 elements at step {earlier}, not this run's 207 at step {last}" \
        in res.stderr and res.stderr.count("\n") == 1
    assert contents(run) == before
    # a finished run's final.restart, likewise, before --extend
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, state="complete")))
    shutil.copy(b, run / "final.restart")
    res = workflow("resume", run, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT and "final.restart holds 207 elements" in res.stderr


def test_a_checkpoint_under_an_odd_path_reads(finished, tmp_path):
    from workflow.runner import restart_readable
    odd = tmp_path / "a b 'c' $d"
    odd.mkdir()
    step, path = RunDir(finished).checkpoints()[-1]
    shutil.copy(path, odd / path.name)
    assert restart_readable(odd / path.name)


def test_only_lammps_judges_a_checkpoint(finished, tmp_path):
    """A checkpoint is unreadable when LAMMPS says so (its ERROR line); a
    check that ends without LAMMPS's word (here a driver that exits 1
    silently, as when MPI fails to start on a loaded machine) says nothing
    of the file: an error, and the resume renames nothing."""
    from workflow.errors import EnvironmentProblem
    from workflow.runner import restart_contents
    step, path = RunDir(finished).checkpoints()[-1]
    good = tmp_path / path.name
    shutil.copy(path, good)
    assert restart_contents(good) == (207, step)
    cut = tmp_path / "checkpoint.1.restart"
    cut.write_bytes(good.read_bytes()[:5000])
    assert restart_contents(cut) is None
    with pytest.raises(EnvironmentProblem, match="could not check this checkpoint .exit status 1"):
        restart_contents(good, driver="/bin/false")
    run = tmp_path / "run"
    shutil.copytree(finished, run, symlinks=True)
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, state="killed")))
    names = sorted(p.name for p in run.iterdir())
    from workflow.resume import plan_resume
    with pytest.raises(EnvironmentProblem):
        plan_resume(run, driver="/bin/false")
    assert sorted(p.name for p in run.iterdir()) == names


def test_a_run_killed_before_its_first_checkpoint_runs_again_from_step_0(finished, tmp_path):
    """Nothing to resume from: the run starts again in its directory and
    ends with the outputs of the uninterrupted run (same data, seed and
    binary: the same steps and breaks)."""
    run = tmp_path / "run"
    shutil.copytree(finished, run, symlinks=True)
    for _, path in RunDir(run).checkpoints():
        path.unlink()
    (run / "final.restart").unlink()
    thermo = (run / "thermo.txt").read_text().splitlines()
    (run / "thermo.txt").write_text("\n".join(thermo[:len(thermo) // 3]) + "\n")    # killed early
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, state="killed", detail="test", checkpoints=[])))
    res = workflow("resume", run, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert "no checkpoint: from the start" in res.stdout
    after = RunDir(run).state()
    assert after["state"] == "complete" and after["segments"][-1]["kind"] == "restart"
    for name in ("thermo.txt", "breaks.txt"):
        assert (run / name).read_bytes() == (finished / name).read_bytes(), name
    assert (run / "log.1.lammps").exists()


def test_undo_of_a_resume_restores_every_byte_even_after_an_interrupted_restore(tmp_path):
    """ResumeUndo on a directory written by hand: cut, log kept, a failed
    segment's writes, then a restore cut short after the log was renamed
    back; the next resume's recover() finishes it, every byte as before."""
    from workflow.resume import ResumeUndo
    d = tmp_path / "run"
    d.mkdir()
    thermo = "# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n" + "".join(
        f"{s} {s}e-8 1 0 1 10 0\n" for s in (0, 100, 200, 300))
    files_before = {"thermo.txt": thermo.encode(), "run.json": b'{"state": "killed"}\n',
                    "log.lammps": b"old log\n", "checkpoint.100.restart": b"restart"}
    for name, data in files_before.items():
        (d / name).write_bytes(data)
    undo = ResumeUndo(d)
    cut = thermo.index("100 ")                       # cut back to the checkpoint at step 100
    undo.save({"thermo.txt": cut})
    os.truncate(d / "thermo.txt", cut)
    undo.keep_log()
    assert (d / "log.1.lammps").read_bytes() == b"old log\n"
    # the failed segment: new rows, a new log and checkpoint, run.json rewritten
    with open(d / "thermo.txt", "a") as fh:
        fh.write("100 1e-6 1 0 1 10 0\n150 1.5e-6 1 0 1 10 0\n")
    (d / "log.lammps").write_bytes(b"new log\n")
    (d / "checkpoint.150.restart.part").write_bytes(b"half")
    (d / "run.json").write_bytes(b'{"state": "failed"}\n')
    # a restore cut short: marked, the log renamed back, nothing else yet
    record = json.loads((d / ".resume-undo" / "undo.json").read_text())
    (d / ".resume-undo" / "undo.json").write_text(json.dumps(dict(record, restoring=True)))
    os.replace(d / "log.1.lammps", d / "log.lammps")
    assert ResumeUndo(d).settle() is True
    assert {p.name: p.read_bytes() for p in d.iterdir()} == files_before
    # killed with its workflow just after the cut: undone (it got no further)
    undo.save({"thermo.txt": cut})
    os.truncate(d / "thermo.txt", cut)
    assert ResumeUndo(d).settle() is True
    assert not (d / ".resume-undo").exists() and (d / "thermo.txt").read_bytes() == thermo.encode()
    # a segment that got further is kept
    undo.save({"thermo.txt": cut})
    os.truncate(d / "thermo.txt", cut)
    with open(d / "thermo.txt", "a") as fh:
        fh.write("".join(f"{s} {s}e-8 1 0 1 10 0\n" for s in (100, 200, 300, 400)))
    assert ResumeUndo(d).settle("failed") is False
    assert (d / "thermo.txt").read_text().splitlines()[-1].startswith("400 ")


@pytest.mark.parametrize("record", [
    {"files": {"/etc/victim": {"offset": 0, "size": 1}}, "names": [], "checkpoints": [],
     "log": None, "last_step": 10**9, "restoring": True},
    {"files": {}, "names": [], "checkpoints": [], "log": "../../victim", "last_step": 10**9},
    {"files": {"../victim": {"offset": 3, "size": 9}}, "names": [], "checkpoints": [],
     "log": None, "last_step": 10**9},
    {"files": {}, "names": ["../victim"], "checkpoints": ["../victim"], "log": None, "last_step": 0},
    [1, 2]])
def test_a_planted_undo_record_is_never_acted_on(tmp_path, record):
    """A run directory from someone else with its own .resume-undo: names
    outside the lists, paths, or no object at all are discarded, and
    nothing inside or outside the directory changes."""
    from workflow.resume import ResumeUndo
    d = tmp_path / "run"
    (d / ".resume-undo").mkdir(parents=True)
    victim = tmp_path / "victim"
    victim.write_bytes(b"someone else's\n")
    (d / "thermo.txt").write_bytes(b"# step time_s ke_J pe_J\n0 0 1 0\n")
    (d / ".resume-undo" / "undo.json").write_text(json.dumps(record))
    (d / ".resume-undo" / "victim").write_bytes(b"attacker's text\n")
    assert ResumeUndo(d).settle() is False
    assert victim.read_bytes() == b"someone else's\n"
    assert (d / "thermo.txt").read_bytes() == b"# step time_s ke_J pe_J\n0 0 1 0\n"
    assert not (d / ".resume-undo").exists()


def test_a_planted_undo_link_is_removed_not_followed(tmp_path):
    from workflow.resume import ResumeUndo
    d = tmp_path / "run"
    d.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine\n")
    (d / ".resume-undo").symlink_to(elsewhere)
    assert ResumeUndo(d).settle() is False
    assert not os.path.lexists(d / ".resume-undo") and (elsewhere / "keep.txt").read_text() == "mine\n"
