"""Readers: the exact LAMMPS layouts round-trip; truncated or missing files
raise errors that name the file."""


import numpy as np
import pytest

from analysis import (
    RunFileError, read_atom_dump, read_bond_dump, read_breaks, read_data_file, read_json,
    read_log_thermo, read_thermo,
)
from analysis.testing import write_tiny_run


@pytest.fixture
def run(tmp_path):
    d = tmp_path / "run"
    return d, write_tiny_run(d)


def test_atom_dump_in_double_precision(run):
    d, ref = run
    traj = read_atom_dump(d / "dump.atoms")
    assert traj.n_frames == 3 and traj.n_atoms == 9
    assert traj.steps.tolist() == [0, 50, 100]
    assert traj.ids.tolist() == list(range(1, 10))
    np.testing.assert_array_equal(traj.masses, ref["masses"])  # from the dump's mass column
    for f in range(3):
        x, v = traj.frame(f)
        # the file's 10 digits, in the simulation's frame (no box shift)
        np.testing.assert_allclose(x, ref["positions"][f], rtol=1e-10, atol=1e-300)
        np.testing.assert_allclose(v, ref["velocities"][f], rtol=1e-10, atol=1e-300)


def test_atom_dump_rows_in_any_order(run):
    d, ref = run
    lines = (d / "dump.atoms").read_text().splitlines(keepends=True)
    # reverse the atom rows of every snapshot (LAMMPS with several ranks)
    out, i = [], 0
    while i < len(lines):
        out += lines[i:i + 9]
        out += lines[i + 9:i + 18][::-1]
        i += 18
    (d / "dump.atoms").write_text("".join(out))
    traj = read_atom_dump(d / "dump.atoms")
    np.testing.assert_array_equal(traj.masses, ref["masses"])
    np.testing.assert_allclose(traj.frame(2)[1], ref["velocities"][2], rtol=1e-10)


def test_atom_dump_masses_from_types_when_no_mass_column(run):
    d, ref = run
    text = (d / "dump.atoms").read_text().replace("id type mass x", "id type x")
    rows = []
    for line in text.splitlines(keepends=True):
        w = line.split()
        rows.append(" ".join(w[:2] + w[3:]) + "\n" if len(w) == 9 else line)
    (d / "dump.atoms").write_text("".join(rows))
    with pytest.raises(RunFileError, match="dump.atoms: no 'mass' column"):
        read_atom_dump(d / "dump.atoms")
    traj = read_atom_dump(d / "dump.atoms", type_masses=read_data_file(d / "system.data").type_masses)
    np.testing.assert_array_equal(traj.masses, ref["masses"])


def test_bond_dump(run):
    d, ref = run
    bonds = read_bond_dump(d / "dump.bonds")
    assert bonds.steps.tolist() == [0, 50, 100]
    assert list(bonds.table.columns) == ["step", "atom1", "atom2", "btype"]
    assert bonds.at(0).tolist() == ref["initial_bonds"].tolist()
    assert bonds.at(100).tolist() == ref["final_bonds"].tolist()
    with pytest.raises(KeyError, match="no bond snapshot at step 7"):
        bonds.at(7)


def test_bond_dump_empty_snapshot_and_broken_type(tmp_path):
    p = tmp_path / "dump.bonds"
    box = "ITEM: BOX BOUNDS ss ss ss\n0 1\n0 1\n0 1\n"
    p.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n2\n" + box
                 + "ITEM: ENTRIES c_bonds[1] c_bonds[2] c_bonds[3]\n2 1 1\n2 3 0\n"
                 + "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ENTRIES\n0\n" + box
                 + "ITEM: ENTRIES c_bonds[1] c_bonds[2] c_bonds[3]\n")
    b = read_bond_dump(p)
    assert b.at(0).tolist() == [[1, 2]]  # sorted pair; type 0 (broken) dropped
    assert b.at(10).shape == (0, 2)


