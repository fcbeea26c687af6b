"""Run time against error (``python -m benchmarks accuracy``, ``make
bench-accuracy``; issue 5, item 1).

Fragmentation is chaotic, so settings are compared as *ensembles*: members
of one setting differ only by ``[numerics] perturbation`` (every coordinate
displaced by ~1e-6 l0, seeded by ``seed``). For each setting the ensemble
means of ``largest_fraction``, ``n_fragments`` and the final kinetic-energy
ratio are compared with those of a reference ensemble at the finest
setting (difference of means with its standard error), and the pooled
fragment-size distributions by a two-sample Kolmogorov-Smirnov distance.
The spread of the reference ensemble is the floor no setting can beat.

Every member is a scene dict planned, generated and run by the workflow;
its catalog is :class:`analysis.fragments.FragmentAnalysis` of the last
snapshot, and :func:`analysis.validation.validate_run` checks it.

Deterministic errors, measured alongside: energy drift of an undamped,
unbreaking block vibrating for 1e5 steps; restitution and deepest overlap
of two-element collisions up to 20 km/s; the speed of a longitudinal wave
along a bar against ``l0 sqrt(k/m)``.

Timings: each member runs on one rank, two members at a time (the machine
has two cores); the cost of a setting is the mean LAMMPS loop time of its
members. Cases are interleaved (member i of every setting before member
i + 1 of any), so machine noise spreads over all settings alike. The record
is rewritten after every member, so that ``--resume`` continues a sweep.

    python -m benchmarks accuracy            # ~40 min
    python -m benchmarks accuracy --full     # ~60 min
"""
from concurrent.futures import ThreadPoolExecutor
import copy
import math
from pathlib import Path
import shutil
import threading
import time
import tomllib

import numpy as np

from rundir import files

from .common import PAPER, machine_stamp, read_record, run_deck, run_generated, write_record

NAME = "accuracy"
HELP = "run time against error: ensembles of the reference case, deterministic errors (make bench-accuracy)"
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
    # only the catalog at the end and the energy are used: 20 snapshot
    # intervals keep the whole-intervals rounding of the run length below 5 %
    data["output"] = {"thermo_interval": 2e-5, "snapshot_interval": data["numerics"]["duration"] / 20}
    # the final KE ratio is compared at the full duration: no auto-stop
    data["numerics"]["auto_stop"] = False
    return data


def with_numerics(data, **kw):
    data = copy.deepcopy(data)
    data["numerics"].update(kw)
    return data


# ---------------------------------------------------------------- one run

def run_scene(data, out):
    """Plan, generate and run the scene dict ``data`` in ``out`` on one rank
    (through the workflow); ``(Generated, run.json, LAMMPS loop time)``."""
    from rundir.formats import read_log
    from workflow.rundir import generate
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    gen = generate(data, out, force=True)
    info = run_generated(gen, 1)
    if info["state"] not in ("complete", "settled"):
        raise RuntimeError(f"{out}: the run ended {info['state']}: {info.get('detail') or info.get('error')}")
    loop = sum(b.loop_time for b in read_log(out / files.LOG_FILE).finished_runs)
    return gen, info, loop


def measure_impact(out):
    """Catalog measures of a finished run directory (the analysis's
    fragments of the last snapshot) and its validation."""
    from analysis.fragments import FragmentAnalysis
    from rundir.formats import read_atom_dump, read_bond_dump, read_thermo
    from analysis.validation import validate_run
    out = Path(out)
    traj = read_atom_dump(out / files.ATOM_DUMP_FILE)
    last = int(traj.steps[-1])
    x, v = traj.frame(traj.n_frames - 1)
    bonds = read_bond_dump(out / files.BOND_DUMP_FILE, steps={last}).at(last)
    cat = FragmentAnalysis(traj.ids, traj.masses, x, v, bonds).run().results.catalog
    thermo = read_thermo(out / files.THERMO_FILE)
    valid = validate_run(out)
    e0 = float(thermo["ke_J"].iloc[0] + thermo["pe_J"].iloc[0])
    return dict(largest_fraction=float(cat["mass_kg"].max() / cat["mass_kg"].sum()),
                n_fragments=int(len(cat)), ke_ratio=float(thermo["ke_J"].iloc[-1] / e0),
                sizes=[int(s) for s in cat["n_elements"]], bonds_broken=valid["bonds"]["broken"],
                t_end=float(thermo["time_s"].iloc[-1]), valid=bool(valid["ok"]))


