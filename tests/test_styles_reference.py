"""Reference values derived by hand for both styles on tiny fixed systems.

For ``bond_style harmonic/break`` (three elements, three bonds of three
types) and ``pair_style hardcore/inelastic`` (four elements, four contacts
of three type pairs, two more pairs in the neighbour list but not in
contact) the energy, the per-atom forces, the per-atom energies, the
per-atom virial (``compute stress/atom``) and the global virial
(``compute pressure NULL virial`` times the volume) after ``run 0`` are
compared with values computed here with numpy from the force laws of
lammps_plugin/doc/*.md (docs/model.md section 2), never from LAMMPS:

    bond:  F1 = [-k (l - l0) - (2 m_red / tau) (v12 . lhat)] lhat,  E = k (l - l0)^2 / 2
    core:  F1 = m_red (omega0^2 delta - 2 zeta omega0 v_n) n,       E = m_red omega0^2 delta^2 / 2
           omega0 = vmax / (overlap d), zeta = -ln(eta) / sqrt(pi^2 + ln(eta)^2) (1 at eta = 0)

The time step keeps omega0 dt below 1e-3, where the style uses that
continuous-time zeta (above it zeta is calibrated numerically, which has no
closed form to check against).

The same numbers are required with newton on and off, on one and two MPI
ranks (the decomposition is checked to put atoms on both ranks), after a
restart round trip (read_restart, no coefficient command: both styles store
theirs) and after a data-file round trip (read_data of what write_data
wrote, coefficients from its Bond Coeffs / Pair Coeffs sections); and
``single()``, through ``compute bond/local`` and ``compute pair/local``,
must give the energy and force of ``compute()``. Tolerance: 1e-12 of the
largest magnitude of each quantity (the agreement found is 4e-16); every
number is printed with %.17g.
"""

import itertools
import re

import numpy as np
import pytest

from conftest import HEADER, read_dump_by_id, run_lmp

pytestmark = pytest.mark.lammps

RTOL = 1e-12
SKIN = 0.005

# ---------------------------------------------------------------------------
# the two systems (SI units)
# ---------------------------------------------------------------------------

# Three elements in a triangle out of any lattice plane; bond 1-2 stretched,
# 1-3 compressed, 2-3 stretched; velocities of a few 100 m/s make the
# dashpot force comparable to the spring force.
BOND = {
    "x": np.array([[0.0010, 0.0020, 0.0030],
                   [0.0215, 0.0040, -0.0020],
                   [0.0080, 0.0190, 0.0115]]),
    "v": np.array([[150.0, -420.0, 260.0],
                   [-380.0, 210.0, 540.0],
                   [90.0, 330.0, -610.0]]),
    "types": [1, 2, 1],
    "masses": {1: 0.02, 2: 0.03},
    # bond type: k, l0, lbar, tau, f (type 3 undamped, type 2 weakening)
    "coeffs": {1: (3.0e8, 0.020, 0.030, 1.0e-4, 1.0),
               2: (2.0e8, 0.019, 0.030, 1.5e-4, 0.95),
               3: (4.0e8, 0.021, 0.030, 0.0, 1.0)},
    # (bond type, atom, atom), atoms numbered from 1
    "bonds": [(1, 1, 2), (2, 2, 3), (3, 1, 3)],
    "dt": 1.0e-7,
}

# Four elements: contacts 1-2 (types 1-1, eta 0: zeta 1), 3-4 (2-2, eta 1:
# zeta 0), 1-3 and 2-4 (1-2, not set: d and eta mixed, eta 0.5); 2-3 and
# 1-4 are within the neighbour list but farther than d.
PAIR = {
    "x": np.array([[0.0, 0.0, 0.0],
                   [0.0170, 0.0020, 0.0010],
                   [0.0040, 0.0150, 0.0030],
                   [0.0130, 0.0130, 0.0100]]),
    "v": np.array([[120.0, 310.0, -80.0],
                   [-450.0, 60.0, 230.0],
                   [200.0, -370.0, 140.0],
                   [-90.0, -260.0, -330.0]]),
    "types": [1, 1, 2, 2],
    "masses": {1: 0.02, 2: 0.012},
    # atom type: d, eta
    "coeffs": {1: (0.018, 0.0), 2: (0.014, 1.0)},
    "vmax": 2000.0,
    "overlap": 0.1,
    "dt": 1.0e-10,
}

