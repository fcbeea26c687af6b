"""Shared helpers for tests that drive the real LAMMPS styles."""

import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
#: make test-long (FRAGMENT_TEST_LONG=1): the slow tests too, and the fuzz
#: tests with all their examples
LONG = os.environ.get("FRAGMENT_TEST_LONG") == "1"


def examples(short, long):
    """A fuzz test's number of examples: ``short`` in make test, ``long``
    in make test-long."""
    return long if LONG else short

from workflow.lammps_styles import driver_path, load_styles  # noqa: E402

# The tests send SIGINT to the workflow as a user's Ctrl-C does. A suite
# started in the background of a non-interactive shell inherits SIGINT
# ignored, and its children would keep ignoring it (Python installs its
# handler only when SIGINT is not ignored): restore the interactive default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# One machine: Open MPI's ob1 messaging (shared memory) without probing for
# UCX devices first, which costs 0.23 s of every MPI start here (0.52 s ->
# 0.29 s for build/lmp -h); a user's setting wins.
os.environ.setdefault("OMPI_MCA_pml", "ob1")
# A process started without mpirun (build/lmp on one rank, the lammps
# module, mpi4py) starts Open MPI's daemon first unless told it will never
# spawn: 0.20 s -> 0.06 s for build/lmp -h, and the suite starts hundreds.
os.environ.setdefault("OMPI_MCA_ess_singleton_isolated", "1")

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMP_NUM_THREADS": "1"}

# Settings every test deck shares: SI units, non-periodic shrink-wrapped box,
# hard cores between bonded elements too, ghost velocities for the dashpots.
HEADER = """
units si
atom_style bond
boundary s s s
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
"""


def run_lmp(deck, workdir, np_ranks=1, check=True, timeout=300):
    """Run ``deck`` with build/lmp (under mpirun for more than one rank).

    Returns the completed process; its ``output`` attribute holds stdout and
    stderr together. With ``check`` a non-zero exit fails the test with the
    LAMMPS output.
    """
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.test").write_text(deck)
    cmd = [str(driver_path()), "-in", "in.test", "-log", "log.lammps"]
    if np_ranks > 1:
        cmd = ["mpirun", "-np", str(np_ranks), "--oversubscribe"] + cmd
    env = dict(os.environ, **MPI_ENV)
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=timeout)
    proc.output = proc.stdout + proc.stderr
    if check and proc.returncode != 0:
        pytest.fail(f"LAMMPS failed ({proc.returncode}):\n{proc.output[-3000:]}")
    return proc


def new_lammps():
    """A Python ``lammps`` instance with the project's styles registered."""
    from lammps import lammps

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    load_styles(lmp)
    return lmp


def atoms_by_id(lmp, name):
    """Per-atom array ``name`` of a one-rank instance, ordered by atom ID."""
    nlocal = lmp.extract_global("nlocal")
    ids = lmp.numpy.extract_atom("id")[:nlocal]
    values = np.array(lmp.numpy.extract_atom(name)[:nlocal])
    return values[np.argsort(ids)]


def read_breaks(path):
    """Break record as an (n, 8) array: step time id1 id2 x y z length
    (rundir.formats.read_breaks, the one reader of the format)."""
    from rundir.formats import read_breaks as read
    lines = Path(path).read_text().splitlines()
    assert lines[0].startswith("#") and lines[1] == "# step time id1 id2 x y z length"
    return read(path).to_numpy(dtype=float).reshape(-1, 8)


def read_dump_by_id(path, columns):
    """Last snapshot of a text ``dump custom`` file, rows ordered by ID."""
    lines = Path(path).read_text().splitlines()
    start = max(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    names = lines[start].split()[2:]
    data = np.array([line.split() for line in lines[start + 1:]], dtype=float)
    data = data[np.argsort(data[:, names.index("id")])]
    return data[:, [names.index(c) for c in columns]]