def test_breaks_thermo_data_json(run):
    d, ref = run
    br = read_breaks(d / "breaks.txt")
    assert list(br.columns) == ["step", "time", "id1", "id2", "x", "y", "z", "length"]
    assert br[["id1", "id2"]].to_numpy().tolist() == [[3, 4], [8, 9]]
    assert br["step"].dtype == np.int64
    th = read_thermo(d / "thermo.txt")
    assert list(th.columns) == ["step", "time_s", "ke_J", "pe_J", "etotal_J", "bonds_left", "bonds_broken"]
    assert th["step"].tolist() == [0, 50, 100]
    data = read_data_file(d / "system.data")
    assert data.n_atoms == 9 and data.n_bonds == 8
    assert data.bonds.tolist() == ref["initial_bonds"].tolist()
    np.testing.assert_allclose(data.masses, ref["masses"])
    np.testing.assert_allclose(data.velocities, ref["velocities"][0])
    assert read_json(d / "run.json")["steps"] == 100


def test_empty_break_record(tmp_path):
    p = tmp_path / "breaks.txt"
    p.write_text("# bonds broken\n# step time id1 id2 x y z length\n")
    br = read_breaks(p)
    assert len(br) == 0 and list(br.columns)[:4] == ["step", "time", "id1", "id2"]


LOG = """LAMMPS (2 Aug 2023)
units si
Per MPI rank memory allocation (min/avg/max) = 5 | 5 | 5 Mbytes
   Step          Time          KinEng         PotEng         TotEng
         0   0              100            0              100
        10   1e-05          90             5              95
Loop time of 0.01 on 1 procs for 10 steps with 9 atoms

   Step          Time          KinEng         PotEng         TotEng
        10   1e-05          90             5              95
WARNING: something (src/x.cpp:1)
        20   2e-05          80             6              86
Loop time of 0.01 on 1 procs for 10 steps with 9 atoms
Total wall time: 0:00:00
"""


def test_log_thermo(tmp_path):
    p = tmp_path / "log.lammps"
    p.write_text(LOG)
    th = read_log_thermo(p)
    assert th["step"].tolist() == [0, 10, 20]
    assert th["ke_J"].tolist() == [100, 90, 80]
    p.write_text(LOG[:LOG.rindex("Loop time")])
    with pytest.raises(RunFileError, match=r"log.lammps: truncated: .*run did not finish"):
        read_log_thermo(p)


def _cut(path, n_bytes_from_end):
    data = path.read_bytes()
    path.write_bytes(data[:-n_bytes_from_end])


@pytest.mark.parametrize("cut", [5, 40, 200])
def test_truncated_atom_dump(run, cut):
    d, _ = run
    _cut(d / "dump.atoms", cut)
    with pytest.raises(RunFileError, match=r"dump.atoms: truncated"):
        read_atom_dump(d / "dump.atoms")


def test_atom_dump_cut_inside_the_header(run):
    d, _ = run
    text = (d / "dump.atoms").read_text()
    (d / "dump.atoms").write_text(text[:text.rindex("ITEM: BOX")])
    with pytest.raises(RunFileError, match=r"dump.atoms: truncated: file ends where 'ITEM: BOX BOUNDS'"):
        read_atom_dump(d / "dump.atoms")


@pytest.mark.parametrize("cut", [3, 12])
def test_truncated_bond_dump(run, cut):
    d, _ = run
    _cut(d / "dump.bonds", cut)
    with pytest.raises(RunFileError, match=r"dump.bonds: truncated"):
        read_bond_dump(d / "dump.bonds")


def test_truncated_breaks(run):
    d, _ = run
    _cut(d / "breaks.txt", 12)
    with pytest.raises(RunFileError, match=r"breaks.txt: truncated or short last row"):
        read_breaks(d / "breaks.txt")


def test_breaks_cut_at_end_of_number(run):
    d, _ = run
    _cut(d / "breaks.txt", 1)  # only the final newline is lost
    with pytest.raises(RunFileError, match=r"breaks.txt: truncated: the last line has no end of line"):
        read_breaks(d / "breaks.txt")


