"""Turn one run directory into the catalog, the summary, figures and pictures.

:func:`run_analysis` is what ``python -m analysis DIR`` and the workflow
call. It reads (see :mod:`rundir.formats`) ``dump.atoms``, ``dump.bonds``,
``thermo.txt`` (or, when it is missing, the thermo table of ``log.lammps``),
``run.json`` (through :func:`rundir.state.read_state`) and, when
present, ``system.data``, ``breaks.txt`` and ``derived.json``.

Only a final run (state ``complete`` or ``settled``, see
:mod:`rundir.state`) is analysed by default: any other state, a
``running`` run whose workflow died (reported ``killed``) or a directory
without ``run.json`` raises :class:`~rundir.formats.RunNotFinal`, whose message
says what the directory holds and what to do. With ``partial=True`` such a
run is analysed anyway, up to its last snapshot, and every output goes to
``DIR/partial/`` marked not final (``"final": false`` in ``summary.json``
and ``checks.json``, ``NOT FINAL (<state> at step S)`` in the figure
titles). A final analysis writes into the run directory itself, with
``"final": true``, and removes a stale ``DIR/partial/``:

``fragments.csv``
    One row per fragment at the last snapshot, sorted by size (see
    :class:`analysis.fragments.FragmentAnalysis` for the columns).
``summary.json``
    The keys of :data:`SUMMARY_KEYS`; ``validation`` is
    :func:`analysis.validation.validate_run` (mass, momentum, bond
    accounting, energy).
``checks.json``
    Consistency checks: total mass and momentum of the catalog, fragments
    implied by the break record, breaks recorded vs bonds lost.
``fig_energy.png, fig_speed.png, fig_mass.png, fig_angles.png, fig_speed_mass.png, sheet.png``
    The figures and the one-page sheet.
``snapshots.png, impact.gif, slices.png``
    Only with ``pictures=True`` (:mod:`analysis.pictures`).
``size_distribution.csv, mass_speed.csv, fragments.dump, fragment_labels.csv``
    ``N(>= D)`` and ``M(>= v)`` (:func:`analysis.fragments.size_distribution`,
    :func:`~analysis.fragments.mass_above_speed`), and the last snapshot
    with each element's fragment (:func:`write_labels`).

Every file is written atomically (:mod:`rundir.atomic`: temporary file,
``fsync``, :func:`os.replace`), so a killed or failed analysis leaves each
output whole, old or new; nothing depends on the clock, so running twice
gives identical files. Whatever the content of the input files, the errors
are :class:`FileNotFoundError`, :class:`~rundir.formats.RunFileError` (naming
the file and the problem) and :class:`~rundir.formats.RunNotFinal`, plus
:class:`OSError` when an output cannot be written.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from rundir.state import FINAL_STATES, read_state
from rundir.files import PARTIAL_DIR
from rundir.formats import (MAX_INT, RunFileError, RunNotFinal, read_atom_dump, read_bond_dump,
                            read_breaks, read_data_file, read_log_thermo, read_thermo)
from rundir.atomic import atomic_write_text
from rundir import RunDir, files
from rundir.records import IMPACT_KEYS, SUMMARY_KEYS, Derived, Summary

from .encounters import bounding_radii, future_contacts
from .composition import element_info
from .fragments import (FragmentAnalysis, body_column, fragments_after_breaks, mass_above_speed,
                        shape_medians, size_distribution, weighted_median)
from .powerlaw import fit_power_law
from .validation import validate_run

__all__ = ["run_analysis", "RunAnalysis", "SUMMARY_KEYS", "power_law_summary", "RunNotFinal"]

FIGURES = [*files.FIGURE_FILES, files.SHEET_FILE]
#: The tables of the catalog besides fragments.csv.
TABLES = [files.SIZE_TABLE_FILE, files.MASS_SPEED_FILE, files.FRAGMENT_DUMP_FILE, files.LABELS_FILE]
PICTURES = [files.SNAPSHOTS_FILE, files.MOVIE_FILE, files.SLICES_FILE]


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


def _non_finite(obj, where=""):
    """Where ``obj`` (a JSON-like tree) holds a nan or inf, or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where or "value")
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = enumerate(obj)
    else:
        return None
    for k, v in items:
        bad = _non_finite(v, f"{where}.{k}" if where else str(k))
        if bad:
            return bad
    return None


