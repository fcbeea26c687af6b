"""The hard-core limit and the contact methods measured against it
(``python -m benchmarks hardcore``, ``make bench-hardcore``; issue 14).

1. **The hard-core limit.** With ``contact_method = "spring"`` the catalog
   converges about linearly to the limit of perfectly hard cores as
   ``contact_overlap`` shrinks. Ensembles at ``LIMIT_OVERLAPS`` (0.05,
   0.025, 0.0125) at ``omega0 dt = 0.05`` are fitted, statistic by
   statistic, with a straight line in the overlap weighted by the standard
   errors of the ensemble means; its value at zero overlap, with the
   standard error of the fit, is the estimate. Statistics: the number of
   fragments, the largest fragment's mass fraction, the final ratio of
   kinetic to initial energy, and the cumulative mass distribution F(n)
   (fraction of the mass in fragments of at most n elements) at the sizes
   ``CDF_SIZES``, each point extrapolated the same way.
2. **The fronts.** Today's defaults (spring, overlap 0.025 at
   omega0 dt = 0.2), two softer spring settings, the impulse method
   (``pair_style hardcore/impulse``) at several time steps and the
   subcycle method (``fix nve/subcycle``: the springs in substeps, by the
   elements that touch) at two overlaps and two steps, each an
   ensemble, compared with the limit: the difference of means, its
   standard error (the member spread and the fit's error together), and
   whether it lies within the *spread* (the standard deviation of one
   member of the stiffest spring ensemble). Cost: the mean LAMMPS loop time
   per member on one rank.

Both scenes of the accuracy benchmark (the reference case, 527 elements;
the 2x finer lattice, 4216 elements); members differ by ``perturbation =
1e-6`` and ``seed`` (1000 + member); every case of a scene runs
interleaved by member (``benchmarks.accuracy.ensemble_runs``), two
one-rank members at a time, so machine load spreads over all cases. The
record is rewritten after every member (``--resume`` continues).

    python -m benchmarks hardcore              # ~1 h on 2 shared cores
    python -m benchmarks hardcore --quick      # 2 members, reference case only
"""
import math
from pathlib import Path
import time

import numpy as np

from analysis.figures import fixed_layout, set_log

from .accuracy import (PERTURBATION, ensemble_runs, impact_scene, ks_distance, mass_samples,
                       with_numerics)
from .common import machine_stamp, measured, read_record, record_path, write_record

NAME = "hardcore"
HELP = "the hard-core limit of the catalog and the contact methods' cost against it (make bench-hardcore)"

LIMIT_OVERLAPS = (0.05, 0.025, 0.0125)
#: the reference case is cheap enough for one stiffer ensemble
LIMIT_OVERLAPS_BY_SCENE = {"paper": LIMIT_OVERLAPS + (0.00625,), "fine": LIMIT_OVERLAPS}
LIMIT_W0_DT = 0.05
MEMBERS = 8
#: sizes (elements) at which the cumulative mass distribution is compared
CDF_SIZES = (1, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144, 233, 377, 610, 987, 1597, 2584)
OBS = ("n_fragments", "largest_fraction", "ke_ratio")
SCENES = (("paper", 1), ("fine", 2))
#: today's defaults, named explicitly (a row keeps its meaning when the
#: workflow's defaults change)
SPRING_DEFAULT = dict(contact_method="spring", contact_overlap=0.025, contact_w0_dt=0.2)


def limit_case(overlap):
    return (f"limit-ov{overlap:g}",
            dict(contact_method="spring", contact_overlap=overlap, contact_w0_dt=LIMIT_W0_DT))


#: a second series towards the limit at the workflow's own w0 dt (0.2), to
#: stiffer contacts than the first can afford (reference case): how much the
#: estimate depends on the step the ensembles ran at. Its softest member is
#: today's defaults (spring-default).
CHECK_W0_DT = 0.2
CHECK_OVERLAPS = (0.0125, 0.00625, 0.003125)


def check_case(overlap):
    return (f"spring-ov{overlap:g}-w0dt{CHECK_W0_DT:g}",
            dict(contact_method="spring", contact_overlap=overlap, contact_w0_dt=CHECK_W0_DT))


