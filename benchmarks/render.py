"""The one renderer: benchmark records (``docs/bench/NAME.json``) into the
marked sections of ``docs/benchmarks.md``, their figures, and the generated
block of numbers in the README.

    python -m benchmarks render [--records DIR] [--out FILE] [--readme FILE]

Each section sits between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``
(:data:`SECTIONS`: record name -> marker name); everything outside the
markers is left as it is. Every number shown is computed here from the
records: the measurements keep the raw runs (every repeat), the renderer
takes minima, medians, ratios and fits.
"""
import json
import math
from pathlib import Path
import statistics

import numpy as np

from analysis.figures import fixed_layout, set_log
from rundir import files
from rundir.atomic import atomic_write_text

from .accuracy import OBS, default_numerics, is_default
from .common import REPRODUCIBLE_GENERATION, RECORDS, RECORDS_WITH_FRAGMENTS, REPO, measured, read_record, stamp_line
from .bodies import section as bodies_section
from .sweep import section as sweep_section
from .analysis_cost import section as analysis_section
from .reproducibility import section as reproducibility_section
from .scaling import Point
from .stress import BASE as STRESS_BASE
from .styles import Block, Case

#: Record name -> section marker, in the order of docs/benchmarks.md.
SECTIONS = {"styles": "bench-styles", "stress": "stress", "accuracy": "accuracy",
            "scaling": "scaling", "impact": "impact", "sorting": "sorting", "hardcore": "hardcore",
            "balance": "balance", "record-cost": "record-cost", "reproducibility": "reproducibility",
            "bodies": "bodies", "sweep": "sweep", "analysis": "analysis"}
README_BLOCK = "bench-summary"
SOURCE_S_PER_ELEMENT_STEP = 4e-4     # docs/model.md sec. 3: Pentium 166 MHz
TARGET_RATIO, AIM_RATIO, TARGET_SPEEDUP_GAP = 1.3, 1.1, 0.10   # issue 2 item 6
TARGET_EFFICIENCY = 0.80      # 2-rank parallel efficiency, from 1e5 elements up (issue 5)
EFFICIENCY_FROM = 1e5 * 0.9   # "from 1e5 elements up" (46^3 = 97,336 counts)
LINEAR_TOLERANCE = 0.25       # increments of bytes/element agree within 25 %
#: lbar / l0 of the stress matrix's material (the weakening thresholds)
LBAR = STRESS_BASE["materials"]["al"]["lbar_over_l0"]
DOC_TITLE = ("# Benchmarks\n\nEach section is rendered by `python -m benchmarks render` from the "
             "records in `docs/bench/`, which its `make` target writes; do not edit by hand.\n")


def _ok(flag):
    return "**met**" if flag else "**missed**"


def _material(ref):
    """The block's material and contact, from a record's ``reference``."""
    return (f"l0 = {ref['l0']:g} m, m = {ref['m']:g} kg, k = {ref['k']:g} N/m, lbar = "
            f"{ref['lbar'] / ref['l0']:g} l0, tau = {ref['tau']:g} s, f = {ref['f']:g}, "
            f"d = 2 r0 = {ref['d']:g} m, eta = {ref['eta']:g}")


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


# ==== styles and scaling: the runs of a case, summarised

def _summary(runs, per=None):
    """Per case (the runs' ``case``): loop times by repeat, their minimum
    (the least disturbed run on a shared machine) and median, section times
    (medians, and those of the fastest repeat), memory, bonds broken and
    contacts at the end, the machine's other work. ``per(case)``: divide
    the times by it (elements x steps)."""
    by = {}
    for rec in runs:
        by.setdefault(rec["case"], []).append(rec)
    out = {}
    for case, recs in by.items():
        k = per(case) if per else 1
        loops = {r["repeat"]: r["loop_time"] / k for r in recs}
        best = min(recs, key=lambda r: r["loop_time"])
        cpus = [r["loop_time"] * r["cpu_percent"] / 100 for r in recs if r["cpu_percent"] is not None]
        out[case] = dict(
            by_repeat=loops, min=min(loops.values()), median=statistics.median(loops.values()),
            cpu_min=min(cpus) if cpus else float("nan"),
            cpu=min(r["cpu_percent"] or 0 for r in recs),
            sections={n: statistics.median(r["sections"].get(n, 0.0) for r in recs) / k
                      for n in recs[0]["sections"]},
            sections_best={n: t / k for n, t in best["sections"].items()},
            natoms=recs[0]["natoms"], nsteps=recs[0]["nsteps"],
            memory_mb=max(r["memory_mb"] or 0 for r in recs),
            rss=max(r["rss_bytes"] or 0 for r in recs), rss_sum=max(r["rss_sum_bytes"] or 0 for r in recs),
            builds=statistics.median(r["neighbor_builds"] or 0 for r in recs),
            bonds0=recs[0]["bonds0"], broken=statistics.median(r["bonds0"] - r["bonds"] for r in recs),
            contacts=statistics.median(r["contacts"] for r in recs),
            load=[r["load1"] for r in recs], foreign_best=best["foreign"],
            foreign={r["repeat"]: r["foreign"] for r in recs})
    return out


def _paired_ratio(a, b):
    """Median over repeats of a's loop time over b's in the same repeat."""
    common = sorted(set(a["by_repeat"]) & set(b["by_repeat"]))
    return statistics.median(a["by_repeat"][r] / b["by_repeat"][r] for r in common)


def _styles_find(summary, label, kind="quiet", ranks=1):
    for case, s in summary.items():
        if case.label == label and case.kind == kind and case.ranks == ranks:
            return case, s
    return None, None


def _styles_baseline(summary, case):
    """The stock run ``case`` is compared with: same scene, ranks and skin."""
    for c, s in summary.items():
        if (c.styles == "stock" and c.kind == case.kind and c.ranks == case.ranks
                and c.skin_over_l0 == case.skin_over_l0):
            return c, s
    return None, None


def _styles_verdicts(summary, ranks):
    """The numbers the targets are about, as a dict."""
    v = {}
    one = ranks[0]
    _, new1 = _styles_find(summary, "new", ranks=one)
    _, st1 = _styles_find(summary, "stock", ranks=one)
    v["ratio_min"] = new1["min"] / st1["min"]
    v["ratio_median"] = new1["median"] / st1["median"]
    v["ratio_paired"] = _paired_ratio(new1, st1)
    v["ratio_cpu"] = new1["cpu_min"] / st1["cpu_min"]
    for label, key in (("new, tau = 0", "tau0"), ("new, f = 0.9", "f09"),
                       ("stock + soft", "soft")):
        _, s = _styles_find(summary, label, ranks=one)
        if s:
            v[f"{key}_ratio_min"] = s["min"] / st1["min"]
            v[f"{key}_ratio_median"] = s["median"] / st1["median"]
    _, sk = _styles_find(summary, "new, skin 0.05 l0", ranks=one)
    _, sks = _styles_find(summary, "stock, skin 0.05 l0", ranks=one)
    if sk and sks:
        v["skin_ratio_min"] = sk["min"] / sks["min"]
        v["skin_ratio_median"] = sk["median"] / sks["median"]
        v["skin_pair"] = sk["sections"].get("Pair", 0.0)
    v["speedup"] = {}
    for r in ranks[1:]:
        _, newr = _styles_find(summary, "new", ranks=r)
        _, str_ = _styles_find(summary, "stock", ranks=r)
        s_new, s_st = new1["min"] / newr["min"], st1["min"] / str_["min"]
        s_new_med, s_st_med = new1["median"] / newr["median"], st1["median"] / str_["median"]
        v["speedup"][r] = dict(new=s_new, stock=s_st, gap=s_new / s_st - 1,
                               new_median=s_new_med, stock_median=s_st_med,
                               gap_median=s_new_med / s_st_med - 1,
                               ratio_min=newr["min"] / str_["min"])
    v["per_element_step"] = new1["min"] / (new1["natoms"] * new1["nsteps"])
    v["stock_per_element_step"] = st1["min"] / (st1["natoms"] * st1["nsteps"])
    _, hn = _styles_find(summary, "new", "hot", one)
    _, hs = _styles_find(summary, "stock", "hot", one)
    if hn and hs:
        v["hot_ratio_min"] = hn["min"] / hs["min"]
        v["hot_ratio_median"] = hn["median"] / hs["median"]
    return v


# ---------------------------------------------------------------- report

def _styles_intro(block, ref, stamp, repeats, command):
    """The heading, how the runs were timed, and the scenes."""
    natoms, nbonds = block.n ** 3, 3 * block.n ** 2 * (block.n - 1)
    L = []
    L.append("## Styles against stock LAMMPS (`make bench-styles`)")
    L.append("")
    L.append(stamp_line(stamp) + f" Command: `{command}`; {repeats} repeats of every "
             "case, interleaved (each repeat runs all cases, alternate repeats in "
             "reverse order). Times are LAMMPS's \"Loop time\" of the timed run; "
             "ratios use the minimum over repeats (the least disturbed run on a "
             "shared machine), with medians alongside. \"Loop CPU\" is the loop time "
             "times LAMMPS's \"% CPU use\": the time the rank actually ran, which "
             "discounts descheduling by other jobs (on 2 ranks a waiting rank spins "
             "and is counted).")
    L.append("")
    L.append(f"**Scene.** A {block.n} x {block.n} x {block.n} simple-cubic block "
             f"({natoms:,} elements, {nbonds:,} bonds), {_material(ref)}; {block.steps} steps "
             f"of dt = {ref['dt']:.4g} s (the project's rule for the reference impact: vmax = "
             f"{ref['vmax']:g} m/s, omega dt = {ref['w0_dt']:.3g}); neighbour skin "
             f"{ref['skin']:.4g} m (bin, checked every step), ghost cut-off {ref['comm']:.4g} m, "
             "`special_bonds lj/coul 1 1 1`, `comm_modify vel yes`, newton on, "
             "open shrink-wrapped box. The stock baseline is `bond_style harmonic` "
             "(K = k/2) + `pair_style zero` with cut-off d; everything else is "
             "identical. The new styles write their break record to a file, as "
             "in the project's runs.")
    L.append("")
    L.append(f"*quiet* (the target's scene): elements displaced at random by up to "
             f"{block.displace_over_l0:g} l0 per component, at rest, so bonds stretch "
             "to at most a quarter of the breakup strain: no bond breaks, no contact "
             "forms, and the run measures the styles' per-step overhead. *hot*: "
             f"velocities uniform per component with r.m.s. {block.sigma:g} m/s "
             "(from a hash of the atom ID, the same on any number of ranks): bonds "
             "break and contacts form, as in the shattered part of an impact.")
    L.append("")
    return L


