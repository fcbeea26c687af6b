"""pair_style hardcore/impulse on 2 to a few hundred elements, against
answers derived by hand.

Without bonds every element flies straight between collisions, so the exact
trajectory of hard spheres is known in closed form: a pair at relative
position r and velocity w meets at the first t with |r + t w| = d, and the
inelastic collision at that moment changes w by -(1 + eta) (w . n) n,
n = (r + t w)/d, shared in inverse proportion to the masses. At the end of
every step the style must reproduce that trajectory (to round-off), for any
approach speed and any place of the collision within the step; momentum and
angular momentum are conserved exactly; no collision, however many meet at
once, adds kinetic energy; and the outcome is the same, bit for bit, on one
and two ranks, with newton on or off, with any contact skin, across a
restart and from one run to the next.
"""

import numpy as np
import pytest

from conftest import HEADER, atoms_by_id, new_lammps, read_dump_by_id, run_lmp

pytestmark = pytest.mark.lammps

MASS = 0.0216
D = 0.018


def pair_run(x, v, masses, eta, dt, steps, extra="", per_step=None):
    """Elements at ``x`` with velocities ``v`` (one type per element, mass
    ``masses``), hard cores of contact distance D and restitution ``eta``;
    ``steps`` steps of ``dt``. Returns the final (x, v) by ID, and the
    values of ``per_step(lmp)`` after every step if given."""
    n = len(x)
    lmp = new_lammps()
    lines = [HEADER, "region box block -2 2 -2 2 -2 2",
             f"create_box {n} box bond/types 1"]
    for k in range(n):
        lines.append(f"mass {k + 1} {masses[k]!r}")
        lines.append(f"create_atoms {k + 1} single {x[k][0]!r} {x[k][1]!r} {x[k][2]!r}")
        lines.append(f"set atom {k + 1} vx {v[k][0]!r} vy {v[k][1]!r} vz {v[k][2]!r}")
    lines += [f"pair_style hardcore/impulse {extra}", f"pair_coeff * * {D} {eta}",
              f"neighbor {D} nsq", "neigh_modify every 1 delay 0 check yes",
              "fix 1 all nve", f"timestep {dt!r}", "run 0"]
    lmp.commands_string("\n".join(lines))
    values = []
    if per_step is None:
        lmp.command(f"run {steps}")
    else:
        for _ in range(steps):
            lmp.command("run 1 pre no post no")
            values.append(per_step(lmp))
    xf, vf = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
    lmp.close()
    return xf, vf, values


def exact_pair(x, v, m, eta, T):
    """The hard-sphere answer for two elements at time T (one collision at
    most): positions and velocities."""
    x, v = np.array(x, float), np.array(v, float)
    r, w = x[0] - x[1], v[0] - v[1]
    a, b, c = w @ w, 2 * r @ w, r @ r - D * D
    disc = b * b - 4 * a * c
    if disc < 0 or b >= 0:
        return x + T * v, v
    t = (-b - np.sqrt(disc)) / (2 * a)
    if t > T:
        return x + T * v, v
    n = (r + t * w) / D
    u = w @ n
    p = -(1 + eta) * m[0] * m[1] / (m[0] + m[1]) * u * n
    v2 = v + np.array([p / m[0], -p / m[1]])
    return x + t * v + (T - t) * v2, v2


def head_on(speed, b=0.0, phase=0.37, dt=2.0e-7):
    """Two elements closing at ``speed`` with impact parameter ``b`` (in d),
    first touching ``phase`` of the way through step 3."""
    xc = D * np.sqrt(1 - b * b)
    t_touch = (2 + phase) * dt
    half = 0.5 * speed * t_touch
    x = [[-xc / 2 - half, -b * D / 2, 0.0], [xc / 2 + half, b * D / 2, 0.0]]
    v = [[speed / 2, 0.0, 0.0], [-speed / 2, 0.0, 0.0]]
    return x, v, dt


