"""A run directory never lies, processes die together, checkpoints resume.

Kill tests: SIGTERM and SIGKILL to the workflow and SIGKILL to one LAMMPS
rank, at moments drawn from a seeded generator; afterwards no process of
the run is left, run.json says what happened and `resume` completes it.
"""
import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import commands
import scenes
from rundir import RunDir
from rundir.exits import ExitStatus
from rundir.state import live_processes, read_state

REPO = scenes.REPO
# The suite runs three workers on two cores, so a rank that spins while it
# waits for its partner takes the core its partner needs: these runs of
# hundreds of elements yield instead (on 1,000 elements, the two 2-rank kill
# tests beside two busy processes: 23 s instead of 44 s, 14 instead of 46
# rank-seconds of loop).
# Not for the styles' tiny runs, whose every step would then wait for a
# time slice (a 1 s restart test took 22 s).
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1", OMPI_MCA_mpi_yield_when_idle="1")
# 512 elements, 2.5e-4 s: about 13,000 steps, 1.3 s on one idle core, five
# checkpoints; a kill comes within the first 1.8 checkpoints, which leaves
# 0.8 s before the end (more under load: the run slows too)
LONG = scenes.edited(scenes.load(), **{
    "bodies.target.elements": [8, 8, 8], "numerics.duration": 2.5e-4,
    "numerics.auto_stop": False, "output.checkpoint_interval": 5.0e-5})
MOMENTS = random.Random(20261215)

pytestmark = [pytest.mark.lammps]


def workflow(*args):
    """A command that is not killed: in this process (tests/commands.py)."""
    return commands.workflow(*args, env=ENV)


