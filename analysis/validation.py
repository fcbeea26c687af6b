"""Validation of one run: what an isolated lattice-spring system must
conserve, checked on the files of its run directory.

:func:`validate_run` is called by the analysis of every run (the
``validation`` entry of ``summary.json``) and by the benchmarks. Four
checks, each an entry with ``ok`` (True, False, or None when the run
directory lacks what the check needs) and the numbers it compared:

``mass``
    The last snapshot holds every element of ``system.data`` (the dump
    reader checks that every snapshot has the ids of the first) and the
    total mass of the dump equals that of the data file, to the dump's
    rounding (``dump_modify format float %.10g`` in ``inputs/impact.in``:
    a relative ``5e-10`` per value).
``momentum``
    The system is isolated (no external force, no wall, an open box), and
    every pair or bond force acts on its two elements with opposite signs,
    so the total momentum changes only by round-off. Bound used: per time
    step, the two half-kicks of velocity Verlet round every velocity once
    each (``u m |v|``, ``u = 2^-53``), and the force on an element is a sum
    of at most :data:`FORCE_TERMS` terms whose rounding, over one step,
    is at most ``(w0 dt) m |v|`` per term with ``w0 dt`` at most
    :data:`rundir.styles.W0_DT_MAX` (a spring or contact force changes
    an element's momentum by at most its ``w0 dt`` times its momentum
    scale in one step). With ``Sigma m |v| <= sqrt(2 M E)`` (Cauchy-Schwarz;
    the kinetic energy is at most the total energy ``E``, the potential
    energies being positive), the tolerance is

        |p_end - p_0| <= (2 (1 + FORCE_TERMS W0_DT_MAX) n + 2 N) u S,
        S = max(sqrt(2 M E_max), Sigma m |v| of the snapshots compared)

    for ``n`` steps and ``N`` elements (the ``2 N`` is LAMMPS's own sum
    ``mass(all) vcm(all)``, twice). The momentum comes from the thermo
    columns ``v_px v_py v_pz`` of the logs (15 digits) when they cover the
    run from step 0, else from the first and last snapshots of
    ``dump.atoms``, whose rounding adds ``4 x 5e-10 S`` (mass and velocity,
    two snapshots).
``bonds``
    Bond accounting: bonds at the start (``system.data``) = bonds surviving
    at the last snapshot + bonds broken up to that step (``breaks.txt``);
    every broken bond was a bond at the start, none is broken twice, none
    survives; the thermo record's ``bonds_left`` and ``bonds_broken`` at
    that step agree. With ``derived.json``, no surviving bond is longer
    than its weakened breakup length ``lbar f^(n1 + n2)`` (``n``: breaks at
    each of its elements before that step; weakening applies from the step
    after a break), to the rounding of the dumped positions.
``energy``
    The total energy never rises above its initial value ``E0`` by more
    than ``energy_tolerance x max(|E0|, energy_floor)`` (the deck's own
    check, with its numbers from ``derived.json``; without them the
    ``[numerics]`` defaults).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rundir.styles import ENERGY_TOLERANCE, W0_DT_MAX
from rundir.formats import (RunFileError, read_atom_dump, read_bond_dump, read_breaks,
                            read_data_file, read_log, read_log_thermo, read_thermo)
from rundir import RunDir, files
from rundir.records import Derived

__all__ = ["validate_run", "UNIT_ROUNDOFF", "FORCE_TERMS", "DUMP_ROUNDING", "momentum_tolerance"]

#: Unit round-off of double precision.
UNIT_ROUNDOFF = 2.0 ** -53
#: Force terms on one element: 6 bonds and 12 touching hard cores (the
#: kissing number of equal spheres).
FORCE_TERMS = 6 + 12
#: Relative rounding of a value in dump.atoms (``%.10g``, inputs/impact.in).
DUMP_ROUNDING = 0.5e-9
_MOMENTUM_COLUMNS = ("v_px", "v_py", "v_pz")


def momentum_tolerance(n_steps, n_atoms, from_dumps):
    """Allowed ``|p_end - p_0| / S`` (see the module notes)."""
    tol = (2 * (1 + FORCE_TERMS * W0_DT_MAX) * n_steps + 2 * n_atoms) * UNIT_ROUNDOFF
    return tol + (4 * DUMP_ROUNDING if from_dumps else 0.0)


def _num(x):
    """A finite float, or None (JSON has no NaN)."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _logs(run_dir):
    """The logs of a run in order: ``log.N.lammps`` kept by resumes, then ``log.lammps``."""
    kept = []
    for p in run_dir.glob("log.*.lammps"):
        middle = p.name[len("log."):-len(".lammps")]
        if middle.isdigit():
            kept.append((int(middle), p))
    return [p for _, p in sorted(kept)] + [run_dir / files.LOG_FILE]


