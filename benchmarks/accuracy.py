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

    python -m benchmarks.accuracy --out docs/benchmarks.md          # ~40 min
    python -m benchmarks.accuracy --out docs/benchmarks.md --full   # ~60 min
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

from benchmarks.common import (REPO, machine_stamp, parse_log, replace_section,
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
    return generate(data, out, force=True)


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
    ``{name: [record, ...]}``; a case may carry its own member count as a
    third item. Members already in ``existing`` (same dict
    shape, e.g. from the saved JSON) are kept and not run again;
    ``on_record(results)`` is called after every member (intermediate JSON)."""
    existing = existing or {}
    cases = [c if len(c) == 3 else (c[0], c[1], None) for c in cases]
    jobs = []
    for i in range(members):
        order = cases if i % 2 == 0 else cases[::-1]
        for name, data, m in order:
            if i >= (m or members):
                continue
            if any(r["member"] == i for r in existing.get(name, [])):
                continue
            jobs.append((name, i, with_numerics(data, seed=1000 + i,
                                                perturbation=PERTURBATION)))
    results = {name: list(existing.get(name, [])) for name, _, _ in cases}
    t0 = time.perf_counter()
    done = [0]
    lock = threading.Lock()

    def one(job):
        name, i, data = job
        out = Path(work) / f"{name}-m{i}"
        gen = generate_run(data, out)
        res = run_dir_lammps(out)
        rec = measure_impact(out)
        rec.update(member=i, loop_time=sum(r.loop_time for r in res["runs"]), wall_s=res["wall_s"],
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
                # the spring integrator is measured: a contact soft enough
                # (overlap 0.2 at the workflow's vmax for a body at rest)
                # that the coarsest step stays inside its stability limit
                # (auto-stop off: a block that breaks nothing would settle)
                numerics={"duration": nsteps * dt, "dt": dt, "seed": 7,
                          "perturbation": 1e-3, "contact_overlap": 0.2,
                          "auto_stop": False},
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
        if int(th["step"].iloc[-1]) != gen.numerics.nsteps:
            raise RuntimeError(f"{out}: ended at step {th['step'].iloc[-1]} of "
                               f"{gen.numerics.nsteps}")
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
                numerics={"duration": dur, "seed": 7, "auto_stop": False,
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

def case(w0dt, overlap, **more):
    """Numerics overrides of one setting; every setting names its contact
    limit and stiffness explicitly, so a row keeps its meaning when the
    defaults change (the report marks the row that equals the defaults)."""
    return dict(contact_w0_dt=w0dt, contact_overlap=overlap, **more)


# Settings whose trajectory is that of another setting (the skin changes
# only when lists are rebuilt, not the forces): a few members measure the
# cost, and their catalogs are checked against the twin's.
COST_ONLY_MEMBERS = 4


def sweep_cases(full):
    """``(scene label, refine, [(case name, overrides, members or None)], reference)``.

    The contact's softness is a first-order error (it falls about linearly
    with ``contact_overlap``), so the reference is the stiffest contact
    affordable: ``finest``, overlap 0.025 at w0 dt 0.05; ``ref`` (overlap
    0.05 at w0 dt 0.05) shows how far the next-stiffest is from it. Rows
    around the defaults (w0 dt 0.2 at overlap 0.025) and the previous
    defaults (0.1 at 0.1); cost-only rows change the neighbour lists of
    w0 dt 0.2 at overlap 0.05. The finer scene (2x finer lattice, 4216 elements, ~30x the
    cost per member) runs ``finest`` with half the members."""
    finest, ref = case(0.05, 0.025), case(0.05, 0.05)
    default = case(0.2, 0.05)

    def cost_only(**lists):
        return dict(default, **lists)

    paper = [("finest", finest, None),
             ("ref", ref, None),
             ("w0dt0.1-ov0.1", case(0.1, 0.1), None),
             ("w0dt0.2-ov0.1", case(0.2, 0.1), None),
             ("w0dt0.1-ov0.05", case(0.1, 0.05), None),
             ("w0dt0.2-ov0.05", default, None),
             ("w0dt0.3-ov0.05", case(0.3, 0.05), None),
             ("w0dt0.1-ov0.025", case(0.1, 0.025), None),
             ("w0dt0.2-ov0.025", case(0.2, 0.025), None),
             ("w0dt0.3-ov0.025", case(0.3, 0.025), None),
             ("w0dt0.2-ov0.2", case(0.2, 0.2), None),
             ("vmax1.0", case(0.2, 0.05, vmax_safety=1.0), None),
             ("skin0.5", cost_only(skin_over_l0=0.5), COST_ONLY_MEMBERS),
             ("skin2.0", cost_only(skin_over_l0=2.0), COST_ONLY_MEMBERS),
             ("bin", cost_only(neighbor_style="bin"), COST_ONLY_MEMBERS),
             ("autostop", case(0.2, 0.05, auto_stop=True), None)]
    fine = [("finest", finest, FINE_FINEST_MEMBERS),
            ("ref", ref, None),
            ("w0dt0.1-ov0.1", case(0.1, 0.1), None),
            ("w0dt0.2-ov0.05", default, None),
            ("w0dt0.2-ov0.025", case(0.2, 0.025), None),
            ("w0dt0.3-ov0.025", case(0.3, 0.025), None),
            ("skin0.5", cost_only(skin_over_l0=0.5), COST_ONLY_MEMBERS),
            ("skin2.0", cost_only(skin_over_l0=2.0), COST_ONLY_MEMBERS),
            ("nsq", cost_only(neighbor_style="nsq"), COST_ONLY_MEMBERS)]
    if full:
        fine += [("w0dt0.3-ov0.05", case(0.3, 0.05), None),
                 ("w0dt0.2-ov0.1", case(0.2, 0.1), None),
                 ("autostop", case(0.2, 0.05, auto_stop=True), None)]
    scenes = [("paper", 1, paper, "finest"), ("fine", 2, fine, "finest")]
    # 3x finer (14,229 elements, in the 5,000-50,000 range; ~10x the
    # 2x scene's cost per member): the defaults against `ref`, a few
    # members, with --full or --scenes fine3
    fine3 = [("ref", ref, FINE3_MEMBERS), ("w0dt0.2-ov0.025", case(0.2, 0.025), FINE3_MEMBERS)]
    scenes.append(("fine3", 3, fine3, "ref"))
    return scenes


FINE_FINEST_MEMBERS = 8
FINE3_MEMBERS = 4


def default_numerics():
    """The workflow's current defaults of the swept numerics."""
    from workflow.scene import numerics_defaults
    d = numerics_defaults()
    return {k: d[k] for k in ("contact_w0_dt", "contact_overlap", "vmax_safety",
                              "skin_over_l0", "neighbor_style", "nsq_max_atoms", "auto_stop")}


