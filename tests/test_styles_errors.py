"""The styles never crash on input: every bad or unusual deck either runs
correctly or stops with a LAMMPS ERROR line that says what is wrong.

Each deck has at most a few elements and runs a few steps.
"""

import re

import pytest

from conftest import HEADER, read_breaks, run_lmp
from reliability.tiny_decks import BOND, BOND_COEFF, MASS, PAIR, PAIR_COEFF, two_bonded
from reliability.tiny_decks import RUN10 as RUN

pytestmark = pytest.mark.lammps

BOND_COEFFS_SECTION = "\nBond Coeffs # harmonic/break\n\n1 3.375e8 0.02 0.02032 0 1\n"


def pair_box(bond_types=1, atom_types=2):
    """Two elements (types 1 and 2 if there are two), bonded by type 1."""
    return f"""
region box block -1 1 -1 1 -1 1
create_box {atom_types} box bond/types {bond_types} extra/bond/per/atom 2
mass * {MASS}
create_atoms 1 single 0 0 0
create_atoms {atom_types} single 0.02 0 0
create_bonds single/bond 1 1 2
"""


def empty_box(bond_types="bond/types 1"):
    return f"""
region box block -1 1 -1 1 -1 1
create_box 1 box {bond_types}
mass 1 {MASS}
"""


def run_deck(tmp_path, deck, data=None, np_ranks=1):
    if data is not None:
        tmp_path.mkdir(parents=True, exist_ok=True)
        (tmp_path / "data.in").write_text(data)
    return run_lmp(deck, tmp_path, np_ranks=np_ranks, check=False, timeout=60)


def assert_error(proc, *words):
    """A LAMMPS error: non-zero exit, no death by a signal, and an ERROR line
    holding all of ``words``."""
    tail = proc.output[-3000:]
    assert proc.returncode > 0 and proc.returncode not in (134, 139), tail
    errors = [line for line in proc.output.splitlines() if "ERROR" in line]
    assert errors, tail
    assert any(all(w in line for w in words) for line in errors), errors


def assert_runs(proc):
    assert proc.returncode == 0, proc.output[-3000:]
    assert "ERROR" not in proc.output


# ---------------------------------------------------------------------------
# bond coefficients missing: named, whatever the order of the commands
# (these crashed in the pair style's init_style, which asked the bond style
# for its rest lengths before LAMMPS checked them)

MISSING_BOND_COEFFS = {
    "create_box, pair first": (HEADER + pair_box() + PAIR + PAIR_COEFF + BOND + RUN, None),
    "create_box, bond first": (HEADER + pair_box() + BOND + PAIR + PAIR_COEFF + RUN, None),
    "create_box, no pair style": (HEADER + pair_box() + BOND + RUN, None),
    "data file without Bond Coeffs": (
        HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + RUN, two_bonded()),
    "bond_style again after read_data": (
        HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + BOND + RUN,
        two_bonded(BOND_COEFFS_SECTION)),
    "bond_style again, pair style after it": (
        HEADER + BOND + "read_data data.in\n" + BOND + PAIR + PAIR_COEFF + RUN,
        two_bonded(BOND_COEFFS_SECTION)),
    "bond_style again after bond_coeff": (
        HEADER + pair_box() + PAIR + PAIR_COEFF + BOND + BOND_COEFF + BOND + RUN, None),
    "bond_write": (HEADER + pair_box() + BOND + PAIR + PAIR_COEFF +
                   "bond_write 1 10 0.015 0.025 table.txt HB\n", None),
    "write_data": (HEADER + pair_box() + BOND + "write_data out.data\n", None),
}


@pytest.mark.parametrize("case", list(MISSING_BOND_COEFFS))
def test_missing_bond_coeffs_name_the_types(tmp_path, case):
    deck, data = MISSING_BOND_COEFFS[case]
    proc = run_deck(tmp_path, deck, data)
    assert_error(proc, "bond_style harmonic/break: no coefficients for bond type(s) 1 of 1",
                 "after the last bond_style command")


@pytest.mark.parametrize("pair_first", [True, False])
def test_bond_types_beyond_the_coefficients_are_named(tmp_path, pair_first):
    bond = BOND + BOND_COEFF
    pair = PAIR + PAIR_COEFF
    body = pair + bond if pair_first else bond + pair
    proc = run_deck(tmp_path, HEADER + pair_box(bond_types=3) + body + RUN)
    assert_error(proc, "no coefficients for bond type(s) 2 3 of 3")