def _log_momentum(run_dir):
    """``(step0, p0, step1, p1)`` from the thermo columns of the logs, or None
    when they do not cover the run from step 0."""
    rows = []
    for path in _logs(run_dir):
        try:
            log = read_log(path)
        except (OSError, RunFileError):
            return None
        for block in log.runs:
            if not all(c in block.thermo_header for c in _MOMENTUM_COLUMNS + ("Step",)):
                continue
            for row in (block.thermo_rows[:1] + block.thermo_rows[-1:]) if block.thermo_rows else []:
                d = dict(zip(block.thermo_header, row))
                rows.append((d["Step"], np.array([d[c] for c in _MOMENTUM_COLUMNS])))
    if not rows or rows[0][0] != 0:
        return None
    (s0, p0), (s1, p1) = rows[0], max(rows, key=lambda r: r[0])
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
        return None
    return int(s0), p0, int(s1), p1


def _mass(data, traj):
    if data is None:
        return dict(ok=None, reason=f"no {files.DATA_FILE}", atoms_final=int(traj.n_atoms))
    m_data = float(data.masses.sum())
    m_dump = float(traj.masses.sum())
    rel = abs(m_dump - m_data) / m_data
    ids_ok = traj.n_atoms == data.n_atoms and np.array_equal(np.sort(data.atom_ids), traj.ids)
    ok = bool(ids_ok and rel <= DUMP_ROUNDING)
    out = dict(ok=ok, atoms_initial=int(data.n_atoms), atoms_final=int(traj.n_atoms),
               mass_initial_kg=m_data, mass_final_kg=m_dump, relative_change=_num(rel),
               tolerance=DUMP_ROUNDING)
    if not ok:
        out["problem"] = (f"{traj.n_atoms} elements in the last snapshot, {data.n_atoms} in {files.DATA_FILE}"
                          if not ids_ok else f"total mass changed by {rel:.3g} of it (> {DUMP_ROUNDING:g})")
    return out


def _momentum(run_dir, traj, frames, energy_max):
    (x0, v0), (x1, v1) = frames
    m = traj.masses
    scale_dumps = max(float(np.sum(m * np.linalg.norm(v0, axis=1))),
                      float(np.sum(m * np.linalg.norm(v1, axis=1))))
    logged = _log_momentum(run_dir)
    if logged is not None and logged[2] >= int(traj.steps[-1]):
        s0, p0, s1, p1 = logged
        source = "log"
    else:
        s0, s1 = int(traj.steps[0]), int(traj.steps[-1])
        p0, p1 = m @ v0, m @ v1
        source = files.ATOM_DUMP_FILE
    energy_scale = math.sqrt(2 * float(m.sum()) * energy_max) if energy_max and energy_max > 0 else 0.0
    scale = max(energy_scale, scale_dumps)
    dp = float(np.linalg.norm(p1 - p0))
    tol = momentum_tolerance(s1 - s0, traj.n_atoms, source != "log")
    rel = dp / scale if scale > 0 else (0.0 if dp == 0 else math.inf)
    ok = bool(rel <= tol)
    out = dict(ok=ok, source=source, steps=[s0, s1], change_kg_m_s=[_num(c) for c in p1 - p0],
               scale_kg_m_s=_num(scale), relative_change=_num(rel), tolerance=tol)
    if not ok:
        out["problem"] = f"total momentum changed by {rel:.3g} of sum m|v| (> {tol:.3g})"
    return out


