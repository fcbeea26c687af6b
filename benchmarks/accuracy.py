"""Run time against error (``make bench-accuracy``; issue 5, item 1).

Fragmentation is chaotic, so settings are compared as *ensembles*: members
of one setting differ only by ``[numerics] perturbation`` (every coordinate
displaced by ~1e-6 l0, seeded by ``seed``). For each setting the ensemble
means of ``largest_fraction``, ``n_fragments`` and the final kinetic-energy
ratio are compared with those of a reference ensemble at the finest
setting (difference of means with its standard error), and the pooled
fragment-size distributions by a two-sample Kolmogorov-Smirnov distance.
The spread of the reference ensemble is the floor no setting can beat.

Deterministic errors, measured alongside: energy drift of an undamped,
unbreaking block vibrating for 1e5 steps; restitution and deepest overlap
of two-element collisions up to 20 km/s; the speed of a longitudinal wave
along a bar against ``l0 sqrt(k/m)``.

Timings: each member runs on one rank, two members at a time (the machine
has two cores); the cost of a setting is the mean LAMMPS loop time of its
members. Cases are interleaved (member i of every setting before member
i + 1 of any), so machine noise spreads over all settings alike.

    python -m benchmarks.accuracy --out docs/benchmarks.md          # reduced
    python -m benchmarks.accuracy --out docs/benchmarks.md --full   # ~40 min+
"""
import argparse
from concurrent.futures import ThreadPoolExecutor
import copy
import json
import math
from pathlib import Path
import shutil
import sys
import threading
import time
import tomllib

import numpy as np

from benchmarks.common import (REPO, machine_stamp, parse_log, replace_section, to_toml,
                               run_lammps, stamp_line)

SECTION = "accuracy"
PAPER = REPO / "inputs" / "paper_test_case.toml"
PERTURBATION = 1e-6


# ---------------------------------------------------------------- scenes

def impact_scene(refine=1):
    """The reference case (refine = 1), or the same bodies and materials on
    a lattice ``refine`` times finer: l0 / refine, elements * refine, m and
    k from eqs. (2), (3) (density, vs given), tau = 20 l0/vs as in the
    source (a damping time per lattice spacing, decision)."""
    data = tomllib.loads(PAPER.read_text())
    if refine != 1:
        data["title"] = f"reference case on a {refine}x finer lattice"
        data["materials"]["aluminium"]["l0"] /= refine
        for body in data["bodies"].values():
            body["elements"] = [n * refine for n in body["elements"]]
    # only the catalog at the end and the energy are used: two snapshots
    # (a single snapshot interval would let the whole-intervals rounding of
    # the run length double the step count: 20 intervals keep it below 5 %)
    data["output"] = {"thermo_interval": 2e-5, "snapshot_interval": data["numerics"]["duration"] / 20}
    # the final KE ratio is compared at the full duration: no auto-stop
    # (on by default since e2214d5; a settled run would end early and the
    # kinetic energy at its last step is not the one at 2e-3 s)
    data["numerics"]["auto_stop"] = False
    return data


def with_numerics(data, **kw):
    data = copy.deepcopy(data)
    data["numerics"].update(kw)
    return data


# ---------------------------------------------------------------- one run

def generate_run(data, out):
    """Write the scene and its run directory; returns the generator result."""
    from workflow.rundir import generate
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = out.parent / f"{out.name}.toml"
    scene.write_text(to_toml(data))
    return generate(scene, out, force=True)


def run_dir_lammps(out, np_=1):
    out = Path(out).resolve()
    res = run_lammps(out / "impact.in", out, np_=np_, variables={"run_dir": out},
                     timeout=3600)
    return res


def measure_impact(out):
    """Catalog measures of a finished run directory: fragments are the
    connected components of the initial bonds minus the broken ones."""
    from analysis.fragments import find_fragments
    from analysis.io import read_breaks, read_data_file, read_thermo
    out = Path(out)
    data = read_data_file(out / "system.data")
    breaks = read_breaks(out / "breaks.txt")
    thermo = read_thermo(out / "thermo.txt")
    masses = data.masses
    n = len(masses)
    bonds = np.sort(np.asarray(data.bonds, dtype=np.int64).reshape(-1, 2), axis=1)
    broken = np.sort(breaks[["id1", "id2"]].to_numpy(np.int64).reshape(-1, 2), axis=1)
    key = bonds[:, 0] * (n + 1) + bonds[:, 1]
    left = bonds[~np.isin(key, broken[:, 0] * (n + 1) + broken[:, 1])]
    labels, sizes = find_fragments(n, left - 1, masses)
    frag_mass = np.bincount(labels, weights=masses)
    e0 = float(thermo["ke_J"].iloc[0] + thermo["pe_J"].iloc[0])
    return dict(largest_fraction=float(frag_mass.max() / masses.sum()),
                n_fragments=int(len(sizes)),
                ke_ratio=float(thermo["ke_J"].iloc[-1] / e0),
                sizes=[int(s) for s in sizes], bonds_broken=int(len(broken)),
                t_end=float(thermo["time_s"].iloc[-1]))


