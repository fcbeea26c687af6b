# SPDX-License-Identifier: GPL-2.0-or-later
"""Crashes of the styles: build/lmp run directly on tiny decks (bad or
missing coefficients, odd systems)."""
from rundir.files import DECK_FILE, GENERATED, LOG_FILE

from ..fixtures import copy_fixture
from ..judging import crashed, judge, outcome
from ..process import LMP, REPO, run
from ..reading import breaks
from ..registry import add, case
from ..tiny_decks import BOND, BOND_COEFF, MASS, PAIR, PAIR_COEFF, RUN10, two_bonded

KIND = "styles"

STY_HEADER = """units si
atom_style bond
boundary s s s
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
"""
def pair_box(bond_types=1, atom_types=2, x2=0.02):
    """Two elements, 1 and 2, bonded, at x = 0 and ``x2``."""
    return f"""region box block -1 1 -1 1 -1 1
create_box {atom_types} box bond/types {bond_types} extra/bond/per/atom 2
mass * {MASS}
create_atoms 1 single 0 0 0
create_atoms {atom_types} single {x2} 0 0
create_bonds single/bond 1 1 2
"""


DATA_COEFFS = "\nBond Coeffs # harmonic/break\n\n1 3.375e8 0.02 0.02032 0 1\n"


def name_of_deck(deck):
    cmds = [ln.split()[0] for ln in deck.splitlines() if ln.strip()]
    key = [c for c in cmds if c in ("bond_style", "pair_style", "bond_coeff", "pair_coeff",
                                    "read_data", "write_data", "write_restart", "bond_write",
                                    "read_restart", "run_style", "create_box")]
    return "deck(" + " ".join(dict.fromkeys(key)) + ")"


def deck_case(name, deck, words=(), data=None, np_=1, expect_error=True, check=None):
    """build/lmp on ``deck`` (``data``: its data.in): an ERROR line naming
    one of ``words``, or (``expect_error=False``) a run that ``check(dir)``
    finds right (None: no problem)."""
    def fn(ctx):
        d = ctx.mkdir("run")
        (d / "in.deck").write_text(deck)
        if data is not None:
            (d / "data.in").write_text(data)
        ctx.settle()
        cmd = [LMP, "-in", "in.deck", "-log", LOG_FILE, "-nocite"]
        if np_ > 1:
            cmd = ["mpirun", "-np", str(np_), "--oversubscribe"] + cmd
        res = run(cmd, timeout=60, cwd=d)
        text = res.out + res.err
        errors = [ln.strip() for ln in text.splitlines() if ln.startswith("ERROR")]
        if res.timed_out:
            cls, note = "hang", ""
        elif crashed(res):
            cls, note = "crash", "" if errors else "no ERROR line"
        elif res.rc == 0:
            if expect_error:
                cls, note = "silently wrong", "ran without an error: " + ", ".join(words)
            else:
                cls, note = "correct run", ""
                problem = check(d) if check else None
                if problem:
                    cls, note = "silently wrong", problem
        elif not errors:
            cls, note = "crash", "non-zero exit without an ERROR line (LAMMPS abort)"
        elif words and not any(w.lower() in ln.lower() for w in words for ln in errors):
            cls, note = "unclear error", "the ERROR line names none of: " + ", ".join(words)
        else:
            cls, note = "clean error", ""
        row = outcome(ctx, res, cls, note)
        row["command"] = ("mpirun -np 2 " if np_ > 1 else "") + "build/lmp -in " + \
            name_of_deck(deck)
        if errors:
            row["happened"] = ctx.show(errors[0])
        elif res.rc == 0:
            row["happened"] = "ran"
        return row
    add(KIND, name, fn)


def one_break(d):
    """A check: breaks.txt records exactly one break."""
    try:
        n = len(breaks(d))
    except OSError:
        n = 0
    except ValueError as exc:       # rundir.formats.RunFileError
        return str(exc)
    return None if n == 1 else f"{n} breaks recorded, expected 1"


