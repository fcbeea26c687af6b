"""The run-directory layer: RunDir's readers on the tiny run (whose
contents are known by construction, analysis.testing.write_tiny_run), and
the layer imports nothing of the house."""
import ast
from pathlib import Path

import numpy as np
import pytest

from analysis.testing import write_tiny_run
from rundir import RunDir
from rundir import files
from rundir.formats import RunFileError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def tiny(tmp_path):
    run = RunDir(tmp_path / "run")
    return run, write_tiny_run(run.path)


def test_readers_give_what_was_written(tiny):
    run, written = tiny
    assert run.state()["state"] == "complete"
    thermo = run.thermo()
    assert list(thermo.columns) == list(files.THERMO_COLUMNS) and list(thermo["step"]) == [0, 50, 100]
    breaks = run.breaks()
    assert list(breaks.columns) == list(files.BREAK_COLUMNS)
    assert [tuple(r) for r in breaks[["step", "id1", "id2"]].to_numpy()] == [(10, 3, 4), (20, 8, 9)]
    traj = run.atom_dump()
    assert traj.n_frames == 3 and list(traj.ids) == list(written["ids"])
    x, v = traj.frame(2)
    np.testing.assert_allclose(x, written["positions"][2], rtol=1e-15)
    bonds = run.bond_dump()
    assert len(bonds.at(0)) == 8 and len(bonds.at(bonds.steps[-1])) == 6    # two broke
    data = run.data_file()
    assert data.n_atoms == 9 and data.n_bonds == 8
    np.testing.assert_array_equal(data.masses, written["masses"])
    assert run.derived() == {"m": 1.0}


def test_a_missing_file_names_itself(tiny):
    run, _ = tiny
    for read, name in [(run.outcome, files.OUTCOME_FILE), (run.summary, files.SUMMARY_FILE),
                       (run.catalog, files.CATALOG_FILE), (run.log, files.LOG_FILE)]:
        with pytest.raises(FileNotFoundError, match=name):
            read()
    (run.path / files.DERIVED_FILE).write_text("[1, 2]\n")
    with pytest.raises(RunFileError, match="derived.json: not a JSON object"):
        run.derived()


def test_the_catalog_with_its_types(tiny):
    """fragments.csv: ids and counts as integers, everything else a float
    (a column of whole numbers too); a cell that is no number is an error
    naming the file."""
    run, _ = tiny
    head = ",".join(files.CATALOG_COLUMNS) + ",mass_from_target_kg"
    row = ["1", "3", "2"] + ["0"] * 9 + ["7"] + ["1"] * 8 + ["2"]
    (run.path / files.CATALOG_FILE).write_text(head + "\n" + ",".join(row) + "\n")
    cat = run.catalog()
    assert list(cat.columns) == list(files.CATALOG_COLUMNS) + ["mass_from_target_kg"]
    assert {str(cat[c].dtype) for c in files.CATALOG_INTEGERS} == {"int64"}
    assert {str(cat[c].dtype) for c in cat.columns if c not in files.CATALOG_INTEGERS} == {"float64"}
    assert (cat["first_atom_id"][0], cat["mass_kg"][0]) == (7, 2.0)
    (run.path / files.CATALOG_FILE).write_text(head + "\n" + ",".join(["x"] + row[1:]) + "\n")
    with pytest.raises(RunFileError, match="fragments.csv"):
        run.catalog()


def test_checkpoints_in_step_order(tiny):
    run, _ = tiny
    for step in (1000, 200, 30):
        (run.path / files.CHECKPOINT_NAME.format(step=step)).write_bytes(b"x")
    (run.path / "checkpoint.x.restart").write_bytes(b"x")              # not a step: not one
    (run.path / (files.CHECKPOINT_NAME.format(step=5) + ".unreadable")).write_bytes(b"x")
    assert [s for s, _ in run.checkpoints()] == [30, 200, 1000]


def test_the_layer_imports_nothing_of_the_house():
    house = {"workflow", "analysis", "benchmarks", "tools", "tests"}
    for path in (REPO / "rundir").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            assert not [n for n in names if n.split(".")[0] in house], (path.name, names)


def test_no_reader_follows_a_link_out_of_the_directory(tiny, tmp_path):
    run, _ = tiny
    outside = tmp_path / "secret.txt"
    outside.write_text((run.path / "thermo.txt").read_text())
    (run.path / "thermo.txt").unlink()
    (run.path / "thermo.txt").symlink_to(outside)
    with pytest.raises(RunFileError, match="a symbolic link out of its directory"):
        run.thermo()
    # a link that stays inside is a file of the directory
    (run.path / "thermo.txt").unlink()
    (run.path / "thermo.copy.txt").write_text(outside.read_text())
    (run.path / "thermo.txt").symlink_to(run.path / "thermo.copy.txt")
    assert len(run.thermo()) == 3