# ---------------------------------------------------------------- ensembles

def ensemble_runs(cases, members, work, progress=print, workers=2, existing=None,
                  on_record=None):
    """Run every ``(name, scene dict)`` of ``cases`` for ``members`` seeds,
    ``workers`` one-rank runs at a time, interleaved by member. Returns
    ``{name: [record, ...]}``. Members already in ``existing`` (same dict
    shape, e.g. from the saved JSON) are kept and not run again;
    ``on_record(results)`` is called after every member (intermediate JSON)."""
    existing = existing or {}
    jobs = []
    for i in range(members):
        order = cases if i % 2 == 0 else cases[::-1]
        for name, data in order:
            if any(r["member"] == i for r in existing.get(name, [])):
                continue
            jobs.append((name, i, with_numerics(data, seed=1000 + i,
                                                perturbation=PERTURBATION)))
    results = {name: list(existing.get(name, [])) for name, _ in cases}
    t0 = time.perf_counter()
    done = [0]
    lock = threading.Lock()

    def one(job):
        name, i, data = job
        out = Path(work) / f"{name}-m{i}"
        gen = generate_run(data, out)
        res = run_dir_lammps(out)
        rec = measure_impact(out)
        rec.update(member=i, loop_time=res["runs"][-1].loop_time, wall_s=res["wall_s"],
                   nsteps=gen.numerics.nsteps, dt=gen.numerics.dt,
                   natoms=gen.snapshot.N, version=res["version"],
                   l0=gen.placed[0].material.l0, commit=_commit(),
                   auto_stop=bool(gen.numerics.auto_stop))
        with lock:
            results[name].append(rec)
            results[name].sort(key=lambda r: r["member"])
            if on_record:
                on_record(results)
        done[0] += 1
        if progress:
            progress(f"[{done[0]}/{len(jobs)} {time.perf_counter() - t0:6.0f} s] {name} m{i}: "
                     f"loop {rec['loop_time']:.1f} s, largest {rec['largest_fraction']:.3f}, "
                     f"{rec['n_fragments']} fragments, KE {rec['ke_ratio']:.3f}")
        shutil.rmtree(out, ignore_errors=True)
        return rec

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(one, jobs))
    return results


def _commit():
    import subprocess
    try:
        return subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=REPO,
                              capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"


def ks_distance(a, b):
    """Two-sample Kolmogorov-Smirnov distance of samples ``a``, ``b``."""
    a, b = np.sort(a), np.sort(b)
    grid = np.union1d(a, b)
    fa = np.searchsorted(a, grid, side="right") / len(a)
    fb = np.searchsorted(b, grid, side="right") / len(b)
    return float(np.abs(fa - fb).max())


def mass_samples(recs):
    """Pooled sample of fragment sizes weighted by mass: each element is one
    draw of the size of the fragment it belongs to (the cumulative mass
    distribution, which the large fragments dominate)."""
    return np.concatenate([np.repeat(r["sizes"], r["sizes"]) for r in recs])


OBS = ("largest_fraction", "n_fragments", "ke_ratio")


