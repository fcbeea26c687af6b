"""bond_style harmonic/break on systems of two to four elements.

Reference values: the period 2 pi sqrt(m_red / k) of a bonded pair, the
amplitude decay exp(-t / tau) of the dashpot, the breakup length lbar and
its weakening by f per neighbouring break.
"""

import numpy as np
import pytest

from conftest import HEADER, new_lammps, read_breaks, run_lmp

pytestmark = pytest.mark.lammps

MASS = 0.0216
K = 3.375e8
L0 = 0.02
LBAR = 1.016 * L0
MRED = MASS / 2
OMEGA = np.sqrt(K / MRED)
PERIOD = 2 * np.pi / OMEGA


def pair_deck(tau, stretch, steps, dt, extra="", mass2=MASS):
    """A bonded pair on x, stretched by ``stretch``, at rest."""
    return HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 2 box bond/types 1 extra/bond/per/atom 2
mass 1 {MASS}
mass 2 {mass2}
create_atoms 1 single 0 0 0
create_atoms 2 single {L0 + stretch} 0 0
create_bonds single/bond 1 1 2
bond_style harmonic/break
bond_coeff 1 {K} {L0} {LBAR} {tau} 1.0
pair_style hardcore/inelastic vmax 1000 overlap 0.1
pair_coeff * * 0.018 0.2
neighbor 0.005 nsq
fix 1 all nve
timestep {dt}
variable r equal x[2]-x[1]
variable e equal etotal
thermo_style custom step etotal
thermo_modify norm no
{extra}
run {steps}
"""


def read_columns(path):
    return np.loadtxt(path, comments="#")


def test_undamped_pair_period_and_energy_drift(tmp_path):
    dt = PERIOD / 200
    window = 2000    # ten periods
    extra = (f"fix r all ave/time 1 1 1 v_r file r.txt format \" %.15g\"\n"
             f"fix e all ave/time 1 {window} {window} v_e file e.txt format \" %.15g\"\n"
             f"run 4000\nunfix r")
    run_lmp(pair_deck(0.0, 0.0002, 200 * 1000 - 4000, dt, extra), tmp_path)

    r = read_columns(tmp_path / "r.txt")
    t, u = r[:, 0] * dt, r[:, 1] - L0
    up = np.nonzero((u[:-1] < 0) & (u[1:] >= 0))[0]
    crossings = t[up] - u[up] * (t[up + 1] - t[up]) / (u[up + 1] - u[up])
    period = np.diff(crossings).mean()
    assert period == pytest.approx(PERIOD, rel=1e-3)

    e = read_columns(tmp_path / "e.txt")[:, 1]
    assert len(e) >= 99    # 1000 periods in windows of ten
    assert abs(e[-1] - e[0]) / e[0] < 1e-6


@pytest.mark.parametrize("mass2", [MASS, 3 * MASS])
def test_damped_pair_amplitude_decays_with_tau(tmp_path, mass2):
    tau = 10 * PERIOD
    dt = PERIOD / 400
    extra = 'fix r all ave/time 1 1 1 v_r file r.txt format " %.15g"'
    run_lmp(pair_deck(tau, 0.0002, int(3 * tau / dt), dt, extra, mass2=mass2), tmp_path)
    r = read_columns(tmp_path / "r.txt")
    t, u = r[:, 0] * dt, np.abs(r[:, 1] - L0)
    peaks = np.nonzero((u[1:-1] > u[:-2]) & (u[1:-1] >= u[2:]))[0] + 1
    slope = np.polyfit(t[peaks], np.log(u[peaks]), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=0.01)


def cluster(lmp, velocities):
    """Three bonded elements in an L, damping on, given velocities."""
    lmp.commands_string(HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1 extra/bond/per/atom 2
mass 1 {MASS}
create_atoms 1 single 0 0 0
create_atoms 1 single {L0} 0 0
create_atoms 1 single 0 {L0} 0
create_bonds single/bond 1 1 2
create_bonds single/bond 1 1 3
bond_style harmonic/break
bond_coeff 1 {K} {L0} {LBAR} {PERIOD} 1.0
pair_style hardcore/inelastic vmax 1000 overlap 0.1
pair_coeff 1 1 0.018 0.2
neighbor 0.005 nsq
fix 1 all nve
timestep {PERIOD / 100}
""")
    for atom_id, (vx, vy) in enumerate(velocities, start=1):
        lmp.command(f"set atom {atom_id} vx {vx} vy {vy}")
    lmp.command("run 0")


def kinetic_energy_and_angular_momentum(lmp):
    from conftest import atoms_by_id

    x, v = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
    com = x.mean(axis=0)
    ke = 0.5 * MASS * (v ** 2).sum()
    lz = MASS * np.cross(x - com, v)[:, 2].sum()
    return ke, lz