@pytest.mark.parametrize("bond_coeff", [BOND_COEFF, ""])
@pytest.mark.parametrize("pair_coeff", ["", "pair_coeff 1 1 0.018 0.2\n"])
def test_missing_pair_coeffs_stop_before_the_bond_style_is_asked(tmp_path, bond_coeff,
                                                                 pair_coeff):
    # LAMMPS checks pair coefficients first, with its own message (Pair::init
    # is not virtual in this version)
    proc = run_deck(tmp_path, HEADER + pair_box() + BOND + bond_coeff + PAIR + pair_coeff + RUN)
    assert_error(proc, "All pair coeffs are not set")


def test_pair_coeffs_of_unlike_types_mix(tmp_path):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF + PAIR +
            "pair_coeff 1 1 0.018 0.2\npair_coeff 2 2 0.016 0.5\n" + RUN)
    assert_runs(run_deck(tmp_path, deck))


# ---------------------------------------------------------------------------
# write_data / write_restart noinit skip LAMMPS's checks (stock styles
# segfault there)

@pytest.mark.parametrize("command, words", [
    ("write_data out.data noinit",
     "bond_style harmonic/break: write_data needs coefficients for every bond type"),
    ("write_restart out.restart noinit",
     "bond_style harmonic/break: write_restart needs coefficients for every bond type"),
])
def test_noinit_output_without_bond_coeffs(tmp_path, command, words):
    proc = run_deck(tmp_path, HEADER + pair_box() + BOND + command + "\n")
    assert_error(proc, words, "bond type(s) 1 have none")


def test_noinit_write_data_without_pair_coeffs(tmp_path):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF + PAIR + "pair_coeff 1 1 0.018 0.2\n"
            "write_data out.data noinit\n")
    proc = run_deck(tmp_path, deck)
    assert_error(proc, "pair_style hardcore/inelastic: write_data needs pair_coeff I I",
                 "type(s) 2")


def test_noinit_write_data_mixes_unset_pairs(tmp_path):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF + PAIR +
            "pair_coeff 1 1 0.018 0.2\npair_coeff 2 2 0.016 0.4\n"
            "write_data out.data noinit pair ij\n")
    assert_runs(run_deck(tmp_path, deck))
    text = (tmp_path / "out.data").read_text()
    assert re.search(r"^1 2 0\.017 0\.3$", text, re.M), text


# ---------------------------------------------------------------------------
# coefficients and settings: counts, words, NaN and infinities

@pytest.mark.parametrize("coeff, words", [
    ("1 3.375e8 0.02 0.02032 0", "needs 5 coefficients: k l0 lbar tau f"),
    ("1 3.375e8 0.02 0.02032 0 1 7", "needs 5 coefficients: k l0 lbar tau f"),
    ("1 stiff 0.02 0.02032 0 1", "Expected floating point parameter instead of 'stiff'"),
    ("1 nan 0.02 0.02032 0 1", "Expected floating point parameter instead of 'nan'"),
    ("1 3.375e8 0.02 inf 0 1", "Expected floating point parameter instead of 'inf'"),
    ("1 1e400 0.02 0.02032 0 1", "k = 1e400 is not a finite number"),
    ("1 3.375e8 0.02 1e400 0 1", "lbar = 1e400 is not a finite number"),
    ("1 3.375e8 0.02 0.02032 1e999 1", "tau = 1e999 is not a finite number"),
    ("2 3.375e8 0.02 0.02032 0 1", "out of bounds"),
])
def test_bad_bond_coeff(tmp_path, coeff, words):
    deck = HEADER + pair_box() + BOND + f"bond_coeff {coeff}\n" + PAIR + PAIR_COEFF + RUN
    assert_error(run_deck(tmp_path, deck), words)


@pytest.mark.parametrize("settings, coeff, words", [
    ("", "* * 0.018", "needs I J d eta"),
    ("", "* * nan 0.2", "Expected floating point parameter instead of 'nan'"),
    ("", "* * 1e400 0.2", "d = 1e400 is not a finite number"),
    ("", "* * 0.018 inf", "Expected floating point parameter instead of 'inf'"),
    ("", "3 3 0.018 0.2", "out of bounds"),
    ("vmax 1e400", "* * 0.018 0.2", "vmax = 1e400 is not a finite number"),
    ("contactskin 1e400", "* * 0.018 0.2", "contactskin = 1e400 is not a finite number"),
    ("overlap nan", "* * 0.018 0.2", "Expected floating point parameter instead of 'nan'"),
    ("vmax", "* * 0.018 0.2", "vmax needs a value"),
])
def test_bad_pair_settings_and_coeff(tmp_path, settings, coeff, words):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF +
            f"pair_style hardcore/inelastic {settings}\npair_coeff {coeff}\n" + RUN)
    assert_error(run_deck(tmp_path, deck), words)