def compare(recs, ref, rng=None):
    """Errors of ensemble ``recs`` against ``ref``: per observable the
    difference of means, its standard error, the reference spread; the KS
    distance of the mass-weighted size distributions with a bootstrap
    (over members) standard error."""
    rng = rng or np.random.default_rng(0)
    out = {}
    for k in OBS:
        a = np.array([r[k] for r in recs], float)
        b = np.array([r[k] for r in ref], float)
        se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        out[k] = dict(mean=float(a.mean()), std=float(a.std(ddof=1)),
                      diff=float(a.mean() - b.mean()), se=se,
                      ref_mean=float(b.mean()), ref_std=float(b.std(ddof=1)))
    ks = ks_distance(mass_samples(recs), mass_samples(ref))
    boot = []
    for _ in range(200):
        ia = rng.integers(0, len(recs), len(recs))
        ib = rng.integers(0, len(ref), len(ref))
        boot.append(ks_distance(mass_samples([recs[i] for i in ia]),
                                mass_samples([ref[i] for i in ib])))
    out["ks_mass"] = dict(value=ks, se=float(np.std(boot)))
    out["cost_s"] = float(np.mean([r["loop_time"] for r in recs]))
    out["cost_se"] = float(np.std([r["loop_time"] for r in recs], ddof=1) / math.sqrt(len(recs)))
    out["nsteps"] = recs[0]["nsteps"]
    out["natoms"] = recs[0]["natoms"]
    out["members"] = len(recs)
    out["refine"] = round(0.02 / (recs[0].get("l0") or 0.02))
    return out


def ks_floor(ref):
    """KS distance between the two halves of the reference ensemble."""
    h = len(ref) // 2
    return ks_distance(mass_samples(ref[:h]), mass_samples(ref[h:]))


# ---------------------------------------------------------------- deterministic

def block_scene(steps_per_period, nsteps=100_000, eta=1.0):
    """An undamped 10 x 10 x 10 aluminium block (reference-case lattice) set
    vibrating by displacements of 1e-3 l0 (strain far below lbar/l0 - 1);
    dt = T_spring / steps_per_period given, nsteps steps."""
    data = tomllib.loads(PAPER.read_text())
    mat = data["materials"]["aluminium"]
    mat.pop("tau_over_l0_vs")
    mat["tau"] = 0.0
    mat["eta"] = eta
    m = mat["density"] * mat["l0"] ** 3
    k = m * (mat["vs"] / mat["l0"]) ** 2
    t_spring = 2 * math.pi * math.sqrt(0.5 * m / k)
    dt = t_spring / steps_per_period
    return dict(title="undamped vibrating block", materials=data["materials"],
                bodies={"block": {"material": "aluminium", "elements": [10, 10, 10]}},
                numerics={"duration": nsteps * dt, "dt": dt, "seed": 7,
                          "perturbation": 1e-3},
                output={"thermo_interval": 200 * dt, "snapshot_interval": nsteps * dt})


def energy_drift(work, cases=((20, 1.0), (35, 1.0), (50, 1.0), (100, 1.0), (50, 0.2)),
                 nsteps=100_000):
    """Relative energy error of the vibrating block against steps per spring
    period: the largest |E - E0| / E_vib over the run (E_vib = E0 - the
    lattice's zero energy, i.e. the whole initial energy) and the drift
    (E_end - E0) / E0."""
    from analysis.io import read_thermo
    rows = []
    for p, eta in cases:
        out = Path(work) / f"drift-{p}-{eta}"
        gen = generate_run(block_scene(p, nsteps, eta), out)
        res = run_dir_lammps(out)
        th = read_thermo(out / "thermo.txt")
        e = (th["ke_J"] + th["pe_J"]).to_numpy()
        rows.append(dict(steps_per_period=p, eta=eta, dt=gen.numerics.dt,
                         nsteps=gen.numerics.nsteps,
                         max_rel=float(np.abs(e - e[0]).max() / e[0]),
                         drift_rel=float((e[-1] - e[0]) / e[0]),
                         bonds_broken=int(th["bonds_broken"].iloc[-1]),
                         loop_time=res["runs"][-1].loop_time))
        shutil.rmtree(out, ignore_errors=True)
    return rows


def bar_scene(steps_per_period, n=120, speed=10.0):
    """A 1-element-wide bar of n reference-case elements along x, struck end
    on by one element at ``speed`` (strain ~ speed / 2 vs, far below lbar)."""
    data = tomllib.loads(PAPER.read_text())
    dur = 0.1 * 0.02 / speed + 1.2 * n * 0.02 / 2500.0
    return dict(title="wave along a bar", materials=data["materials"],
                bodies={"bar": {"material": "aluminium", "elements": [n, 1, 1]},
                        "striker": {"material": "aluminium", "elements": [1, 1, 1]}},
                impact={"projectile": "striker", "target": "bar", "speed": speed,
                        "azimuth_deg": 0.0, "gap": 1.0},
                numerics={"duration": dur, "seed": 7,
                          "steps_per_spring_period": float(steps_per_period)},
                output={"thermo_interval": dur / 2000, "snapshot_interval": dur / 2000})