_MISSING = "no coefficients for bond type(s)"
deck_case("bond_style harmonic/break without bond_coeff, pair first",
          STY_HEADER + pair_box() + PAIR + PAIR_COEFF + BOND + RUN10, [_MISSING])
deck_case("bond_style harmonic/break without bond_coeff, bond first",
          STY_HEADER + pair_box() + BOND + PAIR + PAIR_COEFF + RUN10, [_MISSING])
deck_case("bond_style harmonic/break without bond_coeff, no pair style",
          STY_HEADER + pair_box() + BOND + RUN10, [_MISSING])
deck_case("data file without Bond Coeffs",
          STY_HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + RUN10, [_MISSING],
          data=two_bonded("", 0))
deck_case("data file without Bond Coeffs, 2 ranks",
          STY_HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + RUN10, [_MISSING],
          data=two_bonded("", 0), np_=2)
deck_case("bond_style again after read_data", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + BOND + RUN10, [_MISSING], data=two_bonded(DATA_COEFFS, 0))
deck_case("bond_write without bond_coeff", STY_HEADER + pair_box() + BOND + PAIR + PAIR_COEFF
          + "bond_write 1 10 0.015 0.025 table.txt HB\n", [_MISSING])
deck_case("write_data without bond_coeff", STY_HEADER + pair_box() + BOND + "write_data out.data\n",
          [_MISSING])
deck_case("write_restart noinit without bond_coeff",
          STY_HEADER + pair_box() + BOND + "write_restart out.restart noinit\n", ["write_restart"])
deck_case("bond types beyond the coefficients", STY_HEADER + pair_box(bond_types=3) + BOND
          + BOND_COEFF + PAIR + PAIR_COEFF + RUN10, ["bond type(s) 2 3"])
