"""The styles on a modern LAMMPS: fragment_styles_plugin.so, built from the
same sources as build/lmp, loaded with `plugin load` into a LAMMPS with the
PLUGIN package (the PyPI wheel in .venv-modern, tools/deps_modern.sh), runs
the same fixed impact deck as Debian's driver to the same energies, break
record and final state, on one rank and on two and across a restart file;
a plugin built for another LAMMPS release is refused.

Skipped when no such LAMMPS or plugin is found; `make test-modern` installs
and builds both and runs this file with FRAGMENT_REQUIRE_MODERN=1, which
turns the skip into a failure. FRAGMENT_MODERN_LMP and FRAGMENT_PLUGIN_PATH
name another LAMMPS executable and plugin.
"""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import MPI_ENV, REPO
from workflow.lammps_styles import driver_path

pytestmark = pytest.mark.lammps

MODERN_LMP = Path(os.environ.get("FRAGMENT_MODERN_LMP", REPO / ".venv-modern" / "bin" / "lmp"))
PLUGIN = Path(os.environ.get("FRAGMENT_PLUGIN_PATH",
                             REPO / "build" / "modern" / "fragment_styles_plugin.so"))
# the MPICH launcher next to the wheel's lmp (PyPI mpich); Debian's mpirun is OpenMPI's
MODERN_MPIEXEC = MODERN_LMP.parent / "mpiexec"

# An 8 x 8 x 5 target (320 elements) and a 2 x 2 x 2 projectile (8), nearest
# neighbours bonded, the projectile off-centre at 1 km/s: it reaches the
# target at step ~110, contacts and breaks follow for the rest of the 500
# steps. The only line that differs between the two programs is chosen by
# -var plugin 1: Debian's driver has the styles already.
LOAD = """\
# plugin 1: load the styles from ${plugin_path} (a LAMMPS with the PLUGIN package)
variable plugin index 0
if "${plugin} == 1" then "plugin load ${plugin_path}" "plugin list"
"""
NEIGHBOURS = """\
comm_modify vel yes cutoff 0.05
neighbor 0.01 bin
neigh_modify every 1 delay 0 check yes
"""
MOTION = """\
fix 1 all nve
timestep 2.0e-7
variable broken equal f_HARMONIC_BREAK[1]
compute contact all pair hardcore/inelastic
thermo_style custom step ke pe ebond evdwl etotal v_broken c_contact[3]
thermo_modify format float %.17g
thermo 20
fix out all print 20 "$(step) $(ke:%.17g) $(pe:%.17g) $(ebond:%.17g) $(evdwl:%.17g) \
$(etotal:%.17g) $(v_broken) $(c_contact[3])" {mode} energies.txt screen no
run ${{steps}}
write_restart impact.restart
write_dump all custom final.txt id type x y z vx vy vz modify sort id format float %.17g
"""
DECK = LOAD + """\
variable steps index 500
units si
atom_style bond
boundary s s s
newton on on
special_bonds lj/coul 0.0 1.0 1.0
lattice sc 0.02
region space block -0.5 7.5 -0.5 7.5 -0.5 9.5
region target block -0.25 7.25 -0.25 7.25 -0.25 4.25
region projectile block 2.75 4.25 2.75 4.25 5.75 7.25
create_box 2 space bond/types 1 extra/bond/per/atom 6 extra/special/per/atom 6
create_atoms 1 region target
create_atoms 2 region projectile
mass * 0.0216
group projectile type 2
displace_atoms projectile move 0.3 0.1 0.0
bond_style harmonic/break file breaks.txt
bond_coeff 1 3.375e8 0.02 0.02032 1.6e-4 0.998
""" + NEIGHBOURS + """\
# bonds between nearest neighbours (create_bonds wants 1-2 weights of 0)
pair_style zero 0.021
pair_coeff * *
create_bonds many all all 1 0.019 0.021
special_bonds lj/coul 1.0 1.0 1.0
pair_style hardcore/inelastic vmax 1500 overlap 0.1
pair_coeff * * 0.018 0.2
velocity projectile set 0.0 0.0 -1000.0 units box
""" + MOTION.format(mode="file")
# the second half of a run split by a restart file (restart files hold no
# path of the break record: the input names it again)
RESUME = LOAD + """\
variable steps index 250
read_restart impact.restart
fix_modify HARMONIC_BREAK file breaks.txt append yes
""" + NEIGHBOURS + MOTION.format(mode="append")
ENERGY_COLUMNS = ["step", "ke", "pe", "ebond", "evdwl", "etotal", "broken", "in_contact"]


