"""pair_style hardcore/inelastic on two elements, where the answer is known.

A linear spring-dashpot contact of damping ratio zeta rebounds with
restitution exp(-pi zeta / sqrt(1 - zeta^2)) at any speed; its finite
duration makes the measured restitution depend on the time step
(omega0 dt) and, in oblique collisions, on the overlap (the pair rotates
while in contact). The bounds asserted here are the ones documented in
lammps_plugin/doc/pair_hardcore_inelastic.md.
"""

import numpy as np
import pytest

from conftest import HEADER, atoms_by_id, new_lammps, run_lmp

pytestmark = pytest.mark.lammps

MASS = 0.0216
D = 0.018


def contact_point(rel_pos, rel_vel, d, entering):
    """Free-flight point where |rel_pos + s rel_vel| = d (entry or exit)."""
    a = rel_vel @ rel_vel
    b = 2.0 * rel_pos @ rel_vel
    c = rel_pos @ rel_pos - d * d
    roots = np.roots([a, b, c]).real
    s = roots.min() if entering else roots.max()
    return (rel_pos + s * rel_vel) / d


def collide(speed, eta, impact_parameter, omega_dt=0.05, overlap=0.01, gap=0.05):
    """Two elements meet at relative ``speed`` from ``gap`` d apart; returns
    the measurements."""
    lmp = new_lammps()
    omega = speed / (overlap * D)
    dt = omega_dt / omega
    b = impact_parameter * D
    gap = gap * D
    xc = np.sqrt(D * D - b * b)
    lmp.commands_string(HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single {-(xc / 2 + gap)} {-b / 2} 0
create_atoms 1 single {xc / 2 + gap} {b / 2} 0
set atom 1 vx {speed / 2}
set atom 2 vx {-speed / 2}
pair_style hardcore/inelastic vmax {speed} overlap {overlap}
pair_coeff 1 1 {D} {eta}
neighbor {D} nsq
fix 1 all nve
timestep {dt}
run 0
""")
    x0, v0 = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
    nsteps = int((2 * gap / speed + 60.0 / omega) / dt) + 1
    lmp.command(f"run {nsteps}")
    x1, v1 = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
    lmp.close()

    g0, g1 = v0[1] - v0[0], v1[1] - v1[0]
    n_in = contact_point(x0[1] - x0[0], g0, D, entering=True)
    n_out = contact_point(x1[1] - x1[0], g1, D, entering=False)
    vn_in, vn_out = g0 @ n_in, g1 @ n_out
    tangential_in = np.linalg.norm(g0 - vn_in * n_in)
    tangential_out = np.linalg.norm(g1 - vn_out * n_out)
    momentum = MASS * v1.sum(axis=0)
    return {
        "restitution": -vn_out / vn_in,
        "tangential_ratio": tangential_out / tangential_in if b > 0 else 1.0,
        "momentum_error": np.abs(momentum - MASS * v0.sum(axis=0)).max() / (MASS * speed),
    }


@pytest.mark.parametrize("speed", [10.0, 1.0e3, 1.0e4])
@pytest.mark.parametrize("eta", [0.0, 0.2, 0.5, 1.0])
@pytest.mark.parametrize("impact_parameter", [0.0, 0.5])
def test_collision_restitution_momentum_tangential(speed, eta, impact_parameter):
    # one collision: off eta by where in a step the contact begins (the
    # mean over those places is eta, below)
    result = collide(speed, eta, impact_parameter)
    assert abs(result["restitution"] - eta) < 0.015
    assert result["momentum_error"] < 1e-12
    # central forces keep the angular momentum of the pair: the tangential
    # relative velocity at separation equals the one at first contact
    assert abs(result["tangential_ratio"] - 1.0) < 1e-9


def test_core_stays_hard_at_20_km_s():
    """At vmax = 20 km/s the deepest overlap is below the 'overlap' fraction."""
    lmp = new_lammps()
    speed, overlap = 2.0e4, 0.1
    omega = speed / (overlap * D)
    dt = 0.2 / omega
    lmp.commands_string(HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single {-0.6 * D} 0 0
create_atoms 1 single {0.6 * D} 0 0
set atom 1 vx {speed / 2}
set atom 2 vx {-speed / 2}
pair_style hardcore/inelastic vmax {speed} overlap {overlap}
pair_coeff 1 1 {D} 0.2
neighbor {D} nsq
fix 1 all nve
timestep {dt}
variable r equal sqrt((x[2]-x[1])^2)
""")
    closest = np.inf
    for _ in range(200):
        lmp.command("run 1 pre no post no")
        closest = min(closest, lmp.extract_variable("r"))
    lmp.close()
    deepest = (D - closest) / D
    assert 0.05 < deepest <= overlap