# ---------------------------------------------------------------------------
# reserved fix IDs

WEAKENING = "bond_coeff 1 3.375e8 0.02 0.02032 0 0.9\n"


def test_user_fix_with_the_state_fix_id(tmp_path):
    deck = HEADER + pair_box() + "fix HARMONIC_BREAK all nve\n" + BOND + BOND_COEFF + RUN
    assert_error(run_deck(tmp_path, deck),
                 "Fix ID HARMONIC_BREAK is reserved for the internal fix of bond_style "
                 "harmonic/break", "style nve")


def test_user_fix_with_the_state_fix_id_after_it_exists(tmp_path):
    # LAMMPS refuses the replacement before any style code runs: its own
    # message, the command below it
    deck = HEADER + pair_box() + BOND + BOND_COEFF + "fix HARMONIC_BREAK all nve\n" + RUN
    proc = run_deck(tmp_path, deck)
    assert_error(proc, "Replacing a fix, but new style != old style")
    assert "Last command: fix HARMONIC_BREAK all nve" in proc.output


@pytest.mark.parametrize("user_fix, style", [
    ("fix HARMONIC_BREAK_COUNT all nve", "nve"),
    ("fix HARMONIC_BREAK_COUNT all property/atom i_other", "property/atom"),
])
def test_user_fix_with_the_count_fix_id(tmp_path, user_fix, style):
    deck = (HEADER + pair_box() + user_fix + "\n" + BOND + WEAKENING + PAIR + PAIR_COEFF + RUN)
    assert_error(run_deck(tmp_path, deck),
                 "Fix ID HARMONIC_BREAK_COUNT is reserved for the per-atom counts",
                 f"the fix of style {style} with this ID does not define them")


def test_count_fix_needs_ghost_values(tmp_path):
    deck = (HEADER + pair_box() +
            "fix HARMONIC_BREAK_COUNT all property/atom i_harmonic_break_count "
            "i_harmonic_break_fresh\n" + BOND + WEAKENING + PAIR + PAIR_COEFF + RUN)
    assert_error(run_deck(tmp_path, deck), "fix HARMONIC_BREAK_COUNT needs the keyword 'ghost yes'")


def test_count_fix_defined_by_the_input_is_used(tmp_path):
    deck = (HEADER + pair_box() +
            "fix HARMONIC_BREAK_COUNT all property/atom i_harmonic_break_count "
            "i_harmonic_break_fresh ghost yes\n" + BOND + WEAKENING + PAIR + PAIR_COEFF + RUN)
    assert_runs(run_deck(tmp_path, deck))


# ---------------------------------------------------------------------------
# hybrid styles, rRESPA

@pytest.mark.parametrize("styles, coeffs", [
    ("harmonic/break harmonic",
     "bond_coeff 1 harmonic/break 3.375e8 0.02 0.02032 0 1\nbond_coeff 2 harmonic 1 0.02\n"),
    ("harmonic/break", "bond_coeff * harmonic/break 3.375e8 0.02 0.02032 0 1\n"),
])
def test_bond_hybrid_is_refused(tmp_path, styles, coeffs):
    deck = (HEADER + pair_box(bond_types=2) + f"bond_style hybrid {styles}\n" + coeffs + PAIR +
            PAIR_COEFF + RUN)
    assert_error(run_deck(tmp_path, deck),
                 "bond_style harmonic/break cannot be a sub-style of bond_style hybrid")


def test_respa_is_refused(tmp_path):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF +
            "run_style respa 2 2 bond 1 pair 2\n" + RUN)
    assert_error(run_deck(tmp_path, deck),
                 "bond_style harmonic/break does not support run_style respa")


