"""The member table and the per-point aggregate of a sweep: the one
definition of their columns, the row of one member, the statistics of a
point, and the distribution exponents fitted per member.

``members.csv`` (and ``members.parquet``, written at the end of a call):
one row per member, columns in the order of :func:`member_columns`:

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

:class:`Tables` keeps both up to date as members finish; a cell is
written by :func:`cell_text`.
"""
from collections import Counter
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
           "member_table", "aggregate", "Tables", "cell_text", "write_parquet", "param_text"]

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
    (a :class:`rundir.records.Derived`, as :func:`workflow.rundir.plan`
    derives it): ``Q`` its ``projectile_ke_per_target_mass``
    (``0.5 m_p v^2 / M_t``), ``Q_R`` its ``reduced_ke`` (``0.5 mu v^2``)
    over ``M_tot = m_p + M_t``."""
    imp = derived.impact if derived is not None else None
    if imp is None:
        return dict(_NO_IMPACT)
    mp, mt = derived.body_mass(imp.projectile), derived.body_mass(imp.target)
    return dict(projectile_mass_kg=mp, target_mass_kg=mt,
                Q_J_kg=imp.projectile_ke_per_target_mass,
                Q_R_J_kg=imp.reduced_ke / (mp + mt) if imp.reduced_ke is not None else None)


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
    scalars = summary_scalars(summary)
    lot = None
    if (scalars.get("largest_fraction") is not None and row["target_mass_kg"]
            and derived.system is not None and derived.system.mass is not None):
        lot = float(scalars["largest_fraction"]) * derived.system.mass / row["target_mass_kg"]
    row["largest_over_target"] = lot
    row.update(scalars)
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


def _float_text(value):
    return "" if value != value else "%.10g" % value


#: How a cell of each type is written (the rest as str, None empty).
_CELL = {type(None): lambda v: "", bool: lambda v: "True" if v else "False",
         np.bool_: lambda v: "True" if v else "False", float: _float_text,
         np.float64: _float_text, int: str, str: str}


def cell_text(value):
    """One CSV field of a table, by the value's type: floats as %.10g (NaN
    empty), bools ``True``/``False``, integers as they are, None empty,
    anything else its text. The text pandas' ``to_csv(float_format=
    "%.10g")`` gives for the tables' columns (each of one type, with None for
    missing); pandas, which formats by the column's type, differs for a
    float in a column with text or bools (its repr) and for an integer of
    11 or more digits in a column with missing values (%.10g of it)."""
    how = _CELL.get(type(value))
    if how is None:
        how = _float_text if isinstance(value, float) else str
    return how(value)


class _Echo:
    """A file whose write returns what it is given: ``csv.writer`` over it
    returns each row's line."""
    @staticmethod
    def write(text):
        return text


_LINE = csv.writer(_Echo(), lineterminator="\n")


def _csv_lines(rows):
    """The CSV lines (with their newline) of ``rows``, lists of fields,
    quoted and joined by the csv module as pandas does."""
    return [_LINE.writerow(fields) for fields in rows]


_NUMBER_TYPES = frozenset((type(None), bool, int, float, np.bool_, np.float64, np.int64))


def _is_number(value):
    return type(value) in _NUMBER_TYPES or isinstance(value, (int, float, np.bool_, np.integer))


def _kinds(row):
    """The keys of ``row`` with a value, and those whose value is no number."""
    valued = {k for k, v in row.items() if v is not None}
    return valued, {k for k in valued if not _is_number(row[k])}


def _point_statistics(x, ok):
    """mean, se, std, min, max of each column of ``x`` (members x
    statistics) over its entries where ``ok``: NaN where too few."""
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
    return mean, se, std, lo, hi


