"""The break record of harmonic/break, written by its internal fix
HARMONIC_BREAK: the same on one and two ranks and whatever the flush
interval, on disk at every thermo step and before every restart file,
and continued after read_restart where the input names it again
(restart files hold no path)."""

import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import MPI_ENV, read_breaks, run_lmp
from test_styles_parallel import lattice_setup
from workflow.lammps_styles import driver_path

pytestmark = [pytest.mark.lammps, pytest.mark.mpi]

L0 = 0.02
SPEED = 200.0    # m/s: the 10^3 block shatters within steps 9 to 15
MOTION = """
fix 1 all nve
timestep 1.0e-7
"""


def shattering_block(thermo=5, extra="", steps=30):
    return lattice_setup((10, 10, 10), 1.016 * L0, 0.95, 1.6e-4) + f"""
velocity all create {0.0216 * SPEED ** 2 / (3 * 1.380649e-23)} 4928459 loop geom
{MOTION}
thermo {thermo}
{extra}
run {steps}
"""


def keys(path):
    """(step, id1, id2) of every record line."""
    return [(int(f[0]), int(f[2]), int(f[3]))
            for f in (line.split() for line in path.read_text().splitlines()[2:])]


def assert_old_order(records):
    """The order of the record since its first version: steps increasing,
    within a step sorted by (id1, id2), id1 < id2, each bond once."""
    keys = [(int(r[0]), int(r[2]), int(r[3])) for r in records]
    assert keys == sorted(keys)
    assert len(set(keys)) == len(keys)
    assert all(a < b for _, a, b in keys)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The whole shattering on one rank, flushed at thermo steps."""
    workdir = tmp_path_factory.mktemp("reference")
    run_lmp(shattering_block(), workdir)
    return workdir / "breaks.txt"


def test_record_is_the_same_on_one_and_two_ranks_in_the_old_order(tmp_path, reference):
    run_lmp(shattering_block(), tmp_path, np_ranks=2)
    one, two = read_breaks(reference), read_breaks(tmp_path / "breaks.txt")
    assert len(one) == 3 * 10 * 10 * 9    # every bond breaks
    assert len(np.unique(one[:, 0])) > 5   # over several steps and flushes
    # the same breaks in the same order; positions and lengths to rounding
    np.testing.assert_array_equal(two[:, [0, 2, 3]], one[:, [0, 2, 3]])
    np.testing.assert_allclose(two[:, [1, 4, 5, 6, 7]], one[:, [1, 4, 5, 6, 7]], rtol=1e-9,
                               atol=1e-12)
    assert_old_order(one)


@pytest.mark.parametrize("ranks", [1, 2])
@pytest.mark.parametrize("flush", ["flush 1", "flush 7", "flush 1000"])
def test_flush_interval_does_not_change_the_record(tmp_path, ranks, flush):
    # flush 1: what the bond style wrote itself before, at every step
    run_lmp(shattering_block(), tmp_path / "default", np_ranks=ranks)
    run_lmp(shattering_block(extra=f"fix_modify HARMONIC_BREAK {flush}"), tmp_path / "other",
            np_ranks=ranks)
    assert (tmp_path / "other" / "breaks.txt").read_bytes() == \
        (tmp_path / "default" / "breaks.txt").read_bytes()


@pytest.mark.parametrize("ranks", [1, 2])
def test_record_is_on_disk_at_every_thermo_step(tmp_path, reference, ranks):
    """A run that dies at step 13 (an error, no end of run) has every break up
    to its last thermo step, 10, on disk."""
    deck = shattering_block(extra="variable one equal 1\n"
                                  "fix die all halt 13 v_one > 0 error hard")
    proc = run_lmp(deck, tmp_path, np_ranks=ranks, check=False)
    assert proc.returncode != 0
    kept, whole = keys(tmp_path / "breaks.txt"), keys(reference)
    up_to_10 = [k for k in whole if k[0] <= 10]
    assert 100 < len(up_to_10) < len(whole)
    assert kept[:len(up_to_10)] == up_to_10
    assert kept == whole[:len(kept)]


@pytest.mark.parametrize("ranks", [1, 2])
def test_record_is_on_disk_when_a_restart_file_is_written(tmp_path, reference, ranks):
    """thermo only at the ends of the run; the restart command at step 12:
    a run that dies at step 13 has the breaks up to step 12 on disk."""
    deck = shattering_block(thermo=0, extra="restart 12 r.*.restart\nvariable one equal 1\n"
                                            "fix die all halt 13 v_one > 0 error hard")
    proc = run_lmp(deck, tmp_path, np_ranks=ranks, check=False)
    assert proc.returncode != 0
    assert (tmp_path / "r.12.restart").exists()
    kept, whole = keys(tmp_path / "breaks.txt"), keys(reference)
    up_to_12 = [k for k in whole if k[0] <= 12]
    assert 100 < len(up_to_12) < len(whole)
    assert kept[:len(up_to_12)] == up_to_12
    assert kept == whole[:len(kept)]


def split_decks(split_at, total=30, record="breaks.txt"):
    first = shattering_block(thermo=3, steps=split_at) + "write_restart r.restart\n"
    first = first.replace("file breaks.txt", f"file {record}")
    resumed = f"""
