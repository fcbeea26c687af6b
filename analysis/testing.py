"""Writers of tiny run directories in the exact LAMMPS text formats, for tests.

They write what LAMMPS and the workflow write (``dump custom``, ``dump
local``, ``fix print``, the break record, an ``atom_style bond`` data file,
``run.json`` with its run state), so the readers are tested on the real layouts.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rundir import files

__all__ = ["write_atom_dump", "write_bond_dump", "write_breaks", "write_thermo", "write_data_file",
           "write_run_dir"]


def _box_lines(x):
    lo, hi = x.min(axis=0), x.max(axis=0)
    return "ITEM: BOX BOUNDS ss ss ss\n" + "".join(f"{lo[d]:.10g} {hi[d]:.10g}\n" for d in range(3))


def write_atom_dump(path, steps, ids, types, masses, positions, velocities):
    """``dump custom ... id type mass x y z vx vy vz`` with shrink-wrapped box.

    ``positions``, ``velocities``: shape (F, N, 3), one entry per step.
    """
    out = []
    for f, step in enumerate(steps):
        x, v = np.asarray(positions[f], float), np.asarray(velocities[f], float)
        out.append(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(ids)}\n")
        out.append(_box_lines(x))
        out.append("ITEM: ATOMS id type mass x y z vx vy vz\n")
        for i in range(len(ids)):
            out.append(f"{ids[i]} {types[i]} {masses[i]:.10g} {x[i, 0]:.10g} {x[i, 1]:.10g} {x[i, 2]:.10g} "
                       f"{v[i, 0]:.10g} {v[i, 1]:.10g} {v[i, 2]:.10g}\n")
    Path(path).write_text("".join(out))


def write_bond_dump(path, steps, bonds_per_step, positions):
    """``dump local ... c_bonds[1] c_bonds[2] c_bonds[3]`` (id1 id2 type).

    ``bonds_per_step``: list of (M_f, 2) atom-id arrays (type 1 written).
    """
    out = []
    for f, step in enumerate(steps):
        b = np.asarray(bonds_per_step[f], dtype=int).reshape(-1, 2)
        out.append(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{len(b)}\n")
        out.append(_box_lines(np.asarray(positions[f], float)))
        out.append("ITEM: ENTRIES c_bonds[1] c_bonds[2] c_bonds[3]\n")
        out.extend(f"{i} {j} 1\n" for i, j in b)
    Path(path).write_text("".join(out))


def write_breaks(path, rows):
    """Break record: two comment lines, then ``step time id1 id2 x y z length``."""
    out = ["# bonds broken during the run (bond_style harmonic/break)\n",
           "# step time id1 id2 x y z length\n"]
    out.extend(f"{r[0]} {r[1]:.10g} {r[2]} {r[3]} {r[4]:.10g} {r[5]:.10g} {r[6]:.10g} {r[7]:.10g}\n" for r in rows)
    Path(path).write_text("".join(out))


def write_thermo(path, steps, dt, ke, pe, bonds_left, bonds_broken):
    """``fix print`` history: ``# step time_s ke_J pe_J etotal_J bonds_left bonds_broken``."""
    out = ["# step time_s ke_J pe_J etotal_J bonds_left bonds_broken\n"]
    for s, k, p, bl, bb in zip(steps, ke, pe, bonds_left, bonds_broken):
        out.append(f"{s} {s * dt:.10g} {k:.10g} {p:.10g} {k + p:.10g} {bl} {bb}\n")
    Path(path).write_text("".join(out))


def write_data_file(path, ids, types, type_masses, positions, velocities, bonds):
    """``atom_style bond`` data file with Masses, Atoms, Velocities, Bonds."""
    x = np.asarray(positions, float)
    lo, hi = x.min(axis=0) - 0.01, x.max(axis=0) + 0.01
    b = np.asarray(bonds, dtype=int).reshape(-1, 2)
    out = ["LAMMPS data file (test)\n", "\n", f"{len(ids)} atoms\n", f"{len(b)} bonds\n",
           f"{len(type_masses)} atom types\n", "1 bond types\n", "\n"]
    out += [f"{lo[d]:.10g} {hi[d]:.10g} {a}lo {a}hi\n" for d, a in enumerate("xyz")]
    out += ["\nMasses\n\n"] + [f"{t} {m:.10g}\n" for t, m in sorted(type_masses.items())]
    out += ["\nAtoms  # bond\n\n"] + [f"{i} 1 {t} {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}\n"
                                     for i, t, p in zip(ids, types, x)]
    out += ["\nVelocities\n\n"] + [f"{i} {v[0]:.10g} {v[1]:.10g} {v[2]:.10g}\n" for i, v in zip(ids, velocities)]
    if len(b):
        out += ["\nBonds\n\n"] + [f"{n + 1} 1 {i} {j}\n" for n, (i, j) in enumerate(b)]
    Path(path).write_text("".join(out))