def wave_speed(work, periods=(10, 20, 50, 100), n=120):
    """Front speed along the bar: the times at which elements 20 and n - 20
    (counted from the struck end) first reach half the particle speed of the
    front's plateau; speed = distance / time difference, against
    c = l0 sqrt(k/m)."""
    from analysis.io import read_atom_dump
    rows = []
    for p in periods:
        out = Path(work) / f"bar-{p}"
        gen = generate_run(bar_scene(p, n), out)
        run_dir_lammps(out)
        traj = read_atom_dump(out / "dump.atoms")
        mat = gen.placed[0].material
        c = mat.l0 * math.sqrt(mat.k / mat.m)
        vx = np.array([traj.frame(i)[1][:, 0] for i in range(traj.n_frames)])
        t = np.asarray(traj.steps, float) * gen.numerics.dt
        # bar elements are ids 1..n along x (element 0 is the struck end
        # nearest the striker, which comes from -x); the striker is id n + 1
        xs = traj.frame(0)[0][:n, 0]
        order = np.argsort(xs)
        i1, i2 = order[20], order[n - 20]
        plateau = np.median(np.abs(vx[:, order[5:15]]).max(axis=0))
        times = []
        for i in (i1, i2):
            j = np.nonzero(np.abs(vx[:, i]) >= 0.5 * plateau)[0][0]
            # linear interpolation of the crossing
            f = (0.5 * plateau - abs(vx[j - 1, i])) / (abs(vx[j, i]) - abs(vx[j - 1, i]))
            times.append(t[j - 1] + f * (t[j] - t[j - 1]))
        speed = (xs[i2] - xs[i1]) / (times[1] - times[0])
        rows.append(dict(steps_per_period=p, dt=gen.numerics.dt, c_model=c,
                         c_measured=float(speed), rel_error=float(speed / c - 1)))
        shutil.rmtree(out, ignore_errors=True)
    return rows


def collisions(contact_w0_dt=(0.05, 0.1, 0.2), overlaps=(0.05, 0.1, 0.2),
               speeds=(100.0, 1e3, 3162.0, 1e4, 2e4), vmax=1.5 * 3162.0, eta=0.2):
    """Two reference-case elements head on at each speed, contact stiffness
    set as the workflow sets it for the reference case (vmax = 1.5 x 3162
    m/s, overlap), dt = contact_w0_dt / w0: measured restitution and
    deepest overlap / d."""
    from workflow.lammps_styles import load_styles
    from lammps import lammps
    mass, d = 0.0216, 0.018
    rows = []
    for wdt in contact_w0_dt:
        for ov in overlaps:
            w0 = vmax / (ov * d)
            dt = wdt / w0
            for v in speeds:
                lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
                load_styles(lmp)
                gap = 0.02 * d
                lmp.commands_string(f"""
units si
atom_style bond
boundary s s s
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {mass}
create_atoms 1 single {-(d / 2 + gap)} 0 0
create_atoms 1 single {d / 2 + gap} 0 0
set atom 1 vx {v / 2}
set atom 2 vx {-v / 2}
pair_style hardcore/inelastic vmax {vmax} overlap {ov} maxoverlap 0.99
pair_coeff 1 1 {d} {eta}
neighbor {d} nsq
fix 1 all nve
timestep {dt}
variable r equal abs(x[2]-x[1])
variable g equal vx[2]-vx[1]
""")
                closest, steps = np.inf, 0
                nmax = int((2 * gap / v + 40 / w0) / dt) + 10
                while steps < nmax:
                    lmp.command("run 1 pre no post no")
                    steps += 1
                    closest = min(closest, lmp.extract_variable("r"))
                g = lmp.extract_variable("g")
                lmp.close()
                rows.append(dict(contact_w0_dt=wdt, overlap=ov, speed=v,
                                 restitution=float(g / v), eta=eta,
                                 deepest=float((d - closest) / d)))
    return rows


# ---------------------------------------------------------------- sweeps