def test_damping_spares_a_translating_cluster():
    lmp = new_lammps()
    cluster(lmp, [(30.0, -20.0)] * 3)
    ke0, _ = kinetic_energy_and_angular_momentum(lmp)
    lmp.command("run 2000")
    ke1, _ = kinetic_energy_and_angular_momentum(lmp)
    lmp.close()
    assert abs(ke1 - ke0) / ke0 < 1e-12


def test_damping_conserves_angular_momentum_of_a_rotating_cluster():
    lmp = new_lammps()
    spin = 500.0    # rad/s about the centre of mass; stretches bonds by ~1e-6 l0
    com = np.array([L0, L0]) / 3
    positions = np.array([[0, 0], [L0, 0], [0, L0]]) - com
    velocities = [(-spin * y, spin * x) for x, y in positions]
    cluster(lmp, velocities)
    _, lz0 = kinetic_energy_and_angular_momentum(lmp)
    lmp.command("run 5000")
    _, lz1 = kinetic_energy_and_angular_momentum(lmp)
    lmp.close()
    assert abs(lz1 - lz0) / abs(lz0) < 1e-10


SPEED = 1.0       # m/s, the speed at which bonds are pulled apart
DT = 1.0e-7       # one step moves a pulled element by 1e-7 m


def star_deck(weaken, pulls, record="breaks.txt", extra_setup=""):
    """Element 2 at the centre, bonded to 1 (-x), 3 (+x) and 4 (+y).

    Every element is moved by fix move; ``pulls`` is a list of (atom, steps):
    that atom moves straight away from the centre for that many steps.
    """
    deck = HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1 extra/bond/per/atom 3
mass 1 {MASS}
create_atoms 1 single {-L0} 0 0
create_atoms 1 single 0 0 0
create_atoms 1 single {L0} 0 0
create_atoms 1 single 0 {L0} 0
create_bonds single/bond 1 1 2
create_bonds single/bond 1 2 3
create_bonds single/bond 1 2 4
bond_style harmonic/break file {record}
bond_coeff 1 {K} {L0} {LBAR} 0 {weaken}
pair_style hardcore/inelastic vmax 1000 overlap 0.1
pair_coeff 1 1 0.018 0.2
neighbor 0.005 nsq
timestep {DT}
{extra_setup}
thermo_style custom step f_HARMONIC_BREAK[1] f_HARMONIC_BREAK[2] pe
"""
    direction = {1: (-1, 0), 3: (1, 0), 4: (0, 1)}
    for n, (atom, steps) in enumerate(pulls):
        dx, dy = direction[atom]
        deck += f"""
group pulled{n} id {atom}
fix pull{n} pulled{n} move linear {SPEED * dx} {SPEED * dy} 0
run {steps}
unfix pull{n}
"""
    return deck


def break_lengths(path):
    return {(int(r[2]), int(r[3])): r[7] for r in read_breaks(path)}


def test_pulled_bond_breaks_when_it_first_exceeds_lbar_and_never_rebonds(tmp_path):
    steps = int(1.1 * (LBAR - L0) / (SPEED * DT))
    deck = star_deck(1.0, [(1, steps)])
    # push element 1 back to where it started: the bond stays broken
    deck += f"""
group back id 1
fix back back move linear {SPEED} 0 0
run {steps}
variable nleft equal f_HARMONIC_BREAK[2]
variable ebond equal ebond
thermo_style custom step v_nleft ebond
run 0
print "LEFT ${{nleft}} ${{ebond}}"
"""
    proc = run_lmp(deck, tmp_path)
    lengths = break_lengths(tmp_path / "breaks.txt")
    assert list(lengths) == [(1, 2)]
    assert LBAR < lengths[(1, 2)] <= LBAR + SPEED * DT * (1 + 1e-6)
    left = [line for line in proc.output.splitlines() if line.startswith("LEFT")][-1]
    assert float(left.split()[1]) == 2
    records = read_breaks(tmp_path / "breaks.txt")
    assert len(records) == 1    # recorded once, not again after the push back


def test_weakening_multiplies_a_neighbours_breakup_length_by_f_then_f_squared(tmp_path):
    f = 0.995    # f^2 lbar = 1.0059 l0: still above the rest length
    steps = int(1.1 * (LBAR - L0) / (SPEED * DT))
    run_lmp(star_deck(f, [(1, steps), (4, steps), (3, steps)]), tmp_path)
    lengths = break_lengths(tmp_path / "breaks.txt")
    assert set(lengths) == {(1, 2), (2, 4), (2, 3)}
    step_travel = SPEED * DT * (1 + 1e-6)
    for bond, expected in [((1, 2), LBAR), ((2, 4), LBAR * f), ((2, 3), LBAR * f * f)]:
        assert expected < lengths[bond] <= expected + step_travel


def test_weakening_survives_write_data_and_read_data(tmp_path):
    """After the (1,2) break, a data file keeps element 2's count: bond (2,3)
    then breaks at f lbar in the new run."""
    f = 0.995
    steps = int(1.1 * (LBAR - L0) / (SPEED * DT))
    run_lmp(star_deck(f, [(1, steps)]) + "write_data star.data\n", tmp_path)
    deck = HEADER + f"""
