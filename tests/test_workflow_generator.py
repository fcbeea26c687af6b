"""The lattice generator, the Snapshot and the data file."""
from pathlib import Path
import shutil
import subprocess

import numpy as np
import pytest

from workflow.assemble import build_system, impact_direction
from workflow.datafile import read_data, write_data
from workflow.derive import derive_materials
from workflow.lattice import (block_bonds, block_positions, bond_count,
                              flaw_mask, rotation_matrix)
from workflow.rundir import plan
from workflow.scene import load_scene
from workflow.snapshot import Snapshot

INPUTS = Path(__file__).resolve().parent.parent / "inputs"
SIZES = [(1, 1, 1), (2, 1, 1), (3, 3, 3), (5, 10, 10), (2, 7, 4)]


@pytest.mark.parametrize("n", SIZES)
def test_block_counts(n):
    pos = block_positions(n, 0.02)
    bonds = block_bonds(n)
    nx, ny, nz = n
    assert len(pos) == nx * ny * nz
    assert len(bonds) == bond_count(n) == (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    assert len(np.unique(np.sort(bonds, axis=1), axis=0)) == len(bonds)
    assert np.allclose(pos.mean(axis=0), 0.0, atol=1e-15)
    # bulk coordination 6, bonds only between nearest neighbours
    deg = np.bincount(bonds.ravel(), minlength=len(pos))
    if min(n) >= 3:
        assert deg.max() == 6
    assert deg.sum() == 2 * len(bonds)


@pytest.mark.parametrize("angles", [(0, 0, 0), (10, 20, 30), (0, 0, 45)])
def test_bond_lengths_all_l0(angles):
    rot = rotation_matrix(angles)
    assert np.allclose(rot @ rot.T, np.eye(3))
    pos = block_positions((4, 3, 5), 0.02) @ rot.T
    b = block_bonds((4, 3, 5))
    lengths = np.linalg.norm(pos[b[:, 0]] - pos[b[:, 1]], axis=1)
    assert np.allclose(lengths, 0.02, rtol=1e-12)
    # nearest neighbours not bonded do not exist: every pair at l0 is bonded
    from scipy.spatial import cKDTree
    pairs = cKDTree(pos).query_pairs(0.02 * 1.001)
    assert len(pairs) == len(b)


def test_flaws_statistics_and_seed():
    nb, frac = 20000, 0.1
    a = flaw_mask(nb, frac, seed=3, stream=1)
    sigma = np.sqrt(nb * frac * (1 - frac))
    assert abs(a.sum() - nb * frac) < 5 * sigma
    assert np.array_equal(a, flaw_mask(nb, frac, seed=3, stream=1))
    assert not np.array_equal(a, flaw_mask(nb, frac, seed=4, stream=1))
    assert not np.array_equal(a, flaw_mask(nb, frac, seed=3, stream=2))
    assert flaw_mask(nb, 0.0, seed=3).sum() == 0


def test_paper_system_com_frame_and_placement():
    scene = load_scene(INPUTS / "paper_test_case.toml")
    placed, snap = build_system(scene, derive_materials(scene))
    assert snap.N == 527
    assert len(snap.bonds) == bond_count((5, 10, 10)) + bond_count((3, 3, 3))
    assert np.allclose(snap.bond_lengths(), 0.02, rtol=1e-12)
    p_scale = snap.total_mass() * 3162.0
    assert np.allclose(snap.momentum(), 0.0, atol=1e-12 * p_scale)
    assert np.allclose(snap.center_of_mass(), 0.0, atol=1e-12)
    proj, targ = snap.types == 2, snap.types == 1
    vp = snap.velocities[proj].mean(axis=0)
    vt = snap.velocities[targ].mean(axis=0)
    vrel = vp - vt
    assert np.linalg.norm(vrel) == pytest.approx(3162.0, rel=1e-12)
    assert np.degrees(np.arctan2(vrel[1], vrel[0])) == pytest.approx(18.0)
    assert vrel[2] == pytest.approx(0.0, abs=1e-9)
    # the line of flight passes through the target's COM
    cp = snap.positions[proj].mean(axis=0)
    ct = snap.positions[targ].mean(axis=0)
    d = impact_direction(18.0, 0.0)
    sep = ct - cp
    assert np.linalg.norm(sep - np.dot(sep, d) * d) < 1e-12
    assert cp[0] < ct[0] and np.dot(sep, d) > 0
    # about one lattice spacing between the nearest elements
    gaps = np.linalg.norm(snap.positions[proj][:, None] - snap.positions[targ][None], axis=2)
    assert gaps.min() == pytest.approx(0.02, rel=1e-6)
    # each element of a body has the body's velocity
    assert np.allclose(snap.velocities[proj], vp) and np.allclose(snap.velocities[targ], vt)


def test_flaws_in_scene_reproducible(tmp_path):
    scene = load_scene(INPUTS / "small_test.toml")
    _, snap1 = build_system(scene, derive_materials(scene))
    _, snap2 = build_system(scene, derive_materials(scene))
    assert np.array_equal(snap1.bonds, snap2.bonds)
    full = bond_count((5, 6, 6)) + bond_count((3, 3, 3))
    missing = full - len(snap1.bonds)
    nb = bond_count((5, 6, 6))
    assert 0 < missing < nb * 0.05 + 5 * np.sqrt(nb * 0.05 * 0.95)


def test_snapshot_validation():
    with pytest.raises(ValueError, match="positions must be an N x 3 array"):
        Snapshot(np.zeros((3, 2)), [1, 1, 1], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="masses must be > 0"):
        Snapshot(np.zeros((2, 3)), [1, 1], [1.0, 0.0])
    with pytest.raises(ValueError, match="types must be an array of length 2"):
        Snapshot(np.zeros((2, 3)), [1], [1.0, 1.0])
    with pytest.raises(ValueError, match="bonds must index elements 0..1"):
        Snapshot(np.zeros((2, 3)), [1, 1], [1.0, 1.0], bonds=[[0, 2]])
    with pytest.raises(ValueError, match="bonds must join two different elements"):
        Snapshot(np.zeros((2, 3)), [1, 1], [1.0, 1.0], bonds=[[1, 1]])
    with pytest.raises(ValueError, match="velocities must be an N x 3 array"):
        Snapshot(np.zeros((2, 3)), [1, 1], [1.0, 1.0], velocities=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="different masses"):
        Snapshot(np.zeros((2, 3)), [1, 1], [1.0, 2.0]).type_masses()


def _paper_snapshot():
    scene = load_scene(INPUTS / "paper_test_case.toml")
    _, placed, snap, num, _ = plan(scene)
    return placed, snap, num


def _same_system(a, b):
    assert a.N == b.N
    assert np.allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    assert np.allclose(a.velocities, b.velocities, rtol=1e-12, atol=1e-9)
    assert np.array_equal(a.types, b.types)
    assert np.allclose(a.masses, b.masses, rtol=1e-14)
    assert np.array_equal(a.bodies, b.bodies)
    sa = {tuple(sorted(p)) + (t,) for p, t in zip(a.bonds.tolist(), a.bond_types)}
    sb = {tuple(sorted(p)) + (t,) for p, t in zip(b.bonds.tolist(), b.bond_types)}
    assert len(sa) == len(a.bonds) and sa == sb


def test_data_file_round_trip(tmp_path):
    placed, snap, num = _paper_snapshot()
    coeffs = {1: (3.375e8, 0.02, 0.02032, 1.6e-4, 1.0), 2: (3.375e8, 0.02, 0.02032, 1.6e-4, 1.0)}
    pairs = {ij: (p["d"], p["eta"]) for ij, p in num.pair.items()}
    write_data(tmp_path / "s.data", snap, bond_coeffs=coeffs, pair_coeffs=pairs)
    back, extra = read_data(tmp_path / "s.data")
    _same_system(snap, back)
    assert extra["bond_coeffs"][1] == list(coeffs[1])
    assert extra["pair_coeffs"][(1, 2)] == pytest.approx([0.018, 0.2])
    assert extra["header"] == {"atoms": 527, "bonds": len(snap.bonds),
                               "atom types": 2, "bond types": 2}


def _lammps_round_trip(lmp, tmp_path, styles):
    placed, snap, num = _paper_snapshot()
    coeffs = {b.index: (b.material.k, b.material.l0, b.material.lbar,
                        b.material.tau, b.material.f) for b in placed}
    pairs = {ij: (p["d"], p["eta"]) for ij, p in num.pair.items()}
    write_data(tmp_path / "system.data", snap, bond_coeffs=coeffs, pair_coeffs=pairs)
    (tmp_path / "in.rt").write_text(
        "units si\natom_style bond\nboundary s s s\n"
        "special_bonds lj/coul 1.0 1.0 1.0\ncomm_modify vel yes cutoff 0.03\n"
        + styles + "write_data out.data\n")
    res = subprocess.run([str(lmp), "-in", "in.rt", "-log", "none", "-nocite"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout[-2000:]
    back, extra = read_data(tmp_path / "out.data")
    _same_system(snap, back)
    return extra


@pytest.mark.skipif(shutil.which("lmp") is None, reason="no stock LAMMPS (lmp)")
def test_data_file_read_by_stock_lammps(tmp_path):
    _lammps_round_trip(shutil.which("lmp"), tmp_path,
                       "bond_style zero\npair_style zero 0.02\n"
                       "read_data system.data nocoeff\nbond_coeff *\npair_coeff * *\n")


@pytest.mark.lammps
def test_data_file_read_by_project_lammps(tmp_path):
    from workflow.errors import EnvironmentProblem
    from workflow.runner import find_driver
    try:
        lmp = find_driver()
    except EnvironmentProblem as exc:  # the driver is missing
        pytest.skip(str(exc))
    extra = _lammps_round_trip(lmp, tmp_path,
                               "bond_style harmonic/break\n"
                               "pair_style hardcore/inelastic vmax 4743 overlap 0.1\n"
                               "read_data system.data\n")
    assert extra["bond_coeffs"][1] == pytest.approx([3.375e8, 0.02, 0.02032, 1.6e-4, 1.0])


def test_perturbation_seeded_and_small():
    from workflow.lattice import perturbation_displacements
    a = perturbation_displacements(500, 1e-6, 0.02, seed=3, stream=1)
    assert a.shape == (500, 3)
    assert np.array_equal(a, perturbation_displacements(500, 1e-6, 0.02, seed=3, stream=1))
    assert not np.array_equal(a, perturbation_displacements(500, 1e-6, 0.02, seed=4, stream=1))
    assert abs(a.std() / (1e-6 * 0.02) - 1) < 0.1
    assert not perturbation_displacements(10, 0.0, 0.02, seed=3).any()