def start(scene, out, np_=1):
    return subprocess.Popen([sys.executable, "-m", "workflow", "run", str(scene), "--out",
                             str(out), "--np", str(np_), "--progress", "0.5", "--no-analysis"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=ENV)


def wait_for_step(out, step, timeout=60):
    """Wait until thermo.txt has passed ``step``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            rows = [ln for ln in (out / "thermo.txt").read_text().splitlines()
                    if ln and not ln.startswith("#")]
            if rows and int(rows[-1].split()[0]) > step:
                return
        except (FileNotFoundError, ValueError, IndexError):
            pass
        time.sleep(0.1)
    pytest.fail(f"{out}: the run did not reach step {step}")


def kill_one_rank(out):
    """SIGKILL to one of the two LAMMPS ranks running ``out``."""
    ranks = [p for p in live_processes(out)
             if b"lmp" in Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0")[0]]
    assert len(ranks) == 2, ranks
    os.kill(ranks[-1], signal.SIGKILL)


def no_process_left(out, timeout=15):
    deadline = time.monotonic() + timeout
    while live_processes(out):
        if time.monotonic() > deadline:
            pids = live_processes(out)
            for pid in pids:
                os.kill(pid, signal.SIGKILL)
            pytest.fail(f"processes {pids} outlived the workflow")
        time.sleep(0.2)


def checkpoint_step(out):
    derived = json.loads((out / "derived.json").read_text())
    return derived["numerics"]["checkpoint_every"]


def check_continuous(out):
    """thermo.txt, both dumps and the break record after a resume: every
    step once, in order, to the planned end; breaks unique."""
    derived = json.loads((out / "derived.json").read_text())["numerics"]
    rows = np.array([[float(x) for x in ln.split()] for ln in (out / "thermo.txt").read_text()
                     .splitlines() if ln and not ln.startswith("#")])
    steps = rows[:, 0].astype(int)
    assert steps[0] == 0 and steps[-1] == derived["nsteps"]
    assert set(np.diff(steps)) == {derived["thermo_every"]}
    assert np.allclose(rows[:, 1], steps * derived["dt"], rtol=1e-12, atol=0)
    for dump in ("dump.atoms", "dump.bonds"):
        lines = (out / dump).read_text().splitlines()
        ts = [int(lines[i + 1]) for i, ln in enumerate(lines) if ln == "ITEM: TIMESTEP"]
        assert ts == list(range(0, derived["nsteps"] + 1, derived["snapshot_every"])), dump
    breaks = [ln.split() for ln in (out / "breaks.txt").read_text().splitlines()
              if ln and not ln.startswith("#")]
    pairs = [(b[2], b[3]) for b in breaks]
    assert len(pairs) == len(set(pairs))
    bsteps = [int(b[0]) for b in breaks]
    assert bsteps == sorted(bsteps)
    assert np.allclose([float(b[1]) for b in breaks], np.array(bsteps) * derived["dt"],
                       rtol=1e-9, atol=0)
    assert int(rows[-1, 6]) == len(breaks)


@pytest.fixture(scope="module")
def long_scene(tmp_path_factory):
    return scenes.write(tmp_path_factory.mktemp("scene") / "long.toml", LONG)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_cleanly_and_resume_completes(long_scene, tmp_path, sig):
    out = tmp_path / "run"
    proc = start(long_scene, out)
    wait_for_step(out, 0)
    wait_for_step(out, MOMENTS.randint(1, 3) * checkpoint_step(out) // 2)
    proc.send_signal(sig)
    text = proc.communicate(timeout=120)[0]
    assert proc.returncode == ExitStatus.INTERRUPTED, text
    assert "Traceback" not in text
    no_process_left(out)
    info = read_state(out)
    assert info["state"] == "killed" and info["signal"] == signal.Signals(sig).name
    assert info["checkpoints"], info
    assert not (out / "STOP").exists()
    res = workflow("resume", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert read_state(out)["state"] == "complete"
    check_continuous(out)
    assert (out / "log.1.lammps").exists()


def test_sigkill_of_the_workflow_leaves_no_process(long_scene, tmp_path):
    out = tmp_path / "run"
    proc = start(long_scene, out, np_=2)
    wait_for_step(out, 0)
    wait_for_step(out, int(checkpoint_step(out) * MOMENTS.uniform(1.1, 1.8)))
    proc.kill()
    proc.wait()
    no_process_left(out)
    info = read_state(out)
    assert info["state"] == "killed" and "died" in info["detail"]
    res = workflow("resume", out, "--no-analysis", "--np", "2")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    check_continuous(out)


def test_sigkill_of_one_rank_fails_the_run_cleanly(long_scene, tmp_path):
    out = tmp_path / "run"
    proc = start(long_scene, out, np_=2)
    wait_for_step(out, 0)
    wait_for_step(out, int(checkpoint_step(out) * MOMENTS.uniform(1.1, 1.8)))
    kill_one_rank(out)
    text = proc.communicate(timeout=60)[0]
    assert proc.returncode == ExitStatus.LAMMPS_FAILED, text
    assert "Traceback" not in text
    no_process_left(out)
    info = read_state(out)
    assert info["state"] == "failed" and info["error"]
    res = workflow("resume", out, "--no-analysis", "--np", "2")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    check_continuous(out)


def _contents(d):
    return {p.name: p.read_bytes() for p in sorted(Path(d).iterdir())
            if p.is_file() and p.name != ".lock"}


def test_a_resume_that_fails_leaves_the_directory_as_it_was(long_scene, tmp_path):
    """One rank killed early in a resumed segment, before it got as far as
    the run had been: the directory byte for byte as before the resume (the
    bytes cut away put back, the log renamed back, run.json and the
    checkpoints as they were)."""
    out = tmp_path / "run"
    res = workflow("run", long_scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stderr
    info = read_state(out)
    (out / "run.json").write_text(json.dumps(dict(info, state="killed", detail="test")))
    (out / "final.restart").unlink()
    first, *later = sorted(RunDir(out).checkpoints())
    for _, path in later:          # resumed from the first: most of the run to run again
        path.unlink()
    before = _contents(out)
    proc = subprocess.Popen([sys.executable, "-m", "workflow", "resume", str(out), "--np", "2",
                             "--no-analysis", "--progress", "0.5"], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    deadline = time.monotonic() + 60
    while not (out / "log.1.lammps").exists():       # the outputs are cut back
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.02)
    wait_for_step(out, first[0] + 2 * checkpoint_step(out) // 10)
    kill_one_rank(out)
    text = proc.communicate(timeout=60)[0]
    assert proc.returncode == ExitStatus.LAMMPS_FAILED, text
    assert "is left as it was before this resume" in text and "Traceback" not in text
    no_process_left(out)
    after = _contents(out)
    assert sorted(after) == sorted(before)
    assert [n for n in before if after[n] != before[n]] == []
    assert not (out / ".resume-undo").exists()
    res = workflow("resume", out, "--no-analysis")        # and it resumes as before
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    check_continuous(out)


def test_extend_lengthens_a_finished_run(tmp_path):
    scene = scenes.write(tmp_path / "s.toml", scenes.edited(
        scenes.load(), **{"numerics.auto_stop": False}))
    out = tmp_path / "run"
    res = workflow("run", scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stderr
    before = read_state(out)
    res = workflow("resume", out, "--no-analysis")
    assert res.returncode == ExitStatus.INVALID_INPUT and "--extend" in res.stderr
    res = workflow("resume", out, "--extend", "8e-6", "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    after = read_state(out)
    assert after["state"] == "complete"
    assert after["steps"] > before["steps"] and after["segments"][-1]["kind"] == "extend"
    lines = (out / "dump.atoms").read_text().splitlines()
    ts = [int(lines[i + 1]) for i, ln in enumerate(lines) if ln == "ITEM: TIMESTEP"]
    assert ts == sorted(set(ts)) and ts[-1] == after["steps"]


def test_resumed_catalog_equals_the_unbroken_one(tmp_path):
    """Not chaotic: a slow projectile bounces off without breaking a bond."""
    data = scenes.edited(scenes.load(), **{
        "impact.speed": 20.0, "impact.azimuth_deg": 0.0, "impact.gap": 1.0,
        "numerics.duration": 6e-4, "numerics.auto_stop": False,
        "output.snapshot_interval": 1e-4, "output.checkpoint_interval": 1e-4,
        "bodies.target.flaws": 0.0, "bodies.target.elements": [5, 5, 5]})
    scene = scenes.write(tmp_path / "slow.toml", data)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert workflow("run", scene, "--out", whole, "--no-figures").returncode == 0
    res = workflow("run", scene, "--out", cut, "--no-analysis")
    assert res.returncode == 0
    info = read_state(cut)
    # as if killed after the older of the two checkpoints kept
    (cut / "final.restart").unlink()
    kept = sorted(int(n.split(".")[1]) for n in os.listdir(cut) if n.startswith("checkpoint."))
    assert len(kept) == 2 and kept[0] < info["steps"]
    (cut / f"checkpoint.{kept[1]}.restart").unlink()
    from rundir.atomic import atomic_write_json
    atomic_write_json(cut / "run.json", dict(info, state="killed", detail="test"))
    res = workflow("resume", cut, "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    a = np.genfromtxt(whole / "fragments.csv", delimiter=",", names=True)
    b = np.genfromtxt(cut / "fragments.csv", delimiter=",", names=True)
    assert len(a) == len(b) == 2
    assert read_state(whole)["steps"] == read_state(cut)["steps"]
    summary = json.loads((whole / "summary.json").read_text())
    assert summary["bonds_broken"] == 0
    spinning = np.sqrt(sum(a[f"spin_{c}_rad_s"] ** 2 for c in "xyz")) > 1e-3
    for name in a.dtype.names:
        if name.endswith("_deg"):   # +-180 deg are one direction
            diff = (a[name] - b[name] + 180.0) % 360.0 - 180.0
            assert np.allclose(diff, 0.0, atol=1e-6), name
        elif name.startswith("spin_") and name.endswith("_rad_s"):   # round-off when at rest
            assert np.allclose(a[name], b[name], rtol=1e-6, atol=1e-6), name
        elif name == "spin_period_s":   # of a fragment that does not spin: round-off
            assert np.allclose(a[name][spinning], b[name][spinning], rtol=1e-6), name
        else:
            assert np.allclose(a[name], b[name], rtol=1e-6, atol=1e-9), name


def test_no_settling_before_the_bodies_meet(tmp_path):
    """A projectile far upstream: generate warns it cannot arrive, and
    auto-stop waits (the run lasts its duration instead of 'settling')."""
    data = scenes.edited(scenes.load(), **{"impact.gap": 40.0, "numerics.duration": 6e-6,
                                           "numerics.settle_time": 1e-6})
    scene = scenes.write(tmp_path / "far.toml", data)
    out = tmp_path / "run"
    res = workflow("run", scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert "cannot reach the target" in res.stderr
    assert read_state(out)["state"] == "complete"


def test_two_runs_cannot_share_a_directory(tmp_path):
    # lasts long enough for the second command to be refused while the first
    # runs, on a loaded machine; stopped as soon as it is
    scene = scenes.write(tmp_path / "longer.toml", scenes.edited(LONG, **{"numerics.duration": 2e-3}))
    out = tmp_path / "run"
    proc = start(scene, out)
    wait_for_step(out, 10)
    res = workflow("run", scene, "--out", out, "--force", "--no-analysis")
    assert res.returncode == ExitStatus.BUSY, res.stderr
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert read_state(out)["state"] == "killed"


def test_extend_a_settled_run_from_where_it_ended(tmp_path):
    # the small scene settles after about 1 ms (4 transits of its target)
    data = scenes.edited(scenes.load(), **{"numerics.auto_stop": True, "numerics.duration": 2e-3})
    scene = scenes.write(tmp_path / "settle.toml", data)
    out = tmp_path / "run"
    assert workflow("run", scene, "--out", out, "--no-analysis").returncode == 0
    before = read_state(out)
    assert before["state"] == "settled"
    res = workflow("resume", out, "--extend", "1e-5", "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    after = read_state(out)
    assert after["state"] == "complete" and after["steps"] > before["steps"]
    assert after["steps"] * after["dt"] < before["steps"] * before["dt"] + 2e-5
    steps = [int(ln.split()[0]) for ln in (out / "thermo.txt").read_text().splitlines()
             if ln and not ln.startswith("#")]
    assert steps == sorted(set(steps))
    lines = (out / "dump.atoms").read_text().splitlines()
    ts = [int(lines[i + 1]) for i, ln in enumerate(lines) if ln == "ITEM: TIMESTEP"]
    assert ts == sorted(set(ts)) and before["steps"] in ts and ts[-1] == after["steps"]


def test_a_copied_run_directory_resumes_where_it_now_is(long_scene, tmp_path):
    """Restart files hold no path: a stopped run copied elsewhere resumes
    there, writes only there, and the original is left as it was."""
    import shutil
    out = tmp_path / "run"
    proc = start(long_scene, out)
    wait_for_step(out, 0)
    wait_for_step(out, checkpoint_step(out) + 1)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    no_process_left(out)
    assert read_state(out)["state"] == "killed" and read_state(out)["checkpoints"]
    copy = tmp_path / "elsewhere" / "copy"
    shutil.copytree(out, copy)
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    res = workflow("resume", copy, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert read_state(copy)["state"] == "complete"
    check_continuous(copy)
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert read_state(out)["state"] == "killed"
    assert str(out) not in (copy / "log.lammps").read_text()


def test_checkpoints_by_wall_time_and_a_resume_from_one(tmp_path):
    """output.checkpoint_wall_time: checkpoints between those by simulated
    time (here only at the end), on thermo steps; a run killed after one
    resumes from it to the same end."""
    data = scenes.edited(scenes.load(), **{
        "numerics.auto_stop": False, "numerics.duration": 1.6e-4,
        "output.checkpoint_interval": 1.6e-4, "output.checkpoint_wall_time": 0.02})
    scene = scenes.write(tmp_path / "wall.toml", data)
    out = tmp_path / "run"
    res = workflow("run", scene, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    derived = json.loads((out / "derived.json").read_text())["numerics"]
    assert derived["checkpoint_wall_s"] == 0.02 and derived["checkpoint_every"] == derived["nsteps"]
    info = read_state(out)
    kept = sorted(int(n.split(".")[1]) for n in os.listdir(out) if n.startswith("checkpoint."))
    by_wall = [s for s in kept if s % derived["checkpoint_every"]]
    assert by_wall and all(s % derived["thermo_every"] == 0 for s in by_wall), kept
    # as if killed after the checkpoint by wall time
    (out / "final.restart").unlink()
    for s in kept:
        if s > by_wall[0]:
            (out / f"checkpoint.{s}.restart").unlink()
    from rundir.atomic import atomic_write_json
    atomic_write_json(out / "run.json", dict(info, state="killed", detail="test"))
    res = workflow("resume", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    assert f"from step {by_wall[0]}" in res.stdout, res.stdout
    assert read_state(out)["state"] == "complete"
    check_continuous(out)