def _require_finite(obj, run_dir, name):
    bad = _non_finite(obj)
    if bad:
        raise RunFileError(run_dir, f"{name}: {bad} is not finite (nan or inf): numbers in the run's files "
                                    "are too large or inconsistent")
    return obj


def _json_text(obj, run_dir, name):
    return json.dumps(_require_finite(obj, run_dir, name), indent=2, allow_nan=False) + "\n"


def _text(value, limit=200):
    """``value`` as one line of at most ``limit`` characters, for a message."""
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _count(value):
    """``value`` as a step count (int >= 0), or None if it is not one."""
    if isinstance(value, bool):
        return None
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        value = int(value)
    return value if isinstance(value, int) and 0 <= value <= MAX_INT else None


def _read_run_state(run_dir):
    """``run.json`` through :func:`rundir.state.read_state`, its errors
    as RunFileError; the fields the analysis uses are checked."""
    path = run_dir / files.RUN_JSON
    try:
        info = read_state(run_dir)
    except (ValueError, TypeError, RecursionError) as exc:    # read_state names the file
        problem = _text(exc, 300)
        if problem.startswith(f"{path}: "):
            problem = problem[len(f"{path}: "):]
        raise RunFileError(path, problem) from None
    if info.get("steps") is not None and _count(info["steps"]) is None:
        raise RunFileError(path, f"steps = {_text(repr(info['steps']), 60)}: not a step count")
    for key, positive in (("wall_time_s", False), ("dt", True)):
        value = info.get(key)
        if value is None:
            continue
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                or value < 0 or (positive and value == 0)):
            raise RunFileError(path, f"{key} = {_text(repr(value), 60)}: not a "
                                     f"{'positive' if positive else 'non-negative'} number of seconds")
    return info


def _last_snapshot_step(path, chunk=1 << 20):
    """Step of the last ``ITEM: TIMESTEP`` of a dump, read from its end
    (cheap on a large dump); None if there is none or it is unreadable."""
    marker = b"ITEM: TIMESTEP\n"
    try:
        with open(path, "rb") as fh:
            pos = fh.seek(0, 2)
            tail = b""
            while pos > 0:
                start = max(0, pos - chunk)
                fh.seek(start)
                # keep the start of the later chunk: a marker cut by the
                # boundary, and the step line after a marker near it
                tail = fh.read(pos - start) + tail[:64]
                pos = start
                k = tail.rfind(marker)
                if k >= 0:
                    line = tail[k + len(marker):].split(b"\n", 1)[0].strip()
                    return int(line) if line.isdigit() and len(line) < 20 else None
    except OSError:
        return None
    return None


def _not_final_problem(run_dir, info):
    """One line (to follow ``DIR: ``): what the run directory holds, and
    what to do about it."""
    d = str(run_dir)
    state = info.get("state")
    last = _last_snapshot_step(run_dir / files.ATOM_DUMP_FILE)
    snap = (f" (last snapshot at step {last})" if last is not None
            else f" (no snapshot in {files.ATOM_DUMP_FILE})" if (run_dir / files.ATOM_DUMP_FILE).exists()
            else f" (no {files.ATOM_DUMP_FILE})")
    anyway = f"Analyse it anyway with --partial (outputs go to {d}/{PARTIAL_DIR}/, marked not final)"
    if state is None:
        return (f"no {files.RUN_JSON}: the run was not started by the workflow or did not get far{snap}; "
                f"its catalog would not be final. {anyway}, or run it: python -m workflow run SCENE --out {d}")
    why = []
    for key, label in (("limit", "limit "), ("signal", "signal "), ("error", ""), ("detail", "")):
        if info.get(key) not in (None, ""):
            why.append(label + _text(info[key], 160))
    text = f"the run is {state}" + (f" ({'; '.join(why)})" if why else "")
    steps, planned = _count(info.get("steps")), _count(info.get("nsteps_planned"))
    if steps is not None:
        text += f" at step {steps}" + (f" of {planned}" if planned is not None else "")
    text += snap
    if state == "running":    # read_state says so only while the lock is held
        return (text + "; it is still going (its lock is held), its catalog would not be final. "
                f"Wait for it to end, or analyse it now with --partial (outputs go to {d}/{PARTIAL_DIR}/, "
                "marked not final)")
    return text + f"; its catalog would not be final. {anyway}, or resume it: python -m workflow resume {d}"


