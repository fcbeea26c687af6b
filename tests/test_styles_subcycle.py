"""fix nve/subcycle on a few elements, where the answer is velocity Verlet.

Without bonds the scheme is velocity Verlet at the substep h = dt/N for
the elements that touch and exact free flight for the others, so a
collision ends as under ``fix nve`` at ``timestep h``: to round-off, as
long as no contact begins exactly at a step's end (where round-off
decides on which side of d a pair is; the gaps here avoid it).
"""

import numpy as np
import pytest

from conftest import HEADER, atoms_by_id, new_lammps, run_lmp

pytestmark = pytest.mark.lammps

MASS = 0.0216
D = 0.018


def row(positions, velocities, eta, nsub, h, steps, vmax, overlap=0.01, bonds=""):
    """Elements at ``positions`` (x, y) with ``velocities`` (vx, vy) run
    ``steps`` steps of fix nve/subcycle ``nsub`` at timestep nsub h (or fix
    nve at h, nsub = 0); positions, velocities and the fix's vector."""
    lmp = new_lammps()
    atoms = "\n".join(f"create_atoms 1 single {x} {y} 0" for x, y in positions)
    speeds = "\n".join(f"set atom {k + 1} vx {vx} vy {vy}" for k, (vx, vy) in enumerate(velocities))
    fix = f"fix 1 all nve/subcycle {nsub}" if nsub else "fix 1 all nve"
    dt = h * max(nsub, 1)
    lmp.commands_string(HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1 extra/bond/per/atom 4 extra/special/per/atom 8
mass 1 {MASS}
{atoms}
{speeds}
pair_style hardcore/inelastic vmax {vmax} overlap {overlap}
pair_coeff 1 1 {D} {eta}
{bonds}
neighbor {D} nsq
neigh_modify every 1 delay 0 check yes
{fix}
timestep {dt}
run 0
""")
    vector = []
    for _ in range(steps):
        lmp.command("run 1 pre no post no")
        if nsub:
            vector.append([lmp.extract_fix("1", 0, 1, k) for k in range(5)])
    x, v = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
    lmp.close()
    return x, v, np.array(vector)


def omega(vmax, overlap=0.01):
    return vmax / (overlap * D)


@pytest.mark.parametrize("nsub", [4, 16])
@pytest.mark.parametrize("eta", [0.0, 0.2, 1.0])
@pytest.mark.parametrize("impact_parameter", [0.0, 0.5])
def test_two_body_collision_is_velocity_verlet_at_the_substep(nsub, eta, impact_parameter):
    speed = 1000.0
    h = 0.05 / omega(speed)
    b = impact_parameter * D
    xc = np.sqrt(D * D - b * b) / 2 + 0.0537 * D
    pos, vel = [(-xc, -b / 2), (xc, b / 2)], [(speed / 2, 0.0), (-speed / 2, 0.0)]
    substeps = 64 * 16    # the approach and the contact (about 63 substeps) and beyond
    x0, v0, _ = row(pos, vel, eta, 0, h, substeps, speed)
    x1, v1, vec = row(pos, vel, eta, nsub, h, substeps // nsub, speed)
    assert np.abs(v1 - v0).max() < 1e-9 * speed
    assert np.abs(x1 - x0).max() < 1e-12
    assert np.abs(v1.sum(axis=0)).max() < 1e-12 * speed      # momentum (equal masses)
    assert vec[:, 0].max() == 2 and vec[-1, 3] == nsub       # both in the substeps once touching


def test_an_element_reached_within_a_step_joins_the_substeps():
    # 1 hits 2 at rest, which is pushed into 3 at rest within the same
    # step (a step of 1024 substeps holds the whole sequence): 3 cannot be
    # found at the step's start, only when 2 reaches it
    speed = 1000.0
    h = 0.05 / omega(speed)
    gap = 0.0211 * D
    pos = [(-D - gap, 0.0), (0.0, 0.0), (D + gap, 0.0)]
    vel = [(speed, 0.0), (0.0, 0.0), (0.0, 0.0)]
    x0, v0, _ = row(pos, vel, 0.5, 0, h, 4096, speed)
    x1, v1, vec = row(pos, vel, 0.5, 1024, h, 4, speed)
    assert np.abs(v1 - v0).max() < 1e-9 * speed
    assert v1[2, 0] > 0.1 * speed                      # 3 was hit
    assert vec[0, 0] == 3                              # all three in the first step's substeps
    assert np.abs(v1.sum(axis=0) - v0.sum(axis=0)).max() < 1e-12 * speed


def test_an_element_nothing_reaches_moves_as_under_fix_nve():
    """Free flight is fix nve's x += dt v at every step, to the bit."""
    speed = 1000.0
    h = 0.05 / omega(speed)
    nsub = 16
    pos = [(-D, 0.0), (0.1 * D, 0.0), (0.5, 0.3)]
    vel = [(speed, 0.0), (0.0, 0.0), (-200.0, 300.0)]
    x1, v1, vec = row(pos, vel, 0.2, nsub, h, 64, speed)
    dt = float(f"{h * nsub}")
    expected = np.array([0.5, 0.3, 0.0])
    for _ in range(64):
        expected = expected + dt * np.array([-200.0, 300.0, 0.0])
    assert x1[2].tolist() == expected.tolist() and v1[2].tolist() == [-200.0, 300.0, 0.0]
    assert vec[:, 0].max() == 2                        # only the colliding pair
    assert abs(v1[1, 0]) > 0.1 * speed


def test_one_substep_with_bonds_is_fix_nve():
    """N = 1 with bonds: the kicks of fix nve split in two (bonds, then
    contacts), the same to round-off over a short impact on a bonded pair."""
    speed = 300.0
    h = 0.2 / omega(speed)
    l0 = 0.02
    pos = [(-l0 / 2, 0.0), (l0 / 2, 0.0), (-l0 / 2 - D - 0.0537 * D, 0.001)]
    vel = [(0.0, 0.0), (0.0, 0.0), (speed, 0.0)]
    bonds = (f"bond_style harmonic/break\nbond_coeff 1 3.375e8 {l0} {1.016 * l0} 1.6e-4 1.0\n"
             "create_bonds single/bond 1 1 2")
    x0, v0, _ = row(pos, vel, 0.2, 0, h, 400, speed, bonds=bonds)
    x1, v1, _ = row(pos, vel, 0.2, 1, h, 400, speed, bonds=bonds)
    assert np.abs(v1 - v0).max() < 1e-8 * speed
    assert np.abs(v0[:2]).max() > 1.0                  # the bonded pair was hit


@pytest.mark.parametrize("fix, pair, message", [
    ("fix 1 all nve/subcycle 0", "hardcore/inelastic", "N = 0 must be >= 1"),
    ("fix 1 all nve/subcycle", "hardcore/inelastic", "fix ID all nve/subcycle N"),
    ("group one id 1\nfix 1 one nve/subcycle 4", "hardcore/inelastic", "must be for group all"),
    ("fix 1 all nve/subcycle 4", "hardcore/impulse", "needs pair_style hardcore/inelastic"),
    ("fix 1 all nve/subcycle 4\nfix 2 all nve/subcycle 4", "hardcore/inelastic", "only one may be defined"),
    ("neigh_modify delay 5\nfix 1 all nve/subcycle 4", "hardcore/inelastic", "needs neigh_modify every 1 delay 0"),
    ("fix 1 all nve/subcycle 4\nminimize 0 0 10 10", "hardcore/inelastic", "minimize would see no contact forces"),
])
def test_bad_use_is_a_one_line_error(tmp_path, fix, pair, message):
    coeff = "" if pair == "hardcore/impulse" else " vmax 1000 overlap 0.01"
    deck = HEADER + f"""
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
create_atoms 1 single -0.01 0 0
create_atoms 1 single 0.01 0 0
pair_style {pair}{coeff}
pair_coeff 1 1 {D} 0.2
neighbor 0.01 nsq
neigh_modify every 1 delay 0 check yes
{fix}
timestep 1e-8
run 10
"""
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    errors = [ln for ln in proc.output.splitlines() if ln.startswith("ERROR")]
    assert errors and message in errors[0], proc.output[-1500:]


def parallel_deck(nsub, h, steps, speed, positions, velocities):
    """The row of ``positions`` on the x axis as a deck for build/lmp,
    printing each element's velocity at the end (``processors 2 1 1``:
    on two ranks each half of the x axis has its own)."""
    atoms = "\n".join(f"create_atoms 1 single {x} {y} 0" for x, y in positions)
    speeds = "\n".join(f"set atom {k + 1} vx {vx} vy {vy}" for k, (vx, vy) in enumerate(velocities))
    prints = "\n".join(f'print "V {k + 1} $(vx[{k + 1}]:%.17g) $(vy[{k + 1}]:%.17g)"'
                        for k in range(len(positions)))
    fix = f"fix 1 all nve/subcycle {nsub}" if nsub else "fix 1 all nve"
    return f"""
units si
atom_style bond
atom_modify map array
boundary s s s
processors * 1 1
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {MASS}
{atoms}
{speeds}
pair_style hardcore/inelastic vmax {speed} overlap 0.01
pair_coeff 1 1 {D} 0.5
neighbor {D} bin
neigh_modify every 1 delay 0 check yes
{fix}
timestep {h * max(nsub, 1)}
run {steps}
{prints}
"""


def printed_velocities(output):
    rows = [ln.split() for ln in output.splitlines() if ln.startswith("V ")]
    return np.array([[float(r[2]), float(r[3])] for r in rows])


@pytest.mark.mpi
def test_contacts_across_ranks_are_those_of_one_rank(tmp_path):
    """A row of four, two on each rank: 1 hits 2, 2 is pushed into 3 (on
    the other rank) and 3 into 4 within single steps: the ghosts follow
    their owners through the substeps, and the row ends as on one rank
    and as under fix nve at the substep."""
    speed = 1000.0
    h = 0.05 / omega(speed)
    gap = 0.0211 * D
    pos = [(-1.5 * D - 1.5 * gap, 0.0), (-0.5 * D - 0.5 * gap, 0.001),
           (0.5 * D + 0.5 * gap, -0.001), (1.5 * D + 1.5 * gap, 0.0)]
    vel = [(speed, 0.0), (0.0, 0.0), (0.0, 0.0), (-0.3 * speed, 0.0)]
    plain = printed_velocities(run_lmp(parallel_deck(0, h, 2048, speed, pos, vel), tmp_path / "nve").output)
    for ranks in (1, 2):
        proc = run_lmp(parallel_deck(256, h, 8, speed, pos, vel), tmp_path / f"np{ranks}", np_ranks=ranks)
        assert "2 by 1 by 1" in proc.output if ranks == 2 else True
        v = printed_velocities(proc.output)
        assert np.abs(v - plain).max() < 1e-9 * speed, (ranks, v, plain)
        assert abs(v[:, 0].sum() - plain[:, 0].sum()) < 1e-12 * speed
    assert np.abs(plain[2:]).max() > 0.1 * speed       # the blow crossed to the other rank
