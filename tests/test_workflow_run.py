"""End to end: a small scene through `python -m workflow run --np 2`."""
import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "inputs" / "small_test.toml"


def _driver_or_skip():
    from workflow.errors import EnvironmentProblem
    from workflow.runner import find_driver
    try:
        return find_driver()
    except EnvironmentProblem as exc:  # the driver is missing
        pytest.skip(str(exc))


def read_dump_steps(path):
    """Timesteps and per-step entry counts of a LAMMPS text dump."""
    steps, counts, lines = [], [], Path(path).read_text().splitlines()
    for i, ln in enumerate(lines):
        if ln.startswith("ITEM: TIMESTEP"):
            steps.append(int(lines[i + 1]))
        elif ln.startswith("ITEM: NUMBER OF"):
            counts.append(int(lines[i + 1]))
    return steps, counts


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    _driver_or_skip()
    out = tmp_path_factory.mktemp("small") / "run"
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    res = subprocess.run([sys.executable, "-m", "workflow", "run", str(SCENE),
                          "--np", "2", "--out", str(out), "--progress", "1",
                          "--no-analysis"],
                         cwd=REPO, capture_output=True, text=True, timeout=120, env=env)
    out.joinpath("cli.txt").write_text(res.stdout + res.stderr)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return out


@pytest.mark.lammps
@pytest.mark.mpi
def test_run_directory_complete(run_dir):
    for f in ("scene.toml", "derived.json", "derivation.txt", "system.data",
              "settings.in", "impact.in", "log.lammps", "thermo.txt", "dump.atoms",
              "dump.bonds", "breaks.txt", "final.restart", "run.json"):
        assert (run_dir / f).is_file(), f
    info = json.loads((run_dir / "run.json").read_text())
    derived = json.loads((run_dir / "derived.json").read_text())
    num = derived["numerics"]
    assert info["exit_status"] == 0 and info["np"] == 2
    # two ranks rebalance as the fragments fly apart (workflow.ranks)
    from workflow.ranks import BALANCE_EVERY
    i = info["command"].index("balance_every")
    assert info["command"][i - 1:i + 2] == ["-var", "balance_every", str(BALANCE_EVERY)]
    assert "rcb" in (run_dir / "log.lammps").read_text()
    assert info["steps"] == num["nsteps"] and info["dt"] == num["dt"]
    assert info["lammps_version"] and "Sep 2021" in info["lammps_version"]
    assert info["seed"] == 7 and info["wall_time_s"] > 0
    assert "steps/s" in (run_dir / "cli.txt").read_text()


@pytest.mark.lammps
@pytest.mark.mpi
def test_thermo_and_dumps(run_dir):
    derived = json.loads((run_dir / "derived.json").read_text())
    num, system = derived["numerics"], derived["system"]
    lines = (run_dir / "thermo.txt").read_text().splitlines()
    assert lines[0] == "# step time_s ke_J pe_J etotal_J bonds_left bonds_broken"
    t = np.loadtxt(run_dir / "thermo.txt", comments="#")
    assert t[0, 0] == 0 and t[-1, 0] == num["nsteps"]
    assert np.all(np.diff(t[:, 0]) == num["thermo_every"])
    assert t[-1, 1] == pytest.approx(num["nsteps"] * num["dt"], rel=1e-9)
    assert t[0, 2] == pytest.approx(system["kinetic_energy"], rel=1e-9)
    assert t[0, 5] == system["bonds"] and t[0, 6] == 0
    assert np.all(t[:, 5] + t[:, 6] == system["bonds"])
    # dissipative system: total energy never grows (beyond round-off)
    assert np.all(np.diff(t[:, 4]) <= 1e-4 * t[0, 4])
    assert t[-1, 4] < t[0, 4]
    steps, counts = read_dump_steps(run_dir / "dump.atoms")
    assert steps == list(range(0, num["nsteps"] + 1, num["snapshot_every"]))
    assert set(counts) == {system["atoms"]}
    bsteps, bcounts = read_dump_steps(run_dir / "dump.bonds")
    assert bsteps == steps
    assert bcounts[0] == system["bonds"] and bcounts[-1] == t[-1, 5]


@pytest.mark.lammps
@pytest.mark.mpi
def test_break_record(run_dir):
    lines = (run_dir / "breaks.txt").read_text().splitlines()
    assert lines[0].startswith("#")
    assert lines[1].split() == ["#", "step", "time", "id1", "id2", "x", "y", "z", "length"]
    rec = np.loadtxt(run_dir / "breaks.txt", comments="#", ndmin=2)
    t = np.loadtxt(run_dir / "thermo.txt", comments="#")
    assert len(rec) == t[-1, 6] > 0
    pairs = {(int(a), int(b)) for a, b in rec[:, 2:4]}
    assert len(pairs) == len(rec)                       # each break once
    assert np.all(rec[:, 2] < rec[:, 3])
    from workflow.datafile import read_data
    snap, extra = read_data(run_dir / "system.data")
    initial = {(int(extra["ids"][a]), int(extra["ids"][b])) for a, b in np.sort(snap.bonds, axis=1)}
    assert pairs <= initial
    lbar = json.loads((run_dir / "derived.json").read_text())["materials"]["aluminium"]["lbar"]
    assert np.all(rec[:, 7] > lbar * 0.999)


@pytest.mark.lammps
@pytest.mark.mpi
def test_deck_runs_by_hand(run_dir, tmp_path):
    """The documented hand command reproduces the run's start (short run)."""
    import shutil
    from workflow.runner import find_driver, mpi_env
    d = tmp_path / "hand"
    d.mkdir()
    for f in ("system.data", "settings.in", "impact.in"):
        shutil.copy(run_dir / f, d / f)
    cmd = ["mpirun", "-np", "2", str(find_driver()), "-in", str(d / "impact.in"),
           "-var", "run_dir", str(d), "-var", "nsteps", "20", "-var",
           "thermo_every", "10", "-var", "snapshot_every", "10", "-log", str(d / "log.lammps")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=mpi_env())
    assert res.returncode == 0, res.stdout[-2000:]
    a = np.loadtxt(d / "thermo.txt", comments="#")
    b = np.loadtxt(run_dir / "thermo.txt", comments="#")
    assert a[0, 2] == pytest.approx(b[0, 2], rel=1e-12)
    assert a[-1, 0] == 20