# the order of LAMMPS's six tensor components
PAIRS6 = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

# ---------------------------------------------------------------------------
# hand-derived reference values
# ---------------------------------------------------------------------------


def tally(ref, i, j, r_vec, f1, energy, local):
    """Add one interaction (force f1 on atom i, -f1 on j, r_vec = x_i - x_j)."""
    ref["f"][i] += f1
    ref["f"][j] -= f1
    w = np.array([r_vec[a] * f1[b] for a, b in PAIRS6])
    ref["virial"] += w
    for atom in (i, j):
        ref["pe_atom"][atom] += 0.5 * energy
        # compute stress/atom is minus the per-atom virial, shared equally
        ref["stress_atom"][atom] -= 0.5 * w
    ref["energy"] += energy
    ref["local"].append(local)


def empty_reference(n):
    return {"energy": 0.0, "f": np.zeros((n, 3)), "pe_atom": np.zeros(n),
            "stress_atom": np.zeros((n, 6)), "virial": np.zeros(6), "local": []}


def bond_reference(system):
    x, v = system["x"], system["v"]
    mass = [system["masses"][t] for t in system["types"]]
    ref = empty_reference(len(x))
    for btype, a, b in system["bonds"]:
        k, l0, lbar, tau, _ = system["coeffs"][btype]
        i, j = a - 1, b - 1
        r_vec = x[i] - x[j]
        length = np.sqrt(r_vec @ r_vec)
        assert length < lbar    # no break
        lhat = r_vec / length
        m_red = mass[i] * mass[j] / (mass[i] + mass[j])
        dashpot = 2.0 * m_red / tau if tau > 0 else 0.0
        along = -k * (length - l0) - dashpot * ((v[i] - v[j]) @ lhat)
        f1 = along * lhat
        energy = 0.5 * k * (length - l0) ** 2
        tally(ref, i, j, r_vec, f1, energy,
              {"ids": (a, b), "dist": length, "eng": energy, "force": along, "f1": f1})
    return ref


def pair_mixed(system, ti, tj):
    """d and eta of a type pair: set explicitly, or mixed as the style
    documents (mean of the two)."""
    explicit = system.get("explicit", {})
    if (min(ti, tj), max(ti, tj)) in explicit:
        return explicit[(min(ti, tj), max(ti, tj))]
    d_i, eta_i = system["coeffs"][ti]
    d_j, eta_j = system["coeffs"][tj]
    return 0.5 * (d_i + d_j), 0.5 * (eta_i + eta_j)


def damping_ratio(eta):
    if eta == 0.0:
        return 1.0
    return -np.log(eta) / np.sqrt(np.pi ** 2 + np.log(eta) ** 2)


def pair_reference(system):
    x, v, types = system["x"], system["v"], system["types"]
    mass = [system["masses"][t] for t in types]
    ref = empty_reference(len(x))
    ref["near"] = []
    for i, j in itertools.combinations(range(len(x)), 2):
        d, eta = pair_mixed(system, types[i], types[j])
        r_vec = x[i] - x[j]
        r = np.sqrt(r_vec @ r_vec)
        if r >= d:
            if r < d + SKIN:
                ref["near"].append((i + 1, j + 1))
            continue
        n = r_vec / r
        delta = d - r
        omega = system["vmax"] / (system["overlap"] * d)
        assert omega * system["dt"] < 1e-3    # the continuous zeta applies
        zeta = damping_ratio(eta)
        m_red = mass[i] * mass[j] / (mass[i] + mass[j])
        v_n = (v[i] - v[j]) @ n
        along = m_red * (omega ** 2 * delta - 2.0 * zeta * omega * v_n)
        f1 = along * n
        energy = 0.5 * m_red * omega ** 2 * delta ** 2
        tally(ref, i, j, r_vec, f1, energy,
              {"ids": (i + 1, j + 1), "dist": r, "eng": energy, "force": along, "f1": f1,
               "zeta": zeta})
    return ref