def _breakup_lengths(derived, table, traj, x1, breaks, last):
    """Largest surviving-bond length over its weakened breakup length, and
    its allowed excess from the rounding of positions; None without the
    materials in derived.json."""
    try:
        rows = derived.bond_rows()
    except RunFileError:    # no breakup lengths in it (a hand-built run directory)
        return None
    if not rows:
        return None
    lbar = {t: row.lbar for t, row in rows.items()}
    f = {t: row.f for t, row in rows.items()}
    if not len(table):
        return 0.0, 0.0
    index = {int(i): k for k, i in enumerate(traj.ids)}
    try:
        a = np.array([index[int(i)] for i in table["atom1"]])
        b = np.array([index[int(i)] for i in table["atom2"]])
        lb = np.array([lbar[int(t)] for t in table["btype"]])
        fb = np.array([f[int(t)] for t in table["btype"]])
    except KeyError:
        return None
    nbreak = np.zeros(traj.n_atoms, dtype=np.int64)
    if breaks is not None:
        before = breaks[breaks["step"] < last]
        for col in ("id1", "id2"):
            known = [index[int(i)] for i in before[col] if int(i) in index]
            np.add.at(nbreak, known, 1)
    length = np.linalg.norm(x1[a] - x1[b], axis=1)
    allowed = lb * fb ** (nbreak[a] + nbreak[b])
    ratio = length / allowed
    # two positions, three components, each rounded by DUMP_ROUNDING of |x|
    slack = 2 * math.sqrt(3) * DUMP_ROUNDING * float(np.abs(x1).max()) / float(allowed.min())
    return float(ratio.max()), slack


def _bonds(data, bonds, breaks, thermo, traj, x1, derived, last):
    first = int(traj.steps[0])
    if data is not None:
        initial = np.sort(np.asarray(data.bonds, dtype=np.int64).reshape(-1, 2), axis=1)
    else:
        initial = np.sort(bonds.at(first), axis=1)
    surviving = bonds.at(last)
    if breaks is None:
        broken = np.zeros((0, 2), dtype=np.int64)
        later = 0
    else:
        upto = breaks[breaks["step"] <= last]
        later = int(len(breaks) - len(upto))
        broken = np.sort(upto[["id1", "id2"]].to_numpy(np.int64).reshape(-1, 2), axis=1)
    n = int(max(initial.max(initial=0), surviving.max(initial=0), broken.max(initial=0))) + 1

    def keys(pairs):
        return pairs[:, 0] * n + pairs[:, 1]

    k0, ks, kb = keys(initial), keys(surviving), keys(broken)
    twice = int(len(kb) - len(np.unique(kb)))
    not_initial = int((~np.isin(kb, k0)).sum())
    still = int(np.isin(kb, ks).sum())
    unaccounted = int(len(k0) - len(ks) - len(kb))
    out = dict(initial=int(len(k0)), surviving=int(len(ks)), broken=int(len(kb)),
               unaccounted=unaccounted, broken_twice=twice, broken_not_initial=not_initial,
               broken_but_surviving=still, breaks_after_last_snapshot=later)
    problems = []
    if unaccounted:
        problems.append(f"{len(k0)} bonds at the start, {len(ks)} surviving + {len(kb)} broken")
    for count, what in ((twice, "broken twice"), (not_initial, "broken but not a bond at the start"),
                        (still, "broken and surviving")):
        if count:
            problems.append(f"{count} bonds {what}")
    row = thermo[thermo["step"] == last]
    if len(row) and {"bonds_left", "bonds_broken"} <= set(thermo.columns):
        left, gone = (int(row[c].iloc[-1]) if _num(row[c].iloc[-1]) is not None else None
                      for c in ("bonds_left", "bonds_broken"))
        out.update(thermo_bonds_left=left, thermo_bonds_broken=gone)
        if left != len(ks) or gone != len(kb):
            problems.append(f"{files.THERMO_FILE} says {left} left and {gone} broken at step {last}")
    lengths = _breakup_lengths(derived, bonds.table[bonds.table["step"] == last], traj, x1, breaks, last)
    if lengths is None:
        out.update(longest_over_breakup=None, breakup_tolerance=None)
    else:
        worst, slack = lengths
        out.update(longest_over_breakup=_num(worst), breakup_tolerance=_num(slack))
        if not worst <= 1 + slack:
            problems.append(f"a surviving bond is {worst:.6g} times its weakened breakup length")
    out["ok"] = not problems
    if problems:
        out["problem"] = "; ".join(problems)
    return dict(ok=out.pop("ok"), **out)