def is_default(overrides, base=None):
    """Does this setting equal the workflow's current defaults (auto-stop
    aside, which the benchmark switches off)? Keys a setting leaves out had
    the values of ``base``, the defaults when the sweep ran (saved in the
    JSON as ``base_numerics``)."""
    now = default_numerics()
    now["auto_stop"] = False
    base = dict(base or now, auto_stop=False)
    return all(overrides.get(k, base.get(k)) == v for k, v in now.items())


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


def plot(results, path, base=None):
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
        ax.set_xscale("log")
        ax.set_yscale("log", nonpositive="clip")
        ax.set_xlabel("loop time per member, 1 rank (s)")
        ax.set_ylabel(lab)
    axes[0].set_title("dashed: spread of one run in the reference ensemble (KS: half vs half);"
                      " dotted: reference cost; filled: the defaults", fontsize=8, loc="left")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def effective_w0_dt(overrides, dt, refine, base=None):
    """w0 dt the run actually used (the rule rounds the run to whole
    snapshot intervals, which can shorten dt a little); keys left out had
    the values of ``base``."""
    base = base or default_numerics()
    get = lambda k: overrides.get(k, base[k])
    w0 = get("vmax_safety") * 3162.0 / (get("contact_overlap") * 0.018 / refine)
    return w0 * dt


