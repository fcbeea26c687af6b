"""The member table and the per-point aggregate of a sweep: the one
definition of their columns, the row of one member, the statistics of a
point, and the distribution exponents fitted per member.

``members.csv`` / ``members.parquet``: one row per member, columns in the
order of :func:`member_columns`:

* ``name``, ``point``, ``member`` (index in the point);
* the sweep's parameters (one column per swept key, ``members`` when the
  member count varies; lists as JSON text);
* :data:`DERIVED_COLUMNS`: the member's ``seed`` and ``perturbation``, the
  masses, ``Q_J_kg = 0.5 m_p v^2 / M_t`` and the reduced-mass
  ``Q_R_J_kg = 0.5 mu v^2 / M_tot`` (Stewart & Leinhardt 2012, ``mu = m_p
  M_t / M_tot``), ``largest_over_target`` (largest fragment / target mass);
* every scalar of the member's ``summary.json``, nested keys joined by
  ``.`` (``mass_power_law.exponent``, ``validation.ok``; not the histogram
  ``n_by_size`` nor the fit's constant descriptions);
* :data:`DISTRIBUTION_COLUMNS`: the speed-mass exponent ``k`` of
  ``v ~ m^-k`` (:func:`speed_mass_fit`);
* :data:`STATUS_COLUMNS`: ``status`` (``done``, ``failed`` with ``error``,
  ``stopped`` with ``limit``, ``pending`` for a member not finished yet),
  ``member_wall_s`` (generate + LAMMPS + analysis), the engine and ranks.

``points.csv``: one row per point: its parameters, member counts by
status, ``complete``, and for every numeric statistic ``S`` of the members
that are ``done``: ``S.mean``, ``S.se`` (standard error of the mean,
``std/sqrt(n)``), ``S.std`` (spread, ddof 1), ``S.min``, ``S.max``.
"""
import csv
import io
import json
import math

import numpy as np
import pandas as pd

from rundir.atomic import atomic_write_bytes, atomic_write_text

from .. import reproducible as exact

__all__ = ["MARKER", "ID_COLUMNS", "DERIVED_COLUMNS", "DISTRIBUTION_COLUMNS",
           "STATUS_COLUMNS", "STATUSES", "STAT_SUFFIXES", "summary_scalars",
           "impact_energies", "speed_mass_fit", "member_row", "member_columns",
           "member_table", "aggregate", "write_tables", "param_text"]

#: Written last into a member's run directory: the member is finished.
MARKER = "member.json"
ID_COLUMNS = ("name", "point", "member")
DERIVED_COLUMNS = ("seed", "perturbation", "projectile_mass_kg", "target_mass_kg", "Q_J_kg",
                   "Q_R_J_kg", "largest_over_target")
DISTRIBUTION_COLUMNS = ("speed_mass_k", "speed_mass_k_err", "speed_mass_fragments")
STATUS_COLUMNS = ("status", "error", "limit", "member_wall_s", "engine", "ranks")
STATUSES = ("done", "failed", "stopped", "pending")
STAT_SUFFIXES = ("mean", "se", "std", "min", "max")
#: Entries of summary.json that are not per-run scalars.
SUMMARY_SKIP = ("n_by_size", "mass_power_law.form", "mass_power_law.method")
#: Columns that are not statistics of a point (identity, per-member settings).
_NOT_STATS = set(ID_COLUMNS) | {"seed", "ranks", "engine", "status", "error", "limit"}


def summary_scalars(summary):
    """Every scalar of ``summary.json`` as ``{dotted key: value}``, in order."""
    out = {}

    def walk(obj, prefix):
        for k, v in obj.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if key in SUMMARY_SKIP:
                continue
            if isinstance(v, dict):
                walk(v, key)
            elif v is None or isinstance(v, (bool, int, float, str)):
                out[key] = v
    walk(summary or {}, "")
    return out


_NO_IMPACT = dict(projectile_mass_kg=None, target_mass_kg=None, Q_J_kg=None, Q_R_J_kg=None)


