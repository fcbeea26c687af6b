"""harmonic/break and hardcore/inelastic on one and two MPI ranks, and
across a restart: same answers, every bond accounted for."""

import numpy as np
import pytest

from conftest import read_breaks, read_dump_by_id, run_lmp

pytestmark = [pytest.mark.lammps, pytest.mark.mpi]

L0 = 0.02


def lattice_setup(size, lbar, weaken, tau, newton="on"):
    """A simple-cubic block of ``size`` elements, nearest neighbours bonded."""
    nx, ny, nz = size
    return f"""
units si
atom_style bond
boundary s s s
newton on {newton}
special_bonds lj/coul 0.0 1.0 1.0
comm_modify vel yes cutoff 0.05
lattice sc {L0}
region box block -0.25 {nx - 0.75} -0.25 {ny - 0.75} -0.25 {nz - 0.75}
create_box 1 box bond/types 1 extra/bond/per/atom 6 extra/special/per/atom 6
create_atoms 1 box
mass 1 0.0216
bond_style harmonic/break file breaks.txt
bond_coeff 1 3.375e8 {L0} {lbar} {tau} {weaken}
neighbor 0.005 bin
neigh_modify every 1 delay 0 check yes
# bonds between nearest neighbours (create_bonds wants 1-2 weights of 0)
pair_style zero 0.021
pair_coeff * *
create_bonds many all all 1 0.019 0.021
# hard cores act between bonded elements too
special_bonds lj/coul 1.0 1.0 1.0
pair_style hardcore/inelastic vmax 2000 overlap 0.1
pair_coeff 1 1 0.018 0.2
"""


def block_deck(speed, lbar, weaken, tau, newton="on", steps=1000):
    """A 10 x 10 x 10 block with seeded random velocities."""
    return lattice_setup((10, 10, 10), lbar, weaken, tau, newton) + f"""
velocity all create {0.0216 * speed ** 2 / (3 * 1.380649e-23)} 4928459 loop geom
fix 1 all nve
timestep 1.0e-7
variable broken equal f_HARMONIC_BREAK[1]
variable left equal f_HARMONIC_BREAK[2]
thermo_style custom step ke pe v_broken v_left
thermo 100
run {steps}
compute bl all property/local batom1 batom2
dump bonds all local {steps} bonds.txt c_bl[1] c_bl[2]
dump atoms all custom {steps} atoms.txt id x y z vx vy vz
dump_modify atoms format float %.17g
print "COUNTS ${{broken}} ${{left}}"
run 0
"""


def counts(proc):
    line = [line for line in proc.output.splitlines() if line.startswith("COUNTS")][-1]
    return tuple(int(float(v)) for v in line.split()[1:])


def surviving_bonds(path):
    lines = path.read_text().splitlines()
    start = max(i for i, line in enumerate(lines) if line.startswith("ITEM: ENTRIES"))
    rows = np.array([line.split() for line in lines[start + 1:]], dtype=int).reshape(-1, 2)
    return {tuple(sorted(row)) for row in rows}


def test_block_without_breaking_agrees_on_one_and_two_ranks(tmp_path):
    results = {}
    for ranks in (1, 2):
        run_lmp(block_deck(speed=5.0, lbar=1.5 * L0, weaken=1.0, tau=1.6e-4),
                tmp_path / f"np{ranks}", np_ranks=ranks)
        results[ranks] = read_dump_by_id(tmp_path / f"np{ranks}" / "atoms.txt",
                                         ["x", "y", "z", "vx", "vy", "vz"])
    x1, x2 = results[1][:, :3], results[2][:, :3]
    assert np.abs(x1 - x2).max() / np.abs(x1).max() < 1e-9
    v1, v2 = results[1][:, 3:], results[2][:, 3:]
    assert np.abs(v1 - v2).max() / np.abs(v1).max() < 1e-6


@pytest.mark.parametrize("ranks, newton", [(1, "on"), (2, "on"), (2, "off")])
def test_every_break_is_recorded_once_and_bonds_add_up(tmp_path, ranks, newton):
    proc = run_lmp(block_deck(speed=200.0, lbar=1.016 * L0, weaken=0.95, tau=1.6e-4,
                              newton=newton), tmp_path, np_ranks=ranks)
    broken, left = counts(proc)
    initial = 3 * 10 * 10 * 9
    records = read_breaks(tmp_path / "breaks.txt")
    pairs = [tuple(int(v) for v in row[2:4]) for row in records]
    surviving = surviving_bonds(tmp_path / "bonds.txt")
    assert broken > 100    # the scene does break
    assert initial == left + broken == len(surviving) + len(records)
    assert len(set(pairs)) == len(pairs)          # each break once
    assert not set(pairs) & surviving             # a recorded bond is gone
    assert all(a < b for a, b in pairs)