def scene_table(scene, res, base=None):
    c0 = res["compare"][res["reference"]]
    L = [f"#### {scene_title(scene, res)}: reference `{res['reference']}`", "",
         "| setting | numerics | w0 dt used | steps | members | cost (s) | speed-up | "
         "largest_fraction | n_fragments | KE ratio | KS mass |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    order = [res["reference"]] + [n for n in res["compare"] if n != res["reference"]]
    notes = []
    for name in order:
        c = res["compare"][name]
        ov = res["overrides"][name]
        o = ", ".join(f"{k}={v}" for k, v in ov.items())
        label = f"**{name}** (default)" if is_default(ov, base) else name
        if name == res["reference"]:
            cells = [f"{c[k]['mean']:.3g} (spread {c[k]['std']:.2g})" for k in OBS]
            ks = f"floor {res['ks_floor']:.3f}"
        else:
            cells = [f"{c[k]['mean']:.3g}: {fmt(c[k]['diff'], c[k]['se'])}" for k in OBS]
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
        eff = effective_w0_dt(ov, res["runs"][name][0]["dt"], c0.get("refine", 1), base)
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


def report(saved, png_rel):
    results, physics = saved["results"], saved.get("physics")
    drift, waves, coll = saved["drift"], saved["waves"], saved["collisions"]
    d = default_numerics()
    L = ["## Run time against error (`make bench-accuracy`)", "",
         f"{saved.get('command', 'python -m benchmarks.accuracy')} "
         f"({saved['total_s'] / 60:.0f} min in all, with the additions below). "
         + stamp_line(saved["stamp"]), ""]
    if saved.get("added"):
        L += ["Settings added to this sweep afterwards, on the same machine: "
              + "; ".join(saved["added"]) + ".", ""]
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
    for scene in ("paper", "fine", "fine3"):
        if scene in results:
            L += scene_table(scene, results[scene], saved.get("base_numerics"))
    L += [f"![work-precision]({png_rel})", ""]
    if physics and "paper" in results:
        res = results["paper"]
        L += ["#### Disruption of the reference case: numerics or model?", "",
              "Physical and geometric settings (at the sweep's base numerics, the defaults "
              "when it ran: "
              + ", ".join(f"{k} = {v}" for k, v in (saved.get("base_numerics") or d).items()
                          if k in ("contact_w0_dt", "contact_overlap"))
              + ") against the numerical ones above:", "",
              "| setting | largest_fraction | n_fragments | KE ratio | members |",
              "|---|---|---|---|---|"]
        rows = [(n, c) for n, c in res["compare"].items() if not twin_of(n, res)]
        for name, c in rows + list(physics.items()):
            L.append(f"| {name} | {c['largest_fraction']['mean']:.3f} ± "
                     f"{c['largest_fraction']['std'] / math.sqrt(c['members']):.3f} "
                     f"(spread {c['largest_fraction']['std']:.3f}) | "
                     f"{c['n_fragments']['mean']:.0f} ± {c['n_fragments']['std']:.0f} | "
                     f"{c['ke_ratio']['mean']:.3f} | {c['members']} |")
        L.append("")
    L += ["#### Deterministic errors", "",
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
        if scene == "fine3" and not full and not (scenes and scene in scenes):
            continue
        res = saved["results"].setdefault(scene, dict(reference=ref, overrides={}, runs={}))
        res["reference"] = ref
        todo = [c for c in cases if not only or c[0] in only or c[0] == ref]
        for n, o, _ in todo:
            res["overrides"][n] = o
        base = impact_scene(refine)

        def on_record(runs, res=res):
            res["runs"].update(runs)
            _save(json_path, saved)

        runs = ensemble_runs([(n, with_numerics(base, **o), m) for n, o, m in todo],
                             members, work / scene, workers=workers,
                             existing={n: res["runs"].get(n, []) for n, _, _ in todo},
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
                    help="more settings on the finer scene")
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
    members = args.members or 16
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    subset = args.fine_only or args.cases or args.scenes
    if args.report_only or subset or args.resume:
        saved = json.loads(Path(args.json).read_text())
    else:
        saved = dict(results={}, physics={}, base_numerics=default_numerics())
    partial = subset or (args.resume and "stamp" in saved)
    if not args.report_only:
        if not subset:
            # deterministic errors: a resumed run keeps those already measured
            for key, fn in (("collisions", collisions), ("drift", lambda: energy_drift(work)),
                            ("waves", lambda: wave_speed(work))):
                if key not in saved:
                    saved[key] = fn()
                    _save(args.json, saved)
                    print(f"{key} done", flush=True)
        scenes = set(filter(None, args.scenes.split(","))) or None
        only = set(filter(None, args.cases.split(","))) or None
        if args.fine_only:
            scenes = (scenes or set()) | {"fine"} | ({"paper"} if only else set())
        run_sweeps(saved, args.full, members, work, args.json, scenes, only,
                   args.workers)
        if not args.no_physics and not subset:
            old = saved.get("physics_runs", {})

            def on_record(runs):
                saved["physics_runs"] = runs
                _save(args.json, saved)

            runs = ensemble_runs([(n, physics_scene(o)) for n, o in physics_cases(args.full)],
                                 members, work / "physics", workers=args.workers,
                                 existing=old, on_record=on_record)
            ref = saved["results"]["paper"]["runs"]["ref"]
            saved["physics"] = {n: compare(r, ref) for n, r in runs.items()}
            saved["physics_runs"] = runs
        version = next(iter(saved["results"]["paper"]["runs"]["ref"]))["version"]
        # a resumed or partial run keeps the first stamp and adds its time
        command = "`python -m benchmarks.accuracy " + " ".join(
            argv if argv is not None else sys.argv[1:]) + "`"
        if not partial or "stamp" not in saved:
            saved["stamp"] = machine_stamp(version)
            saved["total_s"] = 0.0
            saved["command"] = command
        else:    # settings added to a finished sweep: say so
            saved.setdefault("added", []).append(
                f"{command} at commit {_commit()} ({(time.perf_counter() - t0) / 60:.0f} min)")
        saved["full"] = args.full
        saved["total_s"] = saved.get("total_s", 0.0) + time.perf_counter() - t0
        _save(args.json, saved)
    for res in saved["results"].values():   # members may have been added
        if len(res["runs"].get(res["reference"], [])) > 1:
            finish_scene(res)
    out = Path(args.out)
    png = out.parent / "accuracy_work_precision.png"
    plot(saved["results"], png, saved.get("base_numerics"))
    text = report(saved, png.name)
    replace_section(out, SECTION, text)
    print(f"wrote {out} ({SECTION}) and {png}")


if __name__ == "__main__":
    sys.exit(main())
