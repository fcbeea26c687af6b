"""``make bench-styles``: the project's styles against stock LAMMPS.

    python -m benchmarks.styles --out docs/benchmarks.md

A simple-cubic block of ``n^3`` elements (125,000 by default) with the
reference material of docs/model.md section 3, run for 500 steps by
``build/lmp`` with

* **new**: ``bond_style harmonic/break`` + ``pair_style hardcore/inelastic``;
* **stock**: ``bond_style harmonic`` (``K = k/2``: stock LAMMPS has
  ``E = K (r - r0)^2``) + ``pair_style zero`` with the same cut-off ``d``;

and the same lattice, bonds, neighbour and ghost settings, ``special_bonds
lj/coul 1 1 1`` and ``comm_modify vel yes``. Variants price each feature:
``tau = 0`` (no dashpot), ``f = 0.9`` (weakening bookkeeping on), and a stock
``pair_style soft`` with ``A = 0`` (a stock pair loop over the same
neighbour list, no force), so the cost of looping over contacts at all is
separated from the cost of this pair style.

Two scenes (decision, documented in the report):

* **quiet**: every element displaced at random by up to ``0.002 l0`` per
  component (``displace_atoms random``, seeded, independent of the number
  of ranks), at rest. Bonds stretch to at most a quarter of the breakup
  strain, so no bond breaks and no contact forms; the run measures the
  per-step overhead of the styles, which is what the targets are about.
* **hot**: velocities uniform per component with r.m.s. ``sigma = 200 m/s``
  (from a hash of the atom ID: the same on any number of ranks), no
  displacement. About half of the bonds break within the run and a few per
  cent of the elements are in contact at its end (both measured and
  reported): the cost of the styles where an impact shatters the body.

Numerics follow the project's rule (``workflow.numerics``) for the reference
impact (3.162 km/s): ``vmax = vmax_safety * 3162 m/s``, ``dt =
contact_w0_dt / omega`` with ``omega = vmax / (overlap d)``, skin ``max(0.2
l0, 4 vmax dt)``, ghost cut-off ``max(1.1 lbar, d, 1.5 l0) + skin``.

For ``bench-scaling`` (issue 5): :class:`Scene` takes the block size ``n``,
:func:`deck` writes the input of one :class:`Case` for any scene, and
:func:`measure` runs a list of cases interleaved; a scaling benchmark can
call these with its own sizes and write its own section of the same file.
"""
import argparse
from dataclasses import dataclass, replace, asdict
import json
import math
import os
from pathlib import Path
import statistics
import sys
import tempfile

from .common import (REPO, LammpsFailed, loadavg, machine_stamp, replace_section,
                     run_interleaved, run_lammps, stamp_line)

SECTION = "bench-styles"
SOURCE_S_PER_ELEMENT_STEP = 4e-4     # docs/model.md sec. 3: Pentium 166 MHz
REFERENCE_IMPACT_SPEED = 3162.0      # m/s, docs/model.md sec. 3
TARGET_RATIO, AIM_RATIO, TARGET_SPEEDUP_GAP = 1.3, 1.1, 0.10


def _numerics_defaults():
    """The project's numerics factors (``[numerics]`` defaults)."""
    from workflow.scene import numerics_defaults
    names = ("vmax_safety", "contact_overlap", "contact_w0_dt", "skin_over_l0",
             "comm_margin", "steps_per_spring_period")
    d = numerics_defaults()
    return {k: d[k] for k in names}


# ---------------------------------------------------------------- scene