def normal_restitution(x0, v0, x1, v1):
    """-(normal relative speed out)/(in), along the line of centres at
    contact, with the tangential speeds in and out."""
    w0, w1 = v0[0] - v0[1], v1[0] - v1[1]
    r0 = x0[0] - x0[1]
    a, b, c = w0 @ w0, 2 * r0 @ w0, r0 @ r0 - D * D
    t = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    n = (r0 + t * w0) / D
    return -(w1 @ n) / (w0 @ n), np.linalg.norm(w0 - (w0 @ n) * n), np.linalg.norm(w1 - (w1 @ n) * n)


@pytest.mark.parametrize("speed", [1.0, 100.0, 3162.0, 20000.0])
@pytest.mark.parametrize("eta", [0.0, 0.2, 0.5, 1.0])
@pytest.mark.parametrize("b", [0.0, 0.6])
def test_binary_collision_is_exact_at_any_speed(speed, eta, b):
    # the time step keeps the relative move below d / 10 at every speed
    dt = min(2.0e-7, 0.1 * D / speed)
    x, v, dt = head_on(speed, b, dt=dt)
    masses = [MASS, MASS]
    xf, vf, _ = pair_run(x, v, masses, eta, dt, 6)
    xe, ve = exact_pair(x, v, masses, eta, 6 * dt)
    scale_v, scale_x = speed, speed * 6 * dt + D
    assert np.abs(vf - ve).max() <= 1e-12 * scale_v
    assert np.abs(xf - xe).max() <= 1e-12 * scale_x
    e, t_in, t_out = normal_restitution(np.array(x), np.array(v), xf, vf)
    assert abs(e - eta) <= 1e-12
    assert abs(t_out - t_in) <= 1e-12 * speed
    # after the step of the collision the cores do not overlap
    assert np.linalg.norm(xf[0] - xf[1]) >= D * (1 - 1e-12)


@pytest.mark.parametrize("phase", [0.0, 0.01, 0.5, 0.99])
def test_restitution_does_not_depend_on_where_in_a_step(phase):
    x, v, dt = head_on(1000.0, 0.3, phase=phase)
    xf, vf, _ = pair_run(x, v, [MASS, MASS], 0.2, dt, 5)
    e, _, _ = normal_restitution(np.array(x), np.array(v), xf, vf)
    assert abs(e - 0.2) <= 1e-12
    xe, ve = exact_pair(x, v, [MASS, MASS], 0.2, 5 * dt)
    assert np.abs(xf - xe).max() <= 1e-12 * (1000.0 * 5 * dt + D)


def test_unequal_masses_momentum_and_angular_momentum_exact():
    x, v, dt = head_on(2500.0, 0.45)
    masses = [MASS, 3.7 * MASS]
    v = [[1800.0, 30.0, -12.0], [-700.0, -5.0, 40.0]]
    xf, vf, _ = pair_run(x, v, masses, 0.3, dt, 8)
    xe, ve = exact_pair(x, v, masses, 0.3, 8 * dt)
    assert np.abs(vf - ve).max() <= 1e-12 * 2500.0
    m = np.array(masses)[:, None]
    p0, p1 = (m * np.array(v)).sum(axis=0), (m * vf).sum(axis=0)
    assert np.abs(p1 - p0).max() <= 1e-14 * MASS * 2500.0
    l0 = (m * np.cross(np.array(x), np.array(v))).sum(axis=0)
    l1 = (m * np.cross(xf, vf)).sum(axis=0)
    assert np.abs(l1 - l0).max() <= 1e-12 * MASS * 2500.0 * D


