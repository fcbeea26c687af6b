"""A small impact through LAMMPS, then the analysis: the catalog conserves the
input's mass and momentum, and its fragment count is what the break record
implies. Needs the built driver (build/lmp) and the workflow package."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import commands
from analysis import read_breaks, read_data_file

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "inputs" / "small_test.toml"


def _missing():
    if not (ROOT / "build" / "lmp").exists():
        return "build/lmp is not built yet (make build)"
    if importlib.util.find_spec("workflow.cli") is None:
        return "the workflow package (python -m workflow run) is not there yet"
    if not SCENE.exists():
        return f"{SCENE.relative_to(ROOT)} is not there yet"
    return None


pytestmark = [pytest.mark.lammps, pytest.mark.skipif(_missing() is not None, reason=str(_missing()))]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("impact") / "run"
    proc = commands.workflow("run", SCENE, "--np", "1", "--out", out, "--force")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


def test_catalog_conserves_mass_and_momentum(run_dir):
    data = read_data_file(run_dir / "system.data")
    cat = pd.read_csv(run_dir / "fragments.csv")
    summary = json.loads((run_dir / "summary.json").read_text())
    checks = json.loads((run_dir / "checks.json").read_text())
    assert summary["n_elements"] == data.n_atoms == cat["n_elements"].sum()
    assert cat["mass_kg"].sum() == pytest.approx(data.masses.sum(), rel=1e-9)
    p_catalog = cat["mass_kg"].to_numpy() @ cat[["vx_m_s", "vy_m_s", "vz_m_s"]].to_numpy()
    scale = checks["momentum_scale_kg_m_s"]
    np.testing.assert_allclose(p_catalog, 0.0, atol=1e-6 * scale)
    # momentum in the dump's frame at the end equals the input's momentum
    p_input = data.masses @ data.velocities
    p_end = data.masses.sum() * np.array(checks["dump_com_velocity_m_s"])
    np.testing.assert_allclose(p_end, p_input, atol=1e-5 * scale)


def test_fragment_count_matches_the_break_record(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    checks = json.loads((run_dir / "checks.json").read_text())
    breaks = read_breaks(run_dir / "breaks.txt")
    assert summary["bonds_broken"] == len(breaks) == checks["breaks_recorded"]
    assert summary["n_fragments"] == checks["fragments_implied_by_breaks"]
    assert summary["n_fragments"] > 1  # 3.162 km/s breaks the small target


def test_figures_exist(run_dir):
    for name in ["sheet.png", "fig_mass.png", "fig_energy.png"]:
        assert (run_dir / name).stat().st_size > 1000, name
    assert not (run_dir / "impact.gif").exists()    # pictures only when asked


@pytest.mark.slow
def test_pictures_of_a_real_run(run_dir):
    """The pictures of a real LAMMPS run (the tiny run's are in
    test_analysis_pipeline: the same writers, in make test)."""
    proc = commands.analysis(run_dir, "--pictures")
    assert proc.returncode == 0, proc.stderr
    for name in ["sheet.png", "snapshots.png", "slices.png", "impact.gif"]:
        assert (run_dir / name).stat().st_size > 1000, name