def impact_energies(derived):
    """Masses and specific impact energies of a run from its derived.json
    dict (:func:`workflow.rundir.plan` derives them): ``Q`` its
    ``projectile_ke_per_target_mass`` (``0.5 m_p v^2 / M_t``), ``Q_R`` its
    ``reduced_ke`` (``0.5 mu v^2``) over ``M_tot = m_p + M_t``."""
    imp = (derived or {}).get("impact")
    if not imp:
        return dict(_NO_IMPACT)
    mp = float(derived["bodies"][imp["projectile"]]["mass"])
    mt = float(derived["bodies"][imp["target"]]["mass"])
    return dict(projectile_mass_kg=mp, target_mass_kg=mt,
                Q_J_kg=float(imp["projectile_ke_per_target_mass"]),
                Q_R_J_kg=float(imp["reduced_ke"]) / (mp + mt))


def speed_mass_fit(mass, speed, small_fraction=0.1, min_count=5):
    """The exponent ``k`` of ``v ~ m^-k`` over the fragments of a catalog:
    ordinary least squares of ``ln v`` on ``ln m`` over the moving
    fragments lighter than ``small_fraction`` of the total mass (the range
    of the mass power law; the large remnants are not on the trend).
    Returns ``(k, standard error, fragments used)``; ``k`` is NaN with fewer
    than ``min_count`` fragments or a single distinct mass."""
    mass = np.asarray(mass, float)
    speed = np.asarray(speed, float)
    use = (speed > 0) & (mass < small_fraction * mass.sum())
    n = int(use.sum())
    x, y = exact.log(mass[use]), exact.log(speed[use])
    if n < max(min_count, 3) or np.ptp(x) == 0:
        return math.nan, math.nan, n
    xm = x - x.mean()
    sxx = exact.dot(xm, xm)
    slope = exact.dot(xm, y - y.mean()) / sxx
    resid = y - y.mean() - slope * xm
    err = math.sqrt(exact.dot(resid, resid) / (n - 2) / sxx)
    return -slope, err, n


def param_text(value):
    """A parameter value for a table cell: lists as JSON text."""
    return json.dumps(value) if isinstance(value, (list, tuple, dict)) else value


def member_row(member, keys, status, derived=None, summary=None, catalog=None,
               error=None, limit=None, wall_s=None, engine=None, ranks=None):
    """The row of one member (a dict, JSON-able): see the module notes."""
    params = dict(member.params)
    row = {"name": member.name, "point": member.point, "member": member.index}
    for k in keys:
        row[k] = param_text(params.get(k))
    row["seed"] = member.seed
    row["perturbation"] = member.perturbation
    row.update(impact_energies(derived))
    lot = None
    if summary and derived and row["target_mass_kg"]:
        total = float(derived["system"]["mass"])
        lot = float(summary["largest_fraction"]) * total / row["target_mass_kg"]
    row["largest_over_target"] = lot
    for k, v in summary_scalars(summary).items():
        row[k] = v
    k = err = None
    n = 0
    if catalog is not None:
        k, err, n = speed_mass_fit(catalog["mass_kg"], catalog["speed_m_s"])
        k = None if math.isnan(k) else k
        err = None if math.isnan(err) else err
    row.update(speed_mass_k=k, speed_mass_k_err=err, speed_mass_fragments=n)
    row.update(status=status, error=error, limit=limit, member_wall_s=wall_s,
               engine=engine, ranks=ranks)
    return row


def member_columns(keys, summary_keys=()):
    """The columns of members.csv, in order."""
    return (list(ID_COLUMNS) + list(keys) + list(DERIVED_COLUMNS) + list(summary_keys)
            + list(DISTRIBUTION_COLUMNS) + list(STATUS_COLUMNS))


def member_table(spec, rows):
    """members.csv as a DataFrame: every member of ``spec`` in order, the
    finished from ``rows`` (name -> row), the others ``pending``."""
    summary_keys = []
    fixed = set(member_columns(spec.keys))
    for r in rows.values():
        summary_keys += [k for k in r if k not in fixed and k not in summary_keys]
    cols = member_columns(spec.keys, summary_keys)
    out = []
    for m in spec.members():
        r = rows.get(m.name) or member_row(m, spec.keys, "pending")
        out.append({c: r.get(c) for c in cols})
    return pd.DataFrame(out, columns=cols)


def _stat_columns(df):
    cols = []
    for c in df.columns:
        if c in _NOT_STATS:
            continue
        s = df[c]
        if s.dtype == bool or pd.api.types.is_numeric_dtype(s):
            cols.append(c)
        elif s.dtype == object and s.map(lambda v: v is None or isinstance(v, (bool, int, float))
                                         and not isinstance(v, str)).all() \
                and s.notna().any():
            cols.append(c)
    return cols