def _remove_stale_partial(run_dir):
    """Remove ``DIR/partial`` (left by an analysis of the run before it was final)."""
    stale = run_dir / PARTIAL_DIR
    if stale.is_symlink() or stale.is_file():
        stale.unlink()
    elif stale.is_dir():
        shutil.rmtree(stale)


def _element_info(run_dir, types):
    """:class:`analysis.composition.ElementInfo` of the elements (atom
    ``types``, in the dump's order) from ``derived.json``, and its record
    (:class:`rundir.records.Derived`); ``(None, Derived())`` without it,
    ``(None, derived)`` when it does not describe the bodies."""
    path = run_dir / files.DERIVED_FILE
    if not path.exists():
        return None, Derived()
    derived = RunDir(run_dir).derived()
    try:
        info = element_info(derived, types)
    except RunFileError:    # names its entry already
        raise
    except (KeyError, ValueError) as err:
        raise RunFileError(path, f"no hard-core radius for every atom type ({_text(repr(err), 100)})") from None
    return info, derived


def _future_contacts(info, traj, fa):
    """The ``future_contacts`` entry (:mod:`analysis.encounters`): pairs of
    fragments that may still touch after the last snapshot; None without
    ``derived.json`` (no core radii)."""
    if info is None:
        return None
    res = fa.results
    order = np.argsort(traj.ids)    # FragmentAnalysis works in id order
    radii = info.r0[order]
    cat = res.catalog
    com = cat[["x_m", "y_m", "z_m"]].to_numpy()
    vel = cat[["vx_m_s", "vy_m_s", "vz_m_s"]].to_numpy()
    labels = res.labels - 1
    with np.errstate(all="ignore"):    # overflow is caught by the finiteness check of the summary
        bound = bounding_radii(labels, fa.positions - res.com_position, radii, com)
        return future_contacts(com, vel, bound, masses=cat["mass_kg"].to_numpy())


def impact_summary(catalog, derived, min_elements=10):
    """The summary entries of the impact and of the catalog's shapes and
    composition (docs/decisions.md 5.2.31, 5.2.32): ``Q_J_kg`` (the
    projectile's kinetic energy relative to the target over the target's
    mass), ``projectile_mass_kg``, ``target_mass_kg``,
    ``mass_weighted_median_speed_m_s``, ``median_b_over_a`` and
    ``median_c_over_a`` (fragments of at least ``min_elements`` elements)
    and ``largest_projectile_fraction`` (the projectile's share of the
    heaviest fragment). Entries that cannot be known are None."""
    impact = derived.impact
    out = dict.fromkeys(IMPACT_KEYS)
    if impact is not None:
        mp, mt = (derived.bodies[b].mass if b in derived.bodies else None
                  for b in (impact.projectile, impact.target))
        q = (0.5 * mp * impact.speed * impact.speed / mt
             if None not in (mp, mt, impact.speed) and mt > 0 else math.inf)
        if math.isfinite(q):
            out.update(Q_J_kg=q, projectile_mass_kg=mp, target_mass_kg=mt)
        column = body_column(impact.projectile)
        if column in catalog:
            heaviest = int(np.argmax(catalog["mass_kg"].to_numpy()))
            out["largest_projectile_fraction"] = float(catalog[column].iloc[heaviest]
                                                       / catalog["mass_kg"].iloc[heaviest])
    out["mass_weighted_median_speed_m_s"] = weighted_median(catalog["speed_m_s"], catalog["mass_kg"])
    out["median_b_over_a"], out["median_c_over_a"] = shape_medians(catalog, min_elements)
    return out