def test_truncated_thermo(run):
    d, _ = run
    _cut(d / "thermo.txt", 6)
    with pytest.raises(RunFileError, match=r"thermo.txt: truncated or short last row"):
        read_thermo(d / "thermo.txt")


def test_thermo_without_header(tmp_path):
    p = tmp_path / "thermo.txt"
    p.write_text("0 0 1 0 1 3 0\n")
    with pytest.raises(RunFileError, match=r"thermo.txt: first line must be the '# step time_s"):
        read_thermo(p)
    p.write_text("# step ke_J\n0 1\n")
    with pytest.raises(RunFileError, match=r"thermo.txt: header lacks column\(s\) \['time_s', 'pe_J'\]"):
        read_thermo(p)


def test_truncated_data_file(run):
    d, _ = run
    _cut(d / "system.data", 9)
    with pytest.raises(RunFileError, match=r"system.data: Bonds section has 7 complete lines, header announces 8"):
        read_data_file(d / "system.data")


def test_truncated_json(run):
    d, _ = run
    _cut(d / "run.json", 5)
    with pytest.raises(RunFileError, match=r"run.json: not valid JSON"):
        read_json(d / "run.json")


@pytest.mark.parametrize(
    "reader, name",
    [(read_atom_dump, "dump.atoms"), (read_bond_dump, "dump.bonds"), (read_breaks, "breaks.txt"),
     (read_thermo, "thermo.txt"), (read_log_thermo, "log.lammps"), (read_data_file, "system.data"),
     (read_json, "run.json")],
)
def test_missing_files_are_named(tmp_path, reader, name):
    with pytest.raises(FileNotFoundError, match=f"{name}: file is missing"):
        reader(tmp_path / name)


def test_garbage_dump(tmp_path):
    p = tmp_path / "dump.atoms"
    p.write_text("hello\n")
    with pytest.raises(RunFileError, match=r"dump.atoms: line 1: expected 'ITEM: TIMESTEP'"):
        read_atom_dump(p)


def test_bond_dump_selected_steps(run):
    d, ref = run
    bonds = read_bond_dump(d / "dump.bonds", steps=[100])
    assert bonds.steps.tolist() == [0, 50, 100] and bonds.loaded == {100}
    assert bonds.at(100).tolist() == ref["final_bonds"].tolist()
    with pytest.raises(KeyError, match="bonds of step 0 were not loaded"):
        bonds.at(0)
    _cut(d / "dump.bonds", 3)  # a truncated snapshot is found even when not loaded
    with pytest.raises(RunFileError, match="dump.bonds: truncated"):
        read_bond_dump(d / "dump.bonds", steps=[0])


# --------------------------------------------------------------------------
# content that used to escape as another exception (found by
# tests/test_analysis_fuzz.py): now a RunFileError naming the file


def _replace_line(path, index, text):
    lines = path.read_text().splitlines(keepends=True)
    lines[index] = text + "\n"
    path.write_text("".join(lines))