def deck_two_atoms(extra_pair="", timestep=1e-8, comm="comm_modify vel yes",
                   special="special_bonds lj/coul 1.0 1.0 1.0", speed=1000.0,
                   steps=100):
    return f"""
units si
atom_style bond
boundary s s s
{special}
{comm}
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single -0.01 0 0
create_atoms 1 single 0.01 0 0
set atom 1 vx {speed / 2}
set atom 2 vx {-speed / 2}
pair_style hardcore/inelastic {extra_pair}
pair_coeff 1 1 {D} 0.2
neighbor 0.01 nsq
fix 1 all nve
timestep {timestep}
run {steps}
"""


def test_time_step_too_large_is_an_error_naming_the_stable_step(tmp_path):
    # defaults: omega0 = 2e4 / (0.025 * 0.018) = 4.4e7 /s; dt = 1e-7 gives omega0 dt = 4.4
    proc = run_lmp(deck_two_atoms(timestep=1e-7), tmp_path, check=False)
    assert proc.returncode != 0
    assert "is unstable for the contact" in proc.output
    assert "use timestep <=" in proc.output


def test_coarse_time_step_is_a_warning(tmp_path):
    # omega0 = 2e4 / (0.1 * 0.018) = 1.1e7 /s: omega0 dt = 0.33, above 0.3
    proc = run_lmp(deck_two_atoms(timestep=3e-8, extra_pair="overlap 0.1"), tmp_path)
    assert "resolves the contact of types 1,1 coarsely" in proc.output


def test_needs_ghost_velocities(tmp_path):
    proc = run_lmp(deck_two_atoms(comm=""), tmp_path, check=False)
    assert proc.returncode != 0 and "comm_modify vel yes" in proc.output


def test_needs_pairs_between_bonded_elements(tmp_path):
    proc = run_lmp(deck_two_atoms(special="special_bonds lj/coul 0.0 1.0 1.0"), tmp_path,
                   check=False)
    assert proc.returncode != 0 and "special_bonds lj/coul 1.0 1.0 1.0" in proc.output


def test_overlap_beyond_maxoverlap_stops_the_run(tmp_path):
    # an approach 12x faster than vmax goes deeper than half the contact distance
    proc = run_lmp(deck_two_atoms(extra_pair="vmax 1000 overlap 0.1", timestep=1e-8, speed=12000.0,
                                  steps=1000),
                   tmp_path, check=False)
    assert proc.returncode != 0
    assert "above maxoverlap = 0.5" in proc.output and "Raise vmax" in proc.output


@pytest.mark.parametrize("settings, coeff, message", [
    ("vmax -1", "1 1 0.018 0.2", "vmax = -1 must be > 0"),
    ("overlap 1.5", "1 1 0.018 0.2", "overlap = 1.5 must be in (0, 1)"),
    ("overlap 0.2 maxoverlap 0.1", "1 1 0.018 0.2", "maxoverlap = 0.1 must be in (overlap, 1)"),
    ("speed 3", "1 1 0.018 0.2", "unknown keyword speed"),
    ("", "1 1 0.018 1.5", "eta = 1.5 must be in [0, 1]"),
    ("", "1 1 -0.018 0.2", "d = -0.018 must be > 0"),
    ("", "1 1 0.018", "needs I J d eta"),
])
def test_bad_coefficients_name_the_parameter_and_range(tmp_path, settings, coeff, message):
    deck = HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 1.0
