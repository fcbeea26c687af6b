"""The run-directory layer: RunDir's readers on the tiny run (whose
contents are known by construction, analysis.testing.write_tiny_run), and
the layer imports nothing of the house."""
import ast
import json
import re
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
    assert run.derived().document == {"m": 1.0} and run.derived().system is None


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


def test_derived_as_a_record(tmp_path):
    """derived.json read once into typed fields; an absent entry is None,
    one of the wrong kind an error naming the entry."""
    from rundir.records import Derived
    doc = {"title": "t", "seed": 3,
           "materials": {"al": {"m": 2.0, "l0": 0.5, "r0": 0.2, "lbar": 0.51, "f": 0.9}},
           "bodies": {"target": {"type": 1, "material": "al", "count": 8, "mass": 16.0,
                                 "center": [0, 0, 0]},
                      "projectile": {"type": 2, "material": "al", "count": 1, "mass": 2.0,
                                     "center": [1, 0, 0], "direction": [-1, 0, 0]}},
           "system": {"atoms": 9, "bonds": 12, "mass": 18.0},
           "numerics": {"dt": 1e-7, "nsteps": 100, "skin": 0.1},
           "impact": {"projectile": "projectile", "target": "target", "speed": 10.0}}
    (tmp_path / files.DERIVED_FILE).write_text(json.dumps(doc))
    d = RunDir(tmp_path).derived()
    assert (d.system.atoms, d.numerics.dt, d.numerics.nsteps, d.seed) == (9, 1e-7, 100, 3)
    assert d.body_mass(d.impact.target) == 16.0 and d.bodies["projectile"].direction == (-1.0, 0, 0)
    assert d.document == doc and d.numerics.contact_method is None and d.bond_types is None
    # the older layout (no atom or bond types): one of each per body, a site l0^3
    rows = d.type_rows()
    assert [(t, r.body, r.r0, r.site_volume) for t, r in rows.items()] == [
        (1, "target", 0.2, 0.125), (2, "projectile", 0.2, 0.125)]
    assert {t: (r.lbar, r.f) for t, r in d.bond_rows().items()} == {1: (0.51, 0.9), 2: (0.51, 0.9)}
    for entry, value, named in [("system", {"atoms": -1}, "system.atoms"),
                                ("numerics", {"dt": "fast"}, "numerics.dt"),
                                ("bodies", {"target": {"mass": [1]}}, "bodies.target.mass"),
                                ("impact", {"projectile": "p"}, "impact.target"),
                                ("atom_types", {"x": {}}, "atom_types.x")]:
        bad = dict(doc, **{entry: value})
        with pytest.raises(RunFileError, match=rf"derived.json: {re.escape(named)}"):
            Derived.from_document(bad, files.DERIVED_FILE)
    assert Derived.from_document({}).describes_bodies is False


def test_summary_as_a_record(tiny):
    """summary.json's record writes the text it was read from."""
    from analysis import run_analysis
    from rundir.records import SUMMARY_KEYS, Summary
    run, _ = tiny
    document = run_analysis(run.path, figures=False)
    summary = run.summary()
    assert summary.as_document() == document and list(document) == SUMMARY_KEYS
    assert summary.text() == (run.path / files.SUMMARY_FILE).read_text()
    assert (summary.n_elements, summary.n_fragments, summary.final) == (9, 3, True)
    with pytest.raises(RunFileError, match="summary.json: n_fragments is \"3\""):
        Summary.from_document(dict(document, n_fragments="3"))
    with pytest.raises(RunFileError, match="summary.json: largest_fraction is null"):
        Summary.from_document(dict(document, largest_fraction=None))