@pytest.mark.parametrize("hybrid", ["hybrid", "hybrid/overlay"])
def test_pair_hybrid_runs(tmp_path, hybrid):
    coeffs = ("pair_coeff 1 1 hardcore/inelastic 0.018 0.2\n"
              "pair_coeff 2 2 hardcore/inelastic 0.018 0.2\npair_coeff 1 2 zero\n")
    if hybrid == "hybrid/overlay":
        coeffs = "pair_coeff * * hardcore/inelastic 0.018 0.2\npair_coeff * * zero\n"
    deck = (HEADER + pair_box() + BOND + BOND_COEFF +
            f"pair_style {hybrid} hardcore/inelastic vmax 1000 overlap 0.1 zero 0.02\n" + coeffs +
            "compute p all pair hardcore/inelastic\n"
            "thermo_style custom step c_p c_p[3]\n" + RUN)
    assert_runs(run_deck(tmp_path, deck))


def test_pair_hybrid_with_unset_pairs(tmp_path):
    deck = (HEADER + pair_box() + BOND + BOND_COEFF +
            "pair_style hybrid hardcore/inelastic vmax 1000 zero 0.02\n"
            "pair_coeff 1 1 hardcore/inelastic 0.018 0.2\npair_coeff 1 2 zero\n" + RUN)
    assert_error(run_deck(tmp_path, deck), "All pair coeffs are not set")


# ---------------------------------------------------------------------------
# unusual but valid decks run

def three_in_a_row():
    return (HEADER + empty_box("bond/types 1 extra/bond/per/atom 2") +
            "".join(f"create_atoms 1 single {x} 0 0\n" for x in (0.0, 0.02, 0.04)) +
            "create_bonds single/bond 1 1 2\ncreate_bonds single/bond 1 2 3\n")


VALID = {
    "no atoms": HEADER + empty_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF + RUN,
    "no atoms, damping and weakening": (
        HEADER + empty_box() + BOND + "bond_coeff 1 3.375e8 0.02 0.02032 1e-4 0.9\n" + PAIR +
        PAIR_COEFF + RUN),
    "atoms but no bonds, run 0": (
        HEADER + empty_box() + "create_atoms 1 single 0 0 0\ncreate_atoms 1 single 0.05 0 0\n" +
        BOND + "bond_coeff 1 3.375e8 0.02 0.02032 1e-4 0.9\n" + PAIR + PAIR_COEFF +
        "neighbor 0.005 nsq\nrun 0\n"),
    "no bond types": (
        HEADER + empty_box("") + "create_atoms 1 single 0 0 0\ncreate_atoms 1 single 0.05 0 0\n" +
        BOND + PAIR + PAIR_COEFF + RUN),
    "atom_style atomic": (
        HEADER.replace("atom_style bond", "atom_style atomic") + empty_box("") +
        "create_atoms 1 single 0 0 0\ncreate_atoms 1 single 0.05 0 0\n" + PAIR + PAIR_COEFF +
        RUN),
    "newton off": (
        HEADER + "newton off\n" + three_in_a_row() + BOND + WEAKENING + PAIR + PAIR_COEFF + RUN),
    "no pair style": HEADER + three_in_a_row() + BOND + BOND_COEFF + RUN,
    "bond_style replaced by another": (
        HEADER + three_in_a_row() + BOND + BOND_COEFF + "bond_style harmonic\n"
        "bond_coeff 1 1 0.02\n" + PAIR + PAIR_COEFF + RUN),
}


@pytest.mark.parametrize("case", list(VALID))
def test_valid_deck_runs(tmp_path, case):
    assert_runs(run_deck(tmp_path, VALID[case]))


@pytest.mark.mpi
def test_no_atoms_on_two_ranks(tmp_path):
    deck = (HEADER + empty_box() + BOND + "bond_coeff 1 3.375e8 0.02 0.02032 1e-4 0.9\n" + PAIR +
            PAIR_COEFF + RUN)
    assert_runs(run_deck(tmp_path, deck, np_ranks=2))


def test_units_lj(tmp_path):
    deck = (HEADER.replace("units si", "units lj").replace("cutoff 0.06", "cutoff 2.0") + """
region box block -5 5 -5 5 -5 5
create_box 1 box bond/types 1 extra/bond/per/atom 2
mass 1 1.0
create_atoms 1 single 0 0 0
create_atoms 1 single 1.0 0 0
create_bonds single/bond 1 1 2
velocity all set 0 0 0
set atom 2 vx 5.0
bond_style harmonic/break file breaks.txt
bond_coeff 1 100 1.0 1.1 0.5 0.9
pair_style hardcore/inelastic vmax 10 overlap 0.1
pair_coeff * * 0.9 0.2
neighbor 0.3 nsq
fix 1 all nve
timestep 0.0005
run 200
""")
    assert_runs(run_deck(tmp_path, deck))
    assert len(read_breaks(tmp_path / "breaks.txt")) == 1


