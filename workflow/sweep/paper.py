"""An ensemble beside a single run of the same scene (``python -m workflow
ensemble ... --compare RUN_DIR``; ``make paper``).

Writes into the ensemble's directory:

``comparison.csv`` / ``comparison.json``
    For each main statistic: the single run's value, the ensemble's mean,
    standard error, spread (standard deviation), minimum and maximum, the
    members used, and how many spreads the single run is from the mean.
``sheet_ensemble.png``
    The single run's sheet (its ``sheet.png``) above the members' values
    of each statistic with the ensemble mean, its standard error and the
    single run marked.
"""
import io
import json
import math

import numpy as np
import pandas as pd

from rundir import files
from rundir.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from analysis.figures import fixed_layout, set_title

from .figures import MAIN_STATS
from .table import summary_scalars

__all__ = ["compare_with_single", "COMPARISON_COLUMNS"]

COMPARISON_COLUMNS = ("statistic", "label", "single", "mean", "se", "std", "min", "max", "n",
                      "single_minus_mean_over_std")


def _f(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def compare_with_single(study, run_dir):
    """The comparison files of the ensemble ``study`` with the single run
    in ``run_dir`` (its summary.json); returns the table."""
    from rundir import RunDir
    run = RunDir(run_dir)
    try:
        single = summary_scalars(run.summary().as_document())
    except FileNotFoundError:
        print(f"--compare {run_dir}: no summary (the run is not analysed); skipped")
        return None
    table = pd.read_csv(study.out / "members.csv")
    points = pd.read_csv(study.out / "points.csv")
    done = table[table["status"] == "done"]
    rows = []
    for stat, label in MAIN_STATS:
        if f"{stat}.mean" not in points:
            continue
        p = points.iloc[0]
        s = single.get(stat)
        if stat == "speed_mass_k":
            from .table import speed_mass_fit
            cat = run.catalog()
            s = speed_mass_fit(cat["mass_kg"], cat["speed_m_s"])[0]
        std = p[f"{stat}.std"]
        rows.append(dict(statistic=stat, label=label, single=_f(None if s is None else float(s)),
                         mean=_f(p[f"{stat}.mean"]), se=_f(p[f"{stat}.se"]), std=_f(std),
                         min=_f(p[f"{stat}.min"]), max=_f(p[f"{stat}.max"]),
                         n=int(done[stat].notna().sum()) if stat in done else 0,
                         single_minus_mean_over_std=_f((float(s) - p[f"{stat}.mean"]) / std)
                         if s is not None and std and math.isfinite(std) else None))
    df = pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
    atomic_write_text(study.out / "comparison.csv",
                      df.to_csv(index=False, float_format="%.6g", lineterminator="\n"))
    atomic_write_json(study.out / "comparison.json", dict(
        single_run=str(run_dir), ensemble=str(study.out), members=int(len(table)),
        members_done=int(len(done)), rows=json.loads(df.to_json(orient="records"))))
    _sheet(study.out / "sheet_ensemble.png", run.path / files.SHEET_FILE, done, df, study.spec.title)
    return df


def _sheet(path, single_sheet, done, df, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    has_sheet = single_sheet.is_file()
    fig = plt.figure(figsize=(13, 15 if has_sheet else 7.5))
    gs = fig.add_gridspec(3 if has_sheet else 2, 3,
                          height_ratios=[2.2, 1, 1] if has_sheet else None)
    if has_sheet:
        ax = fig.add_subplot(gs[0, :])
        ax.imshow(plt.imread(single_sheet))
        ax.axis("off")
        set_title(ax, "single run (seed of the scene, no perturbation)", fontsize=10)
    first = 1 if has_sheet else 0
    for i, row in enumerate(df.itertuples()):
        r, c = divmod(i, 3)
        ax = fig.add_subplot(gs[first + r, c])
        y = done[row.statistic].astype(float).to_numpy() if row.statistic in done else np.array([])
        ax.plot(np.arange(len(y)), y, "o", color="C0", ms=5, label="members")
        if row.mean is not None:
            ax.axhline(row.mean, color="k", lw=1, label="ensemble mean")
            if row.se is not None:
                ax.axhspan(row.mean - row.se, row.mean + row.se, color="k", alpha=0.12,
                           label="standard error")
        if row.single is not None:
            ax.axhline(row.single, color="C3", lw=1.5, ls="--", label="single run")
        ax.set_xlabel("member")
        ax.set_ylabel(row.label, fontsize=8)
        se = f" +- {row.se:.2g}" if row.se is not None else ""
        sd = f", spread {row.std:.2g}" if row.std is not None else ""
        single = f"{row.single:.4g}" if row.single is not None else "-"
        set_title(ax, f"ensemble {row.mean:.4g}{se}{sd}; single {single}", fontsize=8)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle(f"{title or 'ensemble'}: {len(done)} members beside the single run", fontsize=11)
    fixed_layout(fig, rows=3 if has_sheet else 2, cols=3, left=0.8, wgap=0.9, hgap=0.9, note=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