@dataclass(frozen=True)
class Scene:
    """A block of ``n^3`` elements and the numerics of the run."""
    n: int = 50
    l0: float = 0.02             # m
    m: float = 0.0216            # kg
    k: float = 3.375e8           # N/m
    lbar_over_l0: float = 1.016
    tau: float = 1.6e-4          # s
    f: float = 1.0
    r0_over_l0: float = 0.45     # contact distance d = 2 r0
    eta: float = 0.2
    steps: int = 500
    kind: str = "quiet"          # "quiet" or "hot"
    displace_over_l0: float = 0.002   # quiet: max random displacement per component
    sigma: float = 200.0         # hot: r.m.s. velocity per component (m/s)
    seed: int = 4928

    def __post_init__(self):
        if self.kind not in ("quiet", "hot"):
            raise ValueError(f"scene kind must be 'quiet' or 'hot', not {self.kind!r}")
        if self.n < 2:
            raise ValueError(f"block size n must be >= 2, not {self.n}")

    @property
    def natoms(self):
        return self.n ** 3

    @property
    def nbonds(self):
        return 3 * self.n ** 2 * (self.n - 1)

    @property
    def d(self):
        return 2 * self.r0_over_l0 * self.l0

    @property
    def lbar(self):
        return self.lbar_over_l0 * self.l0

    def numerics(self):
        """vmax, omega, dt, skin, ghost cut-off by the project's rule."""
        nm = _numerics_defaults()
        vmax = nm["vmax_safety"] * REFERENCE_IMPACT_SPEED
        omega = vmax / (nm["contact_overlap"] * self.d)
        t_spring = 2 * math.pi * math.sqrt(0.5 * self.m / self.k)
        dt = min(nm["contact_w0_dt"] / omega, t_spring / nm["steps_per_spring_period"])
        skin = max(nm["skin_over_l0"] * self.l0, 4 * vmax * dt)
        comm = max(self.lbar * (1 + nm["comm_margin"]), self.d, 1.5 * self.l0) + skin
        return dict(vmax=vmax, overlap=nm["contact_overlap"], omega=omega, dt=dt,
                    omega_dt=omega * dt, t_spring=t_spring, skin=skin, comm=comm)


@dataclass(frozen=True)
class Case:
    """One measured configuration: styles, feature switches, ranks."""
    label: str
    styles: str = "new"          # "new", "stock" or "stock-soft"
    ranks: int = 1
    kind: str = "quiet"
    tau: float | None = None     # None: the scene's
    f: float | None = None
    skin_over_l0: float | None = None   # None: the project's rule; else the
                                        # pair list's skin after create_bonds

    def __str__(self):
        return f"{self.label} ({self.kind}, {self.ranks} rank{'s' if self.ranks > 1 else ''})"


def default_cases(ranks=(1, 2), hot=True):
    """The cases of ``make bench-styles``."""
    one, more = ranks[0], [r for r in ranks[1:]]
    cases = [Case("new", "new", one), Case("stock", "stock", one),
             Case("new, tau = 0", "new", one, tau=0.0),
             Case("new, f = 0.9", "new", one, f=0.9),
             Case("stock + soft", "stock-soft", one),
             Case("new, skin 0.05 l0", "new", one, skin_over_l0=0.05),
             Case("stock, skin 0.05 l0", "stock", one, skin_over_l0=0.05)]
    for r in more:
        cases += [Case("new", "new", r), Case("stock", "stock", r)]
    if hot:
        for r in ranks:
            cases += [Case("new", "new", r, "hot"), Case("stock", "stock", r, "hot")]
    return cases


def _g(x):
    return f"{x:.10g}"