def test_read_restart_then_run(tmp_path):
    """Breaks before the restart are counted after it, the record goes on."""
    deck = three_in_a_row() + """
velocity all set 0 0 0
set atom 3 vx 400
set atom 1 vx -10
bond_style harmonic/break file breaks.txt
bond_coeff 1 3.375e8 0.02 0.02032 1e-4 0.9
""" + PAIR + PAIR_COEFF + """
neighbor 0.005 nsq
fix 1 all nve
timestep 1e-7
run 100
write_restart r.restart
"""
    assert_runs(run_deck(tmp_path, deck))
    broken = len(read_breaks(tmp_path / "breaks.txt"))
    assert broken == 2
    resumed = """
read_restart r.restart
fix_modify HARMONIC_BREAK file breaks.txt append yes
neighbor 0.005 nsq
fix 1 all nve
variable broken equal f_HARMONIC_BREAK[1]
run 100
print "BROKEN ${broken}"
"""
    proc = run_deck(tmp_path, resumed)
    assert_runs(proc)
    assert "BROKEN 2" in proc.output
    assert len(read_breaks(tmp_path / "breaks.txt")) == broken


def test_read_restart_then_bond_style_again_needs_coeffs(tmp_path):
    deck = three_in_a_row() + BOND + BOND_COEFF + PAIR + PAIR_COEFF + RUN + \
        "write_restart r.restart\n"
    assert_runs(run_deck(tmp_path, deck))
    resumed = "read_restart r.restart\n" + BOND + RUN
    assert_error(run_deck(tmp_path, resumed), "no coefficients for bond type(s) 1 of 1")


@pytest.mark.lammps
@pytest.mark.parametrize("factor, ok", [(0.98, True), (1.02, False)])
def test_the_pair_style_limit_is_the_workflow_limit(tmp_path, factor, ok):
    """hardcore/inelastic refuses omega0 dt above rundir.styles.W0_DT_MAX,
    the limit the workflow's time-step rule checks: one limit, two readers."""
    from rundir.styles import W0_DT_MAX
    w0 = 1000.0 / (0.1 * 0.018)
    deck = (HEADER + "region box block -1 1 -1 1 -1 1\ncreate_box 1 box bond/types 1 "
            "extra/bond/per/atom 2\nmass 1 0.0216\ncreate_atoms 1 single 0 0 0\n"
            "create_atoms 1 single 0.02 0 0\ncreate_bonds single/bond 1 1 2\n"
            + BOND + BOND_COEFF + PAIR + "pair_coeff * * 0.018 0.2\n"
            + f"neighbor 0.005 nsq\nfix 1 all nve\ntimestep {factor * W0_DT_MAX / w0!r}\nrun 2\n")
    proc = run_lmp(deck, tmp_path, check=False)
    assert (proc.returncode == 0) == ok, proc.output[-1500:]
    if not ok:
        assert "pair_style hardcore/inelastic: timestep" in proc.output


@pytest.mark.lammps
def test_the_pair_style_default_overlap_is_the_workflow_default(tmp_path):
    """Without 'overlap', hardcore/inelastic sizes its cores with the
    workflow's measured contact_overlap: the timestep it asks for names
    omega0 = vmax / (overlap d)."""
    import re
    from workflow.scene import NumericsSpec
    vmax, d = 1000.0, 0.018
    deck = (HEADER + "region box block -1 1 -1 1 -1 1\ncreate_box 1 box bond/types 1 "
            "extra/bond/per/atom 2\nmass 1 0.0216\ncreate_atoms 1 single 0 0 0\n"
            "create_atoms 1 single 0.02 0 0\ncreate_bonds single/bond 1 1 2\n"
            + BOND + BOND_COEFF + f"pair_style hardcore/inelastic vmax {vmax}\n"
            + f"pair_coeff * * {d} 0.2\nneighbor 0.005 nsq\nfix 1 all nve\ntimestep 1e-3\nrun 2\n")
    proc = run_lmp(deck, tmp_path, check=False)
    m = re.search(r"use timestep <= (\S+) or lower vmax", proc.output)
    assert m, proc.output[-1500:]
    omega = 0.3 / float(m.group(1))     # OMEGA_DT_ACCURATE / omega0
    assert vmax / (omega * d) == pytest.approx(NumericsSpec(duration=1.0).contact_overlap, rel=1e-5)
