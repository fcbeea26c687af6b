"""Turn one run directory into the catalog, the summary, figures and pictures.

:func:`run_analysis` is what ``python -m analysis DIR`` and the workflow
call. It reads (see :mod:`analysis.io`) ``dump.atoms``, ``dump.bonds``,
``thermo.txt`` (or, when it is missing, the thermo table of ``log.lammps``)
and, when present, ``system.data``, ``breaks.txt`` and ``run.json``; it
writes into the run directory:

``fragments.csv``
    One row per fragment at the last snapshot, sorted by size (see
    :class:`analysis.fragments.FragmentAnalysis` for the columns).
``summary.json``
    The keys of :data:`SUMMARY_KEYS`.
``checks.json``
    Consistency checks: total mass and momentum of the catalog, fragments
    implied by the break record, breaks recorded vs bonds lost.
``fig_energy.png, fig_speed.png, fig_mass.png, fig_angles.png, fig_speed_mass.png, sheet.png``
    The figures and the one-page sheet.
``snapshots.png, impact.gif``
    Only with ``pictures=True``.

Every file is written atomically (temporary file + :func:`os.replace`), and
nothing depends on the clock, so running twice gives identical files.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from .figures import write_figures, write_sheet
from .encounters import bounding_radii, future_contacts
from .fragments import FragmentAnalysis, fragments_after_breaks
from .io import (
    RunFileError, atomic_write_text, read_atom_dump, read_bond_dump, read_breaks, read_data_file,
    read_json, read_log_thermo, read_thermo,
)
from .powerlaw import fit_power_law

__all__ = ["run_analysis", "SUMMARY_KEYS", "power_law_summary"]

#: Keys of ``summary.json``, in order.
SUMMARY_KEYS = [
    "n_elements", "n_fragments", "largest_fraction", "second_fraction", "n_by_size",
    "median_speed_m_s", "speed_p90_m_s", "kinetic_energy_ratio_final",
    "bonds_initial", "bonds_broken", "mass_power_law", "wall_time_s", "steps",
    "future_contacts",
]

FIGURES = ["fig_energy.png", "fig_speed.png", "fig_mass.png", "fig_angles.png", "fig_speed_mass.png", "sheet.png"]
PICTURES = ["snapshots.png", "impact.gif"]


def power_law_summary(catalog, total_mass, small_fraction=0.1, min_count=5):
    """Fit N(>= m) over the small-fragment range; the ``mass_power_law`` entry.

    The small-fragment range is ``1 <= n <= n_max`` elements, ``n_max`` the
    largest fragment lighter than ``small_fraction`` of the total mass (the
    large remnants are not part of the power-law trend). The fit is
    :func:`analysis.powerlaw.fit_power_law`.

    Returns
    -------
    fit : PowerLawFit or None
    entry : dict
        ``form, method, exponent, uncertainty, n_min_elements,
        n_max_elements, m_min_kg, m_max_kg, n_fragments_fit,
        small_fraction, reason`` (``exponent``/``uncertainty`` null and
        ``reason`` set when there is no fit).
    """
    sizes = catalog["n_elements"].to_numpy()
    mass = catalog["mass_kg"].to_numpy()
    small = mass < small_fraction * total_mass
    entry = {
        "form": "N(>=m) ~ m^(-exponent)",
        "method": "maximum likelihood, discrete power law p(n) ~ n^-(exponent+1) in element count n, "
                  "truncated to the range; uncertainty = 1/sqrt(Fisher information) "
                  "(Clauset, Shalizi & Newman 2009)",
        "exponent": None, "uncertainty": None,
        "n_min_elements": None, "n_max_elements": None, "m_min_kg": None, "m_max_kg": None,
        "n_fragments_fit": int(small.sum()), "small_fraction": small_fraction, "reason": None,
    }
    if not small.any():
        entry["reason"] = f"no fragment lighter than {small_fraction} of the total mass"
        return None, entry
    n_max = int(sizes[small].max())
    fit = fit_power_law(sizes[small], n_min=1, n_max=n_max, min_count=min_count)
    in_range = small & (sizes <= n_max)
    entry.update(n_min_elements=1, n_max_elements=n_max,
                 m_min_kg=float(mass[in_range].min()), m_max_kg=float(mass[in_range].max()))
    if fit is None:
        entry["reason"] = (f"too few fragments or sizes to fit ({int(in_range.sum())} fragments, "
                           f"{len(np.unique(sizes[in_range]))} distinct sizes; need {min_count} and 2)")
        return None, entry
    entry.update(exponent=fit.exponent, uncertainty=fit.exponent_err, n_fragments_fit=fit.n_fit)
    return fit, entry


def _json_text(obj):
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def _core_radii(run_dir, types):
    """Hard-core radius r0 of each element from ``derived.json`` (atom type
    of each body -> its material's r0), or None without it."""
    path = run_dir / "derived.json"
    if not path.exists():
        return None
    derived = read_json(path)
    if "bodies" not in derived or "materials" not in derived:
        return None    # not written by the workflow (e.g. a hand-built run)
    try:
        r0_of_type = {int(b["type"]): float(derived["materials"][b["material"]]["r0"])
                      for b in derived["bodies"].values()}
        return np.array([r0_of_type[int(t)] for t in types])
    except (KeyError, TypeError, ValueError) as err:
        raise RunFileError(path, f"no hard-core radius for every atom type ({err!r})") from None


def _future_contacts(run_dir, traj, fa):
    """The ``future_contacts`` entry (:mod:`analysis.encounters`): pairs of
    fragments that may still touch after the last snapshot; None without
    ``derived.json`` (no core radii)."""
    res = fa.results
    order = np.argsort(traj.ids)    # FragmentAnalysis works in id order
    radii = _core_radii(run_dir, traj.types[order])
    if radii is None:
        return None
    cat = res.catalog
    com = cat[["x_m", "y_m", "z_m"]].to_numpy()
    vel = cat[["vx_m_s", "vy_m_s", "vz_m_s"]].to_numpy()
    labels = res.labels - 1
    bound = bounding_radii(labels, fa.positions - res.com_position, radii, com)
    return future_contacts(com, vel, bound)


def _load_thermo(run_dir):
    if (run_dir / "thermo.txt").exists():
        return read_thermo(run_dir / "thermo.txt")
    if (run_dir / "log.lammps").exists():
        return read_log_thermo(run_dir / "log.lammps")
    raise FileNotFoundError(f"{run_dir / 'thermo.txt'}: file is missing (and no log.lammps to fall back on)")


def run_analysis(run_dir, pictures=False, small_fraction=0.1):
    """Analyse one run directory and write its outputs (see module notes).

    Parameters
    ----------
    run_dir : str or Path
        A run directory written by the workflow.
    pictures : bool
        Also render ``snapshots.png`` and ``impact.gif`` (slower).
    small_fraction : float
        Fragments lighter than this fraction of the total mass form the
        range of the power-law fit.

    Returns
    -------
    dict
        The content of ``summary.json``.

    Raises
    ------
    FileNotFoundError
        The directory or a required file is missing (named).
    RunFileError
        A file is truncated or malformed (named).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir}: run directory is missing")
    data = read_data_file(run_dir / "system.data") if (run_dir / "system.data").exists() else None
    traj = read_atom_dump(run_dir / "dump.atoms", type_masses=data.type_masses if data else None)
    thermo = _load_thermo(run_dir)
    run_info = read_json(run_dir / "run.json") if (run_dir / "run.json").exists() else {}
    breaks = read_breaks(run_dir / "breaks.txt") if (run_dir / "breaks.txt").exists() else None

    last_step = int(traj.steps[-1])
    bonds = read_bond_dump(run_dir / "dump.bonds", steps={int(traj.steps[0]), last_step})
    if run_info.get("steps") is not None and int(run_info["steps"]) != last_step:
        raise RunFileError(traj.path, f"last snapshot is at step {last_step} but run.json says the run "
                                      f"has {run_info['steps']} steps (dump truncated?)")
    try:
        final_bonds = bonds.at(last_step)
    except KeyError:
        raise RunFileError(bonds.path, f"no snapshot at step {last_step}, the last step of dump.atoms") from None

    x, v = traj.frame(traj.n_frames - 1)
    fa = FragmentAnalysis(traj.ids, traj.masses, x, v, final_bonds).run()
    res = fa.results
    cat = res.catalog
    total = res.total_mass

    row0 = thermo[thermo["step"] == 0]
    first = row0.iloc[0] if len(row0) else thermo.iloc[0]
    e0 = float(first["ke_J"] + first["pe_J"])
    ke_ratio = float(thermo["ke_J"].iloc[-1] / e0) if e0 != 0 else None

    if data is not None:
        bonds_initial = data.n_bonds
    else:  # no data file: the bonds of the first snapshot
        try:
            bonds_initial = int(len(bonds.at(int(traj.steps[0]))))
        except KeyError:
            raise RunFileError(bonds.path, f"no snapshot at step {traj.steps[0]}, the first step of dump.atoms, "
                                           "and no system.data to count the initial bonds") from None
    fit, pl_entry = power_law_summary(cat, total, small_fraction)
    sizes, counts = np.unique(cat["n_elements"].to_numpy(), return_counts=True)
    frac = np.sort(cat["mass_kg"].to_numpy())[::-1] / total  # by mass (the catalog is by size)
    speed = cat["speed_m_s"].to_numpy()
    summary = {
        "n_elements": int(traj.n_atoms),
        "n_fragments": int(res.n_fragments),
        "largest_fraction": float(frac[0]),
        "second_fraction": float(frac[1]) if len(frac) > 1 else 0.0,
        "n_by_size": {str(int(s)): int(c) for s, c in zip(sizes, counts)},
        "median_speed_m_s": float(np.median(speed)),
        "speed_p90_m_s": float(np.percentile(speed, 90)),
        "kinetic_energy_ratio_final": ke_ratio,
        "bonds_initial": int(bonds_initial),
        "bonds_broken": int(bonds_initial - len(final_bonds)),
        "mass_power_law": pl_entry,
        "wall_time_s": float(run_info["wall_time_s"]) if run_info.get("wall_time_s") is not None else None,
        "steps": int(run_info["steps"]) if run_info.get("steps") is not None else last_step,
        "future_contacts": _future_contacts(run_dir, traj, fa),
    }
    assert list(summary) == SUMMARY_KEYS

    p = res.momentum
    p_scale = float(np.sum(traj.masses * np.linalg.norm(v - res.com_velocity, axis=1)))
    checks = {
        "catalog_mass_kg": float(cat["mass_kg"].sum()),
        "input_mass_kg": float(traj.masses.sum()),
        # sum of M_F V_F over the catalog (centre-of-mass frame): zero up to round-off
        "catalog_momentum_kg_m_s": [float(c) for c in p],
        # sum of m_i |v_i| (centre-of-mass frame): the scale to compare it with
        "momentum_scale_kg_m_s": p_scale,
        # centre-of-mass velocity of the whole system in the dump's frame:
        # zero when the run started in the centre-of-mass frame and conserved momentum
        "dump_com_velocity_m_s": [float(c) for c in res.com_velocity],
        "final_step": last_step,
        "bonds_final": int(len(final_bonds)),
        "breaks_recorded": int(len(breaks)) if breaks is not None else None,
        "fragments_implied_by_breaks": (
            int(fragments_after_breaks(traj.ids, data.bonds, breaks[["id1", "id2"]].to_numpy()))
            if (breaks is not None and data is not None) else None),
    }
    implied = checks["fragments_implied_by_breaks"]
    if implied is not None and implied != summary["n_fragments"]:
        warnings.warn(f"{run_dir}: the break record implies {implied} fragments, "
                      f"the surviving bonds give {summary['n_fragments']}", stacklevel=2)

    atomic_write_text(run_dir / "fragments.csv",
                      cat.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
    atomic_write_text(run_dir / "summary.json", _json_text(summary))
    atomic_write_text(run_dir / "checks.json", _json_text(checks))

    element_mass = float(np.mean(traj.masses))
    write_figures(run_dir, thermo, e0, cat, fit, element_mass)
    write_sheet(run_dir / "sheet.png", f"run {run_dir.resolve().name}: fragments at step {last_step}",
                summary, thermo, e0, cat, fit, element_mass)

    if pictures:
        from .pictures import frame_positions, write_movie, write_snapshots

        times = dict(zip(thermo["step"].astype(int).tolist(), thermo["time_s"].astype(float).tolist()))
        if run_info.get("dt") is not None:
            for s in traj.steps.tolist():
                times.setdefault(int(s), int(s) * float(run_info["dt"]))
        pos = frame_positions(traj, traj.masses)
        labels = res.labels
        sizes_of_label = cat["n_elements"].to_numpy()[labels - 1]
        write_snapshots(run_dir / "snapshots.png", traj, pos, labels, sizes_of_label, times)
        write_movie(run_dir / "impact.gif", traj, pos, labels, sizes_of_label, times)
    return summary