def test_the_systems_exercise_every_term():
    """The fixed systems are not degenerate: every damped bond and contact
    has both terms of its force law, no force or virial component is near
    zero (the tolerance is relative to the largest one)."""
    bonds = bond_reference(BOND)
    assert [round(entry["dist"] / BOND["coeffs"][t][1] - 1, 3) for entry, (t, *_) in
            zip(bonds["local"], BOND["bonds"])] == [0.06, 0.278, -0.035]
    pairs = pair_reference(PAIR)
    assert [entry["ids"] for entry in pairs["local"]] == [(1, 2), (1, 3), (2, 4), (3, 4)]
    assert sorted({round(entry["zeta"], 4) for entry in pairs["local"]}) == [0.0, 0.2155, 1.0]
    assert pairs["near"] == [(1, 4), (2, 3)]
    for ref in (bonds, pairs):
        assert np.all(np.abs(ref["virial"]) > 0.05 * np.abs(ref["virial"]).max())
        assert np.all(np.abs(ref["f"]) > 0.05 * np.abs(ref["f"]).max())
    # the dashpot changes each damped force by more than 10 %
    for (btype, a, b), entry in zip(BOND["bonds"], bonds["local"]):
        k, l0, _, tau, _ = BOND["coeffs"][btype]
        spring = -k * (entry["dist"] - l0)
        if tau > 0:
            assert abs(entry["force"] - spring) > 0.1 * abs(spring)
    for entry in pairs["local"]:
        if entry["zeta"] > 0:
            d, _ = pair_mixed(PAIR, *(PAIR["types"][k - 1] for k in entry["ids"]))
            spring = 2 * entry["eng"] / (d - entry["dist"])
            assert abs(entry["force"] - spring) > 0.1 * abs(spring)


# ---------------------------------------------------------------------------
# decks
# ---------------------------------------------------------------------------


def f17(value):
    return f"{value:.17g}"


def data_file(system, nbondtypes):
    """The system as a data file: positions and velocities exact to the bit."""
    x, v, types = system["x"], system["v"], system["types"]
    bonds = system.get("bonds", [])
    lines = ["LAMMPS data file: tests/test_styles_reference.py", "",
             f"{len(x)} atoms", f"{len(bonds)} bonds", f"{len(system['masses'])} atom types",
             f"{nbondtypes} bond types", "",
             "-0.05 0.05 xlo xhi", "-0.05 0.05 ylo yhi", "-0.05 0.05 zlo zhi", "",
             "Masses", ""]
    lines += [f"{t} {f17(m)}" for t, m in system["masses"].items()]
    lines += ["", "Atoms # bond", ""]
    lines += [f"{n + 1} 1 {t} {f17(p[0])} {f17(p[1])} {f17(p[2])}"
              for n, (t, p) in enumerate(zip(types, x))]
    lines += ["", "Velocities", ""]
    lines += [f"{n + 1} {f17(u[0])} {f17(u[1])} {f17(u[2])}" for n, u in enumerate(v)]
    if bonds:
        lines += ["", "Bonds", ""]
        lines += [f"{n + 1} {t} {a} {b}" for n, (t, a, b) in enumerate(bonds)]
    return "\n".join(lines) + "\n"


COUNT_FIX = ("fix HARMONIC_BREAK_COUNT all property/atom i_harmonic_break_count "
             "i_harmonic_break_fresh ghost yes")


def bond_coeff_lines(system):
    return "".join(f"bond_coeff {t} {' '.join(f17(c) for c in coeffs)}\n"
                   for t, coeffs in system["coeffs"].items())


def pair_style_line(system):
    skin = system.get("contactskin")
    extra = "" if skin is None else f" contactskin {f17(skin)}"
    return (f"pair_style hardcore/inelastic vmax {f17(system['vmax'])} "
            f"overlap {f17(system['overlap'])}{extra}\n")