def _styles_case_table(cases, summary):
    """Every case against its stock baseline (same scene, ranks and skin)."""
    L = []
    L.append("| case | scene | ranks | loop min (s) | loop median (s) | "
             "s per element-step | / stock (min) | / stock (median) | loop CPU min (s) | "
             "/ stock (CPU) | "
             "bonds broken | pairs closer than d at the end | neighbour builds | "
             "memory / rank (MB) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case in cases:
        s = summary[case]
        _, st = _styles_baseline(summary, case)
        rmin = s["min"] / st["min"] if st else float("nan")
        rmed = s["median"] / st["median"] if st else float("nan")
        rcpu = s["cpu_min"] / st["cpu_min"] if st else float("nan")
        L.append(f"| {case.label} | {case.kind} | {case.ranks} | {s['min']:.3f} | "
                 f"{s['median']:.3f} | {s['min'] / (s['natoms'] * s['nsteps']):.3g} | "
                 f"{rmin:.2f} | {rmed:.2f} | {s['cpu_min']:.3f} | {rcpu:.2f} | "
                 f"{s['broken']:,.0f} | "
                 f"{s['contacts']:,.0f} | {s['builds']:.0f} | {s['memory_mb']:.1f} |")
    L.append("")
    return L


def _styles_targets(v, stamp, one):
    """The verdicts on the ratio and speed-up targets (issue 2 item 6)."""
    L = []
    L.append("**Against the targets.**")
    L.append("")
    r = v["ratio_min"]
    L.append(f"* new / stock on {one} rank, quiet: **{r:.2f}x** (median {v['ratio_median']:.2f}x,"
             f" paired per repeat {v['ratio_paired']:.2f}x, from CPU time "
             f"{v['ratio_cpu']:.2f}x); target <= {TARGET_RATIO}x: "
             f"{_ok(r <= TARGET_RATIO)}; aim {AIM_RATIO}x: {_ok(r <= AIM_RATIO)}.")
    for rr, sp in v["speedup"].items():
        L.append(f"* {rr}-rank speed-up, quiet: new **{sp['new']:.2f}**, stock "
                 f"**{sp['stock']:.2f}** (medians {sp['new_median']:.2f}, "
                 f"{sp['stock_median']:.2f}); new's is {100 * sp['gap']:+.1f} % of "
                 f"stock's (median {100 * sp['gap_median']:+.1f} %); target within "
                 f"{100 * TARGET_SPEEDUP_GAP:.0f} %: "
                 f"{_ok(sp['gap'] >= -TARGET_SPEEDUP_GAP)}. New / stock on {rr} ranks: "
                 f"{sp['ratio_min']:.2f}x.")
    if "hot_ratio_min" in v:
        L.append(f"* hot scene, {one} rank: new / stock {v['hot_ratio_min']:.2f}x "
                 f"(median {v['hot_ratio_median']:.2f}x).")
    # a stock run slower on more ranks: the machine was busy, not the styles slow
    slow = [rr for rr, sp in v["speedup"].items() if sp["stock"] < 1.0]
    if slow:
        load = stamp.get("load", "?")
        L.append(f"* **Caution:** on {', '.join(map(str, slow))} ranks even the stock run "
                 f"was slower than on one: other work held the cores (load average "
                 f"{load}), so these speed-ups measure the machine, not the styles; "
                 "the new/stock ratio at equal ranks is still meaningful.")
    pes = v["per_element_step"]
    L.append(f"* Time per element per step: new {pes:.3g} s, stock "
             f"{v['stock_per_element_step']:.3g} s on one core; the source quotes "
             f"{SOURCE_S_PER_ELEMENT_STEP:g} s on a Pentium 166 MHz, "
             f"{SOURCE_S_PER_ELEMENT_STEP / pes:,.0f} times more.")
    L.append("")
    return L


def _styles_feature_costs(summary, v, one):
    """What each feature adds to the stock loop, from the variant cases."""
    L = []
    L.append("**What each feature costs** (quiet, 1 rank, extra loop time as a "
             "fraction of the stock run; from the minima):")
    L.append("")
    _, new1 = _styles_find(summary, "new", ranks=one)
    _, st1 = _styles_find(summary, "stock", ranks=one)
    base = st1["min"]
    if "tau0_ratio_min" in v:
        L.append(f"* the dashpot (`tau > 0` against `tau = 0`): "
                 f"{v['ratio_min'] - v['tau0_ratio_min']:+.2f} "
                 f"(new with tau = 0 is {v['tau0_ratio_min']:.2f}x stock).")
    if "f09_ratio_min" in v:
        L.append(f"* weakening bookkeeping (`f = 0.9` against `f = 1`, no break "
                 f"happens): {v['f09_ratio_min'] - v['ratio_min']:+.2f}.")
    if "soft_ratio_min" in v:
        L.append(f"* a stock pair loop over the same neighbour list (`pair_style soft`, "
                 f"A = 0, against `zero`, which loops over nothing): "
                 f"{v['soft_ratio_min'] - 1:+.2f}; hardcore/inelastic's Pair time is "
                 f"{new1['sections'].get('Pair', 0) / base:.2f} of the stock loop.")
    if "skin_ratio_min" in v:
        L.append(f"* a pair list sized for contacts (skin 0.05 l0, so d + skin < l0 and "
                 f"bonded neighbours at rest are not listed; both styles): new / stock "
                 f"{v['skin_ratio_min']:.2f}x (median {v['skin_ratio_median']:.2f}x), "
                 f"hardcore/inelastic's Pair time {v['skin_pair']:.3f} s against "
                 f"{new1['sections'].get('Pair', 0):.3f} s with the rule's skin.")
    L.append("")
    return L


def _styles_section_table(cases, summary, one):
    """Median LAMMPS timer sections of the quiet cases on ``one`` rank."""
    L = []
    L.append(f"Median time per section (s), quiet, {one} rank:")
    L.append("")
    names = ["Pair", "Bond", "Neigh", "Comm", "Output", "Modify", "Other"]
    quiet1 = [c for c in cases if c.kind == "quiet" and c.ranks == one]
    L.append("| section | " + " | ".join(c.label for c in quiet1) + " |")
    L.append("|---|" + "---|" * len(quiet1))
    for name in names:
        L.append(f"| {name} | " + " | ".join(
            f"{summary[c]['sections'].get(name, 0.0):.3f}" for c in quiet1) + " |")
    L.append("| **loop (median)** | " + " | ".join(
        f"{summary[c]['median']:.3f}" for c in quiet1) + " |")
    L.append("")
    return L


def _styles_repeats_table(cases, summary, repeats):
    """The raw loop times, every case by repeat."""
    L = []
    L.append("Loop times of every repeat (s):")
    L.append("")
    L.append("| case | scene | ranks | " + " | ".join(f"#{i + 1}" for i in range(repeats))
             + " |")
    L.append("|---|---|---|" + "---|" * repeats)
    for case in cases:
        s = summary[case]
        L.append(f"| {case.label} | {case.kind} | {case.ranks} | " + " | ".join(
            f"{s['by_repeat'].get(i, float('nan')):.3f}" for i in range(repeats)) + " |")
    return L


def _styles_report(block, ref, cases, summary, v, stamp, repeats, command):
    one = min({c.ranks for c in cases})
    return "\n".join(_styles_intro(block, ref, stamp, repeats, command)
                     + _styles_case_table(cases, summary)
                     + _styles_targets(v, stamp, one)
                     + _styles_feature_costs(summary, v, one)
                     + _styles_section_table(cases, summary, one)
                     + _styles_repeats_table(cases, summary, repeats)) + "\n"


# ==== scaling
def _scaling_get(summary, n, kind, styles, ranks):
    for p, s in summary.items():
        if (p.n, p.kind, p.styles, p.ranks) == (n, kind, styles, ranks):
            return p, s
    return None, None


def _fit(xs, ys):
    """Least-squares a + b x."""
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    return my - b * mx, b


def _scaling_analyse(summary, sizes, ranks, hot_n):
    """Ratios, efficiencies and the memory analysis, as a dict."""
    one = ranks[0]
    v = dict(ratio={}, efficiency={}, memory={})
    for kind in ("quiet", "hot"):
        for n in sizes + [hot_n]:
            for r in ranks:
                _, a = _scaling_get(summary, n, kind, "new", r)
                _, b = _scaling_get(summary, n, kind, "stock", r)
                if a and b:
                    v["ratio"][(kind, n, r)] = dict(min=a["min"] / b["min"],
                                                    median=a["median"] / b["median"],
                                                    paired=_paired_ratio(a, b))
            if len(ranks) > 1:
                r2 = ranks[1]
                for styles in ("new", "stock"):
                    _, a = _scaling_get(summary, n, kind, styles, one)
                    _, b = _scaling_get(summary, n, kind, styles, r2)
                    if a and b:
                        # per element-step times: T1 / (r T_r) of the loop
                        v["efficiency"][(kind, n, styles)] = dict(
                            min=a["min"] * one / (b["min"] * r2),
                            median=a["median"] * one / (b["median"] * r2))
    for styles in ("new", "stock"):
        rows = []
        for n in sizes:
            _, s = _scaling_get(summary, n, "quiet", styles, one)
            if s:
                rows.append((n ** 3, s["rss"], s["memory_mb"] * 2 ** 20))
        if len(rows) >= 2:
            N = [r[0] for r in rows]
            a_rss, b_rss = _fit(N, [r[1] for r in rows])
            a_lmp, b_lmp = _fit(N, [r[2] for r in rows])
            inc_rss = [(rows[i][1] - rows[i - 1][1]) / (rows[i][0] - rows[i - 1][0])
                       for i in range(1, len(rows))]
            inc_lmp = [(rows[i][2] - rows[i - 1][2]) / (rows[i][0] - rows[i - 1][0])
                       for i in range(1, len(rows))]
            # linear: the increments over the upper sizes (where the fixed
            # part no longer dominates) agree, and the fit's residuals are small
            upper = inc_rss[-2:] if len(inc_rss) >= 2 else inc_rss
            spread = (max(upper) - min(upper)) / max(upper) if max(upper) > 0 else float("nan")
            resid = max(abs(r[1] - (a_rss + b_rss * r[0])) / r[1] for r in rows)
            v["memory"][styles] = dict(rows=rows, rss_fit=(a_rss, b_rss),
                                       lmp_fit=(a_lmp, b_lmp), inc_rss=inc_rss,
                                       inc_lmp=inc_lmp, spread=spread, resid=resid,
                                       linear=spread <= LINEAR_TOLERANCE)
    return v


# ---------------------------------------------------------------- report

def _f(x):
    return "?" if x is None else f"{x:.2f}"


def _mb(x):
    return x / 2 ** 20


def _scaling_scenes(sizes, hot_n):
    """(scene, n) of the table rows: the quiet sizes, then the hot one."""
    return [("quiet", n) for n in sizes] + [("hot", hot_n)]


def _scaling_intro(pts, stamp, repeats, command, sizes, budget, ref, block):
    """The heading, how the runs were timed, and the scenes and decks."""
    L = []
    L.append("## Cost and scaling, 1e3 to 1e6 elements (`make bench-scaling`)")
    L.append("")
    L.append(stamp_line(stamp) + f" Command: `{command}`; {repeats} repeats of every "
             "case, interleaved (each repeat runs all cases, alternate repeats in "
             "reverse order, new and stock of one size and rank count side by side). "
             "Times are LAMMPS's \"Loop time\" of the timed run divided by elements x "
             "steps; the tables use the minimum over repeats (the least disturbed run "
             "on a shared machine), with medians and the median of per-repeat paired "
             "ratios alongside.")
    L.append("")
    L.append("**Scene and decks** are those of `make bench-styles` "
             "(`benchmarks.styles.deck`): simple-cubic n^3 blocks, "
             f"{_material(ref)}; dt = {ref['dt']:.4g} s, skin "
             f"{ref['skin']:.4g} m, ghost cut-off {ref['comm']:.4g} m (the project's "
             "numerics defaults for the reference impact); new = `harmonic/break` + "
             "`hardcore/inelastic`, stock = `harmonic` (K = k/2) + `pair_style zero` "
             "with cut-off d, everything else identical. *quiet*: random "
             f"displacements up to {block.displace_over_l0:g} l0, at rest (no break, no "
             f"contact: checked, see the table); *hot*: r.m.s. {block.sigma:g} m/s per "
             "component, bonds break and contacts form. Steps per size: "
             f"about {budget:.0e} element-steps per run (" + ", ".join(
                 f"{n}^3: {next(p.steps for p in pts if p.n == n)}" for n in sizes) + ").")
    L.append("")
    return L


def _scaling_time_table(summary, v, sizes, ranks, hot_n, ncpu):
    """Time per element-step, new against stock, by size and ranks."""
    L = []
    L.append("**Time per element-step** (s; quiet scene unless marked). \"Other work\" "
             "is the machine's busy CPU time during the fastest repeat less the run's "
             "own, per second of wall time: the cores other jobs took (of "
             f"{ncpu}).")
    L.append("")
    L.append("| elements | steps | ranks | new (min) | stock (min) | new / stock (min) | "
             "(median) | (paired) | new median | stock median | % CPU new / stock | "
             "other work, cores (new / stock) | bonds broken | contacts |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for kind, n in _scaling_scenes(sizes, hot_n):
        for r in ranks:
            pa, a = _scaling_get(summary, n, kind, "new", r)
            pb, b = _scaling_get(summary, n, kind, "stock", r)
            if not (a and b):
                continue
            rr = v["ratio"][(kind, n, r)]
            tag = "" if kind == "quiet" else " (**hot**)"
            L.append(f"| {n}^3 = {n ** 3:,}{tag} | {pa.steps} | {r} | {a['min']:.3g} | "
                     f"{b['min']:.3g} | **{rr['min']:.2f}** | {rr['median']:.2f} | "
                     f"{rr['paired']:.2f} | {a['median']:.3g} | {b['median']:.3g} | "
                     f"{a['cpu']:.0f} / {b['cpu']:.0f} | {_f(a['foreign_best'])} / "
                     f"{_f(b['foreign_best'])} | {a['broken']:,.0f} | "
                     f"{a['contacts']:,.0f} |")
    L.append("")
    return L


def _scaling_efficiency_table(v, sizes, ranks, hot_n):
    """Parallel efficiency on the second rank count (nothing on one)."""
    if len(ranks) < 2:
        return []
    r2 = ranks[1]
    L = []
    L.append(f"**{r2}-rank parallel efficiency** T1 / ({r2} T{r2}) (per element-step "
             "times; from the minima, medians in brackets):")
    L.append("")
    L.append("| elements | scene | new | stock |")
    L.append("|---|---|---|---|")
    for kind, n in _scaling_scenes(sizes, hot_n):
        en = v["efficiency"].get((kind, n, "new"))
        es = v["efficiency"].get((kind, n, "stock"))
        if en and es:
            L.append(f"| {n ** 3:,} | {kind} | {100 * en['min']:.0f} % "
                     f"({100 * en['median']:.0f} %) | {100 * es['min']:.0f} % "
                     f"({100 * es['median']:.0f} %) |")
    L.append("")
    return L


def _scaling_memory_table(summary, sizes, ranks):
    """Memory by size, ranks and styles, with the increment per added element."""
    L = []
    L.append(f"**Memory** (quiet, {ranks[0]} rank unless stated; peak RSS = largest rank's "
             "`/usr/bin/time` maximum resident set over the whole run, start-up and "
             "set-up included, LAMMPS = \"Per MPI rank memory "
             "allocation\", max over ranks, of the timed run):")
    L.append("")
    L.append("| elements | ranks | styles | LAMMPS (MB) | LAMMPS bytes/element | "
             "peak RSS (MB) | RSS bytes/element | RSS increment from the previous size "
             "(bytes/added element) | RSS all ranks (MB) | all ranks bytes/element |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in ranks:
        for styles in ("new", "stock"):
            prev = None
            for n in sizes:
                _, s = _scaling_get(summary, n, "quiet", styles, r)
                if not s:
                    continue
                N = n ** 3
                lm = s["memory_mb"] * 2 ** 20
                inc = (f"{(s['rss'] - prev[1]) / (N - prev[0]):.0f}" if prev else "")
                L.append(f"| {N:,} | {r} | {styles} | {s['memory_mb']:.1f} | "
                         f"{lm / N:,.0f} | {_mb(s['rss']):.1f} | {s['rss'] / N:,.0f} | "
                         f"{inc} | {_mb(s['rss_sum']):.1f} | {s['rss_sum'] / N:,.0f} |")
                prev = (N, s["rss"])
    L.append("")
    return L


def _scaling_section_table(summary, sizes, ranks):
    """Where the time goes: LAMMPS timer sections of the fastest quiet repeats."""
    L = []
    L.append("**Where the time goes** (s per element-step by LAMMPS timer section, "
             "quiet, fastest repeat):")
    L.append("")
    names = ["Pair", "Bond", "Neigh", "Comm", "Modify", "Output", "Other"]
    cols = [(n, styles, r) for n in sizes for r in ranks for styles in ("new", "stock")]
    cols = [c for c in cols if _scaling_get(summary, c[0], "quiet", c[1], c[2])[1]]
    L.append("| section | " + " | ".join(f"{n}^3 {st} {r}r" for n, st, r in cols) + " |")
    L.append("|---|" + "---|" * len(cols))
    for name in names:
        L.append(f"| {name} | " + " | ".join(
            f"{_scaling_get(summary, n, 'quiet', st, r)[1]['sections_best'].get(name, 0.0):.2e}"
            for n, st, r in cols) + " |")
    L.append("| **loop** | " + " | ".join(
        f"{_scaling_get(summary, n, 'quiet', st, r)[1]['min']:.2e}" for n, st, r in cols) + " |")
    L.append("")
    return L


def _scaling_ratio_targets(summary, v, sizes, ranks, hot_n):
    """The new / stock target per rank count, and the hot scene's ratios."""
    L = []
    rq = {(n, r): v["ratio"][("quiet", n, r)] for n in sizes for r in ranks
          if ("quiet", n, r) in v["ratio"]}
    for r in ranks:
        rs = {n: rq[(n, r)] for n in sizes if (n, r) in rq}
        if not rs:
            continue
        worst = max(max(x["min"], x["paired"]) for x in rs.values())
        busy = [_scaling_get(summary, n, "quiet", st, r)[1]["foreign_best"]
                for n in rs for st in ("new", "stock")]
        busy = max((b for b in busy if b is not None), default=0.0)
        L.append(f"* new / stock per element-step, quiet, {r} rank{'s' if r > 1 else ''}: "
                 + ", ".join(f"{rs[n]['min']:.2f}x (paired {rs[n]['paired']:.2f}x) at "
                             f"{n ** 3:,}" for n in rs)
                 + f"; target <= {TARGET_RATIO}x at every size (the larger of the two "
                 f"estimates): {_ok(worst <= TARGET_RATIO)}"
                 + (f" (other jobs took up to {busy:.2f} cores during the fastest "
                    "repeats: with a rank sharing a core, the 2-rank ratios measure "
                    "contention more than the styles; the 1-rank ratios are the "
                    "reliable ones)" if r > 1 and busy > 0.25 else "") + ".")
    if ("hot", hot_n, ranks[0]) in v["ratio"]:
        L.append(f"* hot scene at {hot_n ** 3:,}: new / stock " + ", ".join(
            f"{v['ratio'][('hot', hot_n, r)]['min']:.2f}x ({r}r)" for r in ranks
            if ("hot", hot_n, r) in v["ratio"]) + " (breaks and contacts cost extra; "
            "not the target's scene).")
    return L


def _scaling_efficiency_target(summary, v, sizes, ranks, ncpu):
    """The parallel-efficiency target from 1e5 elements up (nothing on one rank)."""
    if len(ranks) < 2:
        return []
    L = []
    eff = {n: v["efficiency"][("quiet", n, "new")] for n in sizes
           if n ** 3 >= EFFICIENCY_FROM and ("quiet", n, "new") in v["efficiency"]}
    effs = {n: v["efficiency"][("quiet", n, "stock")] for n in eff}
    if eff:
        lo = min(e["min"] for e in eff.values())
        busy = [_scaling_get(summary, n, "quiet", st, ranks[1])[1]["foreign_best"]
                for n in eff for st in ("new", "stock")]
        busy = [b for b in busy if b is not None]
        L.append(f"* {ranks[1]}-rank parallel efficiency of the new styles from 1e5 "
                 "elements up: " + ", ".join(
                     f"{100 * eff[n]['min']:.0f} % at {n ** 3:,} (stock "
                     f"{100 * effs[n]['min']:.0f} %)" for n in eff)
                 + f"; target >= {100 * TARGET_EFFICIENCY:.0f} %: "
                 f"{_ok(lo >= TARGET_EFFICIENCY)}.")
        # a rank that lost its core bounds the efficiency from below, not the code
        if busy and max(busy) > 0.25:
            L.append(f"  **Caution:** other jobs took up to {max(busy):.2f} cores during "
                     f"even the fastest {ranks[1]}-rank repeats, so on this "
                     f"{ncpu}-core machine a rank shared its core and the "
                     "efficiencies above are lower bounds set by the machine, not the "
                     "code's; the new/stock ratio at equal ranks and the stock "
                     "efficiency alongside are the fair comparison.")
    return L


def _scaling_memory_targets(v):
    """The memory fits (fixed part + bytes per element) and the linearity target."""
    L = []
    for styles in ("new", "stock"):
        m = v["memory"].get(styles)
        if not m:
            continue
        a, b = m["rss_fit"]
        al, bl = m["lmp_fit"]
        L.append(f"* memory, {styles}: peak RSS = {_mb(a):.1f} MB + {b:,.0f} bytes x N "
                 f"(largest residual {100 * m['resid']:.1f} %); increments "
                 + ", ".join(f"{x:,.0f}" for x in m["inc_rss"])
                 + f" bytes per added element (upper two differ by "
                 f"{100 * m['spread']:.0f} %); LAMMPS's own count {bl:,.0f} bytes x N + "
                 f"{_mb(al):.1f} MB. Linear in elements (upper increments within "
                 f"{100 * LINEAR_TOLERANCE:.0f} %): {_ok(m['linear'])}.")
    if "new" in v["memory"] and "stock" in v["memory"]:
        bn, bs = v["memory"]["new"]["rss_fit"][1], v["memory"]["stock"]["rss_fit"][1]
        if bs > 0:
            L.append(f"* new / stock memory per element (slopes of RSS): {bn / bs:.2f}x.")
    return L


def _scaling_machine_notes(summary, sizes, one):
    """The largest size against the source's machine, and this machine's load."""
    L = []
    big = max(sizes)
    _, s1 = _scaling_get(summary, big, "quiet", "new", one)
    _, t1 = _scaling_get(summary, big, "quiet", "stock", one)
    if s1 and t1:
        L.append(f"* at {big ** 3:,} elements on {one} rank: new {s1['min']:.3g} s, stock "
                 f"{t1['min']:.3g} s per element-step; the source quotes "
                 f"{SOURCE_S_PER_ELEMENT_STEP:g} s (Pentium 166 MHz), "
                 f"{SOURCE_S_PER_ELEMENT_STEP / s1['min']:,.0f} times the new styles' "
                 "time here.")
    loads = [x for s in summary.values() for x in s["load"]]
    L.append(f"* load average (1 min) at the start of the runs: {min(loads):.1f} to "
             f"{max(loads):.1f}; the machine is shared, so on 2 ranks a rank can lose its "
             "core to other work (\"% CPU\" below 100 in the table shows it).")
    return L


def _scaling_repeats_table(pts, summary, repeats):
    """The raw times, every case by repeat, with the other work during each."""
    L = []
    L.append("Time per element-step of every repeat (s), with the cores other work "
             "took during it in brackets:")
    L.append("")
    L.append("| case | " + " | ".join(f"#{i + 1}" for i in range(repeats)) + " |")
    L.append("|---|" + "---|" * repeats)
    for p in pts:
        s = summary[p]
        L.append(f"| {p} | " + " | ".join(
            f"{s['by_repeat'].get(i, float('nan')):.3g} ({_f(s['foreign'].get(i))})"
            for i in range(repeats)) + " |")
    return L


def _scaling_report(pts, summary, v, stamp, repeats, command, sizes, ranks, budget, ref, block, hot_n, ncpu):
    L = _scaling_intro(pts, stamp, repeats, command, sizes, budget, ref, block)
    L += _scaling_time_table(summary, v, sizes, ranks, hot_n, ncpu)
    L += _scaling_efficiency_table(v, sizes, ranks, hot_n)
    L += _scaling_memory_table(summary, sizes, ranks)
    L += _scaling_section_table(summary, sizes, ranks)
    L += ["**Against the targets** (issue 5 item 2):", ""]
    L += _scaling_ratio_targets(summary, v, sizes, ranks, hot_n)
    L += _scaling_efficiency_target(summary, v, sizes, ranks, ncpu)
    L += _scaling_memory_targets(v)
    L += _scaling_machine_notes(summary, sizes, ranks[0])
    L.append("")
    L += _scaling_repeats_table(pts, summary, repeats)
    return "\n".join(L) + "\n"


# ==== stress
def _autostop_report(a):
    if a is None:
        return []
    on, off = a["runs"]["auto"], a["runs"]["full"]
    same = on["catalog"] == off["catalog"]
    lines = ["### Auto-stop on the reference case", "",
             "`inputs/paper_test_case.toml` on 2 ranks, with the default auto-stop "
             f"(settle time {on['settle_time']:.3g} s = 4 sound transits of the target, "
             "no single pair within contact range holding more than "
             f"10 E_break = {on['settle_epair']:.4g} J, the elastic energy of its overlap plus its "
             "approach energy) and with "
             "`auto_stop = false`. *Future contacts*: pairs of fragments whose bounding "
             f"spheres still meet on straight paths after the last step (`{files.SUMMARY_FILE}`; "
             "an upper bound on the collisions to come):", "",
             "| run | end | steps | simulated s | loop time s | n_fragments | largest_fraction | "
             "n_by_size | future contacts | fastest approach m/s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in (("auto-stop", on), ("full 2e-3 s", off)):
        c = r["catalog"]
        fc = r.get("future_contacts") or {}
        fast = fc.get("max_approach_speed_m_s")
        lines.append(f"| {name} | {r['end']} | {r['steps']} | {r['t']:.4g} | {r['loop_s']:.2f} | "
                     f"{c['n_fragments']} | {c['largest_fraction']:.6f} | "
                     f"{json.dumps(c['n_by_size'], separators=(',', ':'))} | "
                     f"{fc.get('pairs', '-')} | {_fmt(fast, '.3g')} |")
    lines += ["", f"Auto-stop ends the run at {on['t']:.3g} s instead of {off['t']:.3g} s: "
              f"**{100 * (1 - on['t'] / off['t']):.0f} % of the simulated time saved** "
              f"({100 * (1 - on['loop_s'] / off['loop_s']):.0f} % of the loop time on this "
              f"noisy machine); the catalog is {'**identical**' if same else '**DIFFERENT**'}. "
              f"The last bond breaks at {a['last_break']:.3g} s.", "",
              "The criterion asked for first, no contact at all (contact energy zero), never "
              f"holds here: between 1.2 and 2 ms the contact energy is non-zero at "
              f"{100 * a['late_contact_fraction']:.0f} % of the thermo steps (resting and slow "
              f"contacts between fragments, up to {a['late_epair_max']:.3g} J, while no bond "
              "breaks after the time above). Replayed on the thermo log of the full run, "
              "the stop time of other criteria (settle time; the largest energy of one pair "
              f"within contact range at most x E_break at every thermo step, E_break = 0.5 k "
              f"(lbar - l0)^2 = {a['e_break']:.4g} J) and the bonds that would break after it:", "",
              "| settle time s | x = 0 | x = 1 | x = 10 | x = 100 |", "|---|---|---|---|---|"]
    for settle in sorted({r["settle"] for r in a["replay"]}):
        cells = []
        for x in (0.0, 1.0, 10.0, 100.0):
            r = next(r for r in a["replay"] if r["settle"] == settle and r["x"] == x)
            cells.append("never" if r["stop"] is None else f"{r['stop']:.3g} s ({r['later']} later breaks)")
        lines.append(f"| {settle:.3g} | " + " | ".join(cells) + " |")
    safe = all(r["later"] == 0 for r in a["replay"] if r["settle"] >= on["settle_time"])
    lines += ["", f"Defaults: `settle_transits = 4` ({on['settle_time']:.3g} s here), "
              "`settle_contact_energy = 10`; "
              + ("no criterion at the default settle time or longer lost a break" if safe else
                 "**a criterion at the default settle time or longer lost a break**")
              + "; shorter settle times stop earlier but leave less margin for late breaks (the "
              f"last one at {a['last_break']:.3g} s here).", ""]
    return lines


def _remnant_autostop_report(a, stamp=None):
    """Auto-stop on a large vibrating remnant (issue 11 item 4)."""
    if a is None:
        return []
    on, off = a["runs"]["auto"], a["runs"]["full"]
    sc = a["scene"]
    e_break = on["settle_epair"] / 10.0
    lo, hi = a["summed_after_last_break"]
    plo, phi = a["largest_after_last_break"]
    lines = ["### Auto-stop on a large remnant", "",
             (f"Auto-stop (both subsections) measured apart from the matrix: {stamp_line(stamp)} "
              if stamp else "") +
             f"The reference projectile on a {sc['side']}x{sc['side']}x{sc['side']} target "
             f"({on['elements']} elements) at {sc['speed']:g} m/s, planned for {sc['duration']:g} s, "
             f"on {a['np']} rank, with the default auto-stop (settle time {on['settle_time']:.3g} s, "
             f"no single pair above 10 E_break = {on['settle_epair']:.4g} J) and without:", "",
             "| run | end | steps | simulated s | loop time s | n_fragments | largest fragment (elements) |",
             "|---|---|---|---|---|---|---|"]
    for name, r in (("auto-stop", on), (f"full {sc['duration']:g} s", off)):
        lines.append(f"| {name} | {r['end']} | {r['steps']} | {r['t']:.4g} | {r['loop_s']:.1f} | "
                     f"{r['catalog']['n_fragments']} | {r['largest_elements']} |")
    lines += ["", f"Auto-stop ends the run at {on['t']:.4g} s: **{100 * (1 - on['t'] / off['t']):.0f} % of "
              f"the simulated time saved**; the catalog (every fragment's members) is "
              f"{'**identical**' if a['same_members'] else '**DIFFERENT**'}. The last bond breaks at "
              f"{a['last_break']:.4g} s. After it, the summed approach energy of the pairs within "
              f"contact range, the first criterion, stays between {lo:.0f} and {hi:.0f} J "
              f"({lo / e_break:.0f}-{hi / e_break:.0f} E_break) at every thermo step of the full run: a "
              "sum over the contacts of a vibrating remnant grows with its size, so that criterion "
              f"would never have stopped this run. The largest single pair stays between {plo:.3g} and "
              f"{phi:.3g} J ({plo / e_break:.2g}-{phi / e_break:.2g} E_break).", ""]
    return lines


def _stress_figure(records, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    marks = {"ok": ("o", "tab:green"), "detected": ("s", "tab:orange"),
             "FAILED": ("x", "tab:red")}
    for ax, grp, title in ((axes[0], "grid_damped", "eta 0.2, tau 20 l0/vs"),
                           (axes[1], "grid_elastic", "eta 1, no damping")):
        for r in records:
            if r["group"] != grp:
                continue
            mk, col = marks[r["outcome"]]
            ax.scatter(r["speed"] / 1000, r["dt_factor"], marker=mk, color=col, s=60)
        for lab, (mk, col) in marks.items():
            ax.scatter([], [], marker=mk, color=col, label=lab)
        if any(r["group"] == grp for r in records):    # a --quick matrix has no grid
            set_log(ax, "x")
        ax.set_xlabel("impact speed (km/s)")
        ax.set_ylabel("time step / rule's time step")
        ax.set_title(f"stable region: {title}", fontsize=10)
        ax.set_ylim(0.5, 7.2)
        ax.legend(loc="upper center", fontsize=8, ncol=3)
    fr = sorted((r for r in records if r["group"] == "weakening" and "broken" in r),
                key=lambda r: r["f"])
    ax = axes[2]
    if fr:
        ax.plot([r["f"] for r in fr], [r["broken"] / r["bonds0"] for r in fr], "o-")
    for val, lab in ((1 / LBAR, " l0/lbar"), (math.sqrt(1 / LBAR), " sqrt(l0/lbar)")):
        ax.axvline(val, color="grey", ls="--", lw=1)
        ax.text(val, 0.5 if "sqrt" not in lab else 0.3, lab, color="grey", fontsize=8,
                ha="right" if "sqrt" not in lab else "left")
    ax.set_xlim(0.975, 1.001)
    ax.set_xlabel("neighbour weakening factor f (f < 0.975 off scale)")
    ax.set_ylabel("fraction of bonds broken")
    ax.set_title("bonds broken against f (1 km/s, 8e-5 s)", fontsize=10)
    fixed_layout(fig, cols=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _runaway(records):
    """(smallest f before runaway, baseline fraction, the f curve)."""
    fr = sorted((r for r in records if r["group"] == "weakening" and "broken" in r),
                key=lambda r: -r["f"])
    if not fr:
        return None, None, []
    base = fr[0]["broken"] / fr[0]["bonds0"]
    last_ok = None
    for r in fr:
        if r["broken"] / r["bonds0"] <= 2 * base:
            last_ok = r["f"]
        else:
            break
    return last_ok, base, fr


def _stress_report(records, stamp, fig_name, wall, auto=None, remnant=None, autostop_stamp=None):
    tols = [r["momentum_tolerance"] for r in records if r.get("momentum_tolerance")]
    lines = ["## Stability stress test (`make stress`)", "",
             stamp_line(stamp) + f" Whole matrix: {len(records)} runs, "
             f"{wall / 60:.1f} min.", "",
             "Small impacts (2x2x2 projectile on a 6x6x6 target of the reference "
             "material; two cases on 10x10x10) through the workflow on 2 MPI ranks, "
             "one setting varied at a time around the base case (3.162 km/s, head-on, "
             "eta 0.2, tau 20 l0/vs, f 1, no flaws, the rule's time step). "
             f"`ok`: complete (`{files.RUN_JSON}`) and passed the validation every run gets "
             "(`analysis.validation`: no element lost and the mass unchanged; bonds at "
             "the start = surviving + broken, no surviving bond longer than its weakened "
             "breakup length `lbar f^n`; total momentum conserved to the round-off bound "
             "of the run"
             + (f" ({min(tols):.1g} to {max(tols):.1g} of the momentum scale "
                "`sqrt(2 M E_max)` here)" if tols else "")
             + "; total energy never above its initial value by more than "
             "`energy_tolerance`). `detected`: refused by the generator beyond the "
             "contact's stability limit, or stopped by a stability check (state "
             "`stopped`; the note is the deck's message). `FAILED`: anything else.", "",
             "| case | speed m/s | angle | eta | tau l0/vs | f | flaws | dt/rule | w0 dt | "
             "steps | outcome | max energy rise | momentum | max l/lbar_eff | broken | wall s | note |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(
            f"| {r['name']} | {r['speed']:g} | {r['angle']:g} | {r['eta']:g} | {r['tau']:g} | "
            f"{r['f']:g} | {r['flaws']:g} | {r['dt_factor']:g} | {_fmt(r.get('w0_dt'), '.2f')} | "
            f"{r.get('steps', r.get('nsteps', '-'))} | **{r['outcome']}** | "
            f"{_fmt(r.get('energy_rise'), '.2e')} | {_fmt(r.get('momentum'), '.1e')} | "
            f"{_fmt(r.get('bond_ratio_max'), '.4f')} | {r.get('broken', '-')} | "
            f"{_fmt(r.get('wall_s'), '.1f')} | {r.get('reason', '')[:160]} |")
    counts = {k: sum(r["outcome"] == k for r in records) for k in ("ok", "detected", "FAILED")}
    lines += ["", f"Outcomes: {counts['ok']} ok, {counts['detected']} detected, "
              f"{counts['FAILED']} failed.", ""]
    # stable region table
    lines += ["### Stable region (speed against time step)", "",
              f"![stable region and weakening curve]({fig_name})", ""]
    for grp in ("grid_damped", "grid_elastic"):
        rs = [r for r in records if r["group"] == grp]
        if not rs:
            continue
        speeds = sorted({r["speed"] for r in rs})
        ks = sorted({r["dt_factor"] for r in rs})
        lines += [f"`{grp}` (rows: impact speed m/s; columns: time step / rule's):", "",
                  "| speed | " + " | ".join(f"{k:g}x" for k in ks) + " |",
                  "|---|" + "---|" * len(ks)]
        for v in speeds:
            cells = []
            for k in ks:
                r = next(r for r in rs if r["speed"] == v and r["dt_factor"] == k)
                cell = r["outcome"]
                if r["outcome"] == "ok":
                    cell += f" ({r['energy_rise']:+.1e})"
                cells.append(cell)
            lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["Cells give the largest relative rise of the total energy above its "
              "initial value (negative: it only fell).", ""]
    last_ok, base, fr = _runaway(records)
    lines += ["### Neighbour weakening: bonds broken against f", "",
              "| f | bonds broken | fraction of bonds | outcome |", "|---|---|---|---|"]
    for r in fr:
        lines.append(f"| {r['f']:g} | {r['broken']} | {r['broken'] / r['bonds0']:.3f} | {r['outcome']} |")
    if last_ok is not None:
        nxt = [r for r in fr if r["f"] < last_ok]
        full = [r["f"] for r in fr if r["broken"] >= 0.99 * r["bonds0"]]
        lines += ["", f"At f = 1 the impact (1 km/s) breaks {base:.3f} of the bonds. The smallest "
                  f"f that breaks at most twice as many is **f = {last_ok:g}**"
                  + (f"; at f = {nxt[0]['f']:g} it breaks {nxt[0]['broken'] / nxt[0]['bonds0']:.2f}"
                     f" of them, and from f = {max(full):g} down practically all" if nxt and full else "")
                  + ". The thresholds follow from compounding: a bond next to n breaks "
                  "has its breakup length multiplied by f^n and breaks at its rest length "
                  f"once `f^n lbar < l0`: n = 1 needs `f < l0/lbar = {1 / LBAR:.3f}` (far below the "
                  f"runaway), n = 2 `f < sqrt(l0/lbar) = {math.sqrt(1 / LBAR):.5f}` (the "
                  "full runaway), n = 3 `f < (l0/lbar)^(1/3) = "
                  f"{(1 / LBAR) ** (1 / 3):.5f}` (partial runaways just below it). Keep f "
                  f"above `(l0/lbar)^(1/3)` ({(1 / LBAR) ** (1 / 3):.3f} for `lbar/l0 = {LBAR:g}`).", ""]
    lines += _autostop_report(auto)
    lines += _remnant_autostop_report(remnant, autostop_stamp)
    return "\n".join(lines) + "\n"



# ==== accuracy
def _fmt_err(x, se=None, digits=3):
    if se is None:
        return f"{x:.{digits}g}"
    return f"{x:+.{digits}g} ± {se:.2g}"


SCENE_STYLE = {"paper": ("o", "C0"), "fine": ("s", "C1"), "fine3": ("D", "C2")}
SCENE_NAME = {"paper": "reference case", "fine": "2x finer lattice", "fine3": "3x finer lattice"}
COST_ONLY_KEYS = ("skin_over_l0", "neighbor_style", "nsq_max_atoms")


def scene_title(scene, res):
    c0 = res["compare"][res["reference"]]
    return f"{SCENE_NAME.get(scene, scene)} ({c0['natoms']} elements)"


def twin_of(name, res):
    """The setting whose trajectory a cost-only setting shares (same
    numerics but for the skin or the list style), or None."""
    o = res["overrides"][name]
    if not any(k in o for k in COST_ONLY_KEYS):
        return None
    base = {k: v for k, v in o.items() if k not in COST_ONLY_KEYS}
    for n, other in res["overrides"].items():
        if other == base and n in res["runs"]:
            return n
    return None


def same_catalogs(name, res):
    """A cost-only setting's members against the twin's members of the same
    seed: (identical catalogs, members compared, twin, largest difference
    in bonds broken, in n_fragments), or None for other settings."""
    twin = twin_of(name, res)
    if twin is None:
        return None
    by_member = {r["member"]: r for r in res["runs"][twin]}
    pairs = [(r, by_member[r["member"]]) for r in res["runs"][name] if r["member"] in by_member]
    equal = sum(sorted(a["sizes"]) == sorted(b["sizes"]) and a["bonds_broken"] == b["bonds_broken"]
                for a, b in pairs)
    dbonds = max((abs(a["bonds_broken"] - b["bonds_broken"]) for a, b in pairs), default=0)
    dfrag = max((abs(a["n_fragments"] - b["n_fragments"]) for a, b in pairs), default=0)
    return equal, len(pairs), twin, dbonds, dfrag


def _accuracy_plot(results, path, base=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.8))
    labels = [("largest_fraction", "|Δ largest_fraction|"),
              ("n_fragments", "|Δ n_fragments|"),
              ("ke_ratio", "|Δ KE ratio|"), ("ks_mass", "KS distance, mass distribution")]
    for ax, (key, lab) in zip(axes, labels):
        for scene, res in results.items():
            marker, col = SCENE_STYLE.get(scene, ("^", "C3"))
            cmp_, ref = res["compare"], res["reference"]
            first = True
            for name, c in cmp_.items():
                if name == ref or res["overrides"][name].get("auto_stop") \
                        or twin_of(name, res):
                    continue
                if key == "ks_mass":
                    y, e = c[key]["value"], c[key]["se"]
                else:
                    y, e = abs(c[key]["diff"]), c[key]["se"]
                default = is_default(res["overrides"][name], base)
                ax.errorbar(c["cost_s"], y, yerr=e, fmt=marker, capsize=2, color=col,
                            mfc="white" if not default else col, ms=8 if default else 5,
                            label=scene_title(scene, res) if first else None)
                first = False
                ax.annotate(name + (" (default)" if default else ""), (c["cost_s"], y),
                            fontsize=6, xytext=(3, 3), textcoords="offset points", color=col)
            c = cmp_[ref]
            floor = res["ks_floor"] if key == "ks_mass" else c[key]["ref_std"]
            ax.axhline(floor, ls="--", lw=0.8, color=col)
            ax.axvline(c["cost_s"], ls=":", lw=0.8, color=col)
        set_log(ax, "xy")
        ax.set_xlabel("loop time per member, 1 rank (s)")
        ax.set_ylabel(lab)
    axes[0].set_title("dashed: spread of one run in the reference ensemble (KS: half vs half);"
                      " dotted: reference cost; filled: the defaults", fontsize=8, loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=8)
    fixed_layout(fig, cols=4, bottom=1.1)     # the legend below the axes
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scene_table(scene, res, base=None):
    c0 = res["compare"][res["reference"]]
    L = [f"#### {scene_title(scene, res)}: reference `{res['reference']}`", "",
         "| setting | numerics | w0 dt used | steps | members | cost (s) | speed-up | "
         "largest_fraction | n_fragments | KE ratio | KS mass |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    order = [res["reference"]] + [n for n in res["compare"] if n != res["reference"]]
    for name in order:
        c = res["compare"][name]
        ov = res["overrides"][name]
        o = ", ".join(f"{k}={v}" for k, v in ov.items())
        label = f"**{name}** (default)" if is_default(ov, base) else name
        if name == res["reference"]:
            cells = [f"{c[k]['mean']:.3g} (spread {c[k]['std']:.2g})" for k in OBS]
            ks = f"floor {res['ks_floor']:.3f}"
        else:
            cells = [f"{c[k]['mean']:.3g}: {_fmt_err(c[k]['diff'], c[k]['se'])}" for k in OBS]
            ks = f"{c['ks_mass']['value']:.3f} ± {c['ks_mass']['se']:.3f}"
        same = same_catalogs(name, res)
        if same:
            # the forces are those of the twin, but the lists' order changes
            # the round-off of force sums, which chaos can amplify: the
            # members are compared with the twin's, seed by seed
            eq, n, twin, db, dn = same
            cells = [f"forces of `{twin}`: {eq} of {n} catalogs identical"
                     + (f", the others within {db} bonds broken and {dn} fragments"
                        if eq < n else "")] + ["-"] * (len(OBS) - 1)
            ks = "-"
        eff = res["runs"][name][0]["w0_dt"]
        runs = res["runs"][name]
        if not all(r.get("t_end", 2e-3) >= 2e-3 * (1 - 1e-9) for r in runs):
            t = np.mean([r["t_end"] for r in runs])
            cost = f"{c['cost_s']:.2f}, ends at {t * 1e3:.2f} ms"
            speed = "-"
        else:
            cost = f"{c['cost_s']:.2f} ± {c['cost_se']:.2f}"
            speed = f"{c0['cost_s'] / c['cost_s']:.2f}"
        L.append(f"| {label} | {o} | {eff:.3f} | {c['nsteps']} | {c['members']} | {cost} | "
                 f"{speed} | " + " | ".join(cells) + f" | {ks} |")
    L += [""]
    return L


def _accuracy_intro(saved, d):
    """The heading, what the record holds, and how the ensembles are compared;
    ``d``: the workflow's defaults of the swept numerics."""
    L = ["## Run time against error (`make bench-accuracy`)", "",
         f"{saved.get('command', 'python -m benchmarks.accuracy')} "
         f"({saved['total_s'] / 60:.0f} min in all, with the additions below). "
         + stamp_line(saved["stamp"]), ""]
    if saved.get("added"):
        L += ["Added to or kept in this record: " + "; ".join(saved["added"]) + ".", ""]
    L += _earlier_scenes(saved)
    L += [
         "Ensembles: members differ only by `[numerics] perturbation = 1e-6` "
         "(seeded random displacements of 1e-6 l0) and `seed` (1000 + member). Each member runs "
         "on one rank, two members at a time, cases interleaved by member; cost = mean LAMMPS "
         "loop time per member ± its standard error. Every run covers the full 2e-3 s "
         "(`auto_stop = false`) except the `autostop` row. Errors are "
         "differences of ensemble means from the reference ensemble ± their standard error; "
         "*spread* is the standard deviation of one run in the reference ensemble, the floor "
         "no setting can beat for a single run. KS: two-sample Kolmogorov-Smirnov "
         "distance between the pooled mass-weighted fragment-size "
         "distributions (the cumulative mass distribution), ± bootstrap "
         "over members; its floor is the KS distance between the two halves "
         "of the reference ensemble. Settings that change only the neighbour lists "
         "(skin, list style) run fewer members: their catalogs are compared with the "
         "same-seed members of the setting they share the forces with. "
         "Numerics of every row are explicit; **bold** marks the row equal to the workflow's "
         f"defaults at this commit ({', '.join(f'{k} = {v}' for k, v in d.items())}; "
         "auto-stop aside); keys a row leaves out had the defaults of the sweep's commit ("
         + ", ".join(f"{k} = {v}" for k, v in saved.get("base_numerics", d).items()
                     if k != "auto_stop")
         + "). Interpretation: docs/accuracy_findings.md.", ""]
    return L


def _physics_table(res, physics, base):
    """The reference case's physical and geometric settings against its
    numerical ones (``res``); ``base``: the sweep's base numerics."""
    L = ["#### Disruption of the reference case: numerics or model?", "",
         "Physical and geometric settings (at the sweep's base numerics, the defaults "
         "when it ran: "
         + ", ".join(f"{k} = {v}" for k, v in base.items()
                     if k in ("contact_w0_dt", "contact_overlap"))
         + ") against the numerical ones above:", "",
         "| setting | largest_fraction | n_fragments | KE ratio | members |",
         "|---|---|---|---|---|"]
    # a cost-only setting repeats its twin's physics: one row is enough
    rows = [(n, c) for n, c in res["compare"].items() if not twin_of(n, res)]
    for name, c in rows + list(physics.items()):
        L.append(f"| {name} | {c['largest_fraction']['mean']:.3f} ± "
                 f"{c['largest_fraction']['std'] / math.sqrt(c['members']):.3f} "
                 f"(spread {c['largest_fraction']['std']:.3f}) | "
                 f"{c['n_fragments']['mean']:.0f} ± {c['n_fragments']['std']:.0f} | "
                 f"{c['ke_ratio']['mean']:.3f} | {c['members']} |")
    L.append("")
    return L


def _drift_table(drift):
    """Energy drift of an undamped, unbreaking block against the time step."""
    L = ["#### Deterministic errors", "",
         "Energy of an undamped, unbreaking 10x10x10 block (reference lattice, "
         "excited by 1e-3 l0 displacements), 1e5 steps at dt = T_spring/x:", "",
         "| steps per spring period x | contact eta | dt (s) | max abs(E-E0)/E0 | (E_end-E0)/E0 | bonds broken |",
         "|---|---|---|---|---|---|"]
    for r in drift:
        L.append(f"| {r['steps_per_period']} | {r.get('eta', 0.2)} | {r['dt']:.3g} | {r['max_rel']:.2e} | "
                 f"{r['drift_rel']:+.2e} | {r['bonds_broken']} |")
    return L


def _wave_table(waves):
    """The longitudinal wave speed along a bar against the model's."""
    L = ["", "Longitudinal wave along a 1-element-wide bar of 120 elements "
         "(front at half its plateau particle speed, elements 20 to 100), "
         "against c = l0 sqrt(k/m):", "",
         "| steps per spring period | dt (s) | c model (m/s) | measured (m/s) | rel. error |",
         "|---|---|---|---|---|"]
    for r in waves:
        L.append(f"| {r['steps_per_period']} | {r['dt']:.3g} | {r['c_model']:.1f} | "
                 f"{r['c_measured']:.1f} | {r['rel_error']:+.2e} |")
    return L


def _collision_table(coll):
    """Two elements head on: restitution and deepest overlap by contact
    numerics (rows) and speed (columns)."""
    L = ["", "Two elements head on (eta = 0.2), contact stiffness as the workflow "
         "sets it for the reference case (vmax = 1.5 x 3162 m/s): measured "
         "restitution / deepest overlap as a fraction of d:", ""]
    speeds = sorted({r["speed"] for r in coll})
    L += ["| w0 dt | overlap | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |",
          "|---|---|" + "---|" * len(speeds)]
    keys = sorted({(r["contact_w0_dt"], r["overlap"]) for r in coll})
    for kk in keys:
        cells = [next(f"{r['restitution']:.3f} / {r['deepest']:.3f}" for r in coll
                      if (r["contact_w0_dt"], r["overlap"]) == kk and r["speed"] == v)
                 for v in speeds]
        L.append(f"| {kk[0]} | {kk[1]} | " + " | ".join(cells) + " |")
    L.append("")
    return L


def _accuracy_report(saved, png_rel):
    results, physics = saved["results"], saved.get("physics")
    d = default_numerics()
    L = _accuracy_intro(saved, d)
    for scene in ("paper", "fine", "fine3"):
        if scene in results:
            L += _scene_table(scene, results[scene], saved.get("base_numerics"))
    L += [f"![work-precision]({png_rel})", ""]
    if physics and "paper" in results:
        L += _physics_table(results["paper"], physics, saved.get("base_numerics") or d)
    L += _drift_table(saved["drift"])
    L += _wave_table(saved["waves"])
    L += _collision_table(saved["collisions"])
    return "\n".join(L)



# ==== sorting
def _sorting_report(runs, stamp):
    # a case that ran more than once: its fastest run
    results, by, count = [], {}, {}
    for r in runs:
        count[r["name"]] = count.get(r["name"], 0) + 1
        old = by.get(r["name"])
        if old is None:
            results.append(r["name"])
        if old is None or (r["loop_s_per_step"] or math.inf) < (old["loop_s_per_step"] or math.inf):
            by[r["name"]] = r
    results = [by[n] for n in results]
    lines = ["## Atom sorting (`make bench-sorting`)", "",
             stamp_line(stamp), "",
             "LAMMPS sorts atoms every 1000 steps by default into bins spanning the whole "
             "shrink-wrapped box; the deck turns sorting off (`atom_modify sort 0 0.0`). "
             f"The reference case ({results[0]['elements']} elements) through the workflow, 1 rank; cost per step "
             "from the thermo table's CPU column, peak memory the largest resident set of the "
             "ranks.", "",
             "| run | sorting | steps done | state | loop time / step | peak memory | note |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        per = f"{r['loop_s_per_step'] * 1e6:.1f} us" if r["loop_s_per_step"] else "-"
        note = r["error"] or ("stopped at the wall limit" if r["stopped_by_wall_limit"] else
                              f"fastest of {count[r['name']]} runs" if count[r["name"]] > 1 else "")
        lines.append(f"| {r['name']} | {'every %d' % r['sort_every'] if r['sort_every'] else 'off'} "
                     f"| {r['steps']:,} of {r['nsteps']:,} | {r['state']} | {per} | "
                     f"{r['peak_bytes'] / 2**20:.0f} MiB | {note[:90]} |")
    lines += ["", "Cost per step in each tenth of the run (us/step):", ""]
    for name in ("10x reference", "10x reference, LAMMPS default"):
        r = by.get(name)
        if r and r["windows"]:
            lines.append(f"- {name}: " + ", ".join(f"{c * 1e6:.1f}" for c, _ in r["windows"])
                         + f" (last/first {r['windows'][-1][0] / r['windows'][0][0]:.2f})")
    off, on = by.get("reference"), by.get("reference, LAMMPS default")
    if off and on and off["loop_s_per_step"] and on["loop_s_per_step"]:
        lines += ["", f"Over the reference duration sorting costs "
                  f"{on['loop_s_per_step'] / off['loop_s_per_step']:.2f}x the loop time of no "
                  f"sorting (at {off['elements']} elements the whole system fits in cache either way)."]
    long_off, long_on = by.get("10x reference"), by.get("10x reference, LAMMPS default")
    if long_off and long_on and long_off["windows"] and long_on["windows"]:
        g_off = long_off["windows"][-1][0] / long_off["windows"][0][0]
        g_on = long_on["windows"][-1][0] / long_on["windows"][0][0]
        lines.append(f"Over 10x the duration the cost per step (last tenth / first) changes by {g_off:.2f}x "
                     f"without sorting and by {g_on:.2f}x with LAMMPS's default, by step "
                     f"{long_on['windows'][-1][1]:,}; the peak memory is {long_off['peak_bytes'] / 2**20:.0f} "
                     f"MiB against {long_on['peak_bytes'] / 2**20:.0f} MiB"
                     + (", as the sort bins fill the growing box" if g_on > 2 * g_off else "") + ".")
    far = by.get("body 100 m away, LAMMPS default")
    if far:
        lines.append("A body 100 m away with LAMMPS's default: "
                     + (f"`{far['error']}`." if far["error"] else f"{far['state']}."))
    lines.append("Sorting stays off: on a short run it changes the loop time by a few percent "
                 "either way, on long ones its cost has no bound.")
    return "\n".join(lines) + "\n"


# ==== sections from records

def _styles_analysis(rec):
    cases = [Case(**c) for c in rec["cases"]]
    summary = _summary([dict(r, case=cases[r["case"]]) for r in rec["runs"]])
    return cases, summary, _styles_verdicts(summary, tuple(rec["ranks"]))


def styles_section(rec, out_dir=None):
    cases, summary, v = _styles_analysis(rec)
    return _styles_report(Block(**rec["block"]), rec["reference"], cases, summary, v, rec["stamp"],
                          rec["repeats"], rec["command"])


def _scaling_analysis(rec):
    pts = [Point(**p) for p in rec["points"]]
    summary = _summary([dict(r, case=pts[r["case"]]) for r in rec["runs"]], per=lambda p: p.natoms * p.steps)
    return pts, summary, _scaling_analyse(summary, rec["sizes"], tuple(rec["ranks"]), rec["hot_n"])


def scaling_section(rec, out_dir=None):
    pts, summary, v = _scaling_analysis(rec)
    return _scaling_report(pts, summary, v, rec["stamp"], rec["repeats"], rec["command"], rec["sizes"],
                           tuple(rec["ranks"]), rec["budget"], rec["reference"], Block(**rec["block"]),
                           rec["hot_n"], rec["stamp"]["nproc"])


def stress_section(rec, out_dir):
    fig = "stress.png"
    _stress_figure(rec["cases"], Path(out_dir) / fig)
    return _stress_report(rec["cases"], rec["stamp"], fig, rec["wall_s"], rec.get("autostop"),
                          rec.get("remnant_autostop"), rec.get("autostop_stamp"))


def accuracy_section(rec, out_dir):
    png = "accuracy_work_precision.png"
    _accuracy_plot(rec["results"], Path(out_dir) / png, rec.get("base_numerics"))
    return _accuracy_report(rec, png)


def sorting_section(rec, out_dir=None):
    return _sorting_report(rec["runs"], rec["stamp"])


# ==== the README's numbers

def _date(rec):
    return measured(rec["stamp"])


def _default_costs(accuracy):
    """``(scene, comparison)`` of the accuracy sweep's defaults row per scene."""
    out = []
    for scene in ("paper", "fine"):
        res = accuracy["results"].get(scene)
        name = next((n for n, o in (res or {}).get("overrides", {}).items()
                     if is_default(o, accuracy.get("base_numerics")) and n in res.get("compare", {})), None)
        if name:
            out.append((scene, res["compare"][name]))
    return out


def _readme_styles(rec, accuracy):
    cases, summary, v = _styles_analysis(rec)
    one = rec["ranks"][0]
    _, new1 = _styles_find(summary, "new", ranks=one)
    _, st1 = _styles_find(summary, "stock", ranks=one)
    _, soft = _styles_find(summary, "stock + soft", ranks=one)
    n = rec["block"]["n"]
    out = [f"* **Cost, block at rest** (`make bench-styles`, {_date(rec)}): on one core the styles cost "
           f"**{v['ratio_min']:.2f}x** stock `bond_style harmonic` + `pair_style zero` on a {n ** 3:,}-element "
           f"block at rest (median {v['ratio_median']:.2f}x, paired per repeat {v['ratio_paired']:.2f}x"
           + (f"; {v['tau0_ratio_min']:.2f}x without damping: the dashpot's velocity reads are "
              f"{v['ratio_min'] - v['tau0_ratio_min']:+.2f} of the stock loop" if "tau0_ratio_min" in v else "")
           + ")."
           + (f" `hardcore/inelastic` keeps its own contact list, so the large skin does not put bonded "
              f"neighbours at rest into every step's loop: its Pair time is "
              f"{new1['sections'].get('Pair', 0) / st1['min']:.2f} of the stock loop, where a stock pair loop "
              f"over the same list costs {soft['min'] / st1['min'] - 1:.2f}." if soft else "")
           + f" {v['per_element_step']:.3g} s per element-step, {SOURCE_S_PER_ELEMENT_STEP / v['per_element_step']:,.0f}"
           " times less than the source's Pentium."]
    _, hot = _styles_find(summary, "new", "hot", one)
    if hot:
        more = [f"{sp:.2f}x on {r} ranks" for r in rec["ranks"][1:]
                for c, s in [_styles_find(summary, "new", "hot", r)] if s
                for sp in [s["min"] / _styles_baseline(summary, c)[1]["min"]]]
        line = (f"* **Cost, shattering** (`make bench-styles`): the same block with r.m.s. "
                f"{rec['block']['sigma']:g} m/s velocities, where {hot['broken']:,.0f} of its {hot['bonds0']:,.0f} "
                f"bonds break within the run and {hot['contacts']:,.0f} pairs end closer than the contact "
                f"distance: **{v['hot_ratio_min']:.2f}x** stock on one rank"
                + (f" ({', '.join(more)})" if more else "")
                + f", {hot['min'] / (hot['natoms'] * hot['nsteps']):.3g} s per element-step.")
        impacts = _default_costs(accuracy) if accuracy and not accuracy.get("quick") else []
        if impacts:
            line += (f" The reference impact itself at the defaults (`make bench-accuracy`, {_date(accuracy)}; "
                     "one rank, the mean of an ensemble run two members at a time): " + "; ".join(
                         f"{c['cost_s'] / c['nsteps'] * 1e6:.3g} us per step, "
                         f"{c['cost_s'] / (c['nsteps'] * c['natoms']):.3g} s per element-step on the "
                         f"{SCENE_NAME[scene]} ({c['natoms']:,} elements, {c['members']} members"
                         + (f"; {measured(accuracy['results'][scene]['stamp'])}"
                            if isinstance(accuracy["results"][scene].get("stamp"), dict) else "") + ")"
                         for scene, c in impacts) + ".")
        out.append(line)
    return out


def _readme_scaling(rec):
    pts, summary, v = _scaling_analysis(rec)
    ranks, sizes = rec["ranks"], rec["sizes"]
    one = ranks[0]
    rq = lambda r: [(n, v["ratio"][("quiet", n, r)]) for n in sizes if ("quiet", n, r) in v["ratio"]]
    line = (f"* **Scaling** (`make bench-scaling`, {_date(rec)}): new / stock per element-step at rest on "
            f"one rank " + ", ".join(f"{x['min']:.2f}x" for _, x in rq(one))
            + " at " + ", ".join(f"{n ** 3:,}" for n, _ in rq(one)) + " elements (paired per repeat "
            + ", ".join(f"{x['paired']:.2f}x" for _, x in rq(one)) + ")")
    for r in ranks[1:]:
        xs = [x["min"] for _, x in rq(r)]
        if xs:
            line += f", {min(xs):.2f}x-{max(xs):.2f}x on {r} ranks"
    hot = [(r, v["ratio"][("hot", rec["hot_n"], r)]["min"]) for r in ranks if ("hot", rec["hot_n"], r) in v["ratio"]]
    if hot:
        line += (f"; shattering ({rec['hot_n'] ** 3:,} elements, hot) " +
                 ", ".join(f"{x:.2f}x ({r}r)" for r, x in hot))
    m = v["memory"].get("new")
    if m:
        line += (f"; memory {m['rss_fit'][1]:,.0f} bytes per element (peak RSS slope, "
                 f"{'linear' if m['linear'] else 'NOT linear'})")
    if len(ranks) > 1:
        eff = [(n, v["efficiency"][("quiet", n, "new")], v["efficiency"][("quiet", n, "stock")])
               for n in sizes if n ** 3 >= EFFICIENCY_FROM and ("quiet", n, "new") in v["efficiency"]]
        if eff:
            line += (f"; {ranks[1]} ranks at " + " and ".join(
                f"{100 * e['min']:.0f} % ({n ** 3:,} elements)" for n, e, _ in eff)
                + " parallel efficiency, stock at " + " and ".join(f"{100 * s['min']:.0f} %" for _, _, s in eff))
    return [line + "."]


def _readme_stress(rec):
    from rundir.styles import W0_DT_MAX
    cases = rec["cases"]
    ok = [r for r in cases if r["outcome"] == "ok"]
    counts = {k: sum(r["outcome"] == k for r in cases) for k in ("ok", "detected", "FAILED")}
    rng = lambda key, rs=cases: (min(r[key] for r in rs), max(r[key] for r in rs))
    damped = [r for r in ok if r["tau"] > 0]
    worst = max(ok, key=lambda r: r["energy_rise"]) if ok else None
    taus = sorted({r["tau"] for r in cases if r["tau"] > 0})
    line = (f"* **Stability** (`make stress`, {_date(rec)}): {len(cases)} scenes from "
            f"{rng('speed')[0] / 1000:g} to {rng('speed')[1] / 1000:g} km/s, 0 to {rng('angle')[1]:g} degrees, "
            f"eta {rng('eta')[0]:g} to {rng('eta')[1]:g}, no damping to tau = {taus[0]:g} l0/vs, flaws up to "
            f"{rng('flaws')[1]:g}, time steps up to {max(r['dt_factor'] for r in ok):g}x the rule's (the "
            f"contact's limit w0 dt = {W0_DT_MAX:g}) and beyond: {counts['ok']} complete and pass the "
            f"validation, {counts['detected']} refused or stopped by a stability check, {counts['FAILED']} "
            "failed.")
    if ok:
        tols = [r["momentum_tolerance"] for r in ok]
        line += (f" Every completed run conserves momentum to {max(r['momentum'] for r in ok):.1g} of "
                 f"its scale sqrt(2 M E) (the validation's round-off bound: {min(tols):.1g} to "
                 f"{max(tols):.1g}) and never gains more than {worst['energy_rise']:.2g} of its energy "
                 f"(`{worst['name']}`: eta {worst['eta']:g}, tau {worst['tau']:g})"
                 + (f"; runs with damping gain at most {max(r['energy_rise'] for r in damped):.2g}"
                    if damped else "") + ".")
    last_ok, _, fr = _runaway(cases)
    nxt = [r for r in fr if last_ok is not None and r["f"] < last_ok]
    if nxt:
        line += (f" Neighbour weakening runs away between f = {last_ok:g} and {nxt[0]['f']:g} for "
                 f"lbar = {LBAR:g} l0.")
    out = [line]
    a = rec.get("autostop")
    if a:
        on, off = a["runs"]["auto"], a["runs"]["full"]
        fc = off.get("future_contacts") or {}
        out.append(f"* **Auto-stop** (`make stress`): on the reference case the run ends at "
                   f"{on['t'] * 1e3:.3g} ms instead of {off['t'] * 1e3:.3g} ms, **{100 * (1 - on['t'] / off['t']):.0f} % "
                   f"of the simulated time saved**, with {'an identical' if on['catalog'] == off['catalog'] else 'a DIFFERENT'} "
                   f"catalog; `{files.SUMMARY_FILE}` lists {fc.get('pairs', '-')} pairs of fragments that may still "
                   f"meet after 2 ms (relative speeds up to {_fmt(fc.get('max_approach_speed_m_s'), '.0f')} m/s).")
    return out


def _earlier_scenes(rec):
    """A sentence for the scenes of an accuracy record kept from an earlier
    record (their own stamp), or nothing."""
    kept = [(SCENE_NAME.get(scene, scene), res["stamp"]) for scene, res in rec["results"].items()
            if isinstance(res.get("stamp"), dict)]
    if not kept:
        return []
    return ["The " + " and the ".join(f"{name}'s numbers come from an earlier record ({measured(st)})"
                                       for name, st in kept) + "."]


def _readme_accuracy(rec):
    results, out = rec["results"], []
    rows = []
    for scene in ("paper", "fine"):
        res = results.get(scene)
        if not res:
            continue
        default = next((n for n, o in res["overrides"].items()
                        if is_default(o, rec.get("base_numerics")) and n in res["compare"]), None)
        if default is None:
            continue
        c, c0 = res["compare"][default], res["compare"][res["reference"]]
        rows.append((scene, res, c, c0))
    if rows:
        ref = rows[0][1]["overrides"][rows[0][1]["reference"]]
        def join(f):    # one value per scene, or one for all if they agree
            values = [f(r) for r in rows]
            return values[0] if len(set(values)) == 1 else " / ".join(values)
        out.append(
            f"* **Accuracy of the defaults** (`make bench-accuracy`, {_date(rec)}; ensembles of up to "
            f"{max(c['members'] for _, _, c, _ in rows)} members): against the stiffest reference ("
            + ", ".join(f"{k} {v}" for k, v in ref.items()) + ") the defaults take "
            + join(lambda r: f"{r[3]['nsteps'] / r[2]['nsteps']:.2g}x") + " fewer steps and "
            + join(lambda r: f"{r[3]['cost_s'] / r[2]['cost_s']:.2f}x") + " less loop time ("
            + join(lambda r: f"{SCENE_NAME[r[0]]}, {r[2]['natoms']:,} elements") + "), with errors of "
            + join(lambda r: f"{r[2]['n_fragments']['diff']:+.0f}") + " fragments (spreads "
            + join(lambda r: f"{r[3]['n_fragments']['std']:.2g}") + "), "
            + join(lambda r: f"{r[2]['largest_fraction']['diff']:+.2g}") + " in the largest fraction (spreads "
            + join(lambda r: f"{r[3]['largest_fraction']['std']:.2g}") + ") and "
            + join(lambda r: f"{r[2]['ke_ratio']['diff']:+.2g}") + " in the final kinetic-energy ratio (spreads "
            + join(lambda r: f"{r[3]['ke_ratio']['std']:.2g}") + "). "
            + "".join(s_ + " " for s_ in _earlier_scenes(rec))
            + "Interpretation and the other settings: `docs/accuracy_findings.md`.")
    paper = results.get("paper")
    if paper and rec.get("physics"):
        base = rec.get("base_numerics") or {}
        d = next((n for n, o in paper["overrides"].items() if is_default(o, base) and n in paper["compare"]), None)
        at_base = next((n for n, o in paper["overrides"].items() if n in paper["compare"] and o == {
            k: base[k] for k in ("contact_w0_dt", "contact_overlap")}), None)
        means = [c["largest_fraction"]["mean"] for n, c in paper["compare"].items() if not twin_of(n, paper)]
        phys = rec["physics"]
        if d:
            c = paper["compare"][d]["largest_fraction"]
            line = (f"* **The reference case disrupts almost completely**: largest fragment {c['mean']:.2f} +- "
                    f"{c['std'] / math.sqrt(paper['compare'][d]['members']):.2f} of the mass with the defaults, "
                    f"{min(means):.2f}-{max(means):.2f} over every numerical setting")
            named = [(k, what) for k, what in (("b0.06", "an off-centre hit (impact parameter 0.06 m)"),
                                               ("tau2", "stronger damping (tau = 2 l0/vs)")) if k in phys]
            if named:
                line += ("; " + " or ".join(f"{what}: {phys[k]['largest_fraction']['mean']:.2f}" for k, what in named)
                         + " change it" + (f" (at {', '.join(f'{k} {v}' for k, v in paper['overrides'][at_base].items())}, "
                                           f"where the head-on case gives "
                                           f"{paper['compare'][at_base]['largest_fraction']['mean']:.2f})"
                                           if at_base else ""))
            out.append(line + ".")
    return out


#: Section titles, for the README's pointer to a section without a record.
TITLES = {"styles": "Styles against stock LAMMPS", "scaling": "Cost and scaling, 1e3 to 1e6 elements",
          "stress": "Stability stress test", "accuracy": "Run time against error",
          "sorting": "Atom sorting"}


#: the parts of a record kept per part (bodies) that hold fragment statistics
FRAGMENT_PARTS = ("outcome", "outcome_offset")


def _older_records(recs):
    """The records (or parts, ``bodies: wave``) measured before the
    kernel-independent generation, and those of them with fragment
    statistics."""
    older, fragments = [], []
    for name, rec in sorted(recs.items()):
        if "stamp" in rec:
            if not rec["stamp"].get("blas"):
                older.append(name)
                if name in RECORDS_WITH_FRAGMENTS:
                    fragments.append(name)
            continue
        parts = [k for k, v in rec.items() if isinstance(v, dict) and "stamp" in v
                 and not v["stamp"].get("blas")]
        if parts:
            older.append(f"{name} ({', '.join(parts)})")
            fragments += [f"{name} {k}" for k in parts if k in FRAGMENT_PARTS]
    return older, fragments


def readme_block(recs, out):
    """The README's generated bullets: the headline numbers of the records
    (for a benchmark without one, where its section is)."""
    L = []
    for name, numbers in (("styles", lambda r: _readme_styles(r, recs.get("accuracy"))),
                          ("scaling", _readme_scaling), ("stress", _readme_stress),
                          ("accuracy", _readme_accuracy)):
        if name in recs:
            L += numbers(recs[name])
        else:
            L.append(f"* **{TITLES[name]}** (`make {'stress' if name == 'stress' else 'bench-' + name}`): "
                     f"no record yet; `docs/benchmarks.md`, section \"{TITLES[name]}\", keeps the "
                     "numbers as they were measured.")
    if "hardcore" in recs:
        from .hardcore import readme_lines
        L += readme_lines(recs["hardcore"])
    if "impact" in recs:
        L += _readme_impact(recs["impact"])
    older, fragments = _older_records(recs)
    if older:
        L.append(f"* (records made before commit {REPRODUCIBLE_GENERATION}, whose scenes were generated "
                 "with the machine's own BLAS rounding, the kernel not recorded: "
                 f"{', '.join(older)}. Their costs, volumes and wave speeds hold: the last bits of a "
                 "generated scene do not change them (styles and scaling do not generate through "
                 "the workflow at all)"
                 + (f"; the fragment statistics of {', '.join(fragments)} are one sample of a run "
                    "that the generation now starts in another last bit" if fragments else "")
                 + "; docs/reproducibility.md)")
    quick = sorted(n for n, r in recs.items() if r.get("quick"))
    if quick:
        L.append(f"* (records of --quick checks, not measurements: {', '.join(quick)})")
    return "\n".join(L) + "\n"


def _readme_impact(rec):
    gib = 1024.0 ** 3
    rss = rec.get("lammps_max_rss_bytes")
    when = f", {measured(rec['stamp'])}" if rec.get("stamp") else ""
    return [f"* **A million elements end to end** (`make bench-impact`{when}): the reference case "
            f"scaled {rec['scale']:g}x per edge, {rec['elements']:,} elements, {rec['nsteps']:,} steps "
            f"on {rec['np']} ranks: LAMMPS {_fmt(rec['lammps_wall_s'], '.0f')} s"
            + (f", {rss / gib:.2f} GiB on its largest rank" if rss else "")
            + f"; generating {rec['generate_s']:.0f} s, analysis and pictures {rec['analysis_s']:.0f} s "
            f"({(rec.get('analysis_max_rss_bytes') or 0) / gib:.1f} GiB)."]


def hardcore_section(rec, out_dir):
    from .hardcore import section
    return section(rec, out_dir)


# ==== balance
def balance_summary(rec):
    """Per scene and case: elements, median loop time, and at the end of
    the run the largest and smallest elements per rank (of the fastest
    repeat); the 2-rank efficiency t1 / (2 t2) of each 2-rank case."""
    out = {}
    for scene in rec["scenes"]:
        rows = {}
        for case in rec["cases"]:
            recs = [r for r in rec["runs"] if r["scene"] == scene and r["case_name"] == case]
            if not recs:
                continue
            best = min(recs, key=lambda r: r["loop_time"])
            rows[case] = dict(elements=best["elements"], nsteps=best["nsteps"],
                              loop=statistics.median(r["loop_time"] for r in recs),
                              loops=[r["loop_time"] for r in recs], comm=best["comm_s"],
                              cpu=best["cpu_percent"], atoms=best["atoms_per_rank"])
        t1 = rows.get("1 rank", {}).get("loop")
        for case, row in rows.items():
            row["efficiency"] = t1 / (2 * row["loop"]) if t1 and row is not rows.get("1 rank") else None
        out[scene] = rows
    return out


def balance_break_even(summary):
    """Sizes (elements) at which 2 balanced ranks beat 1, sizes at which
    they do not, and the size at which the balanced 2-rank efficiency,
    interpolated linearly in log(elements) between the two sizes around
    it, reaches 50 % (None if it does not cross)."""
    pts = sorted((rows["1 rank"]["elements"], rows["2 ranks, rcb"]["efficiency"])
                 for rows in summary.values() if "2 ranks, rcb" in rows and "1 rank" in rows)
    pays = [n for n, e in pts if e > 0.5]
    loses = [n for n, e in pts if e <= 0.5]
    even = None
    for (n0, e0), (n1, e1) in zip(pts, pts[1:]):
        if e0 <= 0.5 < e1:
            even = math.exp(math.log(n0) + (0.5 - e0) / (e1 - e0) * (math.log(n1) - math.log(n0)))
            break
    return pays, loses, even


def balance_section(rec, out_dir):
    from workflow import ranks
    summary = balance_summary(rec)
    lines = ["## Ranks and load balance (`make bench-balance`)", "",
             stamp_line(rec["stamp"]) + f" {rec['repeats']} interleaved repeats; median loop times.",
             "",
             "Each scene runs through the workflow on 1 rank, on 2 ranks with LAMMPS's fixed "
             "brick decomposition, and on 2 ranks with recursive coordinate bisection "
             "(`balance_every` steps: `comm_style tiled`, `balance 1.0 rcb` at the start, `fix "
             "balance ... 1.05 rcb`). Elements per rank are LAMMPS's `Nlocal` at the end of the "
             "run (max / min); 2-rank efficiency is t(1 rank) / (2 t(2 ranks)).", "",
             "| scene | elements | steps | case | loop time s | comm s | CPU % | elements per rank at the end (max / min) | 2-rank efficiency |",
             "|---|---|---|---|---|---|---|---|---|"]
    for scene, rows in summary.items():
        for case, r in rows.items():
            atoms = f"{r['atoms'][1]:.0f} / {r['atoms'][2]:.0f}" if r["atoms"] else "-"
            eff = f"{r['efficiency']:.2f}" if r["efficiency"] is not None else "-"
            lines.append(f"| {scene} | {r['elements']} | {r['nsteps']} | {case} | {r['loop']:.2f} | "
                         f"{_fmt(r['comm'], '.2f')} | {_fmt(r['cpu'], '.0f')} | {atoms} | {eff} |")
    pays, loses, even = balance_break_even(summary)
    lines += ["", "A second rank pays from "
              + (f"{min(pays)} elements" if pays else "none of these sizes")
              + (f" and not at {max(loses)}" if loses else "")
              + (f"; the balanced case's efficiency, interpolated in log(elements), reaches 50 % "
                 f"near {even:,.0f} elements" if even else "")
              + f"; `--np auto` gives a second rank from {2 * ranks.MIN_ELEMENTS_PER_RANK} elements "
              f"(`workflow.ranks.MIN_ELEMENTS_PER_RANK = {ranks.MIN_ELEMENTS_PER_RANK}`) and "
              f"rebalances every {ranks.BALANCE_EVERY} steps with more than one rank.", ""]
    return "\n".join(lines) + "\n"


# ==== the million-element impact
def impact_section(rec, out_dir):
    sc, b = rec["scene"], rec["baseline"]
    tgt, prj = sc["bodies"]["target"]["elements"], sc["bodies"]["projectile"]["elements"]
    steps, n, np_ = rec["nsteps"], rec["elements"], rec["np"]
    per = rec["loop_time"] / (n * steps)
    gib = 1024.0 ** 3
    lines = ["## A million elements end to end (`make bench-impact`, `make bench-scaling FULL=1`)", "",
             stamp_line(rec["stamp"]) + " One run.", "",
             f"The reference case scaled {rec['scale']:g}x per edge: a {'x'.join(map(str, tgt))} "
             f"target hit by a {'x'.join(map(str, prj))} projectile at {sc['impact']['speed']:g} m/s, "
             f"{sc['impact']['azimuth_deg']:g} deg (the reference's specific energy: a shattering "
             f"impact), {n:,} elements, {rec['duration']:g} s simulated in {steps:,} steps of "
             f"{rec['dt']:.3g} s, on {np_} ranks (`--np auto`) with the workflow's balance, "
             "checkpoints and snapshots, then `python -m analysis DIR --pictures`"
             + (f" (the LAMMPS stage is that of a run of the same scene started {rec['run_started']}, "
                "kept; every other stage was measured in this run)" if rec.get("reused_run") else "")
             + ".", "",
             "| stage | wall time s | peak resident set |", "|---|---|---|",
             f"| generate (lattice, bonds, data file, deck) | {rec['generate_s']:.1f} | - |",
             f"| LAMMPS (mpirun -np {np_}) | {_fmt(rec['lammps_wall_s'], '.0f')} | "
             f"{_fmt((rec['lammps_max_rss_bytes'] or float('nan')) / gib, '.2f')} GiB (largest rank); "
             f"LAMMPS's own allocation {_fmt(rec['memory_mb'], '.0f')} MiB per rank |",
             f"| analysis and pictures | {rec['analysis_s']:.1f} | "
             f"{_fmt((rec['analysis_max_rss_bytes'] or float('nan')) / gib, '.2f')} GiB |", "",
             f"The run directory holds {rec['run_dir_bytes'] / gib:.1f} GiB. LAMMPS's loop took "
             f"{rec['loop_time']:.0f} s at {_fmt(rec['cpu_percent'], '.0f')} % CPU, "
             f"{per:.3g} s per element-step (both ranks together)"
             + (f"; elements per rank at the end (average / max / min) "
                f"{' / '.join(f'{x:,.0f}' for x in rec['atoms_per_rank'])}" if rec["atoms_per_rank"] else "")
             + ". Where the time went (LAMMPS's breakdown, s, and share of the loop):", "",
             "| section | s | % |", "|---|---|---|"]
    for name, t in rec["sections"].items():
        lines.append(f"| {name} | {t:.1f} | {100 * t / rec['loop_time']:.1f} |")
    pre = rec.get("prefix") or []
    if pre:
        one = next((r["loop_time"] for r in pre if r["np"] == 1), None)
        from .impact import PREFIX_DURATION    # records written before each run kept it
        dur = pre[0].get("duration", PREFIX_DURATION)
        lines += ["", f"The first {dur:g} s of the same scene ({pre[0]['nsteps']:,} steps of "
                  f"{dur / pre[0]['nsteps']:.3g} s: the rule fits whole output intervals into the "
                  "shorter run) on 1 rank and on 2 "
                  "ranks, with the fixed brick decomposition and with rcb balance (elements per "
                  "rank at the end, average / max / min; 2-rank efficiency t(1) / (2 t(2))):", "",
                  "| case | loop time s | comm s | CPU % | elements per rank | efficiency |",
                  "|---|---|---|---|---|---|"]
        for r in pre:
            eff = f"{one / (r['np'] * r['loop_time']):.2f}" if one and r["np"] > 1 else "-"
            atoms = " / ".join(f"{x:,.0f}" for x in r["atoms_per_rank"]) or "-"
            lines.append(f"| {r['case']} | {r['loop_time']:.1f} | {_fmt(r['sections'].get('Comm'), '.1f')} | "
                         f"{_fmt(r['cpu_percent'], '.0f')} | {atoms} | {eff} |")
    lines += ["", f"The same ranks on a {b['n']}^3 block ({b['n'] ** 3:,} elements, {b['steps']} steps, "
              "`make bench-styles`'s decks) in the same run, seconds per element-step:", "",
              "| block | new | stock | new / stock |", "|---|---|---|---|"]
    cost = {}
    for case, run in zip(b["cases"], b["runs"]):
        cost[(case["kind"], case["styles"])] = run["loop_time"] / (run["natoms"] * run["nsteps"])
    for kind in ("quiet", "hot"):
        new, stock = cost.get((kind, "new")), cost.get((kind, "stock"))
        if new and stock:
            lines.append(f"| {kind} | {new:.3g} | {stock:.3g} | {new / stock:.2f} |")
    if cost.get(("hot", "stock")):
        lines += ["", f"Per element-step the impact costs {per / cost[('hot', 'stock')]:.2f}x the "
                  f"stock styles on the shattering block and {per / cost[('hot', 'new')]:.2f}x the "
                  "new styles there."]
    summ, val = rec.get("summary", {}), rec.get("validation") or {}
    lines += ["", f"Analysis: {summ.get('n_fragments', '-')} fragments, largest fraction "
              f"{_fmt(summ.get('largest_fraction'), '.3f')}"
              + (f"; validation {'passed' if val.get('ok') else 'failed'}" if "ok" in val else "")
              + f" (the catalog of the moment the run stops: the reference case runs 2 ms, which "
              f"scaled with the bodies' size is {2.0 * rec['scale']:.0f} ms here).", ""]
    from .impact import SLICES
    image, kept = Path(out_dir) / SLICES, RECORDS.parent / SLICES
    if not image.exists() and kept.exists() and not rec.get("quick"):
        import shutil      # the measurement writes it next to docs/benchmarks.md
        shutil.copy(kept, image)
    if image.exists():
        lines += [f"![cut through the impact plane of the million-element impact]({SLICES})", ""]
    return "\n".join(lines) + "\n"


# ==== the break record's cost
def record_cost_section(rec, out_dir):
    lines = ["## The break record outside the force computation (`make bench-record-cost`)", "",
             stamp_line(rec["stamp"]) + f" {rec['repeats']} interleaved repeats.", "",
             f"The shattering {rec['n']}^3 block of `make bench-scaling` (the new styles, "
             "bonds breaking and contacts forming), with the styles of the commit before the "
             f"change (`{rec['before']}`: the bond style gathers, sorts and writes the break record "
             "on rank 0 inside the force computation of every step with breaks) and of this commit "
             "(fix HARMONIC_BREAK buffers it and writes it at thermo steps). Loop time and LAMMPS's "
             "Bond section (s), minimum over repeats:", "",
             "| ranks | breaks | before: loop | after: loop | after / before | before: Bond | after: Bond |",
             "|---|---|---|---|---|---|---|"]
    for np_ in sorted({r["np"] for r in rec["runs"]}):
        by = {b: [r for r in rec["runs"] if r["np"] == np_ and r["build"] == b] for b in ("before", "after")}
        if not by["before"] or not by["after"]:
            continue
        lb, la = (min(r["loop_time"] for r in by[b]) for b in ("before", "after"))
        bb, ba = (min(r["sections"].get("Bond", float("nan")) for r in by[b]) for b in ("before", "after"))
        lines.append(f"| {np_} | {by['after'][0]['breaks']} | {lb:.2f} | {la:.2f} | **{la / lb:.2f}** | "
                     f"{bb:.2f} | {ba:.2f} |")
    lines += ["", "Both builds write the same number of breaks. On a loaded machine the 2-rank "
              "times are dominated by ranks losing their cores (see the stamp's load average).", ""]
    return "\n".join(lines) + "\n"


RENDERERS = {"styles": styles_section, "scaling": scaling_section, "impact": impact_section, "stress": stress_section,
             "accuracy": accuracy_section, "sorting": sorting_section, "hardcore": hardcore_section,
             "balance": balance_section, "record-cost": record_cost_section,
             "reproducibility": lambda rec, out_dir: reproducibility_section(rec, out_dir),
             "bodies": lambda rec, out_dir: bodies_section(rec, out_dir),
             "sweep": sweep_section, "analysis": analysis_section}


# ==== files

def markers(name):
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_section(text, name, body):
    """``text`` with ``body`` between the ``name`` markers (appended, with
    its markers, if they are absent)."""
    begin, end = markers(name)
    block = f"{begin}\n{body.rstrip()}\n{end}"
    i, j = text.find(begin), text.find(end)
    if i >= 0 and j > i:
        return text[:i] + block + text[j + len(end):]
    if i >= 0 or j >= 0:
        raise ValueError(f"unbalanced markers of section {name!r}")
    return text.rstrip() + "\n\n" + block + "\n"


def load_records(records=RECORDS):
    """``{name: record}`` of the records present in the directory ``records``."""
    out = {}
    for name in SECTIONS:
        path = Path(records) / f"{name}.json"
        if path.exists():
            out[name] = read_record(path)
    return out


def render(records=RECORDS, out=REPO / "docs" / "benchmarks.md", readme=REPO / "README.md", only=None):
    """Render the sections of the records in ``records`` into ``out`` (and
    its figures next to it) and, unless ``readme`` is None, the README's
    block; ``only``: these record names. Returns the names rendered."""
    recs = load_records(records)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = out.read_text() if out.exists() else DOC_TITLE
    done = []
    for name, rec in recs.items():
        if only and name not in only:
            continue
        text = replace_section(text, SECTIONS[name], RENDERERS[name](rec, out.parent))
        done.append(name)
    atomic_write_text(out, text)
    if readme is not None:
        readme = Path(readme)
        atomic_write_text(readme, replace_section(readme.read_text(), README_BLOCK,
                                                  readme_block(recs, out)))
    return done