def deck(scene, case, record="breaks.txt"):
    """The LAMMPS input of ``case`` on ``scene`` (a string)."""
    s = replace(scene, kind=case.kind)
    nm = s.numerics()
    tau = s.tau if case.tau is None else case.tau
    f = s.f if case.f is None else case.f
    lo, hi = -0.5, s.n - 0.5
    skin = []
    if case.skin_over_l0 is not None:
        # a pair list sized for contacts (d + skin < l0): bonded neighbours
        # at rest are not in it; create_bonds above still used the rule's
        skin = [f"neighbor        {_g(case.skin_over_l0 * s.l0)} bin"]
    if case.styles == "new":
        bond = [f"bond_style      harmonic/break file {record}",
                f"bond_coeff      1 {_g(s.k)} {_g(s.l0)} {_g(s.lbar)} {_g(tau)} {_g(f)}"]
        pair = [f"pair_style      hardcore/inelastic vmax {_g(nm['vmax'])} "
                f"overlap {_g(nm['overlap'])}",
                f"pair_coeff      1 1 {_g(s.d)} {_g(s.eta)}"]
    elif case.styles == "stock":
        bond = ["bond_style      harmonic",
                f"bond_coeff      1 {_g(s.k / 2)} {_g(s.l0)}    # E = K (r-r0)^2: K = k/2"]
        pair = []      # pair_style zero with the contact cut-off, as set up below
    elif case.styles == "stock-soft":
        bond = ["bond_style      harmonic",
                f"bond_coeff      1 {_g(s.k / 2)} {_g(s.l0)}    # E = K (r-r0)^2: K = k/2"]
        pair = [f"pair_style      soft {_g(s.d)}",
                "pair_coeff      * * 0.0    # A = 0: the loop without a force"]
    else:
        raise ValueError(f"unknown styles {case.styles!r}")
    if s.kind == "quiet":
        a = s.displace_over_l0 * s.l0
        start = [f"# quiet: random displacement up to {s.displace_over_l0:g} l0 per "
                 "component, at rest",
                 f"displace_atoms  all random {_g(a)} {_g(a)} {_g(a)} {s.seed} units box"]
    else:
        start = [f"# hot: velocities uniform per component, r.m.s. {s.sigma:g} m/s, "
                 "from a hash of the atom ID (the same on any number of ranks)"]
        for c, (mult, shift) in zip("xyz", ((12.9898, 0.1), (78.233, 0.2), (37.719, 0.3))):
            h = f"43758.5453*sin({mult}*id+{shift})"
            start.append(f"variable        h{c} atom 2*({h}-floor({h}))-1")
            start.append(f"variable        v{c} atom {_g(s.sigma * math.sqrt(3))}*v_h{c}")
        start.append("velocity        all set v_vx v_vy v_vz")
    lines = [
        f"# bench-styles: {case} on a {s.n}^3 simple-cubic block",
        "units           si",
        "atom_style      bond",
        "boundary        s s s",
        "newton          on",
        "atom_modify     map array",
        f"lattice         sc {_g(s.l0)}",
        f"region          block block {lo} {hi} {lo} {hi} {lo} {hi}",
        "create_box      1 block bond/types 1 extra/bond/per/atom 6",
        "create_atoms    1 box",
        f"mass            1 {_g(s.m)}",
        f"comm_modify     vel yes cutoff {_g(nm['comm'])}",
        *bond,
        # create_bonds needs a pair style, a neighbour cut-off beyond the
        # bond search and 1-2 special weights of 0; hardcore/inelastic
        # refuses the latter, so it comes after
        f"pair_style      zero {_g(s.d)}",
        "pair_coeff      * *",
        f"neighbor        {_g(nm['skin'])} bin",
        "neigh_modify    every 1 delay 0 check yes",
        "special_bonds   lj/coul 0.0 1.0 1.0",
        f"create_bonds    many all all 1 {_g(0.95 * s.l0)} {_g(1.05 * s.l0)}",
        "special_bonds   lj/coul 1.0 1.0 1.0",
        *skin,
        *pair,
        *start,
        f"timestep        {_g(nm['dt'])}",
        "fix             integrate all nve",
        "thermo_style    custom step atoms bonds ke pe",
        "thermo_modify   norm no",
        f"thermo          {s.steps}",
        f"run             {s.steps}",
        "# diagnostics after the timed run: pairs closer than d",
        "compute         pairs all pair/local dist",
        "compute         dsum all reduce sum c_pairs",
        "compute         dave all reduce ave c_pairs",
        "variable        contacts equal round(c_dsum/(c_dave+1e-300))",
        "thermo_style    custom step atoms bonds ke pe v_contacts",
        "run             0",
    ]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- running