def write_labels(out, ids, types, masses, bodies, x, v, labels, step):
    """The last snapshot with each element's fragment: ``fragments.dump``
    (LAMMPS dump text, ``id type mol mass x y z vx vy vz fragment``, which
    OVITO reads as is: colour by the ``fragment`` property) and
    ``fragment_labels.csv`` (``atom_id,fragment_id`` and, when known,
    ``mol``: the body's molecule id), both in ascending atom id."""
    lo, hi = x.min(axis=0), x.max(axis=0)
    header = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(ids)}\n"
              "ITEM: BOX BOUNDS ss ss ss\n" + "".join(f"{lo[k]!r} {hi[k]!r}\n" for k in range(3))
              + "ITEM: ATOMS id type mol mass x y z vx vy vz fragment\n")
    buf = io.StringIO()
    mol = bodies if bodies is not None else np.zeros(len(ids), dtype=np.int64)
    np.savetxt(buf, np.column_stack([ids, types, mol, masses, x, v, labels]),
               fmt="%d %d %d %.10g %.10g %.10g %.10g %.10g %.10g %.10g %d")
    atomic_write_text(out / files.FRAGMENT_DUMP_FILE, header + buf.getvalue())
    table = pd.DataFrame({"atom_id": ids, "fragment_id": labels})
    if bodies is not None:
        table["mol"] = bodies
    atomic_write_text(out / files.LABELS_FILE, table.to_csv(index=False, lineterminator="\n"))


def _load_thermo(run_dir):
    """The thermo history and the file it came from."""
    if (run_dir / files.THERMO_FILE).exists():
        return read_thermo(run_dir / files.THERMO_FILE), run_dir / files.THERMO_FILE
    if (run_dir / files.LOG_FILE).exists():
        return read_log_thermo(run_dir / files.LOG_FILE), run_dir / files.LOG_FILE
    raise FileNotFoundError(f"{run_dir / files.THERMO_FILE}: file is missing (and no {files.LOG_FILE} to fall back on)")


def _check_bond_ids(path, bonds, ids, what):
    """RunFileError unless every atom id of ``bonds`` (M, 2) is in ``ids`` (sorted)."""
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    if not len(bonds):
        return
    known = np.isin(bonds, ids)
    if not known.all():
        raise RunFileError(path, f"{what}: bond refers to atom id {int(bonds[~known][0])}, which is not in "
                                 f"{files.ATOM_DUMP_FILE}")


def run_analysis(run_dir, pictures=False, small_fraction=0.1, partial=False, figures=True):
    """Analyse one run directory and write its outputs (see module notes).

    Parameters
    ----------
    run_dir : str or Path
        A run directory written by the workflow.
    pictures : bool
        Also render ``snapshots.png`` and ``impact.gif`` (slower).
    figures : bool
        Draw the figures and the sheet (``fig_*.png``, ``sheet.png``); they
        are most of an analysis's time, and ensemble and sweep members, whose
        tables are what counts, go without them. Without them any old
        ``fig_*.png`` and ``sheet.png`` of the directory are removed, so
        that no figure of an earlier analysis stands beside the new
        tables.
    small_fraction : float
        Fragments lighter than this fraction of the total mass form the
        range of the power-law fit.
    partial : bool
        Analyse a run that is not final too (killed, stopped, failed, still
        running, or without ``run.json``), up to its last snapshot, writing
        into ``DIR/partial/`` marked not final. A final run is analysed as
        usual whatever ``partial`` says.

    Returns
    -------
    dict
        The content of ``summary.json``.

    Raises
    ------
    FileNotFoundError
        The directory or a required file is missing (named).
    RunNotFinal
        The run is not final and ``partial`` is false; the message says
        what the directory holds and how to go on.
    RunFileError
        A file is truncated, malformed or inconsistent with another (named).
    OSError
        An output cannot be written (full disk, read-only directory).
    """
    return RunAnalysis(run_dir, small_fraction=small_fraction, partial=partial).run(
        figures=figures, pictures=pictures).results.summary.as_document()