def sweep_cases(full):
    """``(scene label, refine, [(case name, numerics overrides)], reference name)``.

    Both scenes' references are the finest setting (w0 dt 0.05 at overlap
    0.05, 4x the default's steps). The finer scene (2x finer lattice, 4216
    elements, ~16x the reference case's cost per member) runs the default
    and the settings around it that the reference case singled out."""
    ref = dict(contact_w0_dt=0.05, contact_overlap=0.05)
    paper = [("ref", ref), ("default", {}),
             ("w0dt0.2", dict(contact_w0_dt=0.2)),
             ("w0dt0.3", dict(contact_w0_dt=0.3)),
             ("overlap0.2", dict(contact_overlap=0.2)),
             ("overlap0.2-w0dt0.2", dict(contact_overlap=0.2, contact_w0_dt=0.2)),
             ("vmax1.0", dict(vmax_safety=1.0)),
             ("skin0.1", dict(skin_over_l0=0.1)),
             ("skin0.5", dict(skin_over_l0=0.5))]
    paper += [("w0dt0.05", dict(contact_w0_dt=0.05)),
              ("overlap0.05", dict(contact_overlap=0.05)),
              ("vmax3.0", dict(vmax_safety=3.0)),
              # the default's step with the reference's stiffer contact
              ]
    # the reference case again at this commit (the first pass ran at
    # e8f5ecb, before auto-stop existed, and costs have changed since):
    # reference, default, the default's step with the reference's stiffer
    # contact, a contact limit 0.12 (4x = 0.48 stays below the pair style's
    # 0.5 for make stress's 4x case) at that contact, and the default with
    # auto-stop on (what the KE ratio would be if it were left on)
    head = [("ref", ref), ("default", {}),
            ("overlap0.05-w0dt0.2", dict(contact_overlap=0.05, contact_w0_dt=0.2)),
            ("overlap0.05-w0dt0.12", dict(contact_overlap=0.05, contact_w0_dt=0.12)),
            ("default-autostop", dict(auto_stop=True))]
    fine = [("ref", ref), ("default", {}),
            ("overlap0.05-w0dt0.2", dict(contact_overlap=0.05, contact_w0_dt=0.2)),
            ("w0dt0.2", dict(contact_w0_dt=0.2))]
    if full:
        fine += [("overlap0.05", dict(contact_overlap=0.05)),
                 ("w0dt0.05", dict(contact_w0_dt=0.05)),
                 ("vmax1.0", dict(vmax_safety=1.0)),
                 ("skin0.1", dict(skin_over_l0=0.1))]
    return [("paper", 1, paper, "ref"), ("paper-head", 1, head, "ref"),
            ("fine", 2, fine, "ref")]


def physics_cases(full):
    """Settings of the disruption study (item 4): physical parameters."""
    cases = [("tau2", dict(materials={"tau_over_l0_vs": 2.0})),
             ("tau200", dict(materials={"tau_over_l0_vs": 200.0})),
             ("b0.06", dict(impact={"impact_parameter": 0.06})),
             ("b0.10", dict(impact={"impact_parameter": 0.10})),
             ("eta0.8", dict(materials={"eta": 0.8}))]
    return cases


def physics_scene(over):
    data = impact_scene(1)
    for k, v in over.get("materials", {}).items():
        data["materials"]["aluminium"][k] = v
    data["impact"].update(over.get("impact", {}))
    return data


# ---------------------------------------------------------------- report

def fmt(x, se=None, digits=3):
    if se is None:
        return f"{x:.{digits}g}"
    return f"{x:+.{digits}g} ± {se:.2g}"


SCENE_STYLE = {"paper": ("o", "C0"), "paper-head": ("D", "C2"), "fine": ("s", "C1")}


def scene_title(scene, res):
    c0 = res["compare"][res["reference"]]
    commits = sorted({r.get("commit", "e8f5ecb") for rs in res["runs"].values() for r in rs})
    if scene == "paper" and commits == ["e8f5ecb"]:
        what = "reference case, first pass"
    elif scene == "fine":
        what = "2x finer lattice"
    else:
        what = "reference case, second pass"
    return f"{what} ({c0['natoms']} elements; commit {', '.join(commits)})"