pair_style hardcore/inelastic {settings}
pair_coeff {coeff}
"""
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert message in proc.output


def probe(label):
    """Deck lines printing: force on atom 1, the sum of the pair/local
    forces (single()), and the potential energy."""
    return f"""
compute pl all pair/local dist force
compute fsum all reduce sum c_pl[2]
variable fx1 equal fx[1]
variable fy1 equal fy[1]
variable fpl equal c_fsum
variable ep equal pe
fix p all print 1 "{label} ${{fx1}} ${{fy1}} ${{fpl}} ${{ep}}"
run 0
"""


def test_single_matches_compute_and_restart_keeps_settings(tmp_path):
    """pair/local (which calls single()) equals the force on the atoms; a
    restart keeps vmax, overlap and the coefficients."""
    deck = HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single 0 0 0
create_atoms 1 single 0.0171 0.001 0
set atom 1 vx 30 vy 5
pair_style hardcore/inelastic vmax 500 overlap 0.2
pair_coeff 1 1 {D} 0.3
neighbor 0.01 nsq
timestep 1e-9
thermo_style custom step pe
{probe("FORCE")}
unfix p
write_restart pair.restart
"""
    # a fresh process: `clear` would also drop the registered styles
    deck_after = f"""
read_restart pair.restart
comm_modify vel yes cutoff 0.06
neighbor 0.01 nsq
{probe("AFTER")}
"""
    proc = run_lmp(deck, tmp_path)
    proc_after = run_lmp(deck_after, tmp_path)
    proc.output += proc_after.output
    before = [line for line in proc.output.splitlines() if line.startswith("FORCE")][-1]
    after = [line for line in proc.output.splitlines() if line.startswith("AFTER")][-1]
    fx, fy, fpl, energy = map(float, before.split()[1:])
    assert np.hypot(fx, fy) == pytest.approx(abs(fpl), rel=1e-9)
    # hand computation of the same contact
    r_vec = np.array([0.0 - 0.0171, 0.0 - 0.001])
    r = np.linalg.norm(r_vec)
    omega = 500 / (0.2 * D)
    zeta = -np.log(0.3) / np.sqrt(np.pi ** 2 + np.log(0.3) ** 2)
    vn = np.array([30.0, 5.0]) @ r_vec / r
    mred = MASS / 2
    fmag = mred * (omega ** 2 * (D - r) - 2 * zeta * omega * vn)
    assert fx == pytest.approx(fmag * r_vec[0] / r, rel=1e-9)
    assert energy == pytest.approx(0.5 * mred * omega ** 2 * (D - r) ** 2, rel=1e-9)
    assert [float(v) for v in after.split()[1:]] == pytest.approx([fx, fy, fpl, energy],
                                                                  rel=1e-12)


def test_pair_style_named_again_restores_the_defaults(tmp_path):
    # vmax 100 would allow dt = 1e-7; the default vmax 2e4 does not
    deck = deck_two_atoms(extra_pair="vmax 100", timestep=1e-7).replace(
        "pair_coeff 1 1", "pair_style hardcore/inelastic\npair_coeff 1 1")
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0 and "is unstable for the contact" in proc.output