def _energy(thermo, derived):
    tol = derived.numerics.energy_tolerance
    tol = ENERGY_TOLERANCE if tol is None else tol
    floor = derived.numerics.energy_floor or 0.0
    e = (thermo["ke_J"] + thermo["pe_J"]).to_numpy(dtype=np.float64)
    row0 = np.flatnonzero(thermo["step"].to_numpy() == 0)
    e0 = float(e[row0[0]] if len(row0) else e[0])
    scale = max(abs(e0), floor)
    finite = bool(np.all(np.isfinite(e)))
    rise = float(e.max() - e0) if finite else math.nan
    rel = rise / scale if scale > 0 else (0.0 if rise <= 0 else math.inf)
    ok = bool(finite and rise <= tol * scale)
    out = dict(ok=ok, initial_J=_num(e0), max_J=_num(e.max()) if finite else None,
               max_rise=_num(rel), tolerance=tol, scale_J=_num(scale))
    if not ok:
        out["problem"] = ("the total energy is not finite" if not finite else
                          f"the total energy rose by {rel:.3g} of max(|E0|, energy_floor) (> {tol:g})")
    return out


def validate_run(run_dir):
    """Check the run in ``run_dir`` up to its last snapshot (module notes).

    Returns
    -------
    dict
        ``ok`` (no check failed), ``step`` (the last snapshot), the entries
        ``mass``, ``momentum``, ``bonds``, ``energy`` and ``failures`` (one
        line per failed check). Every number is finite or None.

    Raises
    ------
    FileNotFoundError, RunFileError
        A file the checks need (dump.atoms, dump.bonds, thermo.txt or the
        log) is missing or malformed.
    """
    run_dir = Path(run_dir)
    data = read_data_file(run_dir / files.DATA_FILE) if (run_dir / files.DATA_FILE).exists() else None
    traj = read_atom_dump(run_dir / files.ATOM_DUMP_FILE, type_masses=data.type_masses if data else None)
    if (run_dir / files.THERMO_FILE).exists():
        thermo = read_thermo(run_dir / files.THERMO_FILE)
    else:
        thermo = read_log_thermo(run_dir / files.LOG_FILE)
    breaks = read_breaks(run_dir / files.BREAKS_FILE) if (run_dir / files.BREAKS_FILE).exists() else None
    first, last = int(traj.steps[0]), int(traj.steps[-1])
    bonds = read_bond_dump(run_dir / files.BOND_DUMP_FILE, steps={first, last})
    derived = RunDir(run_dir).derived() if (run_dir / files.DERIVED_FILE).exists() else Derived()
    frames = traj.frame(0), traj.frame(traj.n_frames - 1)
    energy = _energy(thermo, derived)
    e_max = energy["max_J"] if energy["max_J"] is not None else 0.0
    checks = dict(mass=_mass(data, traj),
                  momentum=_momentum(run_dir, traj, frames, e_max),
                  bonds=_bonds(data, bonds, breaks, thermo, traj, frames[1][0], derived, last),
                  energy=energy)
    failures = [f"{name}: {c['problem']}" for name, c in checks.items() if c["ok"] is False]
    return dict(ok=not failures, step=last, **checks, failures=failures)
