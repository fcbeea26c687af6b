"""Atom ids of eight digits survive every output: the same small impact with
its ids shifted by 20,000,000 gives the same dumps, break record and
catalog, ids shifted (dump local prints computed values with %g unless told
otherwise, which rounds 20000123 to 2.00001e+07)."""
import io

import numpy as np
import pandas as pd
import pytest

import scenes
from rundir.formats import read_atom_dump, read_bond_dump, read_breaks
from analysis.pipeline import run_analysis
from workflow.rundir import generate
from workflow.runner import run_lammps

OFFSET = 20_000_000
pytestmark = pytest.mark.lammps


def shift_ids(data_file, offset):
    """Add ``offset`` to every atom id in a data file written by the
    workflow (Atoms: id first; Velocities: id first; Bonds: atom columns)."""
    out, section = [], None
    for line in data_file.read_text().splitlines(keepends=True):
        words = line.split()
        if words and words[0] in ("Masses", "Bond", "PairIJ", "Atoms", "Velocities", "Bonds"):
            section = words[0]
        elif words and words[0].isdigit() and section in ("Atoms", "Velocities"):
            words[0] = str(int(words[0]) + offset)
            line = " ".join(words) + "\n"
        elif words and words[0].isdigit() and section == "Bonds":
            words[2:4] = [str(int(w) + offset) for w in words[2:4]]
            line = " ".join(words) + "\n"
        out.append(line)
    data_file.write_text("".join(out))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("ids")
    made = {}
    for name, offset in (("plain", 0), ("shifted", OFFSET)):
        gen = generate(scenes.SMALL, base / name)
        if offset:
            shift_ids(gen.out / "system.data", offset)
        status = run_lammps(gen.out, 1, stream=io.StringIO())
        assert status == 0, (gen.out / "log.lammps").read_text()[-2000:]
        run_analysis(gen.out, figures=False)
        made[name] = gen.out
    return made


def test_the_shifted_data_file_really_holds_large_ids(runs):
    ids = read_atom_dump(runs["shifted"] / "dump.atoms").ids
    assert ids.min() == OFFSET + 1 and ids.max() > OFFSET + 100


def test_bond_dump_and_break_record_keep_every_digit(runs):
    plain, shifted = runs["plain"], runs["shifted"]
    a, b = read_bond_dump(plain / "dump.bonds"), read_bond_dump(shifted / "dump.bonds")
    assert len(a.table) == len(b.table) > 0
    np.testing.assert_array_equal(a.table[["atom1", "atom2"]].to_numpy() + OFFSET,
                                  b.table[["atom1", "atom2"]].to_numpy())
    text = (shifted / "dump.bonds").read_text()
    assert "e+07" not in text and str(OFFSET + 1) in text
    ba, bb = read_breaks(plain / "breaks.txt"), read_breaks(shifted / "breaks.txt")
    assert len(ba) == len(bb) > 0
    np.testing.assert_array_equal(ba[["id1", "id2"]].to_numpy() + OFFSET, bb[["id1", "id2"]].to_numpy())
    np.testing.assert_array_equal(ba["step"], bb["step"])


def test_catalog_is_the_same_with_ids_shifted(runs):
    a = pd.read_csv(runs["plain"] / "fragments.csv")
    b = pd.read_csv(runs["shifted"] / "fragments.csv")
    assert len(a) == len(b) > 1
    for c in a.columns:
        if c == "first_atom_id":
            np.testing.assert_array_equal(a[c] + OFFSET, b[c])
        else:
            np.testing.assert_array_equal(a[c], b[c])