def pair_coeff_lines(system):
    lines = [f"pair_coeff {t} {t} {f17(d)} {f17(eta)}\n"
             for t, (d, eta) in system["coeffs"].items()]
    lines += [f"pair_coeff {i} {j} {f17(d)} {f17(eta)}\n"
              for (i, j), (d, eta) in system.get("explicit", {}).items()]
    return "".join(lines)


# the global virial W = P V (SI: nktv2p = 1), six components
VIRIAL = " ".join(f"$(c_p[{k}]*vol:%.17g)" for k in range(1, 7))


def measure(kind):
    """Commands that evaluate the system once (run 0) and print every number
    with 17 significant digits."""
    if kind == "bond":
        local = "compute loc all bond/local dist engpot force fx fy fz\n" \
                "compute ids all property/local batom1 batom2\n"
    else:
        local = "compute loc all pair/local dist eng force fx fy fz\n" \
                "compute ids all property/local patom1 patom2\n"
    return f"""
neighbor {SKIN} nsq
compute p all pressure NULL virial
compute pa all pe/atom
compute sa all stress/atom NULL virial
{local}
thermo_style custom step pe ebond evdwl vol c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6]
thermo_modify format float %.17g
dump a all custom 1 atoms.txt id fx fy fz c_pa c_sa[1] c_sa[2] c_sa[3] c_sa[4] c_sa[5] c_sa[6]
dump_modify a format float %.17g sort id
dump l all local 1 local.txt c_ids[1] c_ids[2] c_loc[1] c_loc[2] c_loc[3] c_loc[4] c_loc[5] c_loc[6]
dump_modify l format float %.17g
run 0
print "RESULT energy $(pe:%.17g) $(ebond:%.17g) $(evdwl:%.17g)"
print "RESULT virial {VIRIAL}"
print "RESULT dt $(dt:%.17g)"
undump a
undump l
"""


def original_deck(kind, system, newton):
    """Styles, coefficients and time step given as commands; then the
    restart and data files the other decks read."""
    if kind == "bond":
        styles, coeffs, pair_ij = "bond_style harmonic/break\n", bond_coeff_lines(system), ""
    else:
        styles, coeffs = pair_style_line(system), pair_coeff_lines(system)
        pair_ij = " pair ij" if "explicit" in system else ""
    return HEADER + f"newton {newton}\n" + styles + \
        "read_data system.data extra/bond/per/atom 3 extra/special/per/atom 3\n" + coeffs + \
        f"timestep {f17(system['dt'])}\n" + measure(kind) + \
        f"write_restart system.restart\nwrite_data written.data{pair_ij}\n"


def restart_deck(kind, system, newton):
    """Only what a restart file does not hold: the neighbour settings (in
    measure()); newton as in the restart file. No coefficient command."""
    return f"newton {newton}\nread_restart ../original/system.restart\n" + measure(kind)


def data_deck(kind, system, newton):
    """The data file written by the first deck, with its coefficients;
    given again only what a data file does not hold: the styles (with the
    pair style's settings) and the time step."""
    if kind == "bond":
        # f < 1: the per-atom break counts, as lammps_plugin/doc/bond_harmonic_break.md says
        styles = COUNT_FIX + "\nbond_style harmonic/break\n"
        read = "read_data ../original/written.data fix HARMONIC_BREAK_COUNT NULL " \
               "HARMONIC_BREAK_COUNT\n"
    else:
        styles = pair_style_line(system)
        read = "read_data ../original/written.data\n"
    return HEADER + f"newton {newton}\n" + styles + read + \
        f"timestep {f17(system['dt'])}\n" + measure(kind)


# ---------------------------------------------------------------------------
# running and reading
# ---------------------------------------------------------------------------


def parse(proc, workdir):
    out = {}
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            name, *values = line.split()[1:]
            out[name] = np.array([float(v) for v in values])
    atoms = read_dump_by_id(workdir / "atoms.txt", ["fx", "fy", "fz", "c_pa"] +
                            [f"c_sa[{k}]" for k in range(1, 7)])
    out["f"], out["pe_atom"], out["stress_atom"] = atoms[:, :3], atoms[:, 3], atoms[:, 4:]
    lines = (workdir / "local.txt").read_text().splitlines()
    start = max(i for i, line in enumerate(lines) if line.startswith("ITEM: ENTRIES"))
    out["local"] = np.array([line.split() for line in lines[start + 1:]],
                            dtype=float).reshape(-1, 8)
    match = re.search(r"^Nlocal:\s+(\S+) ave\s+(\S+) max\s+(\S+) min", proc.stdout, re.M)
    out["nlocal_min"] = float(match.group(3))
    return out