BAD_CONTENT = [
    # (file, edit of the valid file, reader, message)
    ("dump.atoms", lambda p: p.write_bytes(b"ITEM: TIMESTEP\n\xff\xfe\n"), read_atom_dump,
     r"not a text file: it holds bytes that are not UTF-8"),
    ("dump.bonds", lambda p: _replace_line(p, 3, "-3"), read_bond_dump,
     r"line 4: a row count -3 is out of range"),
    ("dump.atoms", lambda p: _replace_line(p, 9, "1 1 1 nan 0 0 6 0 0"), read_atom_dump,
     r"snapshot at step 0: column x: non-finite value nan"),
    ("dump.atoms", lambda p: _replace_line(p, 9, "1.5 1 1 0 0 0 6 0 0"), read_atom_dump,
     r"atom ids: 1.5 is not an integer"),
    ("dump.atoms", lambda p: _replace_line(p, 9, "-1 1 1 0 0 0 6 0 0"), read_atom_dump,
     r"atom ids: -1 is below 1"),
    ("dump.atoms", lambda p: _replace_line(p, 9, "1 1 0 0 0 0 6 0 0"), read_atom_dump,
     r"a mass is not positive"),
    ("dump.atoms", lambda p: _replace_line(p, 1, "1" + "0" * 30), read_atom_dump,
     r"line 2: a time step number 1000000000000000000000000000000 is out of range"),
    ("dump.bonds", lambda p: _replace_line(p, 9, "1 2 nan"), read_bond_dump,
     r"bond types: non-finite value nan"),
    ("system.data", lambda p: _replace_line(p, 2, "inf atoms"), read_data_file, r"line 3: bad count 'inf atoms'"),
    ("system.data", lambda p: p.write_text(p.read_text().replace("\n1 1 1 2\n", "\n1 1 x 2\n")), read_data_file,
     r"Bonds: atom id 'x' is not an integer"),
    ("system.data", lambda p: p.write_text(p.read_text().replace("\n1 1 1 2\n", "\n1 1 " + "9" * 30 + " 2\n")),
     read_data_file, r"Bonds: atom id 9+ is out of range"),
    ("system.data", lambda p: p.write_text(p.read_text().replace("\n2 2\n", "\n2\n")), read_data_file,
     r"Masses section has a line without a mass"),
    ("thermo.txt", lambda p: _replace_line(p, 2, "nan 0.005 5 0 5 7 1"), read_thermo,
     r"data row 2, column step: 'nan' is not a finite number"),
    ("thermo.txt", lambda p: _replace_line(p, 2, "50 0.005 5 0 5"), read_thermo,
     r"truncated or short data row 2: 7 columns expected"),
    ("thermo.txt", lambda p: _replace_line(p, 2, "50 0.005 5 0 5 7 1 9"), read_thermo,
     r"malformed table .*Expected 7 fields in line 3, saw 8"),
    ("thermo.txt", lambda p: _replace_line(p, 2, "50 0.005 1e400 0 5 7 1"), read_thermo,
     r"data row 2, column ke_J: '1e400' is not a finite number"),
    ("thermo.txt", lambda p: _replace_line(p, 2, "50 0.005 5 0 5 7 abc"), read_thermo,
     r"data row 2, column bonds_broken: 'abc' is not a finite number"),
    ("breaks.txt", lambda p: _replace_line(p, 2, "10 0.001 3 4.5 0.05 0 0 0.0204"), read_breaks,
     r"columns id1 id2 \(atom ids\): 4.5 is not an integer"),
    ("run.json", lambda p: p.write_text('{"steps": ' + "9" * 5000 + "}"), read_json,
     r"not readable JSON \(ValueError: Exceeds the limit"),
    ("run.json", lambda p: p.write_bytes(b'{"detail": "\xe9"}'), read_json, r"not a text file"),
    ("derived.json", lambda p: p.write_text("12\n"), read_json, r"not a JSON object \(a int\)"),
    ("run.json", lambda p: p.write_text("[" * 100000), read_json, r"not readable JSON \(RecursionError"),
]


@pytest.mark.parametrize("name, edit, reader, message", BAD_CONTENT,
                         ids=[f"{b[0]}:{b[3][:30]}" for b in BAD_CONTENT])
def test_bad_content_is_a_run_file_error(run, name, edit, reader, message):
    d, _ = run
    edit(d / name)
    with pytest.raises(RunFileError, match=f"{name}: .*{message}" if not message.startswith("line") else
                       f"{name}: {message}"):
        reader(d / name)


def test_log_thermo_with_a_repeated_column(tmp_path):
    p = tmp_path / "log.lammps"
    p.write_text(LOG.replace("PotEng         TotEng", "PotEng         PotEng", 1))
    with pytest.raises(RunFileError, match=r"log.lammps: line 4: a column name is repeated"):
        read_log_thermo(p)
    p.write_text(LOG.replace("        10   1e-05          90             5              95\nLoop",
                             "        nan  1e-05          90             5              95\nLoop"))
    with pytest.raises(RunFileError, match=r"log.lammps: thermo column step: non-finite value nan"):
        read_log_thermo(p)