def front_cases():
    """``(name, overrides, kind)``: the spring front (today's defaults and
    two softer contacts) and the impulse front (its contact limit as a
    fraction of d closed per step at vmax; the largest also lifts the
    motion limit, so that the bonds' limit T_spring/50 sets the step)."""
    return [("spring-default", dict(SPRING_DEFAULT), "spring"),
            ("spring-ov0.05", dict(SPRING_DEFAULT, contact_overlap=0.05), "spring"),
            ("spring-ov0.1", dict(SPRING_DEFAULT, contact_overlap=0.1), "spring"),
            ("impulse-0.025", dict(contact_method="impulse", impulse_move_fraction=0.025), "impulse"),
            ("impulse-0.05", dict(contact_method="impulse", impulse_move_fraction=0.05), "impulse"),
            ("impulse-0.1", dict(contact_method="impulse", impulse_move_fraction=0.1), "impulse"),
            # the step of T_spring/50 moves the fastest element 0.11 l0:
            # the run-time move check is lifted with it
            ("impulse-0.2-move0.15", dict(contact_method="impulse", impulse_move_fraction=0.2,
                                          max_move_fraction=0.15, halt_move_fraction=0.25),
             "impulse")] + subcycle_cases()


def subcycle_cases():
    """The subcycle front (fix nve/subcycle: the springs in substeps of
    contact_w0_dt / w0 by the elements that touch, within a step of
    subcycle_move_fraction d_min / vmax): stiffer cores cost substeps only
    where elements touch, so the front runs to stiffer contacts than the
    spring front can afford, at two steps."""
    cases = []
    for move in (0.1, 0.05):
        for overlap in (0.025, 0.00625):
            cases.append((f"subcycle-ov{overlap:g}-move{move:g}",
                          dict(contact_method="subcycle", contact_overlap=overlap,
                               subcycle_move_fraction=move), "subcycle"))
    return cases


#: the kinds of the fronts against the limit, with the marker and colour
#: of each on the work-precision figure
FRONTS = {"spring": ("o", "C0"), "impulse": ("s", "C3"), "subcycle": ("D", "C1")}
#: the workflow's default setting of each cheap method (the README's line)
CHEAP_DEFAULTS = {"impulse": "impulse-0.1", "subcycle": "subcycle-ov0.025-move0.1"}


# ---------------------------------------------------------------- statistics

def mass_cdf(sizes, grid=CDF_SIZES):
    """F(n): the fraction of the mass (elements) in fragments of at most n
    elements, at each n of ``grid``."""
    s = np.sort(np.asarray(sizes, float))
    total = s.sum()
    cum = np.cumsum(s)
    idx = np.searchsorted(s, grid, side="right")
    return np.where(idx > 0, cum[np.maximum(idx - 1, 0)] / total, 0.0)