def aggregate(spec, table):
    """points.csv as a DataFrame (see the module notes).

    Vectorised over the statistics: one float matrix of the members' values
    (non-finite as missing), each point's done members a block of its rows.
    Per point and statistic with pandas it took 6.3 s for 100 points of 10
    members, which a sweep of 1,000 points rewrote every few seconds
    (docs/decisions.md 5.2.48)."""
    keys = list(spec.keys)
    stats = [c for c in _stat_columns(table.drop(columns=keys)) if c != "member"]
    values = np.empty((len(table), len(stats)))
    for j, c in enumerate(stats):
        values[:, j] = pd.to_numeric(table[c].astype(float), errors="coerce").to_numpy(float)
    finite = np.isfinite(values)
    status = table["status"].to_numpy(object)
    rows_of = table.groupby("point", sort=False).indices
    rows = []
    for p in spec.points:
        idx = rows_of.get(p.name, np.empty(0, int))
        st = status[idx]
        row = {"point": p.name}
        params = dict(p.params)
        for k in keys:
            row[k] = param_text(params.get(k))
        row["members"] = p.members
        for s in STATUSES:
            row[f"n_{s}"] = int(np.count_nonzero(st == s))
        row["complete"] = bool(row["n_pending"] == 0)
        done = idx[st == "done"]
        x, ok = values[done], finite[done]
        m = ok.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(ok, x, 0.0).sum(axis=0) / m
            dev = np.where(ok, x - mean, 0.0)
            std = np.sqrt((dev * dev).sum(axis=0) / (m - 1))
        std = np.where(m > 1, std, math.nan)
        lo = np.where(m > 0, np.where(ok, x, np.inf).min(axis=0, initial=np.inf), math.nan)
        hi = np.where(m > 0, np.where(ok, x, -np.inf).max(axis=0, initial=-np.inf), math.nan)
        mean = np.where(m > 0, mean, math.nan)
        se = np.where(m > 1, std / np.sqrt(np.maximum(m, 1)), math.nan)
        for j, c in enumerate(stats):
            row[f"{c}.mean"] = float(mean[j])
            row[f"{c}.se"] = float(se[j])
            row[f"{c}.std"] = float(std[j])
            row[f"{c}.min"] = float(lo[j])
            row[f"{c}.max"] = float(hi[j])
        row["n_used"] = len(done)
        rows.append(row)
    return pd.DataFrame(rows)


def _column_fields(series):
    """A column's CSV fields: floats as %.10g (NaN empty), bools True/False,
    integers as they are, anything else its text (None and NaN empty)."""
    values = series.to_numpy().tolist()
    if series.dtype == np.float64:
        return ["" if v != v else "%.10g" % v for v in values]
    if series.dtype == bool:
        return ["True" if v else "False" for v in values]
    if pd.api.types.is_integer_dtype(series.dtype):
        return [str(v) for v in values]
    return ["" if v is None or (isinstance(v, float) and v != v) else str(v) for v in values]


def _csv(df):
    """``df`` as CSV text, the bytes ``df.to_csv(index=False,
    float_format="%.10g")`` gives: the fields formatted a column at a time,
    then quoted and joined by the csv module as pandas does. 100,000
    members in 2.7 s instead of 8.1 s (docs/decisions.md 5.2.53)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([str(c) for c in df.columns])
    writer.writerows(zip(*(_column_fields(df[c]) for c in df.columns)))
    return buf.getvalue()


def write_tables(out, spec, table, points):
    """members.csv, members.parquet and points.csv in ``out``, atomically."""
    atomic_write_text(out / "members.csv", _csv(table))
    buf = io.BytesIO()
    pq = table.copy()
    for c in pq.columns:    # parquet wants one type per column
        if pq[c].dtype == object:
            kinds = {type(v) for v in pq[c] if v is not None}
            if len(kinds) > 1 or kinds & {list, dict}:
                pq[c] = pq[c].map(lambda v: None if v is None else str(v))
    pq.to_parquet(buf, index=False)
    atomic_write_bytes(out / "members.parquet", buf.getvalue())
    atomic_write_text(out / "points.csv", _csv(points))
