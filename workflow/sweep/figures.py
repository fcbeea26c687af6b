"""Figures of a sweep: the main statistics of the members, mean with its
standard error (error bars) and spread (light bars, one standard
deviation), against each swept axis and against the specific energy Q.

``fig_sweep_<key>.png``: against each swept key (one line per value of the
other keys); ``fig_sweep_Q.png``: against Q (log scale), when Q varies,
with the exponents of the mass distribution and of the speed-mass relation;
``fig_ensemble.png``: a sweep of one point, every member's value with the
mean and its standard error.
"""
import json
import math

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.figures import fixed_layout, set_log, set_title  # noqa: E402
from rundir.atomic import atomic_write_bytes  # noqa: E402

__all__ = ["MAIN_STATS", "write_figures"]

#: (column, label) of the statistics drawn.
MAIN_STATS = (
    ("largest_fraction", "largest fragment / total mass"),
    ("n_fragments", "fragments"),
    ("kinetic_energy_ratio_final", "final kinetic energy / E0"),
    ("median_speed_m_s", "median fragment speed (m/s)"),
    ("mass_power_law.exponent", "b of N(>=m) ~ m^-b"),
    ("speed_mass_k", "k of v ~ m^-k"),
)


def _save(fig, path):
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _numeric(values):
    try:
        return np.array([float(v) for v in values])
    except (TypeError, ValueError):
        return None


def _panel(ax, x, points, stat, label, xlabel, log=False, categories=None, color="C0",
           line_label=None):
    m = points[f"{stat}.mean"].to_numpy(float) if f"{stat}.mean" in points else None
    if m is None:
        ax.set_visible(False)
        return
    se = np.nan_to_num(points[f"{stat}.se"].to_numpy(float))
    sd = np.nan_to_num(points[f"{stat}.std"].to_numpy(float))
    ax.errorbar(x, m, yerr=sd, fmt="none", ecolor=color, alpha=0.25, elinewidth=6)
    ax.errorbar(x, m, yerr=se, fmt="o-", color=color, capsize=3, ms=4, label=line_label)
    ax.set_ylabel(label)
    ax.set_xlabel(xlabel)
    if log:
        set_log(ax, "x")
    if categories is not None:
        ax.set_xticks(range(len(categories)))
        ax.set_xticklabels(categories, rotation=20, fontsize=7)


def _grid(title, note):
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    fig.suptitle(title + (f"  --  {note}" if note else ""), fontsize=10,
                 color="firebrick" if note else "black")
    fixed_layout(fig, rows=2, cols=3, left=0.8, bottom=0.6, top=0.6, wgap=0.9, hgap=0.9)
    return fig, axes.ravel()


def _against(points, key, others, title, note, path, log=False):
    fig, axes = _grid(title, note)
    groups = [((), points)]
    if others:
        groups = list(points.groupby([points[o].map(str) for o in others], sort=False))
    for gi, (gkey, sub) in enumerate(groups):
        vals = list(sub[key])
        x = _numeric(vals)
        cats = None
        if x is None:
            cats = [str(v) for v in dict.fromkeys(map(str, points[key]))]
            x = np.array([cats.index(str(v)) for v in vals], float)
        order = np.argsort(x, kind="stable")
        sub = sub.iloc[order]
        x = x[order]
        lab = (", ".join(f"{o} = {v}" for o, v in zip(others, gkey if isinstance(gkey, tuple)
                                                       else (gkey,))) if others else None)
        for ax, (stat, label) in zip(axes, MAIN_STATS):
            _panel(ax, x, sub, stat, label, key, log=log, categories=cats, color=f"C{gi % 10}",
                   line_label=lab)
    if others:
        axes[0].legend(fontsize=7)
    _save(fig, path)


def _ensemble(table, points, title, note, path):
    fig, axes = _grid(title, note)
    done = table[table["status"] == "done"]
    for ax, (stat, label) in zip(axes, MAIN_STATS):
        if stat not in done:
            ax.set_visible(False)
            continue
        y = done[stat].astype(float).to_numpy()
        ax.plot(np.arange(len(y)), y, "o", color="C0", ms=5)
        mean, se = points[f"{stat}.mean"].iloc[0], points[f"{stat}.se"].iloc[0]
        if math.isfinite(mean):
            ax.axhline(mean, color="k", lw=1)
            if math.isfinite(se):
                ax.axhspan(mean - se, mean + se, color="k", alpha=0.12)
        ax.set_xlabel("member")
        ax.set_ylabel(label)
        set_title(ax, f"mean {mean:.4g} +- {se:.2g} (SE)" if math.isfinite(se) else "", fontsize=8)
    _save(fig, path)