class RunAnalysis:
    """The analysis of one run directory, in the stages of MDAnalysis's
    ``AnalysisBase``: :meth:`run` loads the run (:meth:`load`), finds its
    fragments (:meth:`catalog`), sums them up (:meth:`summarise`), writes the
    tables (:meth:`write`) and, when asked, the figures and pictures. What
    each stage finds is in :attr:`results` (``run_info``, ``traj``, ``thermo``,
    ``catalog``, ``summary`` (a :class:`rundir.records.Summary`), ``derived``
    (a :class:`rundir.records.Derived`), ``checks``, ``out`` ...). See
    :func:`run_analysis` for the parameters and what is raised."""

    def __init__(self, run_dir, small_fraction=0.1, partial=False):
        self.run_dir = Path(run_dir)
        self.small_fraction = small_fraction
        self.partial = partial
        self.results = SimpleNamespace()

    def run(self, figures=True, pictures=False):
        self.load()
        self.catalog()
        self.summarise()
        self.write()
        if figures:
            self.draw_figures()
        else:
            for name in FIGURES:
                (self.results.out / name).unlink(missing_ok=True)
        if pictures:
            self.draw_pictures()
        if self.results.final:
            _remove_stale_partial(self.run_dir)
        return self

    def load(self):
        """run.json's state (refusing a run that is not final unless
        ``partial``), then the data file, the dumps, thermo and the break
        record, checked against each other."""
        run_dir, r = self.run_dir, self.results
        if run_dir.exists() and not run_dir.is_dir():
            raise RunFileError(run_dir, "not a directory: give the run directory")
        if not run_dir.is_dir():
            raise FileNotFoundError(f"{run_dir}: run directory is missing")
        run_info = r.run_info = _read_run_state(run_dir)
        state = r.state = run_info.get("state")
        final = r.final = state in FINAL_STATES
        if not final and not self.partial:
            raise RunNotFinal(run_dir, _not_final_problem(run_dir, run_info), state, run_info)

        data = r.data = read_data_file(run_dir / files.DATA_FILE) if (run_dir / files.DATA_FILE).exists() else None
        traj = r.traj = read_atom_dump(run_dir / files.ATOM_DUMP_FILE,
                                       type_masses=data.type_masses if data else None)
        r.thermo, r.thermo_path = _load_thermo(run_dir)
        r.breaks = read_breaks(run_dir / files.BREAKS_FILE) if (run_dir / files.BREAKS_FILE).exists() else None

        last_step = r.last_step = int(traj.steps[-1])
        bonds = r.bonds = read_bond_dump(run_dir / files.BOND_DUMP_FILE, steps={int(traj.steps[0]), last_step})
        run_steps = _count(run_info.get("steps"))
        if final and run_steps is not None and run_steps != last_step:
            raise RunFileError(traj.path, f"last snapshot is at step {last_step} but {files.RUN_JSON} says the run "
                                          f"has {run_info['steps']} steps (dump truncated?)")
        thermo_last = int(r.thermo["step"].iloc[-1]) if len(r.thermo) else None
        if final and run_steps is not None and thermo_last != run_steps:
            raise RunFileError(r.thermo_path, f"last row is at step {thermo_last} but {files.RUN_JSON} says the "
                                              f"run has {run_info['steps']} steps (another run's, or cut?)")
        # a run that is not final got at least as far as its last snapshot
        # (the run.json of a workflow that died says where it was before)
        r.steps = (run_steps if run_steps is not None else last_step) if final else max(run_steps or 0, last_step)
        try:
            r.final_bonds = bonds.at(last_step)
        except KeyError:
            raise RunFileError(bonds.path, f"no snapshot at step {last_step}, the last step of "
                                           f"{files.ATOM_DUMP_FILE}") from None
        _check_bond_ids(bonds.path, r.final_bonds, traj.ids, f"snapshot at step {last_step}")
        if data is not None:
            _check_bond_ids(run_dir / files.DATA_FILE, data.bonds, traj.ids, "Bonds section")
        return self

    def catalog(self):
        """The fragments of the last snapshot (:class:`FragmentAnalysis`)
        and the energies, each checked to be finite."""
        r = self.results
        traj = r.traj
        r.x, r.v = traj.frame(traj.n_frames - 1)
        r.info, r.derived = _element_info(self.run_dir, traj.types)
        info = r.info
        with np.errstate(all="ignore"):    # overflow is caught below
            r.fragments = FragmentAnalysis(traj.ids, traj.masses, r.x, r.v, r.final_bonds,
                                           volumes=None if info is None else info.volume,
                                           materials=None if info is None else info.materials,
                                           bodies=None if info is None else info.bodies).run()
        res = r.fragments.results
        cat = r.catalog = res.catalog
        total = res.total_mass
        # diameters are NaN without site volumes, a fragment that does not turn has an infinite period
        finite = cat.drop(columns=["diameter_m", "spin_period_s"])
        if (not np.all(np.isfinite(finite.to_numpy(dtype=np.float64))) or not math.isfinite(total)
                or np.isinf(cat["diameter_m"].to_numpy(dtype=np.float64)).any()
                or np.isnan(cat["spin_period_s"].to_numpy(dtype=np.float64)).any()):
            raise RunFileError(traj.path, f"snapshot at step {r.last_step}: masses, positions or velocities too "
                                          "large, the fragment catalog overflows (inf)")

        thermo = r.thermo
        row0 = thermo[thermo["step"] == 0]
        first = row0.iloc[0] if len(row0) else thermo.iloc[0]
        e0 = r.e0 = float(first["ke_J"] + first["pe_J"])
        ke_ratio = r.ke_ratio = float(thermo["ke_J"].iloc[-1] / e0) if e0 != 0 else None
        if not math.isfinite(e0) or (ke_ratio is not None and not math.isfinite(ke_ratio)):
            raise RunFileError(r.thermo_path, f"the energies overflow: E0 = ke + pe at the first row = {e0!r}, "
                                              f"final ke / E0 = {ke_ratio!r}")
        return self

    def summarise(self):
        """summary.json's and checks.json's contents (the run validated)."""
        run_dir, r = self.run_dir, self.results
        traj, data, bonds, cat, res = r.traj, r.data, r.bonds, r.catalog, r.fragments.results
        total = res.total_mass
        if data is not None:
            bonds_initial = data.n_bonds
        else:  # no data file: the bonds of the first snapshot
            try:
                bonds_initial = int(len(bonds.at(int(traj.steps[0]))))
            except KeyError:
                raise RunFileError(bonds.path, f"no snapshot at step {traj.steps[0]}, the first step of "
                                               f"{files.ATOM_DUMP_FILE}, and no {files.DATA_FILE} to count "
                                               "the initial bonds") from None
        r.fit, pl_entry = power_law_summary(cat, total, self.small_fraction)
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
            "kinetic_energy_ratio_final": r.ke_ratio,
            "bonds_initial": int(bonds_initial),
            "bonds_broken": int(bonds_initial - len(r.final_bonds)),
            "mass_power_law": pl_entry,
            "wall_time_s": (float(r.run_info["wall_time_s"]) if r.run_info.get("wall_time_s") is not None
                            else None),
            "steps": int(r.steps),
            **impact_summary(cat, r.derived),
            "future_contacts": _future_contacts(r.info, traj, r.fragments),
            "validation": validate_run(run_dir),
            "run_state": r.state,
            "final": bool(r.final),
        }
        assert list(summary) == SUMMARY_KEYS
        r.summary = Summary.from_document(_require_finite(summary, run_dir, files.SUMMARY_FILE),
                                          run_dir / files.SUMMARY_FILE)
        if not r.summary.validation["ok"]:
            warnings.warn(f"{run_dir}: " + "; ".join(r.summary.validation["failures"]), stacklevel=4)    # the caller of run_analysis

        p = res.momentum
        with np.errstate(all="ignore"):    # overflow is caught by the finiteness check
            p_scale = float(np.sum(traj.masses * np.linalg.norm(r.v - res.com_velocity, axis=1)))
        breaks = r.breaks
        r.checks = {
            "catalog_mass_kg": float(cat["mass_kg"].sum()),
            "input_mass_kg": float(traj.masses.sum()),
            # sum of M_F V_F over the catalog (centre-of-mass frame): zero up to round-off
            "catalog_momentum_kg_m_s": [float(c) for c in p],
            # sum of m_i |v_i| (centre-of-mass frame): the scale to compare it with
            "momentum_scale_kg_m_s": p_scale,
            # centre-of-mass velocity of the whole system in the dump's frame:
            # zero when the run started in the centre-of-mass frame and conserved momentum
            "dump_com_velocity_m_s": [float(c) for c in res.com_velocity],
            "final_step": r.last_step,
            "bonds_final": int(len(r.final_bonds)),
            "breaks_recorded": int(len(breaks)) if breaks is not None else None,
            "fragments_implied_by_breaks": (
                int(fragments_after_breaks(traj.ids, data.bonds, breaks[["id1", "id2"]].to_numpy()))
                if (breaks is not None and data is not None) else None),
            "run_state": r.state,
            "final": bool(r.final),
        }
        implied = r.checks["fragments_implied_by_breaks"]
        if implied is not None and implied != r.summary.n_fragments:
            warnings.warn(f"{run_dir}: the break record implies {implied} fragments, "
                          f"the surviving bonds give {r.summary.n_fragments}", stacklevel=4)    # the caller of run_analysis
        return self

    def write(self):
        """The tables: fragments.csv, summary.json, checks.json, the
        distributions and the labelled last snapshot (into ``DIR/partial/``,
        marked, for a run that is not final)."""
        run_dir, r = self.run_dir, self.results
        summary_text = r.summary.text()
        checks_text = _json_text(r.checks, run_dir, files.CHECKS_FILE)
        out = r.out = run_dir if r.final else run_dir / PARTIAL_DIR
        r.note = None if r.final else f"NOT FINAL ({r.state or 'no ' + files.RUN_JSON} at step {r.steps})"
        if not r.final:
            if out.is_symlink() or (out.exists() and not out.is_dir()):
                out.unlink()    # outputs stay inside the run directory
            out.mkdir(exist_ok=True)
        cat, traj = r.catalog, r.traj
        atomic_write_text(out / files.CATALOG_FILE,
                          cat.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
        atomic_write_text(out / files.SUMMARY_FILE, summary_text)
        atomic_write_text(out / files.CHECKS_FILE, checks_text)
        sizes_table, speed_table = size_distribution(cat), mass_above_speed(cat)
        atomic_write_text(out / files.SIZE_TABLE_FILE,
                          sizes_table.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
        atomic_write_text(out / files.MASS_SPEED_FILE,
                          speed_table.to_csv(index=False, float_format="%.9g", lineterminator="\n"))
        order = np.argsort(traj.ids)
        body_index = None
        if r.info is not None:    # molecule id = the body's index (1-based, derived.json's order)
            body_index = r.info.bodies[0][order] + 1
        write_labels(out, traj.ids[order], traj.types[order], traj.masses[order], body_index,
                     r.x[order], r.v[order], r.fragments.results.labels, r.last_step)
        return self

    def draw_figures(self):
        """fig_*.png and sheet.png (matplotlib, imported only here)."""
        r = self.results
        element_mass = float(np.mean(r.traj.masses))
        title = f"run {self.run_dir.resolve().name}: fragments at step {r.last_step}"
        with warnings.catch_warnings():
            # odd but finite data (an energy E0 of 0, all fragments at rest)
            # makes numpy and matplotlib warn; the figures are drawn all the same
            warnings.simplefilter("ignore", RuntimeWarning)
            with np.errstate(all="ignore"):
                from .figures import write_figures, write_sheet
                panels = {}
                write_figures(r.out, r.thermo, r.e0, r.catalog, r.fit, element_mass, note=r.note,
                              panels=panels)
                write_sheet(r.out / files.SHEET_FILE, title, r.summary, panels, note=r.note)
        return self

    def draw_pictures(self):
        """slices.png, snapshots.png and impact.gif."""
        r = self.results
        traj, thermo, run_info, info, x, out, note = (r.traj, r.thermo, r.run_info, r.info, r.x, r.out,
                                                      r.note)
        cat, derived = r.catalog, r.derived
        res = r.fragments.results
        from .pictures import (frame_positions, impact_plane, subsample, write_movie, write_slices,
                               write_snapshots)

        times = dict(zip(thermo["step"].astype(int).tolist(), thermo["time_s"].astype(float).tolist()))
        if run_info.get("dt") is not None:
            for s in traj.steps.tolist():
                times.setdefault(int(s), int(s) * float(run_info["dt"]))
        labels = res.labels
        sizes_of_label = cat["n_elements"].to_numpy()[labels - 1]
        order = np.argsort(traj.ids)
        materials = projectile = None
        thickness = 0.05 * float(np.ptp(x, axis=0).max())
        if info is not None:
            materials = (info.materials[0][order], info.materials[1])
            if info.projectile in info.bodies[1]:
                projectile = info.bodies[0][order] == info.bodies[1].index(info.projectile)
            thickness = 0.6 * float(np.cbrt(info.volume.max()))    # one lattice layer
        write_slices(out / files.SLICES_FILE, traj, traj.masses, labels, sizes_of_label, times, impact_plane(derived),
                     thickness, materials=materials, projectile=projectile, note=note)
        keep = subsample(traj.n_atoms)    # the 3-D views draw at most MAX_3D elements
        pos = frame_positions(traj, traj.masses, keep)
        write_snapshots(out / files.SNAPSHOTS_FILE, traj, pos, labels[keep], sizes_of_label[keep], times, note=note,
                        total=traj.n_atoms)
        write_movie(out / files.MOVIE_FILE, traj, pos, labels[keep], sizes_of_label[keep], times, note=note)
        return self