fix HARMONIC_BREAK_COUNT all property/atom i_harmonic_break_count i_harmonic_break_fresh &
    ghost yes
bond_style harmonic/break file breaks2.txt
pair_style hardcore/inelastic vmax 1000 overlap 0.1
read_data star.data fix HARMONIC_BREAK_COUNT NULL HARMONIC_BREAK_COUNT
neighbor 0.005 nsq
timestep {DT}
group pulled id 3
fix pull pulled move linear {SPEED} 0 0
run {steps}
"""
    run_lmp(deck, tmp_path)
    lengths = break_lengths(tmp_path / "breaks2.txt")
    assert list(lengths) == [(2, 3)]
    assert LBAR * f < lengths[(2, 3)] <= LBAR * f + SPEED * DT * (1 + 1e-6)


def test_single_matches_compute(tmp_path):
    """compute bond/local (single()) gives the force the atoms feel."""
    deck = pair_deck(PERIOD, 0.0001, 0, PERIOD / 100, extra="""
set atom 1 vx 3.0
compute bl all bond/local dist force engpot
compute bsum all reduce sum c_bl[2] c_bl[3]
variable fx1 equal fx[1]
variable fbl equal c_bsum[1]
variable ebl equal c_bsum[2]
variable eb equal ebond
thermo_style custom step ebond v_fx1 v_fbl v_ebl
thermo_modify format float %.15g
fix p all print 1 "SINGLE ${fx1} ${fbl} ${ebl} ${eb}"
""")
    proc = run_lmp(deck, tmp_path)
    line = [line for line in proc.output.splitlines() if line.startswith("SINGLE")][-1]
    fx1, fbl, ebl, eb = map(float, line.split()[1:])
    stretch = 0.0001
    spring = K * stretch
    # element 1 approaches element 2 at 3 m/s: the dashpot pushes it back
    damping = (2.0 / PERIOD) * MRED * 3.0
    assert fx1 == pytest.approx(spring - damping, rel=1e-9)
    assert abs(fbl) == pytest.approx(abs(fx1), rel=1e-9)
    assert ebl == pytest.approx(0.5 * K * stretch ** 2, rel=1e-9)
    assert eb == pytest.approx(ebl, rel=1e-12)


@pytest.mark.parametrize("coeff, message", [
    ("1 -1 0.02 0.0203 0 1", "k = -1 must be > 0"),
    ("1 1 0 0.0203 0 1", "l0 = 0 must be > 0"),
    ("1 1 0.02 0.02 0 1", "lbar = 0.02 must be > l0 = 0.02"),
    ("1 1 0.02 0.0203 -1 1", "tau = -1 must be >= 0"),
    ("1 1 0.02 0.0203 0 0", "f = 0 must be in (0, 1]"),
    ("1 1 0.02 0.0203 0 1.5", "f = 1.5 must be in (0, 1]"),
    ("1 1 0.02 0.0203 0", "needs 5 coefficients: k l0 lbar tau f"),
])
def test_bad_coefficients_name_the_parameter_and_range(tmp_path, coeff, message):
    deck = HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
bond_style harmonic/break
bond_coeff {coeff}
"""
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert message in proc.output


def test_damping_needs_ghost_velocities(tmp_path):
    deck = pair_deck(PERIOD, 0.0, 10, PERIOD / 100).replace("comm_modify vel yes", "comm_modify")
    deck = deck.replace("pair_style hardcore/inelastic vmax 1000 overlap 0.1\n"
                        "pair_coeff 1 1 0.018 0.2\n", "pair_style zero 0.02\npair_coeff * *\n")
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert "comm_modify vel yes" in proc.output


def test_state_fix_exists_once_coefficients_are_set(tmp_path):
    """bond_style before the box: f_HARMONIC_BREAK is usable before a run."""
    deck = HEADER + f"""
bond_style harmonic/break
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1 extra/bond/per/atom 1
bond_coeff 1 {K} {L0} {LBAR} 0 1
fix counts all ave/time 1 1 1 f_HARMONIC_BREAK[1] f_HARMONIC_BREAK[2] file counts.txt
mass 1 {MASS}
create_atoms 1 single 0 0 0
create_atoms 1 single {L0} 0 0
create_bonds single/bond 1 1 2
pair_style zero 0.02
pair_coeff * *
run 2
"""
    run_lmp(deck, tmp_path)
    assert np.loadtxt(tmp_path / "counts.txt")[-1].tolist() == [2, 0, 1]