def write_run_dir(run_dir, ids, types, type_masses, positions, velocities, initial_bonds, final_bonds,
                  breaks=(), steps=(0, 50, 100), dt=1e-6, ke=None, pe=None, wall_time_s=1.5,
                  state="complete", run_steps=None, **run_fields):
    """A complete tiny run directory.

    Parameters
    ----------
    positions, velocities : array_like, shape (F, N, 3)
        Per snapshot (``len(steps)`` snapshots). Bonds are ``initial_bonds``
        at the first snapshot and ``final_bonds`` at the others.
    breaks : sequence of rows ``(step, time, id1, id2, x, y, z, length)``
    ke, pe : sequence, one per step; default a decaying kinetic energy.
    state : str
        The ``state`` of ``run.json`` (:mod:`rundir.state`); the
        default ``complete`` is a final run.
    run_steps : int, optional
        ``steps`` of ``run.json`` (where the run got to); default the last
        of ``steps``.
    run_fields
        More ``run.json`` fields (``detail``, ``limit``, ``signal``,
        ``nsteps_planned``, ...).
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ids = np.asarray(ids)
    masses = np.array([type_masses[t] for t in types])
    steps = [int(s) for s in steps]
    if ke is None:
        ke = [10.0 * 0.5 ** f for f in range(len(steps))]
    if pe is None:
        pe = [0.0] * len(steps)
    nb0, nb1 = len(initial_bonds), len(final_bonds)
    write_data_file(run_dir / files.DATA_FILE, ids, types, type_masses, positions[0], velocities[0], initial_bonds)
    write_atom_dump(run_dir / files.ATOM_DUMP_FILE, steps, ids, types, masses, positions, velocities)
    write_bond_dump(run_dir / files.BOND_DUMP_FILE, steps, [initial_bonds] + [final_bonds] * (len(steps) - 1), positions)
    write_breaks(run_dir / files.BREAKS_FILE, breaks)
    write_thermo(run_dir / files.THERMO_FILE, steps, dt, ke, pe,
                 [nb0] + [nb1] * (len(steps) - 1), [0] + [nb0 - nb1] * (len(steps) - 1))
    run_steps = steps[-1] if run_steps is None else run_steps
    info = {"state": state, "wall_time_s": wall_time_s, "steps": run_steps, "nsteps_planned": run_steps,
            "np": 1, "dt": dt}
    info.update(run_fields)
    (run_dir / files.RUN_JSON).write_text(json.dumps(info, indent=2) + "\n")
    (run_dir / files.DERIVED_FILE).write_text(json.dumps({"m": float(masses[0])}) + "\n")
    (run_dir / files.SCENE_FILE).write_text("# test scene\n")
    return run_dir


def write_tiny_run(run_dir, steps=(0, 50, 100), dt=1e-4, **run_fields):
    """Nine elements, one body at step 0; two bonds break, leaving fragments
    of 5 (ids 4-8), 3 (ids 1-3) and 1 (id 9) elements.

    Masses (kg): ids 1, 2, 3 -> 1, 2, 3; ids 4-8 -> 1; id 9 -> 2. Velocities
    constant: fragment of 3 moves at (1, 1, 1) m/s, fragment of 5 at
    (-1, -0.2, 0), id 9 at (-0.5, -2.5, -3); total momentum zero.

    ``run_fields`` (``state``, ``detail``, ...) go to :func:`write_run_dir`
    (default: a ``complete`` run).

    Returns
    -------
    dict
        ``ids, masses, positions (F, N, 3), velocities (F, N, 3),
        initial_bonds, final_bonds, breaks`` as written.
    """
    ids = np.arange(1, 10)
    types = np.array([1, 2, 3, 1, 1, 1, 1, 1, 2])
    type_masses = {1: 1.0, 2: 2.0, 3: 3.0}
    x0 = np.zeros((9, 3))
    x0[:3, 0] = [0.0, 0.02, 0.04]
    x0[3:8, 1] = np.arange(5) * 0.02
    x0[3:8, 0] = 0.06
    x0[8] = [0.06, 0.10, 0.0]
    v = np.zeros((9, 3))
    v[:3] = [[6, 0, 0], [0, 3, 0], [0, 0, 2]]
    v[3:8] = [[-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [-1, -1, 0]]
    v[8] = [-0.5, -2.5, -3.0]
    t = np.asarray(steps, float) * dt
    positions = np.array([x0 + v * ti for ti in t])
    velocities = np.array([v for _ in t])
    chain3 = [[1, 2], [2, 3]]
    chain5 = [[4, 5], [5, 6], [6, 7], [7, 8]]
    initial = np.array(chain3 + [[3, 4]] + chain5 + [[8, 9]])
    final = np.array(chain3 + chain5)
    breaks = [(10, 10 * dt, 3, 4, 0.05, 0.0, 0.0, 0.0204), (20, 20 * dt, 8, 9, 0.06, 0.09, 0.0, 0.0205)]
    write_run_dir(run_dir, ids, types, type_masses, positions, velocities, initial, final, breaks=breaks,
                  steps=steps, dt=dt, **run_fields)
    masses = np.array([type_masses[t] for t in types])
    return dict(ids=ids, masses=masses, positions=positions, velocities=velocities,
                initial_bonds=initial, final_bonds=final, breaks=breaks)