def write_figures(out, spec, table, points, note=None):
    """Write the figures of a sweep into ``out``; returns their names."""
    title = spec.title or "sweep"
    names = []
    keys = [k for k in spec.keys if points[k].map(lambda v: json.dumps(v, default=str)).nunique() > 1]
    if len(points) == 1:
        _ensemble(table, points, title, note, out / "fig_ensemble.png")
        names.append("fig_ensemble.png")
    for key in keys:
        name = f"fig_sweep_{key.replace('.', '_')}.png"
        _against(points, key, [k for k in keys if k != key], title, note, out / name)
        names.append(name)
    q = points.get("Q_J_kg.mean")
    if q is not None and np.isfinite(q.to_numpy(float)).sum() > 1 and q.nunique() > 1:
        pts = points.assign(Q_J_kg=q)
        _against(pts, "Q_J_kg", [], title + ": against Q = 0.5 m_p v^2 / M_t (J/kg)", note,
                 out / "fig_sweep_Q.png", log=True)
        names.append("fig_sweep_Q.png")
    return names


def write_qstar_figure(path, result, points, points_r):
    """fig_qstar.png: the largest fraction against Q/Q* (left: of the target
    mass, the search's criterion; right: of the total mass against
    Q_R/Q*_RD, with Stewart & Leinhardt's universal law)."""
    from ..laws import universal_law
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    note = "" if result.get("final") else "  --  NOT FINAL: " + str(result.get("reason", ""))
    fig.suptitle("Q* search: " + result.get("axis", "") + note, fontsize=10,
                 color="black" if result.get("final") else "firebrick")
    for ax, pts, qs, lo, hi, ylab, xlab, law in (
            (a1, points, result.get("qstar_J_kg"), result.get("ci_low_J_kg"),
             result.get("ci_high_J_kg"), "largest fragment / target mass", "Q / Q*", False),
            (a2, points_r, result.get("qstar_R_J_kg"), result.get("ci_R_low_J_kg"),
             result.get("ci_R_high_J_kg"), "largest fragment / total mass", "Q_R / Q*_RD", True)):
        scale = qs if qs else 1.0
        for p in pts:
            if len(p.values):
                ax.plot(np.full(len(p.values), p.q / scale), p.values, ".", color="0.6", ms=4)
                se = np.std(p.values, ddof=1) / math.sqrt(len(p.values)) if len(p.values) > 1 else 0
                ax.errorbar(p.q / scale, p.mean, yerr=se, fmt="o", color="C0", capsize=3)
        fit = result.get("fit") or {}
        mono = (fit.get("R") or {} if law else fit).get("monotone_mean") or {}
        curve = sorted((p.q, mono[p.name]) for p in pts if p.name in mono)
        if curve:
            cq, cf = zip(*curve)
            ax.plot(np.array(cq) / scale, cf, "-", color="C1", lw=1,
                    label="isotonic mean (interpolated in ln Q)")
        if qs:
            ax.axvline(1.0, color="k", lw=0.8)
            if lo and hi:
                ax.axvspan(lo / scale, hi / scale, color="C1", alpha=0.2,
                           label=f"95 % interval {lo:.3g} - {hi:.3g} J/kg")
            set_title(ax, f"{'Q*' if not law else 'Q*_RD'} = {qs:.4g} J/kg", fontsize=9)
        if law:
            x = np.linspace(0.05, 3.0, 200)
            ax.plot(x, universal_law(x), "k--", lw=1,
                    label="Stewart & Leinhardt (2009): -0.5 (Q_R/Q*_RD - 1) + 0.5")
        ax.axhline(0.5, color="0.5", lw=0.6, ls=":")
        set_log(ax, "x")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(xlab + ("" if qs else " (no Q*: J/kg)"))
        ax.set_ylabel(ylab)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower left")
    fixed_layout(fig, cols=2, note=True)     # room for the suptitle
    _save(fig, path)


def write_qstar_comparison(path, searches, title=""):
    """One figure of several Q* searches: the members' mean largest
    fraction of the target against Q, each with its Q* and interval.
    ``searches``: ``[(label, qstar.json dict)]``."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for i, (label, r) in enumerate(searches):
        pts = sorted(r["points"], key=lambda p: p["Q_J_kg"])
        q = np.array([p["Q_J_kg"] for p in pts])
        m = np.array([p["largest_over_target_mean"] for p in pts], float)
        se = np.array([p["largest_over_target_se"] or 0.0 for p in pts], float)
        qs = r.get("qstar_J_kg")
        ax.errorbar(q, m, yerr=se, fmt="o-", ms=4, capsize=2, color=f"C{i}",
                    label=f"{label}: Q* = {qs:.3g} J/kg" if qs else f"{label}: no Q*")
        if qs:
            ax.axvline(qs, color=f"C{i}", lw=0.8, ls="--")
    ax.axhline(0.5, color="0.5", lw=0.6, ls=":")
    set_log(ax, "x")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("Q = 0.5 m_p v^2 / M_t (J/kg)")
    ax.set_ylabel("largest fragment / target mass (mean of 4)")
    set_title(ax, title, fontsize=9)
    ax.legend(fontsize=7)
    fixed_layout(fig)
    _save(fig, path)