def plot(results, path):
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
                if name == ref or name.endswith("autostop"):
                    continue
                if key == "ks_mass":
                    y, e = c[key]["value"], c[key]["se"]
                else:
                    y, e = abs(c[key]["diff"]), c[key]["se"]
                ax.errorbar(c["cost_s"], y, yerr=e, fmt=marker, capsize=2, color=col,
                            label=scene_title(scene, res) if first else None)
                first = False
                ax.annotate(name, (c["cost_s"], y), fontsize=6, xytext=(3, 3),
                            textcoords="offset points", color=col)
            c = cmp_[ref]
            floor = res["ks_floor"] if key == "ks_mass" else c[key]["ref_std"]
            ax.axhline(floor, ls="--", lw=0.8, color=col)
            ax.axvline(c["cost_s"], ls=":", lw=0.8, color=col)
        ax.set_xscale("log")
        ax.set_yscale("log", nonpositive="clip")
        ax.set_xlabel("loop time per member, 1 rank (s)")
        ax.set_ylabel(lab)
    axes[0].set_title("dashed: spread of one run in the reference ensemble (KS: half vs half);"
                      " dotted: reference cost", fontsize=8, loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scene_table(scene, res):
    c0 = res["compare"][res["reference"]]
    L = [f"#### {scene_title(scene, res)}: reference `{res['reference']}` "
         f"({res['overrides'][res['reference']] or 'defaults'})", "",
         "| setting | numerics | effective w0 dt | steps | cost (s) | speed-up | largest_fraction | "
         "n_fragments | KE ratio | KS mass |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    order = [res["reference"]] + [n for n in res["compare"] if n != res["reference"]]
    for name in order:
        c = res["compare"][name]
        o = ", ".join(f"{k}={v}" for k, v in res["overrides"][name].items()) or "defaults"
        if name == res["reference"]:
            cells = [f"{c[k]['mean']:.3g} (spread {c[k]['std']:.2g})" for k in OBS]
            ks = f"floor {res['ks_floor']:.3f}"
        else:
            cells = [f"{c[k]['mean']:.3g}: {fmt(c[k]['diff'], c[k]['se'])}" for k in OBS]
            ks = f"{c['ks_mass']['value']:.3f} ± {c['ks_mass']['se']:.3f}"
        ov = res["overrides"][name]
        w0 = (ov.get("vmax_safety", 1.5) * 3162.0
              / (ov.get("contact_overlap", 0.1) * 0.018 / c0.get("refine", 1)))
        eff = w0 * res["runs"][name][0]["dt"]
        runs = res["runs"][name]
        if not all(r.get("t_end", 2e-3) >= 2e-3 * (1 - 1e-9) for r in runs):
            t = np.mean([r["t_end"] for r in runs])
            cost = f"ends at {t * 1e3:.2f} ms"
            speed = "-"
        else:
            cost = f"{c['cost_s']:.1f}"
            speed = f"{c0['cost_s'] / c['cost_s']:.2f}"
        L.append(f"| {name} | {o} | {eff:.3f} | {c['nsteps']} | {cost} | {speed} | "
                 + " | ".join(cells) + f" | {ks} |")
    L += [f"({c0['members']} members per setting.)", ""]
    return L


def cross_check(results):
    """The second pass's default against the first pass's reference (and
    default): do the two commits' ensembles agree?"""
    if "paper-head" not in results or "paper" not in results:
        return []
    old, new = results["paper"]["runs"], results["paper-head"]["runs"]
    L = ["Cross-check of the two passes (the first pass ran at e8f5ecb, before "
         "auto-stop existed: every one of its runs reached the full 2e-3 s, "
         "`nsteps * dt = 2e-3` in every record):", "",
         "| this commit | first pass (e8f5ecb) | largest_fraction | n_fragments | KE ratio | KS mass |",
         "|---|---|---|---|---|---|"]
    for a, b in (("default", "default"), ("ref", "ref"), ("default", "ref")):
        if a in new and b in old and new[a] and old[b]:
            c = compare(new[a], old[b])
            L.append(f"| {a} | {b} | " + " | ".join(fmt(c[k]['diff'], c[k]['se']) for k in OBS)
                     + f" | {c['ks_mass']['value']:.3f} ± {c['ks_mass']['se']:.3f} |")
    L.append("")
    return L


def report(saved, png_rel):
    results, physics = saved["results"], saved.get("physics")
    drift, waves, coll = saved["drift"], saved["waves"], saved["collisions"]
    L = ["## Run time against error (`make bench-accuracy`)", ""]
    for commit, st in saved.get("stamps", {}).items():
        L += [f"Second pass (finer scene, reference case again, `--fine-only`/`--scenes`, "
              f"{saved.get('partial_s', {}).get(commit, 0) / 60:.0f} min): " + stamp_line(st), ""]
    L += [f"First pass (reference case only, {saved['total_s'] / 60:.0f} min): "
          + stamp_line(saved["stamp"]), "",
          "Ensembles: members differ only by `[numerics] perturbation = 1e-6` "
          "(seeded random displacements of 1e-6 l0) and `seed` (1000 + member). Each member runs "
          "on one rank; cost = mean LAMMPS loop time per member. Every run covers the "
          "full 2e-3 s: the benchmark sets `auto_stop = false` (auto-stop is on by "
          "default since e2214d5 and would end a settled run early, changing the "
          "final kinetic energy; the first pass predates it). Errors are "
          "differences of ensemble means from the reference ensemble (the "
          "finest setting, w0 dt 0.05 at overlap 0.05) ± their standard error; *spread* is the standard "
          "deviation of one run in the reference ensemble, the floor no "
          "setting can beat for a single run. KS: two-sample Kolmogorov-Smirnov "
          "distance between the pooled mass-weighted fragment-size "
          "distributions (the cumulative mass distribution), ± bootstrap "
          "over members; its floor is the KS distance between the two halves "
          "of the reference ensemble. Costs are comparable only within one table "
          "(one commit, one pass): the styles got about 3x faster between e8f5ecb and "
          "the second pass.", ""]
    L += ["### Second pass: finer scene and the reference case at this commit", ""]
    for scene in ("fine", "paper-head"):
        if scene in results:
            L += scene_table(scene, results[scene])
    L += cross_check(results)
    L += [f"![work-precision]({png_rel})", ""]
    if saved.get("notes_md"):
        L += [saved["notes_md"].rstrip(), ""]
    L += ["### First pass (commit e8f5ecb, reference case only; kept as measured)", "",
          "8 members; one snapshot interval per run in this pass (see the caveat "
          "below: read w0 dt from the *effective* column). Two members at a time "
          "on the two cores.", ""]
    if "paper" in results:
        L += scene_table("paper", results["paper"])
    if physics:
        res = results["paper"]
        L += ["#### Disruption of the reference case: numerics or model?", "",
              "| setting | largest_fraction | n_fragments | KE ratio | members |",
              "|---|---|---|---|---|"]
        for name, c in list(res["compare"].items()) + list(physics.items()):
            L.append(f"| {name} | {c['largest_fraction']['mean']:.3f} ± "
                     f"{c['largest_fraction']['std'] / math.sqrt(c['members']):.3f} "
                     f"(spread {c['largest_fraction']['std']:.3f}) | "
                     f"{c['n_fragments']['mean']:.0f} ± {c['n_fragments']['std']:.0f} | "
                     f"{c['ke_ratio']['mean']:.3f} | {c['members']} |")
        L.append("")
    L += ["#### Deterministic errors (first pass)", "",
          "Energy of an undamped, unbreaking 10x10x10 block (reference lattice, "
          "excited by 1e-3 l0 displacements), 1e5 steps at dt = T_spring/x:", "",
          "| steps per spring period x | contact eta | dt (s) | max abs(E-E0)/E0 | (E_end-E0)/E0 | bonds broken |",
          "|---|---|---|---|---|---|"]
    for r in drift:
        L.append(f"| {r['steps_per_period']} | {r.get('eta', 0.2)} | {r['dt']:.3g} | {r['max_rel']:.2e} | "
                 f"{r['drift_rel']:+.2e} | {r['bonds_broken']} |")
    L += ["", "Longitudinal wave along a 1-element-wide bar of 120 elements "
          "(front at half its plateau particle speed, elements 20 to 100), "
          "against c = l0 sqrt(k/m):", "",
          "| steps per spring period | dt (s) | c model (m/s) | measured (m/s) | rel. error |",
          "|---|---|---|---|---|"]
    for r in waves:
        L.append(f"| {r['steps_per_period']} | {r['dt']:.3g} | {r['c_model']:.1f} | "
                 f"{r['c_measured']:.1f} | {r['rel_error']:+.2e} |")
    L += ["", "Two elements head on (eta = 0.2), contact stiffness as the workflow "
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
    return "\n".join(L)


def _save(path, saved):
    """Write the JSON atomically (a partial run is never lost or torn)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(saved, indent=1))
    tmp.replace(path)


def run_sweeps(saved, full, members, work, json_path, scenes=None, only=None,
               workers=2):
    """Run the sweeps' ensembles into ``saved["results"]``, keeping every
    member already there (``--resume``); the JSON is rewritten after every
    member. ``scenes``/``only``: restrict to these scenes / case names."""
    for scene, refine, cases, ref in sweep_cases(full):
        if scenes and scene not in scenes:
            continue
        res = saved["results"].setdefault(scene, dict(reference=ref, overrides={}, runs={}))
        res["reference"] = ref
        todo = [(n, o) for n, o in cases if not only or n in only or n == ref]
        for n, o in todo:
            res["overrides"][n] = o
        base = impact_scene(refine)

        def on_record(runs, res=res):
            res["runs"].update(runs)
            _save(json_path, saved)

        runs = ensemble_runs([(n, with_numerics(base, **o)) for n, o in todo],
                             members, work / scene, workers=workers,
                             existing={n: res["runs"].get(n, []) for n, _ in todo},
                             on_record=on_record)
        res["runs"].update(runs)
        finish_scene(res)
        _save(json_path, saved)
    for res in saved["results"].values():
        if len(res["runs"].get(res["reference"], [])) > 1:
            finish_scene(res)


def finish_scene(res):
    ref = res["reference"]
    runs = res["runs"]
    res["compare"] = {n: compare(r, runs[ref]) for n, r in runs.items() if len(r) > 1}
    res["ks_floor"] = ks_floor(runs[ref])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/benchmarks.md")
    ap.add_argument("--full", action="store_true",
                    help="16 members and more settings on the finer scene")
    ap.add_argument("--members", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2,
                    help="one-rank members run at once (1 on a shared machine)")
    ap.add_argument("--work", default=str(REPO / "results" / "bench-accuracy"))
    ap.add_argument("--json", default=str(REPO / "docs" / "accuracy.json"))
    ap.add_argument("--no-physics", action="store_true")
    ap.add_argument("--fine-only", action="store_true",
                    help="keep the saved JSON's deterministic, physics and reference-case "
                         "results; run the finer scene (and --cases on the reference case)")
    ap.add_argument("--cases", default="",
                    help="comma-separated case names to run (with their scene's reference)")
    ap.add_argument("--scenes", default="", help="comma-separated: paper,fine")
    ap.add_argument("--resume", action="store_true",
                    help="keep the members already in the JSON, run only the missing ones")
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite the section from the saved JSON")
    args = ap.parse_args(argv)
    members = args.members or (16 if args.full else 8)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    partial = args.fine_only or args.resume or args.cases or args.scenes
    if args.report_only or partial:
        saved = json.loads(Path(args.json).read_text())
    else:
        saved = dict(results={}, physics={})
    if not args.report_only:
        if not partial:
            saved["collisions"] = collisions()
            print("collisions done", flush=True)
            saved["drift"] = energy_drift(work)
            print("drift:", saved["drift"], flush=True)
            saved["waves"] = wave_speed(work)
            print("waves:", saved["waves"], flush=True)
        scenes = set(filter(None, args.scenes.split(","))) or None
        only = set(filter(None, args.cases.split(","))) or None
        if args.fine_only:
            scenes = (scenes or set()) | {"fine"} | ({"paper"} if only else set())
        run_sweeps(saved, args.full, members, work, args.json, scenes, only,
                   args.workers)
        if not args.no_physics and not partial:
            pm = members
            runs = ensemble_runs([(n, physics_scene(o)) for n, o in physics_cases(args.full)],
                                 pm, work / "physics", workers=args.workers)
            ref = saved["results"]["paper"]["runs"]["ref"]
            saved["physics"] = {n: compare(r, ref) for n, r in runs.items()}
            saved["physics_runs"] = runs
        version = next(iter(saved["results"]["paper"]["runs"]["ref"]))["version"]
        if partial:
            saved.setdefault("stamps", {})[_commit()] = machine_stamp(version)
            saved["total_s"] = saved.get("total_s", 0.0)
            saved.setdefault("partial_s", {})[_commit()] = (
                saved.get("partial_s", {}).get(_commit(), 0.0) + time.perf_counter() - t0)
        else:
            saved["stamp"] = machine_stamp(version)
            saved["full"] = args.full
            saved["total_s"] = time.perf_counter() - t0
        _save(args.json, saved)
    for res in saved["results"].values():   # members may have been added
        if len(res["runs"].get(res["reference"], [])) > 1:
            finish_scene(res)
    out = Path(args.out)
    png = out.parent / "accuracy_work_precision.png"
    plot(saved["results"], png)
    text = report(saved, png.name)
    extra = out.parent / "accuracy_findings.md"
    if extra.exists():   # the first pass's findings, as written then
        text += "\n" + extra.read_text().replace(
            "### Findings (reduced sweep, this commit)",
            "#### Findings of the first pass (commit e8f5ecb, reference case only; as written then)")
    replace_section(out, SECTION, text)
    print(f"wrote {out} ({SECTION}) and {png}")


if __name__ == "__main__":
    sys.exit(main())