def variant_system(kind, variant):
    """The system of a test case: the base system or a variant of it."""
    system = dict(BOND if kind == "bond" else PAIR)
    if variant == "equal masses":
        # uniform masses: the style's one damping coefficient per bond type
        system["masses"] = {1: 0.02, 2: 0.02}
    elif variant == "contactskin":
        # the style's own contact list instead of LAMMPS's neighbour list
        system["contactskin"] = 0.002
    elif variant == "pair ij":
        # an explicit pair_coeff 1 2 (not the mixing rule); write_data ... pair ij
        system["explicit"] = {(1, 2): (0.0165, 0.3)}
    else:
        assert variant is None, variant
    return system


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """get(kind, case): the three runs of a case, each deck run once per
    module (several tests read the same runs)."""
    base = tmp_path_factory.mktemp("reference")
    done = {}

    def get(kind, case):
        newton, ranks, variant = case
        key = (kind, newton, ranks, variant)
        if key not in done:
            top = base / re.sub(r"[^a-z0-9]+", "_", "_".join(str(k) for k in key))
            system = variant_system(kind, variant)
            (top / "original").mkdir(parents=True)
            (top / "original" / "system.data").write_text(
                data_file(system, len(system["coeffs"]) if kind == "bond" else 0))
            results = {"system": system}
            for stage, deck in (("original", original_deck), ("restart", restart_deck),
                                ("data", data_deck)):
                proc = run_lmp(deck(kind, system, newton), top / stage, np_ranks=ranks)
                assert "WARNING: Restart file used different" not in proc.output
                results[stage] = parse(proc, top / stage)
            results["written_data"] = (top / "original" / "written.data").read_text()
            done[key] = results
        return done[key]

    return get


# (newton pair bond, ranks, variant)
BOND_CASES = [("on on", 1, None), ("off off", 1, None), ("on on", 2, None),
              ("off off", 2, None), ("on off", 2, None), ("on on", 1, "equal masses"),
              ("off off", 2, "equal masses")]
PAIR_CASES = [("on on", 1, None), ("off off", 1, None), ("on on", 2, None),
              ("off off", 2, None), ("off on", 2, None), ("on on", 1, "contactskin"),
              ("off off", 2, "contactskin"), ("on on", 2, "pair ij")]
STAGES = ["original", "restart", "data"]


def case_id(case):
    newton, ranks, variant = case
    label = f"newton {newton}, {ranks} rank{'s' if ranks > 1 else ''}"
    return label + (f", {variant}" if variant else "")


def params(cases):
    """Cases as pytest parameters; those on two ranks are marked mpi."""
    return [pytest.param(case, id=case_id(case),
                         marks=[pytest.mark.mpi] if case[1] > 1 else [])
            for case in cases]


def bond_run(runs, case):
    return runs("bond", case)


def pair_run(runs, case):
    return runs("pair", case)


def close(actual, expected, what):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, what
    scale = max(np.abs(expected).max(), 1e-300)
    error = np.abs(actual - expected).max() / scale
    assert error <= RTOL, f"{what}: relative error {error:.3g}\n{actual}\n{expected}"


def check_against(result, ref, energy_column, ranks):
    if ranks > 1:
        assert result["nlocal_min"] >= 1, "the decomposition left a rank without atoms"
    energy = result["energy"]
    close(energy[0], ref["energy"], "pe")
    close(energy[energy_column], ref["energy"], "style energy")
    assert energy[3 - energy_column] == 0.0    # the other style is not defined
    close(result["f"], ref["f"], "forces")
    close(result["pe_atom"], ref["pe_atom"], "per-atom energy")
    close(result["stress_atom"], ref["stress_atom"], "per-atom virial (stress/atom)")
    close(result["virial"], ref["virial"], "global virial (pressure * volume)")