def test_diagnostics_of_one_collision():
    """compute pair entries 3 and 4 in the step of the collision, and the
    fix's dissipated energy: by hand (1 - eta^2) m_red u^2 / 2."""
    speed, eta, b = 800.0, 0.2, 0.5
    x, v, dt = head_on(speed, b)
    lmp = new_lammps()
    lines = [HEADER, "region box block -1 1 -1 1 -1 1", "create_box 1 box bond/types 1",
             f"mass 1 {MASS}"]
    for k in range(2):
        lines += [f"create_atoms 1 single {x[k][0]!r} {x[k][1]!r} {x[k][2]!r}",
                  f"set atom {k + 1} vx {v[k][0]!r}"]
    lines += ["pair_style hardcore/impulse", f"pair_coeff 1 1 {D} {eta}", f"neighbor {D} nsq",
              "fix 1 all nve", f"timestep {dt!r}", "compute ep all pair hardcore/impulse",
              "thermo_style custom step c_ep c_ep[3] c_ep[4]", "thermo 1", "run 0"]
    lmp.commands_string("\n".join(lines))
    seen = []
    for _ in range(5):
        lmp.command("run 1 pre no post no")
        vec = lmp.extract_compute("ep", 0, 1)
        seen.append((vec[2], vec[3], lmp.extract_fix("HARDCORE_IMPULSE", 0, 1, 4)))
    assert lmp.extract_compute("ep", 0, 0) == 0.0      # a hard core stores no energy
    lmp.close()
    u = speed * np.sqrt(1 - b * b)                      # normal approach speed at contact
    approach = 0.5 * (MASS / 2) * u * u
    counts = [s[0] for s in seen]
    assert counts == [0, 0, 1, 0, 0]
    assert seen[2][1] == pytest.approx(approach, rel=1e-12)
    assert seen[-1][2] == pytest.approx((1 - eta ** 2) * approach, rel=1e-12)