def test_blank_line_between_snapshots(run):
    d, _ = run
    text = (d / "dump.atoms").read_text()
    k = text.index("ITEM: TIMESTEP", 1)
    (d / "dump.atoms").write_text(text[:k] + "\n" + text[k:])
    with pytest.raises(RunFileError, match=r"dump.atoms: line 19: blank line between snapshots"):
        read_atom_dump(d / "dump.atoms")
    (d / "dump.atoms").write_text(text + "\n\n")    # at the end: harmless
    assert read_atom_dump(d / "dump.atoms").n_frames == 3


def test_a_malformed_row_of_a_later_snapshot(run):
    d, _ = run
    lines = (d / "dump.atoms").read_text().splitlines(keepends=True)
    lines[-3] = "7 1 1 0.06 abc 0 -1 0 0\n"    # read only when the frame is asked for
    (d / "dump.atoms").write_text("".join(lines))
    traj = read_atom_dump(d / "dump.atoms")
    with pytest.raises(RunFileError, match=r"dump.atoms: snapshot at step 100: row 7: 'abc' is not a number"):
        traj.frame(2)


def test_outcome_file(tmp_path):
    from rundir.formats import read_outcome
    p = tmp_path / "outcome.txt"
    p.write_text("end stopped limit move step 1200\n")
    assert read_outcome(p) == {"end": "stopped", "limit": "move", "step": 1200}
    p.write_text("end settled limit none step 50\n")
    assert read_outcome(p)["limit"] is None
    for bad, what in [("end settled limit none step 50", "expected one line"),
                      ("end done limit none step 5\n", "end .done. is not one of"),
                      ("end stopped limit speed step 5\n", "limit .speed. is not one of"),
                      ("end stopped limit move step -5\n", "step .-5. is not a step number"),
                      ("end stopped limit move\n", "expected one line")]:
        p.write_text(bad)
        with pytest.raises(RunFileError, match=f"outcome.txt: {what}"):
            read_outcome(p)


def test_log_run_blocks(tmp_path):
    from rundir.formats import read_log
    p = tmp_path / "log.lammps"
    p.write_text(LOG + "ERROR: something (x.cpp:1)\n")
    log = read_log(p)
    assert log.version == "2 Aug 2023"
    assert [r.nsteps for r in log.runs] == [10, 10] and log.runs[0].memory_mb == 5
    assert log.runs[1].thermo(-1)["KinEng"] == 80
    assert log.errors == ["ERROR: something (x.cpp:1)"]
    p.write_text(LOG[:LOG.rindex("Loop time")])
    assert read_log(p).runs[-1].loop_time is None


@pytest.mark.parametrize("read_size", [1, 7, 64])
def test_dump_scanner_in_reads_of_any_size(run, monkeypatch, read_size):
    """The scanner reads about the bytes a snapshot's rows need (a 4 MiB
    read per snapshot made dumps of many small snapshots 17x slower): reads
    of a few bytes, which split every row and every "ITEM:" across reads,
    give the same snapshots and the same errors."""
    import rundir.formats as formats
    d, _ = run
    whole = read_atom_dump(d / "dump.atoms")
    bonds = read_bond_dump(d / "dump.bonds")
    monkeypatch.setattr(formats, "_MIN_CHUNK", read_size)
    monkeypatch.setattr(formats, "_ROW_BYTES", 1)
    small = read_atom_dump(d / "dump.atoms")
    assert np.array_equal(small.steps, whole.steps)
    for k in range(len(whole.steps)):
        a, b = small.frame(k), whole.frame(k)
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert read_bond_dump(d / "dump.bonds").table.equals(bonds.table)
    text = (d / "dump.atoms").read_text()
    last = text.rindex("ITEM: TIMESTEP")
    rows = text[:last].rstrip("\n").split("\n")
    (d / "dump.atoms").write_text("\n".join(rows[:-1]) + "\n" + text[last:])   # a row fewer
    with pytest.raises(RunFileError, match=r"dump.atoms: truncated: snapshot at step \d+ announces"):
        read_atom_dump(d / "dump.atoms")