def run_case(scene, case, workdir, timeout=600):
    """Run one case in ``workdir``; the record of the run as a dict."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / "in.lammps"
    path.write_text(deck(scene, case))
    out = run_lammps(path, workdir, case.ranks, timeout=timeout)
    runs = out["runs"]
    if len(runs) != 2:
        raise LammpsFailed(f"{case}: expected 2 runs in the log, found {len(runs)}")
    main, diag = runs
    first, last = main.thermo(0), diag.thermo(-1)
    return dict(loop_time=main.loop_time, cpu_time=main.cpu_time, nprocs=main.nprocs, nsteps=main.nsteps,
                natoms=main.natoms, sections=main.sections, memory_mb=main.memory_mb,
                neighbor_builds=main.neighbor_builds, bonds0=first["Bonds"],
                bonds=last["Bonds"], contacts=last["v_contacts"], ke0=first["KinEng"],
                wall_s=out["wall_s"], version=out["version"])


def measure(scene, cases, repeats, workroot, progress=print, timeout=600):
    """Every case ``repeats`` times, interleaved; the list of run records."""
    workroot = Path(workroot)

    def one(case, r):
        i = cases.index(case)
        return run_case(scene, case, workroot / f"case{i:02d}_rep{r}", timeout)

    return run_interleaved(cases, repeats, one, progress)


# ---------------------------------------------------------------- summary

def summarize(records):
    """Per case: loop times, min, median, section medians, diagnostics."""
    by = {}
    for rec in records:
        by.setdefault(rec["case"], []).append(rec)
    out = {}
    for case, recs in by.items():
        loops = [r["loop_time"] for r in sorted(recs, key=lambda r: r["repeat"])]
        sections = {}
        for name in recs[0]["sections"]:
            sections[name] = statistics.median(r["sections"].get(name, 0.0) for r in recs)
        cpus = [r["cpu_time"] for r in recs if r["cpu_time"] is not None]
        out[case] = dict(loops=loops, min=min(loops), median=statistics.median(loops),
                         cpu_min=min(cpus) if cpus else float("nan"),
                         sections=sections, natoms=recs[0]["natoms"],
                         nsteps=recs[0]["nsteps"],
                         memory_mb=max(r["memory_mb"] or 0 for r in recs),
                         builds=statistics.median(r["neighbor_builds"] or 0 for r in recs),
                         bonds0=recs[0]["bonds0"],
                         broken=statistics.median(r["bonds0"] - r["bonds"] for r in recs),
                         contacts=statistics.median(r["contacts"] for r in recs),
                         ke0=recs[0]["ke0"], wall=statistics.median(r["wall_s"] for r in recs),
                         by_repeat={r["repeat"]: r["loop_time"] for r in recs})
    return out


def _find(summary, label, kind="quiet", ranks=1):
    for case, s in summary.items():
        if case.label == label and case.kind == kind and case.ranks == ranks:
            return case, s
    return None, None


def baseline(summary, case):
    """The stock run ``case`` is compared with: same scene, ranks and skin."""
    for c, s in summary.items():
        if (c.styles == "stock" and c.kind == case.kind and c.ranks == case.ranks
                and c.skin_over_l0 == case.skin_over_l0):
            return c, s
    return None, None


def _paired_ratio(a, b):
    """Median over repeats of a's loop time over b's in the same repeat."""
    common = sorted(set(a["by_repeat"]) & set(b["by_repeat"]))
    return statistics.median(a["by_repeat"][r] / b["by_repeat"][r] for r in common)


def verdicts(summary, ranks):
    """The numbers the targets are about, as a dict."""
    v = {}
    one = ranks[0]
    _, new1 = _find(summary, "new", ranks=one)
    _, st1 = _find(summary, "stock", ranks=one)
    v["ratio_min"] = new1["min"] / st1["min"]
    v["ratio_median"] = new1["median"] / st1["median"]
    v["ratio_paired"] = _paired_ratio(new1, st1)
    v["ratio_cpu"] = new1["cpu_min"] / st1["cpu_min"]
    for label, key in (("new, tau = 0", "tau0"), ("new, f = 0.9", "f09"),
                       ("stock + soft", "soft")):
        _, s = _find(summary, label, ranks=one)
        if s:
            v[f"{key}_ratio_min"] = s["min"] / st1["min"]
            v[f"{key}_ratio_median"] = s["median"] / st1["median"]
    _, sk = _find(summary, "new, skin 0.05 l0", ranks=one)
    _, sks = _find(summary, "stock, skin 0.05 l0", ranks=one)
    if sk and sks:
        v["skin_ratio_min"] = sk["min"] / sks["min"]
        v["skin_ratio_median"] = sk["median"] / sks["median"]
        v["skin_pair"] = sk["sections"].get("Pair", 0.0)
    v["speedup"] = {}
    for r in ranks[1:]:
        _, newr = _find(summary, "new", ranks=r)
        _, str_ = _find(summary, "stock", ranks=r)
        s_new, s_st = new1["min"] / newr["min"], st1["min"] / str_["min"]
        s_new_med, s_st_med = new1["median"] / newr["median"], st1["median"] / str_["median"]
        v["speedup"][r] = dict(new=s_new, stock=s_st, gap=s_new / s_st - 1,
                               new_median=s_new_med, stock_median=s_st_med,
                               gap_median=s_new_med / s_st_med - 1,
                               ratio_min=newr["min"] / str_["min"])
    v["per_element_step"] = new1["min"] / (new1["natoms"] * new1["nsteps"])
    v["stock_per_element_step"] = st1["min"] / (st1["natoms"] * st1["nsteps"])
    _, hn = _find(summary, "new", "hot", one)
    _, hs = _find(summary, "stock", "hot", one)
    if hn and hs:
        v["hot_ratio_min"] = hn["min"] / hs["min"]
        v["hot_ratio_median"] = hn["median"] / hs["median"]
    return v


# ---------------------------------------------------------------- report

def _ok(flag):
    return "**met**" if flag else "**missed**"


def report(scene, cases, summary, v, stamp, repeats, command):
    nm = scene.numerics()
    ranks = sorted({c.ranks for c in cases})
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
    L.append(f"**Scene.** A {scene.n} x {scene.n} x {scene.n} simple-cubic block "
             f"({scene.natoms:,} elements, {scene.nbonds:,} bonds), l0 = {scene.l0:g} m, "
             f"m = {scene.m:g} kg, k = {scene.k:g} N/m, lbar = {scene.lbar_over_l0:g} l0, "
             f"tau = {scene.tau:g} s, f = {scene.f:g}, d = 2 r0 = {scene.d:g} m, "
             f"eta = {scene.eta:g}; {scene.steps} steps of dt = {nm['dt']:.4g} s (the "
             f"project's rule for the reference impact: vmax = {nm['vmax']:g} m/s, "
             f"omega dt = {nm['omega_dt']:.3g}); neighbour skin {nm['skin']:.4g} m "
             f"(bin, checked every step), ghost cut-off {nm['comm']:.4g} m, "
             "`special_bonds lj/coul 1 1 1`, `comm_modify vel yes`, newton on, "
             "open shrink-wrapped box. The stock baseline is `bond_style harmonic` "
             "(K = k/2) + `pair_style zero` with cut-off d; everything else is "
             "identical. The new styles write their break record to a file, as "
             "in the project's runs.")
    L.append("")
    L.append(f"*quiet* (the target's scene): elements displaced at random by up to "
             f"{scene.displace_over_l0:g} l0 per component, at rest, so bonds stretch "
             "to at most a quarter of the breakup strain: no bond breaks, no contact "
             "forms, and the run measures the styles' per-step overhead. *hot*: "
             f"velocities uniform per component with r.m.s. {scene.sigma:g} m/s "
             "(from a hash of the atom ID, the same on any number of ranks): bonds "
             "break and contacts form, as in the shattered part of an impact.")
    L.append("")
    L.append("| case | scene | ranks | loop min (s) | loop median (s) | "
             "s per element-step | / stock (min) | / stock (median) | loop CPU min (s) | "
             "/ stock (CPU) | "
             "bonds broken | pairs closer than d at the end | neighbour builds | "
             "memory / rank (MB) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case in cases:
        s = summary[case]
        _, st = baseline(summary, case)
        rmin = s["min"] / st["min"] if st else float("nan")
        rmed = s["median"] / st["median"] if st else float("nan")
        rcpu = s["cpu_min"] / st["cpu_min"] if st else float("nan")
        L.append(f"| {case.label} | {case.kind} | {case.ranks} | {s['min']:.3f} | "
                 f"{s['median']:.3f} | {s['min'] / (s['natoms'] * s['nsteps']):.3g} | "
                 f"{rmin:.2f} | {rmed:.2f} | {s['cpu_min']:.3f} | {rcpu:.2f} | "
                 f"{s['broken']:,.0f} | "
                 f"{s['contacts']:,.0f} | {s['builds']:.0f} | {s['memory_mb']:.1f} |")
    L.append("")
    one = ranks[0]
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
    L.append("**What each feature costs** (quiet, 1 rank, extra loop time as a "
             "fraction of the stock run; from the minima):")
    L.append("")
    _, new1 = _find(summary, "new", ranks=one)
    _, st1 = _find(summary, "stock", ranks=one)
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
    L.append(f"Median time per section (s), quiet, {one} rank:")
    L.append("")
    names = ["Pair", "Bond", "Neigh", "Comm", "Output", "Modify", "Other"]
    quiet1 = [c for c in cases if c.kind == "quiet" and c.ranks == one]
    L.append("| section | " + " | ".join(c.label for c in quiet1) + " |")
    L.append("|---|" + "---|" * len(quiet1))
    for name in names:
        L.append(f"| {name} | " + " | ".join(
            f"{summary[c]['sections'].get(name, 0.0):.3f}" for c in quiet1) + " |")
    L.append(f"| **loop (median)** | " + " | ".join(
        f"{summary[c]['median']:.3f}" for c in quiet1) + " |")
    L.append("")
    L.append("Loop times of every repeat (s):")
    L.append("")
    L.append("| case | scene | ranks | " + " | ".join(f"#{i + 1}" for i in range(repeats))
             + " |")
    L.append("|---|---|---|" + "---|" * repeats)
    for case in cases:
        s = summary[case]
        L.append(f"| {case.label} | {case.kind} | {case.ranks} | " + " | ".join(
            f"{s['by_repeat'].get(i, float('nan')):.3f}" for i in range(repeats)) + " |")
    return "\n".join(L) + "\n"


# ---------------------------------------------------------------- main


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.styles", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/benchmarks.md",
                    help="markdown file whose bench-styles section is (re)written")
    ap.add_argument("--n", type=int, default=50, help="elements per block edge (50)")
    ap.add_argument("--steps", type=int, default=500, help="time steps per run (500)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of every case (5)")
    ap.add_argument("--ranks", default="1,2", help="MPI rank counts, first is the base")
    ap.add_argument("--no-hot", action="store_true", help="skip the hot scene")
    ap.add_argument("--workdir", help="keep the run directories here (default: a "
                    "temporary directory, removed at the end)")
    ap.add_argument("--json", help="also write the raw run records to this file")
    ap.add_argument("--quick", action="store_true",
                    help="a 20^3 block, 100 steps, 1 repeat (a check, not a measurement)")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.steps, a.repeats = 20, 100, 1
    ranks = tuple(int(x) for x in a.ranks.split(","))
    scene = Scene(n=a.n, steps=a.steps)
    cases = default_cases(ranks, hot=not a.no_hot)
    command = "python -m benchmarks.styles " + " ".join(argv if argv is not None
                                                        else sys.argv[1:])
    print(f"bench-styles: {len(cases)} cases x {a.repeats} repeats on a {a.n}^3 block, "
          f"{a.steps} steps", flush=True)

    load0 = loadavg()

    def progress(msg):
        print(msg, flush=True)

    if a.workdir:
        records = measure(scene, cases, a.repeats, Path(a.workdir), progress)
    else:
        with tempfile.TemporaryDirectory(prefix="bench-styles-") as tmp:
            records = measure(scene, cases, a.repeats, Path(tmp), progress)
    quiet_new = [r for r in records if r["case"].kind == "quiet"]
    broke = [r for r in quiet_new if r["bonds"] != r["bonds0"] or r["contacts"] > 0]
    if broke:
        print(f"warning: the quiet scene broke bonds or formed contacts in {len(broke)} "
              "runs", file=sys.stderr)
    summary = summarize(records)
    v = verdicts(summary, ranks)
    stamp = machine_stamp(records[0]["version"])
    stamp["load"] = f"{load0} at the start, {loadavg()} at the end"
    text = report(scene, cases, summary, v, stamp, a.repeats, command)
    out = Path(a.out)
    if not out.is_absolute():
        out = Path.cwd() / out
    replace_section(out, SECTION, text)
    if a.json:
        raw = [dict(r, case=asdict(r["case"])) for r in records]
        Path(a.json).write_text(json.dumps(dict(stamp=stamp, scene=asdict(scene),
                                                verdicts=v, records=raw), indent=1,
                                           default=str))
    print(text)
    print(f"wrote section {SECTION!r} of {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
