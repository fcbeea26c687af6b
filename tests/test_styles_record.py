"""The break record of harmonic/break, written by its internal fix
HARMONIC_BREAK: the same on one and two ranks and whatever the flush
interval, on disk at every thermo step and before every restart file."""

import numpy as np
import pytest

from conftest import read_breaks, run_lmp
from test_styles_parallel import lattice_setup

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


@pytest.mark.parametrize("keywords, words", [
    ("flush -1", "flush -1 must be >= 0"),
    ("colour red", "Illegal fix_modify command"),
])
def test_bad_fix_modify(tmp_path, keywords, words):
    deck = shattering_block(extra=f"fix_modify HARMONIC_BREAK {keywords}", steps=1)
    proc = run_lmp(deck, tmp_path, check=False)
    assert proc.returncode != 0
    assert any(words in line for line in proc.output.splitlines() if "ERROR" in line), \
        proc.output[-2000:]