def test_newtons_cradle_in_one_step():
    """Elastic cores: one element hits a row of two touching ones; within one
    step the collisions pass along the row and the last element leaves with
    the speed of the first (its contact time is that of the first collision)."""
    dt, u = 2.0e-7, 500.0
    gap = 0.4 * u * dt
    x = [[-D - gap, 0.0, 0.0], [0.0, 0.0, 0.0], [D, 0.0, 0.0]]
    v = [[u, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    xf, vf, _ = pair_run(x, v, [MASS] * 3, 1.0, dt, 1)
    assert np.abs(vf[:, 0] - [0.0, 0.0, u]).max() <= 1e-12 * u
    t = gap / u
    assert xf[2][0] == pytest.approx(D + (dt - t) * u, rel=1e-12)
    assert xf[0][0] == pytest.approx(-D, rel=1e-12)


def cluster(n, seed, spread=2.4, speed=400.0):
    """``n`` elements on a jittered grid with spacing ``spread`` d/2 around
    the origin, velocities towards the centre plus noise: many meet at
    once."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(n ** (1 / 3)))
    grid = np.array([(i, j, k) for i in range(side) for j in range(side) for k in range(side)])[:n]
    x = (grid - grid.mean(axis=0)) * spread * D / 2 * 1.0 + rng.normal(0, 0.01 * D, (n, 3))
    # no overlap at the start
    for a in range(n):
        for b in range(a):
            assert np.linalg.norm(x[a] - x[b]) > D
    v = -x / np.linalg.norm(x, axis=1).max() * speed + rng.normal(0, 0.3 * speed, (n, 3))
    return x, v


@pytest.mark.parametrize("eta", [0.0, 0.2, 1.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_many_simultaneous_contacts_never_add_energy(eta, seed):
    x, v = cluster(27, seed)
    rng = np.random.default_rng(seed + 10)
    masses = list(MASS * rng.uniform(0.5, 2.0, len(x)))
    m = np.array(masses)[:, None]

    def state(lmp):
        xs, vs = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
        return (0.5 * (m * vs * vs).sum(), (m * vs).sum(axis=0), (m * np.cross(xs, vs)).sum(axis=0),
                lmp.extract_fix("HARDCORE_IMPULSE", 0, 1, 0), lmp.extract_fix("HARDCORE_IMPULSE", 0, 1, 1))

    ke0 = 0.5 * (m * v * v).sum()
    p0, l0 = (m * v).sum(axis=0), (m * np.cross(x, v)).sum(axis=0)
    _, _, hist = pair_run(x, v, masses, eta, 1.0e-6, 40, per_step=state)
    ke = np.array([ke0] + [h[0] for h in hist])
    collisions = sum(h[3] for h in hist)
    assert collisions > 20 and max(h[4] for h in hist) >= 3     # several contacts per element and step
    assert np.all(np.diff(ke) <= 1e-13 * ke0)
    if eta == 1.0:
        assert abs(ke[-1] - ke0) <= 1e-12 * ke0
    else:
        assert ke[-1] < 0.99 * ke0
    pscale = np.sqrt(2 * m.sum() * ke0)
    for h in hist:
        assert np.abs(h[1] - p0).max() <= 1e-13 * pscale
        assert np.abs(h[2] - l0).max() <= 1e-12 * pscale * D * 3


def test_elements_do_not_overlap_after_collisions():
    x, v = cluster(27, 3)
    xf, vf, _ = pair_run(x, v, [MASS] * 27, 0.2, 1.0e-6, 40)
    dist = np.linalg.norm(xf[:, None] - xf[None], axis=2) + np.eye(27) * 1e9
    assert dist.min() >= D * (1 - 1e-9)


def gas_deck(newton="on", extra="", steps=300, restart=None):
    """216 elements in a box, random velocities: a dense inelastic gas."""
    body = f"""
units si
atom_style bond
boundary s s s
newton {newton} on
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
lattice sc 0.021
region box block 0 6 0 6 0 6
create_box 1 box bond/types 1
create_atoms 1 box
mass 1 {MASS}
velocity all create 4.7e25 4928459 loop geom mom no
pair_style hardcore/impulse {extra}
pair_coeff 1 1 {D} 0.3
neighbor 0.01 nsq
neigh_modify every 1 delay 0 check yes
fix 1 all nve
timestep 2e-7
thermo 50
thermo_style custom step ke f_HARDCORE_IMPULSE[1] f_HARDCORE_IMPULSE[3] f_HARDCORE_IMPULSE[5]
"""
    if restart == "write":
        return body + f"run {steps // 2}\nwrite_restart half.restart\n" + tail(steps - steps // 2)
    return body + tail(steps)


def tail(steps):
    return f"""run {steps}
dump d all custom 1 atoms.txt id x y z vx vy vz
dump_modify d format float %.17g
run 0
print "COLLISIONS $(f_HARDCORE_IMPULSE[3])"
"""


def collisions(proc):
    return float(proc.output.split("COLLISIONS ")[1].split()[0])


@pytest.mark.mpi
@pytest.mark.parametrize("ranks, newton, tiled", [(2, "on", False), (2, "off", False),
                                                  (1, "off", False), (2, "on", True)])
def test_same_bits_on_one_and_two_ranks(tmp_path, ranks, newton, tiled):
    ref = run_lmp(gas_deck(), tmp_path / "ref")
    deck = gas_deck(newton=newton)
    if tiled:    # the workflow's load balancing: tiled communication, rcb
        deck = deck.replace("fix 1 all nve", "comm_style tiled\nbalance 1.0 rcb\nfix 1 all nve")
    other = run_lmp(deck, tmp_path / "other", np_ranks=ranks)
    a = read_dump_by_id(tmp_path / "ref" / "atoms.txt", ["x", "y", "z", "vx", "vy", "vz"])
    b = read_dump_by_id(tmp_path / "other" / "atoms.txt", ["x", "y", "z", "vx", "vy", "vz"])
    assert collisions(ref) > 500
    assert collisions(other) == collisions(ref)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("extra", ["contactskin 0", "contactskin 0.001", "contactskin 0.009"])
def test_contact_skin_changes_nothing(tmp_path, extra):
    ref = run_lmp(gas_deck(), tmp_path / "ref")
    other = run_lmp(gas_deck(extra=extra), tmp_path / "other")
    assert collisions(other) == collisions(ref)
    a = read_dump_by_id(tmp_path / "ref" / "atoms.txt", ["x", "y", "z", "vx", "vy", "vz"])
    b = read_dump_by_id(tmp_path / "other" / "atoms.txt", ["x", "y", "z", "vx", "vy", "vz"])
    assert np.array_equal(a, b)


def test_rerun_and_restart_are_bit_identical(tmp_path):
    first = run_lmp(gas_deck(), tmp_path / "a")
    second = run_lmp(gas_deck(), tmp_path / "b")
    run_lmp(gas_deck(restart="write"), tmp_path / "c")
    cols = ["x", "y", "z", "vx", "vy", "vz"]
    a = read_dump_by_id(tmp_path / "a" / "atoms.txt", cols)
    assert np.array_equal(a, read_dump_by_id(tmp_path / "b" / "atoms.txt", cols))
    assert np.array_equal(a, read_dump_by_id(tmp_path / "c" / "atoms.txt", cols))
    assert collisions(first) == collisions(second)
    # the restart file keeps the style and its coefficients
    deck = """
read_restart half.restart
comm_modify vel yes
fix 1 all nve
run 0
print "STYLE $(is_active(pair_style,hardcore/impulse))"
"""
    proc = run_lmp(deck, tmp_path / "c")
    assert "STYLE 1" in proc.output


def deck_errors(pair="pair_style hardcore/impulse", coeff=f"pair_coeff 1 1 {D} 0.2",
                special="special_bonds lj/coul 1.0 1.0 1.0", comm="comm_modify vel yes",
                run_style=""):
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
{pair}
{coeff}
neighbor 0.01 nsq
fix 1 all nve
{run_style}
run 10
"""


@pytest.mark.parametrize("kwargs, message", [
    (dict(comm=""), "comm_modify vel yes"),
    (dict(special="special_bonds lj/coul 0.0 1.0 1.0"), "special_bonds lj/coul 1.0 1.0 1.0"),
    (dict(run_style="run_style respa 2 2 bond 1 pair 2"), "does not support run_style respa"),
    (dict(pair="pair_style hardcore/impulse maxsweeps 0"), "maxsweeps = 0 must be >= 1"),
    (dict(pair="pair_style hardcore/impulse maxoverlap 1.5"), "maxoverlap = 1.5 must be in (0, 1)"),
    (dict(pair="pair_style hardcore/impulse contactskin -1"), "contactskin = -1 must be >= 0"),
    (dict(pair="pair_style hardcore/impulse vmax 3"), "unknown keyword vmax"),
    (dict(coeff=f"pair_coeff 1 1 {D} 1.5"), "eta = 1.5 must be in [0, 1]"),
    (dict(coeff="pair_coeff 1 1 -0.018 0.2"), "d = -0.018 must be > 0"),
    (dict(coeff="pair_coeff 1 1 0.018"), "needs I J d eta"),
])
def test_errors_name_the_cause(tmp_path, kwargs, message):
    proc = run_lmp(deck_errors(**kwargs), tmp_path, check=False)
    assert proc.returncode != 0
    assert message in proc.output


def test_overlap_at_the_start_of_a_step_beyond_maxoverlap_stops(tmp_path):
    # placed overlapping by 0.7 d and approaching: collisions were missed
    deck = deck_errors().replace("create_atoms 1 single -0.01 0 0", "create_atoms 1 single -0.0027 0 0") \
        .replace("create_atoms 1 single 0.01 0 0", "create_atoms 1 single 0.0027 0 0\n"
                 "set atom 1 vx 10\nset atom 2 vx -10")
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert "above maxoverlap = 0.5" in proc.output and "collisions were missed" in proc.output


def test_write_data_round_trip(tmp_path):
    deck = deck_errors(coeff=f"pair_coeff 1 1 {D} 0.35").replace("run 10", "run 0\nwrite_data out.data")
    run_lmp(deck, tmp_path)
    text = (tmp_path / "out.data").read_text()
    assert "Pair Coeffs # hardcore/impulse" in text
    assert f"1 {D:.15g} 0.35" in text


def test_another_pair_style_after_it(tmp_path):
    """The internal fix stays behind when hardcore/inelastic replaces
    hardcore/impulse in the same input, and does nothing; back again, it
    resolves collisions again."""
    deck = deck_errors().replace("run 10", f"""set atom 1 vx 1000
set atom 2 vx -1000
timestep 1e-7
run 20
pair_style hardcore/inelastic vmax 2000 overlap 0.1
pair_coeff 1 1 {D} 0.2
run 20
pair_style hardcore/impulse
pair_coeff 1 1 {D} 0.2
set atom 1 x -0.0095 y 0 z 0 vx 1000 vy 0 vz 0
set atom 2 x 0.0095 y 0 z 0 vx -1000 vy 0 vz 0
run 20
print "COLLISIONS $(f_HARDCORE_IMPULSE[3])"
""")
    proc = run_lmp(deck, tmp_path)
    assert float(proc.output.split("COLLISIONS ")[1].split()[0]) >= 2