def approach_stats(separation, velocity, contactskin=0.002):
    """compute pair's vector for two elements ``separation`` apart along x,
    element 2 moving at ``velocity`` (element 1 at rest)."""
    from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR
    lmp = new_lammps()
    lmp.commands_string(HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single 0 0 0
create_atoms 1 single {separation} 0 0
set atom 2 vx {velocity}
pair_style hardcore/inelastic vmax 100 overlap 0.1 contactskin {contactskin}
pair_coeff 1 1 {D} 0.2
neighbor {D} nsq
compute p all pair hardcore/inelastic
thermo_style custom step c_p c_p[1] c_p[2] c_p[3]
fix 1 all nve
timestep 1e-9
run 0
""")
    vec = lmp.extract_compute("p", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR)
    out = [vec[k] for k in range(3)]
    lmp.close()
    return out


def test_approach_diagnostics_within_contact_range():
    # closing at 10 m/s, outside contact but within d + contactskin:
    # approach energy 0.5 m_red v^2 with m_red = m/2
    approaching, energy, in_contact = approach_stats(D + 0.001, -10.0)
    assert approaching == 1 and in_contact == 0
    assert energy == pytest.approx(0.5 * (MASS / 2) * 100.0, rel=1e-12)
    # separating: nothing approaches; beyond the contact range: not seen
    assert approach_stats(D + 0.001, 10.0)[:2] == [0, 0]
    assert approach_stats(D + 0.003, -10.0)[:2] == [0, 0]
    # in contact and closing
    approaching, energy, in_contact = approach_stats(0.99 * D, -10.0)
    assert approaching == 1 and in_contact == 1


def verlet_restitution(zeta, omega_dt, entry):
    """Head-on restitution of two equal elements as velocity Verlet
    integrates the contact (units omega = 1, speed 1, d = 0): the contact
    begins ``entry`` (0..1) of a step before the end of a drift."""
    dt, r, u, a, inside = omega_dt, entry * omega_dt, -1.0, 0.0, False
    while True:
        uhalf = u + 0.5 * dt * a
        r += dt * uhalf
        a = (-r - 2.0 * zeta * uhalf) if r < 0.0 else 0.0
        u = uhalf + 0.5 * dt * a
        inside = inside or r < 0.0
        if inside and r > 0.0 and u > 0.0:
            return u


def calibrated_zeta(eta, omega_dt, phases=64):
    """zeta whose mean restitution over ``phases`` entry points is eta."""
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        mean = np.mean([verlet_restitution(mid, omega_dt, (k + 0.5) / phases)
                        for k in range(phases)])
        lo, hi = (mid, hi) if mean > eta else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("omega_dt", [0.1, 0.2, 0.4])
@pytest.mark.parametrize("eta", [0.2, 0.5])
def test_restitution_calibrated_for_the_time_step(omega_dt, eta):
    # head on, the contact starting at 16 places within a step: the mean
    # restitution is eta (zeta calibrated for velocity Verlet at this step;
    # the continuous-time zeta gives 0.18 for eta = 0.2 at omega dt = 0.2),
    # and each collision is the one-dimensional Verlet map's
    speed, overlap, phases = 1.0e3, 0.01, 16
    omega = speed / (overlap * D)
    step_travel = speed * omega_dt / omega
    zeta = calibrated_zeta(eta, omega_dt)
    measured, expected = [], []
    for k in range(phases):
        gap = 0.05 * D + (k + 0.5) / phases * step_travel / 2
        measured.append(collide(speed, eta, 0.0, omega_dt=omega_dt, overlap=overlap,
                                gap=gap / D)["restitution"])
        # the gap left (in steps of travel) at the start of the step in
        # which the contact begins
        travel = 2 * gap / step_travel
        entry = travel - np.floor(travel)
        expected.append(verlet_restitution(zeta, omega_dt, entry))
    assert abs(np.mean(measured) - eta) < 0.005
    np.testing.assert_allclose(measured, expected, atol=1e-6)


def memory_per_rank(output):
    """LAMMPS's 'Per MPI rank memory allocation' of the last run, bytes."""
    line = [ln for ln in output.splitlines() if ln.startswith("Per MPI rank memory")][-1]
    return float(line.split("=")[1].split("|")[0]) * 1024 * 1024


@pytest.mark.parametrize("d", [0.018, 0.0195])
def test_memory_usage_counts_the_contact_list(tmp_path, d):
    """A 20^3 grid, spacing 0.02: with the contact list (contactskin 0.001)
    LAMMPS's memory figure holds its arrays and the positions it was built
    at; with d = 0.0195 each nearest-neighbour pair is a candidate."""
    n, pairs = 20 ** 3, 3 * 20 * 20 * 19
    memory = {}
    for skin in ("0", "0.001"):
        deck = HEADER + f"""
lattice sc 0.02
region box block -0.25 19.75 -0.25 19.75 -0.25 19.75
create_box 1 box
create_atoms 1 box
mass 1 {MASS}
pair_style hardcore/inelastic vmax 2000 overlap 0.1 contactskin {skin}
pair_coeff 1 1 {d} 0.2
neighbor 0.005 bin
run 0
"""
        memory[skin] = memory_per_rank(run_lmp(deck, tmp_path / skin).output)
    extra = memory["0.001"] - memory["0"]
    fixed = 4 * (n + 1) + 24 * n    # contact_first, x_at_build
    resolution = 0.001 * 1024 * 1024    # the figure has 4 digits
    if d < 0.019:    # no candidates
        assert abs(extra - fixed) < resolution
    else:            # contact_j, contact_atoms grow by push_back
        candidates = 4 * pairs + 4 * (n - 1)
        assert fixed + candidates - resolution < extra < fixed + 2 * candidates + resolution


LARGEST_DECK = HEADER + f"""
newton {{NEWTON}}
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
# three pairs far apart from each other, one per octant: closing at 10 m/s
# and at 30 m/s within contact range, and one at rest, overlapping
create_atoms 1 single -0.5 -0.5 -0.5
create_atoms 1 single {{-0.5 + D + 0.001}} -0.5 -0.5
create_atoms 1 single 0.5 0.5 0.5
create_atoms 1 single {{0.5 + D + 0.001}} 0.5 0.5
create_atoms 1 single -0.5 0.5 0.5
create_atoms 1 single {{-0.5 + 0.98 * D}} 0.5 0.5
set atom 2 vx -10.0
set atom 4 vx -{{V_FAST}}
pair_style hardcore/inelastic vmax 100 overlap 0.1 contactskin 0.002
pair_coeff 1 1 {D} 0.2
neighbor {D} bin
compute p all pair hardcore/inelastic
thermo_style custom step c_p c_p[4]
fix 1 all nve
timestep 1e-9
run 0
print "largest $(c_p[4]:%.17g) contact $(c_p:%.17g)" file out.txt
"""


@pytest.mark.parametrize("ranks, newton", [(1, "on"), (2, "on"), (2, "off")])
@pytest.mark.parametrize("v_fast", [30.0, 1.0])
def test_largest_pair_energy_is_the_largest_single_pair_on_any_ranks(tmp_path, ranks, newton, v_fast):
    deck = (LARGEST_DECK.replace("{-0.5 + D + 0.001}", repr(-0.5 + D + 0.001))
            .replace("{0.5 + D + 0.001}", repr(0.5 + D + 0.001))
            .replace("{-0.5 + 0.98 * D}", repr(-0.5 + 0.98 * D))
            .replace("{V_FAST}", repr(v_fast)).replace("{NEWTON}", newton))
    run_lmp(deck, tmp_path, np_ranks=ranks)
    words = (tmp_path / "out.txt").read_text().split()
    largest, contact = float(words[1]), float(words[3])
    # the overlapping pair at rest holds only its elastic energy, the
    # contact energy (it is the only contact); the others their approach
    # energy 0.5 m_red v^2
    closing = [0.5 * (MASS / 2) * v * v for v in (10.0, v_fast)]
    assert contact > 0
    assert largest == pytest.approx(max(closing + [contact]), rel=1e-12)