deck_case("pair_style without pair_coeff", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + RUN10, ["pair coeffs"])
deck_case("bond_coeff with NaN k", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 nan 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["nan"])
deck_case("bond_coeff with k = 1e400", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 1e400 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["k"])
deck_case("bond_coeff with negative k", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 -3.375e8 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["k"])
deck_case("bond_coeff with lbar < l0", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.01 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["lbar"])
deck_case("bond_coeff with negative tau", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 -1 1\n" + PAIR + PAIR_COEFF + RUN10, ["tau"])
deck_case("bond_coeff with f = 0", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 0 0\n" + PAIR + PAIR_COEFF + RUN10, ["f"])
deck_case("bond_coeff with 4 values", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 0\n" + PAIR + PAIR_COEFF + RUN10, ["coefficients"])
deck_case("pair_coeff with eta = 2", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + "pair_coeff * * 0.018 2\n" + RUN10, ["eta"])
deck_case("pair_coeff with d = 0", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + "pair_coeff * * 0 0.2\n" + RUN10, ["d"])
deck_case("pair_style vmax 0", STY_HEADER + pair_box() + BOND + BOND_COEFF
          + "pair_style hardcore/inelastic vmax 0 overlap 0.1\n" + PAIR_COEFF + RUN10, ["vmax"])
deck_case("pair_style overlap 1", STY_HEADER + pair_box() + BOND + BOND_COEFF
          + "pair_style hardcore/inelastic vmax 1000 overlap 1\n" + PAIR_COEFF + RUN10, ["overlap"])
deck_case("bond_style hybrid with harmonic/break", STY_HEADER + pair_box(bond_types=2)
          + "bond_style hybrid harmonic/break harmonic\n"
          + "bond_coeff 1 harmonic/break 3.375e8 0.02 0.02032 0 1\nbond_coeff 2 harmonic 1 0.02\n"
          + PAIR + PAIR_COEFF + RUN10, ["hybrid"])
deck_case("run_style respa", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF
          + "run_style respa 2 2 bond 1 pair 2\n" + RUN10, ["respa"])
deck_case("two elements at the same position", STY_HEADER + pair_box(x2=0) + BOND + BOND_COEFF
          + PAIR + PAIR_COEFF + RUN10, ["overlap"])
deck_case("bond stretched beyond lbar at t = 0 (breaks at once)", STY_HEADER + pair_box(x2=0.05)
          + "bond_style harmonic/break file breaks.txt\n" + BOND_COEFF + PAIR + PAIR_COEFF + RUN10,
          expect_error=False, check=one_break)
deck_case("break record file in a missing directory", STY_HEADER + pair_box()
          + "bond_style harmonic/break file /nonexistent/dir/breaks.txt\n" + BOND_COEFF + PAIR
          + PAIR_COEFF + RUN10, ["breaks.txt"])
deck_case("data file with a NaN coordinate", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + RUN10, ["nan", "NaN", "coordinate", "Atoms"],
          data=two_bonded(DATA_COEFFS, "nan"))
deck_case("element at 1e30 m with neighbor bin", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + "neighbor 0.005 bin\nfix 1 all nve\ntimestep 1e-7\nrun 10\n",
          ["bins", "box", "Too"],
          data=two_bonded(DATA_COEFFS, "1e30").replace("-1 1 xlo xhi", "-1 1e30 xlo xhi"))
deck_case("mass 0", STY_HEADER + pair_box().replace(f"mass * {MASS}", "mass * 0") + BOND
          + BOND_COEFF + PAIR + PAIR_COEFF + RUN10, ["mass", "Mass"])
deck_case("timestep 1e-3 (far too long)", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + PAIR_COEFF + "velocity all set 100 0 0\nneighbor 0.005 nsq\nfix 1 all nve\n"
          "timestep 1e-3\nrun 10\n", ["timestep", "overlap", "Lost", "vmax", "dt"])
deck_case("no atoms, 2 ranks", STY_HEADER + """region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 0.0216
""" + BOND + BOND_COEFF + PAIR + "pair_coeff * * 0.018 0.2\n" + RUN10, np_=2, expect_error=False)
deck_case("valid two-element deck", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF
          + RUN10, expect_error=False)


@case(KIND, "impact.in run by hand without settings.in")
def _(ctx):
    d = ctx.mkdir("run")
    res = run([LMP, "-in", REPO / "inputs" / DECK_FILE, "-var", "run_dir", d, "-log",
               d / LOG_FILE, "-nocite"], cwd=d, timeout=60)
    cls = ("clean error" if res.rc and "ERROR" in res.out + res.err and not crashed(res)
           else judge(ctx, res)[0])
    row = outcome(ctx, res, cls, "")
    errs = [ln for ln in (res.out + res.err).splitlines() if ln.startswith("ERROR")]
    if errs:
        row["happened"] = ctx.show(errs[0])
    return row


@case(KIND, "impact.in by hand with -var dt 1e-5 (1000x the rule)")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    for p in list(d.glob("*")):
        if p.name not in GENERATED:
            p.unlink()
    res = run(["mpirun", "-np", "1", LMP, "-in", d / DECK_FILE, "-var", "run_dir", d,
               "-log", d / LOG_FILE, "-var", "dt", "1e-5", "-nocite"], cwd=d, timeout=60)
    text = res.out + res.err
    stopped = [ln for ln in text.splitlines() if "STOPPED" in ln or ln.startswith("ERROR")]
    if res.timed_out:
        cls, note = "hang", ""
    elif crashed(res, markers=False) or (res.rc and not stopped):
        cls, note = "crash", ""
    elif res.rc == 0:
        cls, note = "silently wrong", "ran to the end with a 1000x time step"
    else:
        cls, note = "clean error", ""
    row = outcome(ctx, res, cls, note)
    row["command"] = "mpirun -np 1 build/lmp -in run/impact.in -var run_dir run -var dt 1e-5"
    row["happened"] = ctx.show(stopped[0]) if stopped else row["happened"]
    return row
