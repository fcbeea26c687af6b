"""analysis.universe.run_universe: MDAnalysis over a real run directory gives the
positions, velocities, masses, bonds and times the run wrote."""
import json

import numpy as np
import pytest

import commands
import scenes
from rundir.formats import read_atom_dump, read_data_file, read_thermo
from analysis.universe import run_universe


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("universe") / "run"
    res = commands.workflow("run", scenes.SMALL, "--out", out, "--no-analysis")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr
    return out


@pytest.mark.lammps
def test_the_universe_holds_what_the_run_wrote(run_dir):
    u = run_universe(run_dir)
    traj = read_atom_dump(run_dir / "dump.atoms")
    data = read_data_file(run_dir / "system.data")
    dt = json.loads((run_dir / "run.json").read_text())["dt"]
    assert u.atoms.n_atoms == traj.n_atoms and u.trajectory.n_frames == traj.n_frames
    assert np.allclose(u.atoms.masses, traj.masses, rtol=1e-12)
    assert len(u.bonds) == data.n_bonds
    thermo = read_thermo(run_dir / "thermo.txt").set_index("step")
    for f in range(traj.n_frames):
        ts = u.trajectory[f]
        x, v = traj.frame(f)
        scale = np.abs(x).max()
        assert np.abs(ts.positions - x).max() <= 1e-6 * scale    # float32, box corner restored
        assert np.allclose(ts.velocities, v, rtol=1e-6, atol=1e-6 * np.abs(v).max())
        assert ts.data["step"] == traj.steps[f]
        assert ts.time == pytest.approx(traj.steps[f] * dt, rel=1e-12)
        assert ts.time == pytest.approx(thermo.loc[traj.steps[f], "time_s"], rel=1e-9)
    # total momentum in the centre-of-mass frame: zero, as the run conserves it
    u.trajectory[-1]
    p = (u.atoms.masses[:, None] * u.atoms.velocities).sum(axis=0)
    assert np.abs(p).max() <= 1e-5 * (u.atoms.masses * np.linalg.norm(u.atoms.velocities, axis=1)).sum()
