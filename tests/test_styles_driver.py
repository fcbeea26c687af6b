"""build/lmp takes LAMMPS's command-line options; the Python route works."""

import os
import subprocess

import pytest

from conftest import HEADER, MPI_ENV, new_lammps
from workflow.lammps_styles import driver_path

pytestmark = pytest.mark.lammps

DECK = HEADER + """
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1 extra/bond/per/atom 1
mass 1 0.0216
create_atoms 1 single 0 0 0
create_atoms 1 single 0.02 0 0
create_bonds single/bond 1 1 2
bond_style harmonic/break file breaks.txt
bond_coeff 1 3.375e8 0.02 ${lbar} 0 1
pair_style hardcore/inelastic vmax 1000
pair_coeff 1 1 0.018 0.2
neighbor 0.005 nsq
timestep 1e-8
run 1
write_restart pair.restart
"""


def lmp(args, cwd, np_ranks=1):
    cmd = [str(driver_path())] + args
    if np_ranks > 1:
        cmd = ["mpirun", "-np", str(np_ranks), "--oversubscribe"] + cmd
    return subprocess.run(cmd, cwd=cwd, env=dict(os.environ, **MPI_ENV), capture_output=True,
                          text=True, timeout=120)


def test_in_var_log_screen_under_mpirun(tmp_path):
    (tmp_path / "in.pair").write_text(DECK)
    proc = lmp(["-in", "in.pair", "-var", "lbar", "0.0203", "-log", "run.log", "-screen",
                "none"], tmp_path, np_ranks=2)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout == ""                      # -screen none
    log = (tmp_path / "run.log").read_text()
    assert "1 by 1 by 2 MPI processor grid" in log      # two ranks
    assert "bond_coeff 1 3.375e8 0.02 0.0203 0 1" in log    # -var substituted


def test_restart2data_knows_the_styles(tmp_path):
    (tmp_path / "in.pair").write_text(DECK)
    assert lmp(["-in", "in.pair", "-var", "lbar", "0.0203", "-log", "none"],
               tmp_path).returncode == 0
    proc = lmp(["-restart2data", "pair.restart", "pair.data", "-log", "none"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = (tmp_path / "pair.data").read_text()
    assert "Bond Coeffs # harmonic/break" in data
    assert "1 337500000 0.02 0.0203 0 1" in data
    assert "PairIJ Coeffs # hardcore/inelastic" in data or "Pair Coeffs # hardcore/inelastic" in data


def test_python_module_route(tmp_path):
    lmp_py = new_lammps()
    lmp_py.command("variable lbar equal 0.0203")
    deck = DECK.replace("breaks.txt", str(tmp_path / "breaks.txt")).replace(
        "pair.restart", str(tmp_path / "pair.restart"))
    lmp_py.commands_string(deck)
    assert lmp_py.extract_fix("HARMONIC_BREAK", 0, 1, 0) == 0.0    # broken
    assert lmp_py.extract_fix("HARMONIC_BREAK", 0, 1, 1) == 1.0    # left
    lmp_py.close()


def test_unknown_style_without_registration_fails_clearly(tmp_path):
    """Debian's own lmp does not know the styles: the driver is needed."""
    (tmp_path / "in.pair").write_text(DECK)
    proc = subprocess.run(["/usr/bin/lmp", "-in", "in.pair", "-var", "lbar", "0.0203",
                           "-log", "none"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode != 0
    assert "Unrecognized bond style 'harmonic/break'" in proc.stdout + proc.stderr