class Tables:
    """members.csv and points.csv of a study, kept up to date a member at
    a time (:meth:`add`), so that a rewrite joins text already made.

    A finished member's line is formatted once, when it arrives; a pending
    member's line the first time the table is written. A point's row of
    statistics is computed again only when one of its members arrived.
    Every line is formatted again only when the columns change: a member
    brings a summary key none before had, or a column of numbers gets a
    text value (a statistic no more). At 100,000 members the rewrite took
    10.5 s when it rebuilt the tables in pandas (docs/decisions.md 5.2.54).

    Columns: :func:`member_columns` with the summary keys in the order the
    rows first brought them; statistics: the columns other than identity,
    parameters and per-member settings whose every value is a number, a
    bool or None, and at least one is not None."""

    def __init__(self, spec, rows=None):
        self.rows = {}              # name -> row of a finished member
        self._summary_keys = []     # in the order the rows first brought them
        self._text_in = Counter()   # column -> rows where it is not a number
        self._valued = Counter()    # column -> rows where it is not None
        self._columns = None
        self._line = {}             # name -> members.csv line, finished and pending
        self._point_line = {}       # point name -> (points.csv row, its line)
        self._stats = None          # statistics' columns the point rows were made with
        self.set_spec(spec)
        for row in (rows or {}).values():
            self.add(row)

    # ---- members
    def set_spec(self, spec):
        """Go on with ``spec`` (a Q* search adds points as it goes)."""
        self.spec = spec
        self._members = spec.members()
        self._point_of = {m.name: m.point for m in self._members}
        self._by_point = {}
        for m in self._members:
            self._by_point.setdefault(m.point, []).append(m.name)
        self._fixed = set(member_columns(spec.keys))
        self._pending_kind = None   # _kinds() of a pending row
        self._point_line = {}
        self._set_summary_keys(self._summary_keys)

    def _set_summary_keys(self, keys):
        """The summary columns ``keys``: every line made again if they changed."""
        keys = [k for k in keys if k not in self._fixed]
        columns = member_columns(self.spec.keys, keys)
        self._summary_keys, self._summary_set = keys, set(keys)
        if columns != self._columns:
            self._columns, self._line = columns, {}

    def add(self, row):
        """Record a finished member's row (it replaces an earlier one)."""
        name = row["name"]
        old = self.rows.get(name)
        self.rows[name] = row
        if old is not None:
            # as member_table orders them: by the rows' order, the row in
            # the place of the one it replaces, its keys no more if gone
            self._count(old, -1)
            keys = []
            for r in self.rows.values():
                keys += [k for k in r if k not in self._fixed and k not in keys]
            self._set_summary_keys(keys)
        else:
            new = [k for k in row if k not in self._fixed and k not in self._summary_set]
            if new:
                self._set_summary_keys(self._summary_keys + new)
        self._count(row, +1)
        self._line[name] = self._format(row)
        self._point_line.pop(self._point_of.get(name, row.get("point")), None)

    def _count(self, row, sign):
        valued, text = _kinds(row)
        for k in valued:
            self._valued[k] += sign
        for k in text:
            self._text_in[k] += sign

    def _fields(self, row):
        get = row.get
        return [cell_text(get(c)) for c in self._columns]

    def _format(self, row):
        return _LINE.writerow(self._fields(row))

    def _unformatted(self):
        """The rows whose line is not made yet (pending members, or every
        member after the columns changed)."""
        return [self.rows.get(m.name) or member_row(m, self.spec.keys, "pending")
                for m in self._members if m.name not in self._line]

    def members_csv(self):
        """members.csv's text: every member of the spec in order."""
        todo = self._unformatted()
        self._line.update(zip((r["name"] for r in todo), _csv_lines(map(self._fields, todo))))
        head = _LINE.writerow(self._columns)
        return head + "".join(self._line[m.name] for m in self._members)

    def frame(self):
        """members.csv as a DataFrame (figures, members.parquet)."""
        return member_table(self.spec, self.rows)

    # ---- points
    def stat_columns(self):
        """The columns of members.csv that points.csv gives statistics of."""
        text = {c for c, n in self._text_in.items() if n}
        valued = {c for c, n in self._valued.items() if n}
        if any(m.name not in self.rows for m in self._members):
            if self._pending_kind is None:     # alike in every pending member
                m = next(m for m in self._members if m.name not in self.rows)
                self._pending_kind = _kinds(member_row(m, self.spec.keys, "pending"))
            valued |= self._pending_kind[0]
            text |= self._pending_kind[1]
        skip = _NOT_STATS | set(self.spec.keys) | {"member"}
        return [c for c in self._columns if c not in skip and c in valued and c not in text]

    def _points(self):
        """(row, line) of every point of points.csv, each point's made again
        only when one of its members arrived since, or the statistics'
        columns changed."""
        stats = self.stat_columns()
        if stats != self._stats:
            self._stats, self._point_line = stats, {}
        keys = list(self.spec.keys)
        out = []
        for p in self.spec.points:
            made = self._point_line.get(p.name)
            if made is None:
                row = self._make_point_row(p, keys, stats)
                made = self._point_line[p.name] = (row, _LINE.writerow([cell_text(v) for v in
                                                                       row.values()]))
            out.append(made)
        return out

    def points_rows(self):
        """points.csv's rows (dicts)."""
        return [row for row, _ in self._points()]

    def _make_point_row(self, point, keys, stats):
        names = self._by_point.get(point.name, [])
        status = [self.rows[n]["status"] if n in self.rows else "pending" for n in names]
        row = {"point": point.name}
        params = dict(point.params)
        for k in keys:
            row[k] = param_text(params.get(k))
        row["members"] = point.members
        for s in STATUSES:
            row[f"n_{s}"] = status.count(s)
        row["complete"] = row["n_pending"] == 0
        done = [self.rows[n] for n, s in zip(names, status) if s == "done"]
        x = np.array([[math.nan if r.get(c) is None else float(r[c]) for c in stats]
                      for r in done], float).reshape(len(done), len(stats))
        for j, values in enumerate(zip(*_point_statistics(x, np.isfinite(x)))):
            for suffix, v in zip(STAT_SUFFIXES, values):
                row[f"{stats[j]}.{suffix}"] = float(v)
        row["n_used"] = len(done)
        return row

    def points_csv(self):
        """points.csv's text."""
        made = self._points()
        head = _LINE.writerow(list(made[0][0]) if made else [])
        return head + "".join(line for _, line in made)

    def points_frame(self):
        """points.csv as a DataFrame."""
        return pd.DataFrame(self.points_rows())

    def write(self, out):
        """members.csv and points.csv in ``out``, atomically."""
        atomic_write_text(out / "members.csv", self.members_csv())
        atomic_write_text(out / "points.csv", self.points_csv())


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


def aggregate(spec, rows):
    """points.csv as a DataFrame (see the module notes) of the finished
    members ``rows`` (name -> row)."""
    return Tables(spec, rows).points_frame()


def write_parquet(path, table):
    """members.parquet of the DataFrame ``table``, atomically."""
    buf = io.BytesIO()
    pq = table.copy()
    for c in pq.columns:    # parquet wants one type per column
        if pq[c].dtype == object:
            kinds = {type(v) for v in pq[c] if v is not None}
            if len(kinds) > 1 or kinds & {list, dict}:
                pq[c] = pq[c].map(lambda v: None if v is None else str(v))
    pq.to_parquet(buf, index=False)
    atomic_write_bytes(path, buf.getvalue())