def bar_deck(first_steps, restart_steps=None):
    """A 20 x 2 x 2 bar pulled at both ends; optionally split by a restart."""
    setup = lattice_setup((20, 2, 2), 1.016 * L0, 0.995, 1.6e-4) + """
region left block INF 0.5 INF INF INF INF
region right block 18.5 INF INF INF INF INF
group left region left
group right region right
"""
    # the ends move at constant velocity: no force acts on them
    motion = """
fix 1 all nve
fix holdleft left setforce 0 0 0
fix holdright right setforce 0 0 0
timestep 1.0e-7
"""
    start = """
velocity left set -10.0 0 0 units box
velocity right set 10.0 0 0 units box
"""
    deck = setup + start + motion + f"run {first_steps}\n"
    if restart_steps is None:
        return deck, None
    deck += "write_restart bar.restart\n"
    # restart files keep no path: the input names the record again
    resumed = """
read_restart bar.restart
fix_modify HARMONIC_BREAK file breaks.txt append yes
comm_modify vel yes cutoff 0.05
neighbor 0.005 bin
neigh_modify every 1 delay 0 check yes
""" + motion + f"run {restart_steps}\n"
    return deck, resumed


def test_restart_breaks_the_same_bonds_at_the_same_steps(tmp_path):
    # the bar yields at step ~2486 and a crack cascade runs for ~10 steps,
    # driven by weakening (f = 0.995): split the run in the middle of it
    steps, split_at = 3000, 2490
    whole, _ = bar_deck(steps)
    run_lmp(whole, tmp_path / "whole", np_ranks=2)
    first, resumed = bar_deck(split_at, steps - split_at)
    run_lmp(first, tmp_path / "split", np_ranks=2)
    run_lmp(resumed, tmp_path / "split", np_ranks=2)

    reference = read_breaks(tmp_path / "whole" / "breaks.txt")
    split = read_breaks(tmp_path / "split" / "breaks.txt")
    assert len(reference) > 10
    assert (reference[:, 0] <= split_at).any() and (reference[:, 0] > split_at).any()
    np.testing.assert_array_equal(split[:, [0, 2, 3]], reference[:, [0, 2, 3]])
    np.testing.assert_allclose(split[:, 4:], reference[:, 4:], rtol=1e-9)


def test_ghost_cutoff_shorter_than_lbar_is_an_error(tmp_path):
    deck = block_deck(speed=5.0, lbar=1.5 * L0, weaken=1.0, tau=0, steps=10)
    deck = deck.replace("comm_modify vel yes cutoff 0.05", "comm_modify vel yes cutoff 0.025")
    proc = run_lmp(deck, tmp_path, np_ranks=2, check=False)
    assert proc.returncode != 0
    assert "breakup length plus the neighbour skin, 0.035" in proc.output


@pytest.mark.parametrize("ranks", [1, 2])
def test_undamped_unbreaking_bonds_match_stock_harmonic(tmp_path, ranks):
    """With tau = 0 and no break, harmonic/break is bond_style harmonic
    (K = k/2): same energy, pressure (virial) and forces."""
    results = {}
    for style, coeff in [("harmonic/break", f"3.375e8 {L0} {1.5 * L0} 0 1"),
                         ("harmonic", f"1.6875e8 {L0}")]:
        deck = lattice_setup((6, 6, 6), 1.5 * L0, 1.0, 0.0) + f"""
displace_atoms all random 0.0004 0.0004 0.0004 7254 units box
bond_style {style}
bond_coeff 1 {coeff}
thermo_style custom step ebond press pxy
thermo_modify format float %.15g
variable eb equal ebond
variable p equal press
variable pxy equal pxy
fix out all print 1 "PARITY ${{eb}} ${{p}} ${{pxy}}"
dump forces all custom 1 forces.txt id fx fy fz
dump_modify forces format float %.17g
run 0
"""
        workdir = tmp_path / style.replace("/", "_")
        proc = run_lmp(deck, workdir, np_ranks=ranks)
        line = [row for row in proc.output.splitlines() if row.startswith("PARITY")][-1]
        results[style] = (np.array(line.split()[1:], dtype=float),
                          read_dump_by_id(workdir / "forces.txt", ["fx", "fy", "fz"]))
    (ours, f_ours), (stock, f_stock) = results["harmonic/break"], results["harmonic"]
    assert ours[0] > 0
    np.testing.assert_allclose(ours, stock, rtol=1e-10)
    np.testing.assert_allclose(f_ours, f_stock, rtol=1e-9, atol=1e-9 * np.abs(f_stock).max())


@pytest.mark.parametrize("ranks", [1, 2])
def test_contact_list_gives_the_same_trajectory_as_the_full_list(tmp_path, ranks):
    """The contact list (automatic contactskin = (l0 - d)/2 here) only drops
    pairs that cannot touch before it is rebuilt: same run as without it."""
    results = {}
    for label, keyword in [("auto", ""), ("full", "contactskin 0")]:
        deck = block_deck(speed=200.0, lbar=1.016 * L0, weaken=0.95, tau=1.6e-4, steps=600)
        deck = deck.replace("pair_style hardcore/inelastic vmax 2000 overlap 0.1",
                            f"pair_style hardcore/inelastic vmax 2000 overlap 0.1 {keyword}")
        run_lmp(deck, tmp_path / label, np_ranks=ranks)
        results[label] = read_dump_by_id(tmp_path / label / "atoms.txt", ["x", "y", "z"])
        results[label + "_breaks"] = read_breaks(tmp_path / label / "breaks.txt")
    assert len(results["auto_breaks"]) > 100
    np.testing.assert_array_equal(results["auto_breaks"][:, :4], results["full_breaks"][:, :4])
    np.testing.assert_allclose(results["auto"], results["full"], rtol=0, atol=1e-12)