# ---------------------------------------------------------------- ensembles

def ensemble_runs(cases, members, work, progress=print, workers=2, existing=None,
                  on_record=None):
    """Run every ``(name, scene dict)`` of ``cases`` for ``members`` seeds,
    ``workers`` one-rank runs at a time, interleaved by member. Returns
    ``{name: [record, ...]}``; a case may carry its own member count as a
    third item. Members already in ``existing`` are kept and not run again;
    ``on_record(results)`` is called after every member."""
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
            jobs.append((name, i, with_numerics(data, seed=1000 + i, perturbation=PERTURBATION)))
    results = {name: list(existing.get(name, [])) for name, _, _ in cases}
    t0 = time.perf_counter()
    done = [0]
    lock = threading.Lock()

    def one(job):
        from workflow.runner import git_commit
        name, i, data = job
        out = Path(work) / f"{name}-m{i}"
        gen, info, loop = run_scene(data, out)
        rec = measure_impact(out)
        num = gen.numerics
        rec.update(member=i, loop_time=loop, wall_s=info.get("wall_time_s"), nsteps=num.nsteps,
                   dt=num.dt, w0_dt=num.w0_max * num.dt, natoms=gen.snapshot.N,
                   version=info.get("lammps_version"), l0=gen.placed[0].material.l0,
                   commit=git_commit(short=True), auto_stop=bool(num.auto_stop))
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
    dt = T_spring / steps_per_period (the workflow's spring period), nsteps
    steps."""
    from workflow.rundir import plan
    data = tomllib.loads(PAPER.read_text())
    mat = data["materials"]["aluminium"]
    mat.pop("tau_over_l0_vs")
    mat["tau"] = 0.0
    mat["eta"] = eta
    scene = dict(title="undamped vibrating block", materials=data["materials"],
                 bodies={"block": {"material": "aluminium", "elements": [10, 10, 10]}},
                 # the spring integrator is measured: a contact soft enough
                 # (overlap 0.2 at the workflow's vmax for a body at rest)
                 # that the coarsest step stays inside its stability limit
                 # (auto-stop off: a block that breaks nothing would settle)
                 numerics={"duration": 1e-3, "seed": 7, "perturbation": 1e-3,
                           "contact_overlap": 0.2, "auto_stop": False})
    dt = plan(scene).numerics.t_spring_min / steps_per_period
    scene["numerics"].update(duration=nsteps * dt, dt=dt)
    scene["output"] = {"thermo_interval": 200 * dt, "snapshot_interval": nsteps * dt}
    return scene


def energy_drift(work, cases=((20, 1.0), (35, 1.0), (50, 1.0), (100, 1.0), (50, 0.2)),
                 nsteps=100_000):
    """Relative energy error of the vibrating block against steps per spring
    period: the largest |E - E0| / E_vib over the run (E_vib = E0 - the
    lattice's zero energy, i.e. the whole initial energy) and the drift
    (E_end - E0) / E0."""
    from rundir.formats import read_thermo
    rows = []
    for p, eta in cases:
        out = Path(work) / f"drift-{p}-{eta}"
        gen, info, loop = run_scene(block_scene(p, nsteps, eta), out)
        th = read_thermo(out / files.THERMO_FILE)
        if int(th["step"].iloc[-1]) != gen.numerics.nsteps:
            raise RuntimeError(f"{out}: ended at step {th['step'].iloc[-1]} of {gen.numerics.nsteps}")
        e = (th["ke_J"] + th["pe_J"]).to_numpy()
        rows.append(dict(steps_per_period=p, eta=eta, dt=gen.numerics.dt, nsteps=gen.numerics.nsteps,
                         max_rel=float(np.abs(e - e[0]).max() / e[0]),
                         drift_rel=float((e[-1] - e[0]) / e[0]),
                         bonds_broken=int(th["bonds_broken"].iloc[-1]), loop_time=loop))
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
    from rundir.formats import read_atom_dump
    rows = []
    for p in periods:
        out = Path(work) / f"bar-{p}"
        gen, _, _ = run_scene(bar_scene(p, n), out)
        traj = read_atom_dump(out / files.ATOM_DUMP_FILE)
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


def collision_deck(mass, d, vmax, overlap, eta, dt, speed, nsteps):
    """Two elements head on at ``speed``, ``0.02 d`` apart on each side of
    contact, the contact's position and relative velocity every step."""
    gap = 0.02 * d
    return f"""units si
atom_style bond
boundary s s s
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 {mass!r}
create_atoms 1 single {-(d / 2 + gap)!r} 0 0
create_atoms 1 single {d / 2 + gap!r} 0 0
set atom 1 vx {speed / 2!r}
set atom 2 vx {-speed / 2!r}
pair_style hardcore/inelastic vmax {vmax!r} overlap {overlap!r} maxoverlap 0.99
pair_coeff 1 1 {d!r} {eta!r}
neighbor {d!r} nsq
fix 1 all nve
timestep {dt!r}
variable r equal abs(x[2]-x[1])
variable g equal vx[2]-vx[1]
thermo_style custom step v_r v_g
thermo_modify format float %.17g
thermo 1
run {nsteps}
"""


def collisions(work, contact_w0_dt=(0.05, 0.1, 0.2), overlaps=(0.05, 0.1, 0.2),
               speeds=(100.0, 1e3, 3162.0, 1e4, 2e4)):
    """Two reference-case elements head on at each speed, with the contact
    the workflow plans for the reference case at each overlap (vmax = its
    design speed) and dt = contact_w0_dt / w0 (its contact limit): measured
    restitution and deepest overlap / d. The impact speed goes beyond the
    design speed, which a scene cannot ask for (vmax_safety >= 1), so this
    is a deck of its own (run by the project's driver)."""
    from workflow.rundir import plan
    rows = []
    base = tomllib.loads(PAPER.read_text())
    for wdt in contact_w0_dt:
        for ov in overlaps:
            p = plan(with_numerics(base, contact_w0_dt=wdt, contact_overlap=ov))
            num, mat = p.numerics, p.placed[0].material
            pair = num.pair[(1, 1)]
            w0, dt = num.w0_max, num.dt_limits["contact"]
            for v in speeds:
                gap = 0.02 * pair["d"]
                nsteps = int((2 * gap / v + 40 / w0) / dt) + 10
                workdir = Path(work) / f"collision-{wdt}-{ov}-{v:g}"
                workdir.mkdir(parents=True, exist_ok=True)
                deck = workdir / "in.lammps"
                deck.write_text(collision_deck(mat.m, pair["d"], num.vmax, ov, pair["eta"], dt, v, nsteps))
                _, log = run_deck(deck, workdir)
                block = log.finished_runs[-1]
                r = np.array([row[block.thermo_header.index("v_r")] for row in block.thermo_rows])
                g = block.thermo(-1)["v_g"]
                rows.append(dict(contact_w0_dt=wdt, overlap=ov, speed=v, restitution=float(g / v),
                                 eta=pair["eta"], deepest=float((pair["d"] - r.min()) / pair["d"])))
                shutil.rmtree(workdir, ignore_errors=True)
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


def finish_scene(res):
    ref = res["reference"]
    runs = res["runs"]
    res["compare"] = {n: compare(r, runs[ref]) for n, r in runs.items() if len(r) > 1}
    res["ks_floor"] = ks_floor(runs[ref])


def run_sweeps(saved, full, members, work, save, scenes=None, only=None, workers=2):
    """Run the sweeps' ensembles into ``saved["results"]``, keeping every
    member already there (``--resume``); ``save()`` after every member.
    ``scenes``/``only``: restrict to these scenes / case names."""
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
            save()

        runs = ensemble_runs([(n, with_numerics(base, **o), m) for n, o, m in todo],
                             members, Path(work) / scene, workers=workers,
                             existing={n: res["runs"].get(n, []) for n, _, _ in todo},
                             on_record=on_record)
        res["runs"].update(runs)
        finish_scene(res)
        save()


# ---------------------------------------------------------------- command line

def add_arguments(ap):
    ap.add_argument("--full", action="store_true", help="more settings on the finer scene")
    ap.add_argument("--members", type=int, default=16, help="members per ensemble (16)")
    ap.add_argument("--workers", type=int, default=2,
                    help="one-rank members run at once (1 on a shared machine)")
    ap.add_argument("--no-physics", action="store_true", help="skip the physical settings")
    ap.add_argument("--fine-only", action="store_true",
                    help="keep the record's deterministic, physics and reference-case results; "
                         "run the finer scene (and --cases on the reference case)")
    ap.add_argument("--cases", default="", help="comma-separated case names to run (with their "
                                                "scene's reference)")
    ap.add_argument("--scenes", default="", help="comma-separated: paper,fine,fine3")
    ap.add_argument("--resume", action="store_true",
                    help="keep the members already in the record, run only the missing ones")
    ap.add_argument("--quick", action="store_true",
                    help="2 members of two settings of the reference case and a few deterministic "
                         "cases: a check, not a measurement")


QUICK_CASES = ("finest", "w0dt0.2-ov0.05")


def measure(args, workdir, command, record_path):
    """The record of ``python -m benchmarks accuracy``; an existing record at
    ``record_path`` is continued (``--resume``, ``--cases``, ``--scenes``,
    ``--fine-only``) and rewritten after every member."""
    from workflow.runner import git_commit
    t0 = time.perf_counter()
    subset = args.fine_only or args.cases or args.scenes
    if (subset or args.resume) and Path(record_path).exists():
        saved = read_record(record_path)
    else:
        saved = dict(benchmark=NAME, results={}, physics={}, base_numerics=default_numerics())
    partial = subset or (args.resume and "stamp" in saved)

    def save():
        write_record(record_path, saved)

    if args.quick:
        saved["collisions"] = collisions(workdir, (0.2,), (0.05,), (1e3, 2e4))
        saved["drift"] = energy_drift(workdir, ((50, 1.0),), nsteps=10_000)
        saved["waves"] = wave_speed(workdir, (50,))
        run_sweeps(saved, False, 2, workdir, save, {"paper"}, set(QUICK_CASES), args.workers)
    else:
        if not subset:
            # deterministic errors: a resumed run keeps those already measured
            for key, fn in (("collisions", lambda: collisions(workdir)),
                            ("drift", lambda: energy_drift(workdir)),
                            ("waves", lambda: wave_speed(workdir))):
                if key not in saved:
                    saved[key] = fn()
                    save()
                    print(f"{key} done", flush=True)
        scenes = set(filter(None, args.scenes.split(","))) or None
        only = set(filter(None, args.cases.split(","))) or None
        if args.fine_only:
            scenes = (scenes or set()) | {"fine"} | ({"paper"} if only else set())
        run_sweeps(saved, args.full, args.members, workdir, save, scenes, only, args.workers)
        if not args.no_physics and not subset:
            def on_record(runs):
                saved["physics_runs"] = runs
                save()

            runs = ensemble_runs([(n, physics_scene(o)) for n, o in physics_cases(args.full)],
                                 args.members, Path(workdir) / "physics", workers=args.workers,
                                 existing=saved.get("physics_runs", {}), on_record=on_record)
            ref = saved["results"]["paper"]["runs"]["ref"]
            saved["physics"] = {n: compare(r, ref) for n, r in runs.items()}
            saved["physics_runs"] = runs
    ref_runs = saved["results"]["paper"]["runs"][saved["results"]["paper"]["reference"]]
    version = ref_runs[0]["version"]
    # a resumed or partial run keeps the first stamp and adds its time
    if not partial or "stamp" not in saved:
        saved.update(stamp=machine_stamp(version), total_s=0.0, command=f"`{command}`")
    else:    # settings added to a finished sweep: say so
        saved.setdefault("added", []).append(
            f"`{command}` at commit {git_commit(short=True)} ({(time.perf_counter() - t0) / 60:.0f} min)")
    saved.update(full=args.full, quick=args.quick)
    saved["total_s"] = saved.get("total_s", 0.0) + time.perf_counter() - t0
    return saved