def require_modern():
    """Skip (fail under FRAGMENT_REQUIRE_MODERN=1) without the modern LAMMPS
    or the plugin, with what is missing and how to get it."""
    problem = None
    if not MODERN_LMP.is_file():
        problem = (f"no LAMMPS with the PLUGIN package at {MODERN_LMP}: `make test-modern` "
                   "installs one (tools/deps_modern.sh) and runs this test")
    elif not PLUGIN.is_file():
        problem = (f"plugin {PLUGIN} not built: `make test-modern` builds it "
                   "(cmake -S lammps_plugin -B build/modern -DFRAGMENT_PLUGIN=ON ...)")
    elif any(source.stat().st_mtime > PLUGIN.stat().st_mtime
             for source in (REPO / "lammps_plugin" / "src").iterdir()):
        problem = f"plugin {PLUGIN} is older than lammps_plugin/src: `make test-modern` rebuilds it"
    else:
        info = subprocess.run([str(MODERN_LMP), "-h"], capture_output=True, text=True,
                              env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=60)
        packages = info.stdout.split("Installed packages:", 1)[-1].split("List of", 1)[0]
        if info.returncode != 0 or "PLUGIN" not in packages.split():
            problem = f"{MODERN_LMP} has no PLUGIN package"
    if problem:
        if os.environ.get("FRAGMENT_REQUIRE_MODERN") == "1":
            pytest.fail(problem)
        pytest.skip(problem)


def run(program, workdir, ranks=1, deck=DECK, steps=None):
    """``deck`` in ``workdir`` with Debian's driver ("debian") or the modern
    LAMMPS and the plugin ("modern"); returns its log text."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.impact").write_text(deck)
    env = dict(os.environ, **MPI_ENV)
    if program == "modern":
        cmd = [str(MODERN_LMP), "-var", "plugin", "1", "-var", "plugin_path", str(PLUGIN)]
        launcher = [str(MODERN_MPIEXEC), "-n", str(ranks)]
    else:
        cmd = [str(driver_path())]
        launcher = [shutil.which("mpirun") or "mpirun", "-np", str(ranks), "--oversubscribe"]
    if steps is not None:
        cmd += ["-var", "steps", str(steps)]
    cmd += ["-in", "in.impact", "-log", "log.lammps", "-screen", "none"]
    if ranks > 1:
        cmd = launcher + cmd
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=300)
    log = (workdir / "log.lammps").read_text() if (workdir / "log.lammps").exists() else ""
    if proc.returncode != 0:
        pytest.fail(f"{program} LAMMPS failed ({proc.returncode}):\n"
                    f"{(proc.stdout + proc.stderr + log)[-3000:]}")
    return log


def energies(workdir):
    rows = np.loadtxt(workdir / "energies.txt", comments="#")
    return {name: rows[:, k] for k, name in enumerate(ENERGY_COLUMNS)}


def breaks(workdir):
    """Break record rows: step time id1 id2 x y z length."""
    text = (workdir / "breaks.txt").read_text().splitlines()
    assert text[1] == "# step time id1 id2 x y z length"
    return np.array([line.split() for line in text[2:]], dtype=float).reshape(-1, 8)


def final_state(workdir):
    lines = (workdir / "final.txt").read_text().splitlines()
    start = lines.index(next(line for line in lines if line.startswith("ITEM: ATOMS")))
    return np.array([line.split() for line in lines[start + 1:]], dtype=float)


def assert_same_run(old_dir, new_dir):
    """Energies, break record and final state of two runs of one deck agree
    to round-off."""
    old, new = energies(old_dir), energies(new_dir)
    np.testing.assert_array_equal(new["step"], old["step"])
    np.testing.assert_array_equal(new["broken"], old["broken"])
    np.testing.assert_array_equal(new["in_contact"], old["in_contact"])
    scale = old["etotal"][0]    # the projectile's kinetic energy, 86.4 kJ
    for name in ("ke", "pe", "ebond", "evdwl", "etotal"):
        np.testing.assert_allclose(new[name], old[name], rtol=1e-12, atol=1e-12 * scale,
                                   err_msg=name)
    b_old, b_new = breaks(old_dir), breaks(new_dir)
    np.testing.assert_array_equal(b_new[:, [0, 2, 3]], b_old[:, [0, 2, 3]])
    np.testing.assert_allclose(b_new[:, [1, 4, 5, 6, 7]], b_old[:, [1, 4, 5, 6, 7]],
                               rtol=1e-12, atol=1e-15)
    s_old, s_new = final_state(old_dir), final_state(new_dir)
    np.testing.assert_array_equal(s_new[:, :2], s_old[:, :2])
    np.testing.assert_allclose(s_new[:, 2:], s_old[:, 2:], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_plugin_in_modern_lammps_matches_debian_driver(tmp_path, ranks):
    require_modern()
    if ranks > 1 and not MODERN_MPIEXEC.is_file():
        pytest.skip(f"no MPICH mpiexec next to {MODERN_LMP}")
    debian_log = run("debian", tmp_path / "debian", ranks)
    modern_log = run("modern", tmp_path / "modern", ranks)

    # the two runs are what they claim to be: Debian's 29 Sep 2021 with the
    # driver, a newer LAMMPS with the three styles from the plugin
    assert debian_log.startswith("LAMMPS (29 Sep 2021")
    assert not modern_log.startswith("LAMMPS (29 Sep 2021")
    for kind, style in (("bond", "harmonic/break"), ("pair", "hardcore/inelastic"),
                        ("fix", "HARMONIC/BREAK")):
        assert f"{kind} style plugin {style}\n" in modern_log
    assert "style plugin" not in debian_log
    assert f"{ranks} MPI tasks" in modern_log and f"{ranks} MPI tasks" in debian_log

    # the deck does what it is for: the projectile hits, contacts, bonds break
    old = energies(tmp_path / "debian")
    assert len(old["step"]) == 26 and old["step"][-1] == 500
    assert old["in_contact"].max() > 0 and old["evdwl"].max() > 0
    assert old["broken"][-1] > 100
    assert len(breaks(tmp_path / "debian")) == old["broken"][-1]

    # the same energies at every 20th step, the same bonds broken at the
    # same steps in the same order (times, midpoints and lengths to
    # round-off) and the same final positions and velocities
    assert_same_run(tmp_path / "debian", tmp_path / "modern")


IMPULSE_DECK = DECK.replace("pair_style hardcore/inelastic vmax 1500 overlap 0.1",
                            "pair_style hardcore/impulse") \
    .replace("compute contact all pair hardcore/inelastic", "compute contact all pair hardcore/impulse")


@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_impulse_contacts_in_modern_lammps_match_debian_driver(tmp_path, ranks):
    """pair_style hardcore/impulse and its internal fix from the plugin:
    the same deck with perfectly hard cores, the same run as the driver's."""
    require_modern()
    if ranks > 1 and not MODERN_MPIEXEC.is_file():
        pytest.skip(f"no MPICH mpiexec next to {MODERN_LMP}")
    assert IMPULSE_DECK.count("hardcore/impulse") == 2
    run("debian", tmp_path / "debian", ranks, deck=IMPULSE_DECK)
    modern_log = run("modern", tmp_path / "modern", ranks, deck=IMPULSE_DECK)
    for kind, style in (("pair", "hardcore/impulse"), ("fix", "HARDCORE/IMPULSE")):
        assert f"{kind} style plugin {style}\n" in modern_log
    old = energies(tmp_path / "debian")
    # collisions happen (c_contact[3]: collisions of the step) and bonds break
    assert old["in_contact"].max() > 0 and old["broken"][-1] > 100
    assert np.all(old["evdwl"] == 0.0)
    assert_same_run(tmp_path / "debian", tmp_path / "modern")


