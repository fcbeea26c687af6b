"""A run directory as an MDAnalysis ``Universe``."""
import warnings
from pathlib import Path

import numpy as np

from rundir.formats import RunFileError, _require, read_atom_dump, read_json
from rundir import files

__all__ = ["run_universe"]


def run_universe(run_dir):
    """An MDAnalysis ``Universe`` of a run directory, read the right way.

    Topology from ``system.data`` (atom ids, atom types = bodies, masses in
    kg, the bonds at step 0), trajectory from ``dump.atoms`` with

    * positions in metres in the simulation's own frame: MDAnalysis's
      LAMMPSDUMP reader moves each snapshot so that its box starts at the
      origin; a transformation adds the box's lower corner back;
    * ``ts.time`` in seconds (``dt`` from ``run.json``), ``ts.data['step']``
      the step;
    * velocities in m/s.

    MDAnalysis keeps no unit for these (``universe.trajectory.units`` is
    all None): the numbers are SI, not Angstrom and ps. Its coordinates are
    single precision (float32: 6e-8 of the distance from the origin, 1e-7 m
    on a metre-sized cloud of fragments); :func:`read_atom_dump` gives double
    precision. The bonds that survive at a snapshot are those
    of ``dump.bonds`` (:func:`read_bond_dump`), not the topology's.

    Example::

        from analysis.universe import run_universe
        u = run_universe("results/paper")
        for ts in u.trajectory:
            print(ts.time, u.atoms.center_of_mass())
    """
    import MDAnalysis as mda

    run_dir = Path(run_dir)
    data = _require(run_dir / files.DATA_FILE)
    traj = read_atom_dump(run_dir / files.ATOM_DUMP_FILE)
    dt = read_json(run_dir / files.RUN_JSON).get("dt")
    if not isinstance(dt, (int, float)) or not dt > 0:
        raise RunFileError(run_dir / files.RUN_JSON, "no positive time step 'dt'")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")    # MDAnalysis guesses nothing it needs here
        try:
            universe = mda.Universe(str(data), str(traj.path), topology_format="DATA",
                                    format="LAMMPSDUMP", atom_style="id resid type x y z",
                                    dt=float(dt))
        except Exception as exc:    # MDAnalysis raises assorted types
            raise RunFileError(run_dir, f"MDAnalysis cannot read it ({type(exc).__name__}: {exc})") from exc
    if universe.atoms.n_atoms != traj.n_atoms or not np.array_equal(universe.atoms.ids, traj.ids):
        raise RunFileError(data, f"its atoms are not those of {files.ATOM_DUMP_FILE}")
    box_lo = traj.box_lo.astype(np.float32)

    def box_origin(ts):
        ts.positions += box_lo[ts.frame]
        return ts

    universe.trajectory.add_transformations(box_origin)
    return universe