def ensemble_stats(recs):
    """Mean, standard deviation and standard error of each statistic and of
    each point of F(n) over the members ``recs``."""
    out = {}
    n = len(recs)
    for k in OBS:
        a = np.array([r[k] for r in recs], float)
        out[k] = dict(mean=float(a.mean()), std=float(a.std(ddof=1)) if n > 1 else 0.0,
                      se=float(a.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0)
    F = np.array([mass_cdf(r["sizes"]) for r in recs])
    out["cdf"] = dict(mean=F.mean(axis=0).tolist(),
                      std=(F.std(axis=0, ddof=1) if n > 1 else 0 * F[0]).tolist(),
                      se=((F.std(axis=0, ddof=1) / math.sqrt(n)) if n > 1 else 0 * F[0]).tolist())
    loops = np.array([r["loop_time"] for r in recs], float)
    out["cost_s"] = float(loops.mean())
    out["cost_se"] = float(loops.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
    out["members"] = n
    out["nsteps"] = int(recs[0]["nsteps"])
    out["natoms"] = int(recs[0]["natoms"])
    out["valid"] = all(r.get("valid", True) for r in recs)
    return out


def linear_zero(x, y, se):
    """Weighted least-squares line through (x, y) with standard errors
    ``se``; its value at x = 0 and that value's standard error, the slope,
    and the reduced chi-square of the fit (1 degree of freedom for three
    points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = 1.0 / np.maximum(np.asarray(se, float), 1e-300) ** 2
    A = np.vstack([np.ones_like(x), x]).T
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, b = cov @ (A.T @ (w * y))
    chi2 = float(((y - a - b * x) ** 2 * w).sum() / max(len(x) - 2, 1))
    return float(a), float(math.sqrt(cov[0, 0])), float(b), chi2


def extrapolate(stats_by_overlap):
    """The hard-core limit from ``{overlap: ensemble_stats}``."""
    xs = sorted(stats_by_overlap)
    limit = {}
    for k in OBS:
        ys = [stats_by_overlap[x][k]["mean"] for x in xs]
        ses = [stats_by_overlap[x][k]["se"] for x in xs]
        a, sa, b, chi2 = linear_zero(xs, ys, ses)
        limit[k] = dict(value=a, se=sa, slope=b, chi2=chi2)
    F = []
    for g in range(len(CDF_SIZES)):
        ys = [stats_by_overlap[x]["cdf"]["mean"][g] for x in xs]
        ses = [max(stats_by_overlap[x]["cdf"]["se"][g], 1e-6) for x in xs]
        a, sa, _, _ = linear_zero(xs, ys, ses)
        F.append((min(max(a, 0.0), 1.0), sa))
    limit["cdf"] = dict(value=[f for f, _ in F], se=[s for _, s in F])
    # spread: one member of the stiffest ensemble
    stiff = stats_by_overlap[xs[0]]
    limit["spread"] = {k: stiff[k]["std"] for k in OBS}
    limit["spread"]["cdf"] = float(np.max(stiff["cdf"]["std"]))
    limit["overlaps"] = xs
    return limit


def against_limit(stats, limit):
    """Differences of one ensemble from the limit: per statistic the
    difference, its standard error (ensemble and fit), and whether it is
    within the limit's spread; for F(n) the largest difference over the
    sizes and the same test."""
    out = {}
    for k in OBS:
        diff = stats[k]["mean"] - limit[k]["value"]
        se = math.sqrt(stats[k]["se"] ** 2 + limit[k]["se"] ** 2)
        out[k] = dict(diff=diff, se=se, within=abs(diff) <= limit["spread"][k])
    d = np.abs(np.array(stats["cdf"]["mean"]) - np.array(limit["cdf"]["value"]))
    g = int(np.argmax(d))
    se = math.sqrt(stats["cdf"]["se"][g] ** 2 + limit["cdf"]["se"][g] ** 2)
    out["cdf"] = dict(diff=float(d[g]), at=CDF_SIZES[g], se=se,
                      within=float(d[g]) <= limit["spread"]["cdf"])
    out["all_within"] = all(out[k]["within"] for k in OBS) and out["cdf"]["within"]
    return out


def analyse(res):
    """Limit, per-case statistics and comparisons of one scene's runs."""
    runs = res["runs"]
    stats = {n: ensemble_stats(r) for n, r in runs.items() if len(r) > 1}
    by_overlap = {ov: s for n, s in stats.items() if res["kinds"].get(n) == "limit"
                  for ov in [res["overrides"][n]["contact_overlap"]]}
    out = dict(stats=stats)
    check = {ov: s for n, s in stats.items()
             if res["kinds"].get(n) == "check" or n == "spring-default"
             for ov in [res["overrides"][n]["contact_overlap"]]}
    if len(check) >= 3:
        out["check"] = extrapolate(check)
    if len(by_overlap) >= 2:
        limit = extrapolate(by_overlap)
        out["limit"] = limit
        out["compare"] = {n: against_limit(s, limit) for n, s in stats.items()}
        stiff = runs[limit_case(min(by_overlap))[0]]
        out["ks_floor"] = ks_distance(mass_samples(stiff[: len(stiff) // 2]),
                                      mass_samples(stiff[len(stiff) // 2:]))
        out["ks"] = {n: ks_distance(mass_samples(r), mass_samples(stiff)) for n, r in runs.items()
                     if len(r) > 1}
    return out


# ---------------------------------------------------------------- measurement

PER_STEP_N, PER_STEP_STEPS, PER_STEP_REPEATS = 46, 510, 4


def per_step_points():
    """Item 4: the block of ``make bench-scaling`` (46^3, its decks), quiet
    and shattering, on 1 and 2 ranks: the impulse styles and stock at the
    impulse method's time step for the reference impact, the spring styles
    and stock at the spring rule's step (as ``bench-scaling``)."""
    from workflow.rundir import plan
    from .common import PAPER
    import tomllib
    from .styles import Block, Case
    data = tomllib.loads(PAPER.read_text())
    data["numerics"]["contact_method"] = "impulse"
    dt_imp = plan(data).numerics.dt_rule
    pts = []
    for kind in ("quiet", "hot"):
        block = Block(n=PER_STEP_N, steps=PER_STEP_STEPS, kind=kind)
        for r in (1, 2):
            pts += [(block, Case("impulse", "impulse", r, kind, dt=dt_imp)),
                    (block, Case("stock, impulse dt", "stock", r, kind, dt=dt_imp)),
                    (block, Case("spring", "new", r, kind)),
                    (block, Case("stock", "stock", r, kind))]
    return pts


def measure_per_step(workdir, repeats=PER_STEP_REPEATS):
    from dataclasses import asdict
    from .styles import measure_cases
    pts = per_step_points()
    ref, runs = measure_cases(pts, repeats, Path(workdir) / "per_step")
    return dict(reference=ref, repeats=repeats,
                points=[dict(block=asdict(b), case=asdict(c)) for b, c in pts], runs=runs)


def add_arguments(ap):
    ap.add_argument("--members", type=int, default=MEMBERS, help=f"members per ensemble ({MEMBERS})")
    ap.add_argument("--workers", type=int, default=2, help="one-rank members run at once")
    ap.add_argument("--scenes", default="paper,fine", help="comma-separated: paper,fine")
    ap.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--resume", action="store_true",
                    help="keep the members already in the record, run only the missing ones")
    ap.add_argument("--quick", action="store_true",
                    help="2 members, reference case, a few cases: a check, not a measurement")
    ap.add_argument("--per-step-only", action="store_true",
                    help="only the per-step cost on the bench-scaling block (kept with --resume)")
    ap.add_argument("--no-per-step", action="store_true", help="skip the per-step cost")


def scene_cases(scene="paper", quick=False):
    cases = [limit_case(ov) + ("limit",) for ov in LIMIT_OVERLAPS_BY_SCENE[scene]] + front_cases()
    if scene == "paper":
        cases += [check_case(ov) + ("check",) for ov in CHECK_OVERLAPS]
    if quick:
        keep = {"limit-ov0.05", "limit-ov0.025", "spring-default", "impulse-0.05"}
        cases = [c for c in cases if c[0] in keep]
    return cases


def measure(args, workdir, command):
    t0 = time.perf_counter()
    path = Path(args.records) if getattr(args, "records", None) else record_path(NAME, args.quick)
    if args.resume and path.exists():
        saved = read_record(path)
    else:
        saved = dict(benchmark=NAME, results={}, quick=bool(args.quick), total_s=0.0)
    members = 2 if args.quick else args.members
    scenes = [("paper", 1)] if args.quick else \
        [(s, r) for s, r in SCENES if s in set(filter(None, args.scenes.split(",")))]
    only = set(filter(None, args.cases.split(",")))
    ran = set()    # the cases that got new members

    def save():
        write_record(path, saved)

    if args.per_step_only:
        scenes = []
    for scene, refine in scenes:
        res = saved["results"].setdefault(scene, dict(refine=refine, overrides={}, kinds={}, runs={}))
        cases = [c for c in scene_cases(scene, args.quick) if not only or c[0] in only]
        base = impact_scene(refine)
        for n, o, kind in cases:
            res["overrides"][n] = o
            res["kinds"][n] = kind

        def on_record(runs, res=res):
            res["runs"].update(runs)
            save()

        before = {n: len(res["runs"].get(n, [])) for n, _, _ in cases}
        runs = ensemble_runs([(n, with_numerics(base, **o)) for n, o, _ in cases], members,
                             Path(workdir) / scene, workers=args.workers,
                             existing={n: res["runs"].get(n, []) for n, _, _ in cases},
                             on_record=on_record)
        res["runs"].update(runs)
        ran |= {n for n, _, _ in cases if len(res["runs"].get(n, [])) > before[n]}
        save()
    if not args.no_per_step and not args.quick:
        saved["per_step"] = measure_per_step(workdir)
        save()
    version = next((r["version"] for res in saved["results"].values() for rs in res["runs"].values()
                    for r in rs), None)
    if "stamp" not in saved or not args.resume:
        saved["stamp"] = machine_stamp(version)
        saved["command"] = f"`{command}`"
        saved.pop("resumed", None)
    elif ran:
        # the members run by this --resume, on their own machine stamp
        saved.setdefault("resumed", []).append(dict(stamp=machine_stamp(version), command=f"`{command}`",
                                                    cases=sorted(ran)))
    saved["members"] = members
    saved["perturbation"] = PERTURBATION
    saved["limit_overlaps"] = {k: list(v) for k, v in LIMIT_OVERLAPS_BY_SCENE.items()}
    saved["limit_w0_dt"] = LIMIT_W0_DT
    saved["cdf_sizes"] = list(CDF_SIZES)
    saved["total_s"] = saved.get("total_s", 0.0) + time.perf_counter() - t0
    return saved


# ---------------------------------------------------------------- rendering

SCENE_NAME = {"paper": "reference case", "fine": "2x finer lattice"}
TARGET, AIM = 0.2, 0.1     # loop time against today's defaults (issue 14 item 3)


def _pm(v, se, digits=3):
    return f"{v:.{digits}g} ± {se:.2g}"


def _plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [("n_fragments", "|Δ n_fragments|"), ("largest_fraction", "|Δ largest_fraction|"),
            ("ke_ratio", "|Δ KE ratio|"), ("cdf", "max |Δ F(n)|, mass distribution")]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.8))
    styles = dict(FRONTS, limit=("^", "C2"))
    fills = {"paper": True, "fine": False}
    for ax, (key, label) in zip(axes, keys):
        for scene, res in results.items():
            a = res.get("analysis") or {}
            if "compare" not in a:
                continue
            for kind in styles:
                names = [n for n in a["compare"] if res["kinds"].get(n) == kind]
                pts = sorted((a["stats"][n]["cost_s"], a["compare"][n][key]["diff"],
                              a["compare"][n][key]["se"]) for n in names)
                if not pts:
                    continue
                xs, ys, es = (np.array(v) for v in zip(*pts))
                marker, col = styles[kind]
                ax.errorbar(xs, np.abs(ys), yerr=es, fmt=marker + "-", color=col, capsize=2,
                            mfc=col if fills.get(scene, True) else "white", ms=6,
                            label=f"{kind} ({SCENE_NAME.get(scene, scene)})")
            spread = a["limit"]["spread"][key] if key != "cdf" else a["limit"]["spread"]["cdf"]
            ax.axhline(spread, ls="--", lw=0.8, color="0.4" if fills.get(scene, True) else "0.7")
            d = a["stats"].get("spring-default")
            if d:
                ax.axvline(d["cost_s"], ls=":", lw=0.8, color="C0")
        set_log(ax, "xy")
        ax.set_xlabel("loop time per member, 1 rank (s)")
        ax.set_ylabel(label)
    axes[0].set_title("against the extrapolated hard-core limit; dashed: spread of one member; "
                      "dotted: today's defaults", fontsize=8, loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=6, fontsize=8)
    fixed_layout(fig, cols=4, bottom=1.1)     # the legend below the axes
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _limit_table(res, a, rec):
    L = ["| ensemble | steps | members | cost (s) | n_fragments | largest_fraction | KE ratio |",
         "|---|---|---|---|---|---|---|"]
    for ov in sorted(a["limit"]["overlaps"], reverse=True):
        n = limit_case(ov)[0]
        s = a["stats"].get(n)
        if not s:
            continue
        L.append(f"| spring, overlap {ov:g}, w0 dt {rec['limit_w0_dt']:g} | {s['nsteps']} | "
                 f"{s['members']} | {s['cost_s']:.2f} | "
                 + " | ".join(f"{_pm(s[k]['mean'], s[k]['se'])} (spread {s[k]['std']:.2g})"
                              for k in OBS) + " |")
    lim = a["limit"]
    chk = a.get("check")
    if chk:
        for ov in sorted(chk["overlaps"], reverse=True):
            n = "spring-default" if ov == SPRING_DEFAULT["contact_overlap"] else check_case(ov)[0]
            s = a["stats"].get(n)
            if s:
                L.append(f"| check: spring, overlap {ov:g}, w0 dt {CHECK_W0_DT:g} | {s['nsteps']} | "
                         f"{s['members']} | {s['cost_s']:.2f} | "
                         + " | ".join(f"{_pm(s[k]['mean'], s[k]['se'])} (spread {s[k]['std']:.2g})"
                                      for k in OBS) + " |")
        L.append(f"| check: the same at w0 dt {CHECK_W0_DT:g} (overlap -> 0) | - | - | - | "
                 + " | ".join(f"{_pm(chk[k]['value'], chk[k]['se'])} (spread {chk['spread'][k]:.2g}, "
                              f"chi2 {chk[k]['chi2']:.2g})" for k in OBS) + " |")
    L.append("| **hard-core limit** (overlap -> 0) | - | - | - | "
             + " | ".join(f"**{_pm(lim[k]['value'], lim[k]['se'])}** (spread {lim['spread'][k]:.2g}, "
                          f"slope {lim[k]['slope']:.3g}, chi2 {lim[k]['chi2']:.2g})" for k in OBS) + " |")
    L.append("")
    sizes = rec["cdf_sizes"]
    L += ["Cumulative mass distribution F(n) (fraction of the mass in fragments of at most n "
          "elements) at the limit, ± the fit's standard error:", "",
          "| n | " + " | ".join(str(n) for n in sizes) + " |",
          "|---|" + "---|" * len(sizes),
          "| F(n) | " + " | ".join(f"{v:.3f} ± {s:.3f}" for v, s in zip(lim["cdf"]["value"],
                                                                        lim["cdf"]["se"])) + " |", ""]
    return L


def _front_table(res, a):
    base = a["stats"].get("spring-default")
    L = ["| case | numerics | steps | members | cost (s) | cost / defaults | n_fragments | "
         "largest_fraction | KE ratio | max abs(ΔF(n)) | KS mass | within spread |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, c in a["compare"].items():
        if res["kinds"].get(n) in ("limit", "check"):
            continue
        s = a["stats"][n]
        o = ", ".join(f"{k}={v}" for k, v in res["overrides"][n].items())
        ratio = f"{s['cost_s'] / base['cost_s']:.3f}" if base else "-"
        mark = {True: " ✓", False: ""}
        cells = [f"{s[k]['mean']:.4g}: {c[k]['diff']:+.3g} ± {c[k]['se']:.2g}{mark[c[k]['within']]}"
                 for k in OBS]
        cdf = f"{c['cdf']['diff']:.3f} (n = {c['cdf']['at']}){mark[c['cdf']['within']]}"
        label = f"**{n}**" if n == "spring-default" else n
        outside = [k for k in OBS + ("cdf",) if not c[k]["within"]]
        verdict = "yes" if not outside else "no: " + ", ".join("F(n)" if k == "cdf" else k for k in outside)
        L.append(f"| {label} | {o} | {s['nsteps']} | {s['members']} | "
                 f"{s['cost_s']:.2f} ± {s['cost_se']:.2f} | {ratio} | " + " | ".join(cells)
                 + f" | {cdf} | {a['ks'][n]:.3f} | {verdict} |")
    L.append("")
    return L


def _verdicts(res, a):
    base = a["stats"].get("spring-default")
    if not base:
        return []
    d = a["compare"]["spring-default"]
    L = [f"* today's defaults (`spring-default`): "
         + "; ".join(f"{k} {d[k]['diff']:+.3g} ± {d[k]['se']:.2g}" for k in OBS)
         + f"; F(n) off by {d['cdf']['diff']:.3f} at most: "
         + ("**within** the spread on every statistic" if d["all_within"] else
            "**outside** the spread on " + ", ".join(k for k in OBS + ("cdf",) if not d[k]["within"]))
         + "."]
    chk = a.get("check")
    if chk:
        lim = a["limit"]
        L.append(f"* the second series (w0 dt {CHECK_W0_DT:g}, overlap down to "
                 f"{min(chk['overlaps']):g}) reaches "
                 + "; ".join(f"{k} {chk[k]['value']:.4g} ± {chk[k]['se']:.2g}" for k in OBS)
                 + " at zero overlap, against " + "; ".join(f"{lim[k]['value']:.4g}" for k in OBS)
                 + ": the estimate's dependence on the step the spring ensembles ran at. Against it "
                 "the impulse and subcycle settings differ by "
                 + "; ".join(f"`{n}` " + ", ".join(f"{k} {a['stats'][n][k]['mean'] - chk[k]['value']:+.3g}"
                                                   for k in OBS)
                             for n in a["compare"] if res["kinds"].get(n) in ("impulse", "subcycle"))
                 + ".")
    for kind in ("impulse", "subcycle"):
        L += _cheapest(res, a, kind, base, d)
    return L


def _cheapest(res, a, kind, base, d):
    """The cheapest setting of ``kind`` within the spread on every
    statistic (else on every one but the KE ratio), against the targets."""
    names = [n for n in a["compare"] if res["kinds"].get(n) == kind]
    if not names:
        return []

    def verdict(ratio):
        return (f"**{ratio:.3f}x** the loop time of today's defaults (target <= {TARGET}: "
                f"**{'met' if ratio <= TARGET else 'missed'}**; aim {AIM}: "
                f"**{'met' if ratio <= AIM else 'missed'}**)")
    within = [(a["stats"][n]["cost_s"] / base["cost_s"], n) for n in names if a["compare"][n]["all_within"]]
    if within:
        ratio, n = min(within)
        return [f"* cheapest {kind} setting within the spread on every statistic: `{n}`, {verdict(ratio)}."]
    L = [f"* no {kind} setting is within the spread on every statistic."]
    near = [(a["stats"][n]["cost_s"] / base["cost_s"], n) for n in names
            if all(a["compare"][n][k]["within"] for k in OBS + ("cdf",) if k != "ke_ratio")]
    if near:
        ratio, n = min(near)
        L.append(f"* cheapest {kind} setting within the spread on every statistic but the KE ratio: "
                 f"`{n}`, {verdict(ratio)}; its KE ratio differs from the limit by "
                 f"{a['compare'][n]['ke_ratio']['diff']:+.3g} ± {a['compare'][n]['ke_ratio']['se']:.2g}, "
                 f"today's defaults by {d['ke_ratio']['diff']:+.3g} ± {d['ke_ratio']['se']:.2g}.")
    return L


PER_STEP_TARGETS = {"hot": 1.3, "quiet": 1.1}    # issue 14 item 4


def _per_step_report(ps):
    """Item 4: time per element-step by case, ratios against stock at the
    same time step, and where the difference goes (LAMMPS's sections)."""
    pts = ps["points"]
    by = {}
    for r in ps["runs"]:
        p = pts[r["case"]]
        key = (p["case"]["label"], p["case"]["kind"], p["case"]["ranks"])
        per = r["natoms"] * r["nsteps"]
        by.setdefault(key, []).append(dict(r, per=per))
    n = pts[0]["block"]["n"]
    L = ["#### Per-step cost on the shattering block", "",
         f"The {n}^3 block and decks of `make bench-scaling` (`benchmarks.styles.deck`; "
         f"{pts[0]['block']['steps']} steps, {ps['repeats']} repeats, interleaved): *impulse* = "
         "`harmonic/break` + `hardcore/impulse`, *spring* = `harmonic/break` + `hardcore/inelastic`, "
         "each against stock (`harmonic` + `pair_style zero`) at the same time step: the impulse "
         f"rule's ({pts[0]['case']['dt']:.3g} s) and the spring rule's "
         f"({ps['reference']['dt']:.3g} s) for the reference impact. Time per element-step from "
         "the fastest repeat (median in brackets); *quiet*: at rest, *hot*: bonds break and "
         "contacts form.", "",
         "| scene | ranks | impulse (s) | stock, impulse dt (s) | impulse / stock | spring (s) | "
         "stock (s) | spring / stock | bonds broken (impulse) | collisions or contacts at the end |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    parts = []
    verdict = []
    for kind in ("quiet", "hot"):
        for ranks in (1, 2):
            def best(label):
                rs = by.get((label, kind, ranks), [])
                if not rs:
                    return None, None, None
                t = sorted(x["loop_time"] / x["per"] for x in rs)
                return t[0], t[len(t) // 2], min(rs, key=lambda x: x["loop_time"] / x["per"])
            imp, imp_med, imp_run = best("impulse")
            st, st_med, st_run = best("stock, impulse dt")
            sp, sp_med, _ = best("spring")
            so, so_med, _ = best("stock")
            if imp is None or st is None:
                continue
            L.append(f"| {kind} | {ranks} | {imp:.3g} ({imp_med:.3g}) | {st:.3g} ({st_med:.3g}) | "
                     f"**{imp / st:.2f}** ({imp_med / st_med:.2f}) | "
                     + (f"{sp:.3g} ({sp_med:.3g}) | {so:.3g} ({so_med:.3g}) | {sp / so:.2f} ({sp_med / so_med:.2f})"
                        if sp and so else "- | - | -")
                     + f" | {int(imp_run['bonds0'] - imp_run['bonds']):,} | {int(imp_run['contacts'])} |")
            target = PER_STEP_TARGETS[kind]
            verdict.append(f"{kind}, {ranks} rank{'s' if ranks > 1 else ''}: {imp / st:.2f}x "
                           f"(target <= {target}: **{'met' if imp / st <= target else 'missed'}**)")
            if ranks == 1:
                secs = sorted(set(imp_run["sections"]) | set(st_run["sections"]))
                parts.append((kind, {k: (imp_run["sections"].get(k, 0.0) - st_run["sections"].get(k, 0.0))
                                     / st_run["loop_time"] for k in secs}))
    L += ["", "Impulse against stock: " + "; ".join(verdict) + ".", "",
          "Where the impulse styles' extra time goes (1 rank, fastest repeats, extra time by LAMMPS "
          "section as a fraction of the stock loop; the collisions and their contact list are in "
          "*Modify*, the internal fix's `pre_force`; the bond style's dashpot and break bookkeeping "
          "in *Bond*):", "",
          "| scene | " + " | ".join(k for k in parts[0][1]) + " |" if parts else "",
          "|---|" + "---|" * len(parts[0][1]) if parts else ""]
    for kind, d in parts:
        L.append(f"| {kind} | " + " | ".join(f"{v:+.3f}" for v in d.values()) + " |")
    L.append("")
    return L


def section(rec, out_dir):
    results = rec["results"]
    for res in results.values():
        res["analysis"] = analyse(res)
    png = "hardcore_work_precision.png"
    _plot(results, Path(out_dir) / png)
    from .common import stamp_line
    L = ["## The hard-core limit and the contact methods (`make bench-hardcore`)", "",
         f"{rec.get('command', 'python -m benchmarks hardcore')} ({rec['total_s'] / 60:.0f} min). "
         + stamp_line(rec["stamp"])]
    for again in rec.get("resumed", []):
        L[-1] += (f" The cases {', '.join(f'`{n}`' for n in again['cases'])} were measured again by "
                  f"{again['command']}: " + stamp_line(again["stamp"]))
    L += ["",
         f"Ensembles of {rec['members']} members (perturbation {rec['perturbation']:g} l0, seeds "
         "1000 + member), each member on one rank, two at a time, every case of a scene "
         "interleaved by member; cost = mean LAMMPS loop time per member ± its standard error. "
         "**The hard-core limit**: spring ensembles at decreasing overlap "
         f"(w0 dt {rec['limit_w0_dt']:g}; the overlaps in each table), "
         "each statistic fitted by a straight line in the overlap (weights 1/se^2) and taken at "
         "zero overlap, ± the fit's standard error (chi2: reduced chi-square of the fit, one degree "
         "of freedom). *Spread*: the standard deviation of one member of the stiffest ensemble. "
         "Each case's difference from the limit is ± the standard errors of its mean and of the "
         "limit together; *within spread*: every statistic, and F(n) at every size, differs from "
         "the limit by less than one member's spread (✓ marks each that does). KS mass: Kolmogorov-Smirnov distance of the "
         "pooled mass-weighted size distribution from the stiffest ensemble's (its floor, half "
         "against half of that ensemble, below each table).", ""]
    for scene, res in results.items():
        a = res["analysis"]
        if "limit" not in a:
            continue
        natoms = next(iter(a["stats"].values()))["natoms"]
        L += [f"#### {SCENE_NAME.get(scene, scene)} ({natoms} elements)", ""]
        L += _limit_table(res, a, rec)
        L += _front_table(res, a)
        L += [f"KS floor: {a['ks_floor']:.3f}.", ""]
        L += _verdicts(res, a) + [""]
    L += [f"![work-precision: spring, impulse and subcycle fronts]({png})", ""]
    if rec.get("per_step"):
        L += _per_step_report(rec["per_step"])
    for res in results.values():
        res.pop("analysis", None)
    return "\n".join(L)


WORDS = {"n_fragments": "fragments", "largest_fraction": "largest fraction",
         "ke_ratio": "KE ratio", "cdf": "mass distribution"}


def _signed(x):
    return f"{round(x, 1) + 0.0:+.1f}"


def readme_lines(rec):
    """The README's bullet: the limit of each scene, and the spring defaults
    and the workflow's impulse setting against it."""
    parts = []
    for scene, res in rec["results"].items():
        a = analyse(res)
        if "limit" not in a or "spring-default" not in a["stats"]:
            continue
        lim, base = a["limit"], a["stats"]["spring-default"]
        text = (f"{SCENE_NAME.get(scene, scene)}: {lim['n_fragments']['value']:.0f} ± "
                f"{lim['n_fragments']['se']:.1f} fragments, largest fraction "
                f"{lim['largest_fraction']['value']:.3f}; the spring defaults "
                f"{_signed(a['compare']['spring-default']['n_fragments']['diff'])} fragments")
        for method, name in CHEAP_DEFAULTS.items():    # the workflow's default of each
            if name not in a["stats"]:
                continue
            c = a["compare"][name]
            off = [k for k in OBS + ("cdf",) if not c[k]["within"]]
            text += (f", `contact_method = \"{method}\"` {_signed(c['n_fragments']['diff'])} fragments at "
                     f"{a['stats'][name]['cost_s'] / base['cost_s']:.2f}x their loop time ("
                     + ("within the spread" if not off else
                        "outside the spread on " + ", ".join(WORDS[k] for k in off))
                     + ")")
        parts.append(text)
    if not parts:
        return []
    return [f"* **The hard-core limit** (`make bench-hardcore`, {measured(rec['stamp'])}; ensembles "
            f"of {rec.get('members')} members, spring contacts extrapolated to zero overlap): "
            + "; ".join(parts) + ". The default stays `spring` (docs/decisions.md 5.2.34, 5.2.58)."]