read_restart r.restart
fix_modify HARMONIC_BREAK file breaks.txt append yes
comm_modify vel yes cutoff 0.05
neighbor 0.005 bin
neigh_modify every 1 delay 0 check yes
{MOTION}
thermo 5
run {total - split_at}
"""
    return first, resumed


def lmp(args, cwd):
    return subprocess.run([str(driver_path())] + args, cwd=cwd, env=dict(os.environ, **MPI_ENV),
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("ranks", [1, 2])
def test_moved_restart_continues_the_record_where_the_input_names_it(tmp_path, reference,
                                                                     ranks):
    written = tmp_path / "written_here"
    # an absolute path: it is not in the restart file
    first, resumed = split_decks(12, record=written / "breaks.txt")
    run_lmp(first, written, np_ranks=ranks)
    assert str(written).encode() not in (written / "r.restart").read_bytes()
    moved = tmp_path / "moved" / "elsewhere"
    shutil.copytree(written, moved)
    shutil.rmtree(written)
    run_lmp(resumed, moved, np_ranks=ranks)
    assert not written.exists()
    whole, split = read_breaks(reference), read_breaks(moved / "breaks.txt")
    assert (whole[:, 0] <= 12).any() and (whole[:, 0] > 12).any()
    np.testing.assert_array_equal(split[:, [0, 2, 3]], whole[:, [0, 2, 3]])
    # atom order changes at the restart, hence the summation order: the
    # midpoints agree to rounding (coordinates ~0.2 m)
    np.testing.assert_allclose(split[:, 4:], whole[:, 4:], rtol=1e-9, atol=1e-9)
    # the time goes on across read_restart
    np.testing.assert_allclose(split[:, 1], split[:, 0] * 1.0e-7, rtol=1e-12)


def test_restart2data_of_a_moved_restart_needs_no_record(tmp_path):
    first, _ = split_decks(12)
    run_lmp(first, tmp_path / "a")
    shutil.copy(tmp_path / "a" / "r.restart", tmp_path / "r.restart")
    shutil.rmtree(tmp_path / "a")
    proc = lmp(["-restart2data", "r.restart", "r.data", "-log", "none"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "record" not in proc.stdout + proc.stderr
    assert "Bond Coeffs # harmonic/break" in (tmp_path / "r.data").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.data", "r.restart"]


def test_a_record_not_named_again_after_read_restart_stops_the_run(tmp_path):
    first, resumed = split_decks(12)
    run_lmp(first, tmp_path)
    before = (tmp_path / "breaks.txt").read_bytes()
    proc = run_lmp(resumed.replace("fix_modify HARMONIC_BREAK file breaks.txt append yes\n", ""),
                   tmp_path, check=False)
    assert proc.returncode != 0
    errors = [line for line in proc.output.splitlines() if "ERROR" in line]
    assert any("restart files do not keep its location" in line and
               "fix_modify HARMONIC_BREAK file PATH append yes" in line for line in errors), errors
    assert (tmp_path / "breaks.txt").read_bytes() == before


def test_file_none_after_read_restart_runs_without_a_record(tmp_path):
    first, resumed = split_decks(12)
    run_lmp(first, tmp_path)
    (tmp_path / "breaks.txt").unlink()
    run_lmp(resumed.replace("file breaks.txt append yes", "file none"), tmp_path)
    assert not (tmp_path / "breaks.txt").exists()


@pytest.mark.parametrize("keywords, words", [
    ("file", "file needs a path"),
    ("file x.txt append", "append needs yes or no"),
    ("file x.txt append maybe", "append must be yes or no"),
    ("file none append yes", "append needs a file"),
    ("append yes", "append belongs after file PATH"),
    ("flush -1", "flush -1 must be >= 0"),
    ("colour red", "Illegal fix_modify command"),
])
def test_bad_fix_modify(tmp_path, keywords, words):
    deck = shattering_block(extra=f"fix_modify HARMONIC_BREAK {keywords}", steps=1)
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert any(words in line for line in proc.output.splitlines() if "ERROR" in line), \
        proc.output[-2000:]


def test_record_lines_are_printf_text(reference):
    """The fix formats numbers with std::to_chars: every line is what
    printf("%.0f %.12g %.0f %.0f %.12g %.12g %.12g %.12g\\n") writes for its
    values (exponents, signs, trailing zeros dropped)."""
    lines = reference.read_text().splitlines()
    assert lines[0] == "# harmonic/break bond breaks (units of the run, time from atime)"
    assert lines[1] == "# step time id1 id2 x y z length"
    fmt = "%.0f %.12g %.0f %.0f %.12g %.12g %.12g %.12g"
    assert any("e-" in line for line in lines[2:])    # exponent form occurs
    for line in lines[2:]:
        assert line == fmt % tuple(float(v) for v in line.split())