def test_restart_in_modern_lammps_continues_as_with_debian_driver(tmp_path):
    """Split at step 250 by write_restart / read_restart (the plugin loaded
    again before read_restart): the same continuation in both programs, and
    in the modern one the record of the whole run with its time going on."""
    require_modern()
    for program in ("debian", "modern"):
        run(program, tmp_path / program, steps=250)
        run(program, tmp_path / program, deck=RESUME)
    assert_same_run(tmp_path / "debian", tmp_path / "modern")

    run("modern", tmp_path / "whole")
    split, whole = breaks(tmp_path / "modern"), breaks(tmp_path / "whole")
    assert (split[:, 0] <= 250).any() and (split[:, 0] > 250).any()
    np.testing.assert_array_equal(split[:, [0, 2, 3]], whole[:, [0, 2, 3]])
    # not to rounding: the setup of the resumed run evaluates the dashpots
    # with the full-step velocities of the restart file, the unbroken run
    # with the half-step ones of velocity Verlet (in both LAMMPS versions);
    # the midpoints move apart by up to ~1e-6 m (l0 = 0.02 m) by step 500
    np.testing.assert_allclose(split[:, 4:], whole[:, 4:], rtol=0, atol=1e-5)
    np.testing.assert_allclose(split[:, 1], split[:, 0] * 2.0e-7, rtol=1e-12)


def test_plugin_built_for_another_release_is_refused(tmp_path):
    """The plugin uses LAMMPS's classes directly, so one built against the
    headers of another release stops with an error instead of crashing."""
    require_modern()
    python = MODERN_LMP.parent / "python"
    if not python.is_file() or shutil.which("cmake") is None:
        pytest.skip(f"no cmake, or no Python next to {MODERN_LMP} to find its headers")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(REPO / "lammps_plugin"), "-B", str(build),
                 "-DFRAGMENT_PLUGIN=ON", f"-DLAMMPS_PYTHON={python}",
                 "-DLAMMPS_VERSION_NUMBER=20240829"],
                ["cmake", "--build", str(build), "-j", "2"]):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    (tmp_path / "in.load").write_text(
        f"plugin load {build / 'fragment_styles_plugin.so'}\nprint NOT_REACHED\n")
    proc = subprocess.run([str(MODERN_LMP), "-in", "in.load", "-log", "none"], cwd=tmp_path,
                          env=dict(os.environ, **MPI_ENV), capture_output=True, text=True,
                          timeout=120)
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0, output
    assert ("ERROR: fragment_styles_plugin.so was compiled against the headers of LAMMPS "
            "29 Aug 2024 and cannot be loaded into LAMMPS ") in output, output
    assert "NOT_REACHED" not in output