# ---------------------------------------------------------------------------
# 1-3: hand values, newton on/off, 1 and 2 ranks, restart and data files
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("case", params(BOND_CASES))
def test_bond_energy_forces_virial_match_the_hand_values(runs, case, stage):
    run = bond_run(runs, case)
    ref = bond_reference(run["system"])
    check_against(run[stage], ref, 1, case[1])
    assert run[stage]["dt"][0] == BOND["dt"]


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("case", params(PAIR_CASES))
def test_pair_energy_forces_virial_match_the_hand_values(runs, case, stage):
    run = pair_run(runs, case)
    ref = pair_reference(run["system"])
    check_against(run[stage], ref, 2, case[1])
    assert run[stage]["dt"][0] == PAIR["dt"]


def section(text, title):
    """Rows of a data-file section as lists of numbers."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split("#")[0].strip() == title)
    rows = []
    for line in lines[start + 2:]:
        if not line.strip():
            break
        rows.append([float(v) for v in line.split("#")[0].split()])
    return rows


def test_write_data_writes_the_bond_coeffs(runs):
    text = bond_run(runs, BOND_CASES[0])["written_data"]
    rows = section(text, "Bond Coeffs")
    assert rows == [[t, *coeffs] for t, coeffs in BOND["coeffs"].items()]
    assert "HARMONIC_BREAK_COUNT" in text    # f < 1: the per-atom counts too


def test_write_data_writes_the_pair_coeffs(runs):
    text = pair_run(runs, PAIR_CASES[0])["written_data"]
    rows = section(text, "Pair Coeffs")
    assert rows == [[t, *coeffs] for t, coeffs in PAIR["coeffs"].items()]


def test_write_data_pair_ij_writes_explicit_and_mixed_pairs(runs):
    case = next(case for case in PAIR_CASES if case[2] == "pair ij")
    run = pair_run(runs, case)
    rows = section(run["written_data"], "PairIJ Coeffs")
    assert rows == [[i, j, *pair_mixed(run["system"], i, j)] for i, j in ((1, 1), (1, 2), (2, 2))]
    assert pair_mixed(run["system"], 1, 2) != pair_mixed(PAIR, 1, 2)


# ---------------------------------------------------------------------------
# 4: single() (compute bond/local, compute pair/local) against compute()
# ---------------------------------------------------------------------------


def check_single(result, ref, energy_column):
    """Columns of the local dump: id1 id2 dist energy force fx fy fz."""
    local = result["local"]
    assert len(local) == len(ref["local"]), "one local entry per bond / contact"
    expected = {tuple(sorted(entry["ids"])): entry for entry in ref["local"]}
    n = len(result["f"])
    forces_from_single = np.zeros((n, 3))
    for row in local:
        a, b = int(row[0]), int(row[1])
        entry = expected.pop(tuple(sorted((a, b))))
        sign = 1.0 if (a, b) == entry["ids"] else -1.0    # f1 is the force on entry's first atom
        close(row[2], entry["dist"], f"dist {a}-{b}")
        close(row[3], entry["eng"], f"single() energy {a}-{b}")
        close(row[4], entry["force"], f"single() force {a}-{b}")
        close(row[5:8], sign * entry["f1"], f"single() force vector {a}-{b}")
        forces_from_single[a - 1] += row[5:8]
        forces_from_single[b - 1] -= row[5:8]
    assert not expected, f"missing from the local output: {sorted(expected)}"
    # single() against compute() directly, with no hand value in between
    close(local[:, 3].sum(), result["energy"][energy_column], "sum of single() energies")
    close(forces_from_single, result["f"], "per-atom forces summed from single()")


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("case", params(BOND_CASES))
def test_bond_single_matches_compute(runs, case, stage):
    run = bond_run(runs, case)
    check_single(run[stage], bond_reference(run["system"]), 1)


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("case", params(PAIR_CASES))
def test_pair_single_matches_compute(runs, case, stage):
    run = pair_run(runs, case)
    check_single(run[stage], pair_reference(run["system"]), 2)
