"""Measurements behind the shapes, lattices and strengths of issue 13
(docs/bodies.md): the record ``docs/bench/bodies.json``, its section of
docs/benchmarks.md, docs/bodies.md and its figures (``make bench-bodies``).

    python -m benchmarks bodies [--only PART ...]

Parts (``--only``, default all): ``volumes`` (elements x site volume
against the analytic volume, as the lattice is refined), ``generate`` (time
to fill a 1e6-element sphere), ``wave`` (longitudinal front speed on both
lattices against ``l0 sqrt(k/m)``), ``energy`` (an unbreaking block with
inelastic contacts, 1e5 steps: the simple-cubic lattice shears, the fcc one
keeps its energy), ``weibull`` (loop time with 1 and with 32 bond types),
``outcome`` (largest fragment against specific energy for a block, an sc
sphere and an fcc sphere), ``outcome_offset``, ``render`` (snapshot cost,
matplotlib). Every run goes through the workflow (``python -m workflow
run``) on one rank, two at a time. Each part rewrites its entry of the
record; the others are kept.
"""
from concurrent.futures import ThreadPoolExecutor
import copy
import json
import math
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import time
import tomllib

import numpy as np

from rundir import RunDir, files
from rundir.atomic import atomic_write_text
from workflow.scene import scene_toml

from .common import RECORDS, REPO, machine_stamp

NAME = "bodies"
HELP = "shapes, lattices and strengths: volumes, waves, energy, Weibull cost, outcome (make bench-bodies)"
PARTS = ("volumes", "generate", "wave", "energy", "weibull", "outcome", "outcome_offset", "render")

RECORD = RECORDS / "bodies.json"
PAPER = tomllib.loads((REPO / "inputs" / "paper_test_case.toml").read_text())
AL = PAPER["materials"]["aluminium"]
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_NUM_THREADS="1")


def cpu_seconds(log):
    """LAMMPS's loop time times its '% CPU use' (the CPU time of the loop:
    on a shared machine steadier than the wall time), summed over runs."""
    import re
    text = Path(log).read_text()
    loops = [float(x) for x in re.findall(r"^Loop time of ([0-9.eE+-]+) on", text, re.M)]
    use = [float(x) for x in re.findall(r"^([0-9.]+)% CPU use", text, re.M)]
    return sum(a * b / 100 for a, b in zip(loops, use))


def run(data, out):
    """Generate and run the scene dict ``data`` in ``out`` (one rank) with
    the spring-dashpot contact (the model of docs/model.md section 2.4);
    returns (summary or None, LAMMPS loop time)."""
    data = copy.deepcopy(data)
    data["numerics"].setdefault("contact_method", "spring")
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = out.parent / f"{out.name}.toml"
    scene.write_text(scene_toml(data))
    proc = subprocess.run([sys.executable, "-m", "workflow", "run", str(scene), "--np", "1", "--out", str(out)],
                          capture_output=True, text=True, env=ENV, cwd=REPO)
    if proc.returncode != 0:
        raise RuntimeError(f"{out}: {proc.stderr[-1500:]}")
    from rundir.formats import read_log
    loop = sum(b.loop_time for b in read_log(out / files.LOG_FILE).finished_runs)
    summary = RunDir(out).summary() if (out / files.SUMMARY_FILE).exists() else None
    return summary, loop


def parallel(jobs):
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(lambda j: run(*j), jobs))


# ---------------------------------------------------------------- volumes
def volumes():
    from workflow.lattice import fill, site_volume
    from workflow.shapes import Shape
    shapes = {"sphere": lambda s: Shape("sphere", radius=s),
              "ellipsoid": lambda s: Shape("ellipsoid", semi_axes=(s, 0.7 * s, 0.45 * s)),
              "cylinder": lambda s: Shape("cylinder", radius=0.6 * s, height=1.5 * s)}
    rows = []
    for name, make in shapes.items():
        for lattice in ("sc", "fcc"):
            for n in (4, 8, 16, 32):       # lattice spacings per unit size
                errs, counts = [], []
                for s in (1.0, 1.07, 1.13, 1.21, 1.29):
                    shape = make(s)
                    c = len(fill(lattice, 1.0 / n, shape.half_extent(), shape.contains)[0])
                    counts.append(c)
                    errs.append(c * site_volume(lattice, 1.0 / n) / shape.volume() - 1)
                rows.append(dict(shape=name, lattice=lattice, spacings_per_size=n, elements=int(np.mean(counts)),
                                 mean_abs_error=float(np.mean(np.abs(errs))), max_abs_error=float(np.max(np.abs(errs)))))
    return rows


def generate_time():
    """The bodies (build_system: lattice, types, placement, COM frame) and
    the whole plan (with the data file's text, workflow.datafile)."""
    from workflow.assemble import build_system
    from workflow.derive import derive_materials
    from workflow.rundir import plan
    from workflow.scene import parse_scene
    out = []
    for lattice, radius in (("sc", 62), ("fcc", 55)):
        data = dict(materials=dict(al=dict(AL)), numerics=dict(duration=1e-5),
                    bodies=dict(target=dict(material="al", shape="sphere", radius=radius * AL["l0"],
                                            lattice=lattice)))
        scene = parse_scene(data)
        t0 = time.perf_counter()
        _, snap = build_system(scene, derive_materials(scene))
        t1 = time.perf_counter()
        plan(data)
        t2 = time.perf_counter()
        out.append(dict(lattice=lattice, elements=snap.N, bonds=int(len(snap.bonds)),
                        build_system_s=t1 - t0, plan_s=t2 - t1))
    return out


# ---------------------------------------------------------------- wave speed
def wave_scene(lattice, cells, length):
    mat = dict(AL)
    mat["lbar_over_l0"] = 1.5      # nothing breaks
    mat.pop("tau_over_l0_vs")
    mat["tau"] = 0.0
    speed = 20.0
    vs, l0 = mat["vs"], mat["l0"]
    a = l0 if lattice == "sc" else math.sqrt(2) * l0
    dur = 1.1 * length * a / vs + 0.2 * l0 / speed     # the cores meet after 0.1 l0
    return dict(title=f"plane wave, {lattice}", materials=dict(al=mat),
                bodies=dict(bar=dict(material="al", lattice=lattice, elements=[length, cells, cells]),
                            plate=dict(material="al", lattice=lattice,
                                       elements=[12 if lattice == "sc" else 6, cells, cells])),
                impact=dict(projectile="plate", target="bar", speed=speed, azimuth_deg=0.0, gap=1.0),
                numerics=dict(duration=dur, seed=7, auto_stop=False),
                output=dict(thermo_interval=dur / 500, snapshot_interval=dur / 60))


def wave(work):
    """Front speed along the axis of a wide block struck face on by a plate
    of the same lattice at 20 m/s: the times at which each element of the
    central column first reaches a fraction (0.1, 0.25, 0.5) of the plateau
    v/2 = 10 m/s, fitted against its depth (5 l0 to 3/4 of the length).
    The low threshold follows the leading edge, which lateral release from
    the block's sides cannot reach; the fcc lattice (Poisson's ratio 1/3 along a cube axis)
    is wider so that the axis stays in uniaxial strain longer."""
    from rundir.formats import read_atom_dump
    cases = [("sc", 12, 48), ("fcc", 22, 34)]
    results = parallel([(wave_scene(lat, c, n), Path(work) / f"wave-{lat}") for lat, c, n in cases])
    rows = []
    for (lat, cells, length), (summary, loop) in zip(cases, results):
        out = Path(work) / f"wave-{lat}"
        derived = RunDir(out).derived()
        mat = derived.materials["al"]
        c_model = mat.l0 * math.sqrt(mat.k / mat.m)
        traj = read_atom_dump(out / files.ATOM_DUMP_FILE)
        nbar = derived.bodies["bar"].count
        x0, v0 = (a[:nbar] for a in traj.frame(0))
        axis = np.hypot(x0[:, 1] - np.median(x0[:, 1]), x0[:, 2] - np.median(x0[:, 2]))
        column = np.nonzero(axis <= axis.min() + 1e-9)[0]
        t = np.asarray(traj.steps, float) * derived.numerics.dt
        dv = np.array([traj.frame(i)[1][:nbar, 0] - v0[:, 0] for i in range(traj.n_frames)])
        depth = (x0[:, 0] - x0[:, 0].min()) / mat.l0
        column = column[(depth[column] >= 5) & (depth[column] <= 0.75 * depth.max())]
        row = dict(lattice=lat, elements=int(nbar), cross_section_cells=cells, c_model=c_model,
                   c_bar=c_model * (1.0 if lat == "sc" else math.sqrt(2 / 3)), loop_time=loop)
        for fraction in (0.1, 0.25, 0.5):
            level = fraction * 10.0
            times, where = [], []
            for i in column:
                hit = np.nonzero(np.abs(dv[:, i]) >= level)[0]
                if not len(hit) or hit[0] == 0:
                    continue
                j = hit[0]
                f = (level - abs(dv[j - 1, i])) / (abs(dv[j, i]) - abs(dv[j - 1, i]))
                times.append(t[j - 1] + f * (t[j] - t[j - 1]))
                where.append(x0[i, 0])
            speed = float(np.polyfit(times, where, 1)[0])
            row[f"c_at_{fraction:g}"] = speed
            row[f"rel_error_at_{fraction:g}"] = speed / c_model - 1
        rows.append(row)
        shutil.rmtree(out, ignore_errors=True)
    return rows


# ---------------------------------------------------------------- energy of an unbreaking block
def energy_scene(lattice, elements, nsteps):
    from workflow.rundir import plan
    mat = dict(AL)
    mat.pop("tau_over_l0_vs")
    mat.update(tau=0.0, eta=0.2)
    data = dict(title=f"unbreaking block, {lattice}", materials=dict(al=mat),
                bodies=dict(block=dict(material="al", lattice=lattice, elements=elements)),
                numerics=dict(duration=1e-3, seed=7, perturbation=1e-3, contact_overlap=0.2, auto_stop=False,
                              contact_method="spring"))
    dt = plan(data).numerics.t_spring_min / 50
    data["numerics"].update(duration=nsteps * dt, dt=dt)
    data["output"] = dict(thermo_interval=200 * dt, snapshot_interval=nsteps * dt)
    return data


def energy(work, nsteps=100_000):
    from rundir.formats import read_thermo
    cases = [("sc", [10, 10, 10]), ("fcc", [6, 6, 6])]
    results = parallel([(energy_scene(lat, el, nsteps), Path(work) / f"energy-{lat}") for lat, el in cases])
    rows = []
    for (lat, el), (summary, loop) in zip(cases, results):
        out = Path(work) / f"energy-{lat}"
        th = read_thermo(out / files.THERMO_FILE)
        e = (th["ke_J"] + th["pe_J"]).to_numpy()
        rows.append(dict(lattice=lat, elements=summary.n_elements, steps=int(th["step"].iloc[-1]),
                         energy_end_over_start=float(e[-1] / e[0]), min_over_start=float(e.min() / e[0]),
                         bonds_broken=int(th["bonds_broken"].iloc[-1]), loop_time=loop,
                         history=[[float(a), float(b)] for a, b in zip(th["time_s"][::10], (e / e[0])[::10])]))
        shutil.rmtree(out, ignore_errors=True)
    return rows


# ---------------------------------------------------------------- Weibull cost
def weibull(work, nsteps=600, repeats=5):
    """LAMMPS loop time of a 46^3 block with one bond type and with 32
    Weibull quantile types, the two interleaved (repeat by repeat), one
    rank; the load average is recorded (the machine may be shared)."""
    from workflow.rundir import plan
    cases = {}
    for types in (None, 32):
        m = dict(AL)
        if types:
            m.update(weibull_modulus=9.0, weibull_types=types)
        data = dict(title="Weibull cost", materials=dict(al=m),
                    bodies=dict(block=dict(material="al", elements=[46, 46, 46])),
                    numerics=dict(duration=1e-3, seed=7, perturbation=1e-3, auto_stop=False,
                                  contact_method="spring"))
        dt = plan(data).numerics.dt_rule
        data["numerics"].update(duration=nsteps * dt, dt=dt)
        data["output"] = dict(thermo_interval=100 * dt, snapshot_interval=nsteps * dt)
        cases[types or 1] = data
    loops = {k: [] for k in cases}
    cpus = {k: [] for k in cases}
    loads = []
    for r in range(repeats):
        for k, data in cases.items():
            loads.append(os.getloadavg()[0])
            _, loop = run(data, Path(work) / f"weibull-{k}-{r}")
            loops[k].append(loop)
            cpus[k].append(cpu_seconds(Path(work) / f"weibull-{k}-{r}" / files.LOG_FILE))
            shutil.rmtree(Path(work) / f"weibull-{k}-{r}", ignore_errors=True)
    return [dict(bond_types=k, elements=46 ** 3, steps=nsteps, loop_times=v, cpu_times=cpus[k],
                 load_average=loads) for k, v in loops.items()]


# ---------------------------------------------------------------- outcome against specific energy
def outcome_scene(target, speed):
    mat = dict(AL)
    proj = dict(AL)
    bodies = dict(projectile=dict(material="proj", elements=[3, 3, 3]))
    l0 = AL["l0"]
    impact = dict(projectile="projectile", target="target", speed=speed, azimuth_deg=0.0)
    if target == "block sc":
        bodies["target"] = dict(material="al", elements=[10, 10, 10])
    else:
        lattice = target.split()[1]
        # the sphere of the block's volume, 1000 l0^3
        bodies["target"] = dict(material="al", shape="sphere", radius=(3000 / (4 * math.pi)) ** (1 / 3) * l0,
                                lattice=lattice)
        if target.endswith("offset"):
            # the projectile's rows between the target's, as on the block (even N)
            impact["offset"] = [0.5 * l0, 0.5 * l0]
    return dict(title=f"{target} at {speed:g} m/s", materials=dict(al=mat, proj=proj), bodies=bodies,
                impact=impact,
                numerics=dict(duration=1.5e-3, seed=1),
                output=dict(thermo_interval=1e-6))


def outcome(work, targets=("block sc", "sphere sc", "sphere fcc")):
    speeds = [600.0, 1000.0, 1600.0, 2500.0, 4000.0, 6300.0]
    jobs = [(outcome_scene(t, v), Path(work) / f"outcome-{t.replace(' ', '-')}-{int(v)}")
            for t in targets for v in speeds]
    results = parallel(jobs)
    rows = []
    for (data, out), (s, loop) in zip(jobs, results):
        rows.append(dict(target=data["title"].split(" at ")[0], speed=data["impact"]["speed"],
                         elements=s.n_elements, target_mass_kg=s.target_mass_kg, Q_J_kg=s.Q_J_kg,
                         largest_fraction=s.largest_fraction, second_fraction=s.second_fraction,
                         n_fragments=s.n_fragments, median_b_over_a=s.median_b_over_a,
                         median_c_over_a=s.median_c_over_a, steps=s.steps,
                         kinetic_energy_ratio_final=s.kinetic_energy_ratio_final,
                         valid=s.validation["ok"], loop_time=loop))
        shutil.rmtree(out, ignore_errors=True)
    return rows


def outcome_figure(rows, path):
    from analysis.figures import fixed_layout, new_figure, save_figure
    fig = new_figure((6.4, 4.4))
    ax = fig.add_subplot()
    for target, marker in (("block sc", "s"), ("sphere sc", "o"), ("sphere sc offset", "v"),
                           ("sphere fcc", "^")):
        sel = sorted((r for r in rows if r["target"] == target), key=lambda r: r["Q_J_kg"])
        label = {"sphere sc": "sphere sc, head on (its rows aligned with the projectile's)",
                 "sphere sc offset": "sphere sc, offset by l0/2"}.get(target, target)
        ax.plot([r["Q_J_kg"] for r in sel], [r["largest_fraction"] for r in sel], marker=marker, label=label)
    ax.axhline(0.5, color="k", lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("specific energy Q = m_p v² / (2 M_t) (J/kg)")
    ax.set_ylabel("largest fragment / total mass")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    ax.set_title("outcome against specific energy (aluminium, 3x3x3 projectile)")
    fixed_layout(fig)
    save_figure(fig, path)


def energy_figure(rows, path):
    from analysis.figures import fixed_layout, new_figure, save_figure
    fig = new_figure((6.4, 4.0))
    ax = fig.add_subplot()
    for r in rows:
        h = np.array(r["history"])
        ax.plot(h[:, 0] * 1e3, h[:, 1], label=f"{r['lattice']} ({r['elements']} elements)")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("total energy / initial")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    ax.set_title("unbreaking block, inelastic contacts (eta = 0.2), 1e5 steps")
    fixed_layout(fig)
    save_figure(fig, path)


# ---------------------------------------------------------------- rendering
def render(work):
    from analysis.pictures import slice_panel
    from analysis.figures import new_figure, save_figure
    rows = []
    rng = np.random.default_rng(1)
    for n in (10_000, 100_000, 1_000_000):
        x = rng.normal(size=(n, 3))
        labels = rng.integers(1, 500, n)
        proj = rng.random(n) < 0.02
        t0 = time.perf_counter()
        fig = new_figure((6.0, 5.0))
        slice_panel(fig.add_subplot(), x, labels, proj, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                    thickness=0.05, title="t")
        save_figure(fig, Path(work) / "render.png")
        t1 = time.perf_counter()
        fig = new_figure((6.0, 5.0))
        ax = fig.add_subplot(projection="3d")
        ax.scatter(x[:, 0], x[:, 1], x[:, 2], s=1, c=labels % 20, cmap="tab20", lw=0)
        save_figure(fig, Path(work) / "render3d.png")
        t2 = time.perf_counter()
        rows.append(dict(elements=n, slice_s=t1 - t0, scatter3d_s=t2 - t1))
    return rows


def _stamp(entry):
    st = entry["stamp"]
    return (f"Measured {st['date']} on {st['nproc']} cores of {st['cpu']}, commit {st['commit']}"
            + (f"; load average {min(entry['rows'][0]['load_average']):.1f} to "
               f"{max(entry['rows'][0]['load_average']):.1f} (other sessions' runs)"
               if entry["rows"] and "load_average" in entry["rows"][0] else "") + ".")


def _volumes_doc(e):
    """Section of docs/bodies.md: elements x site volume against the analytic volume."""
    out = ["## Volumes", "", "Elements times the site volume against the analytic volume, mean and largest "
           "absolute error over five sizes (1 to 1.29 units; a sphere of radius 1, an ellipsoid of "
           "semi-axes 1, 0.7, 0.45, a cylinder of radius 0.6 and height 1.5), at 4 to 32 lattice "
           "spacings per unit.", "", "| shape | lattice | spacings per unit | elements | mean error | "
           "largest error |", "|---|---|---|---|---|---|"]
    for r in e["rows"]:
        out.append(f"| {r['shape']} | {r['lattice']} | {r['spacings_per_size']} | {r['elements']:,} | "
                   f"{100 * r['mean_abs_error']:.2f} % | {100 * r['max_abs_error']:.2f} % |")
    out += ["", "The curved shapes converge faster than one spacing over the size; the cylinder's flat ends "
            "fall between planes of sites, an error of up to half a spacing at each end (a block given "
            "by `elements` is exact by construction). " + _stamp(e), ""]
    return out


def _generation_doc(e):
    """Section of docs/bodies.md: the time to generate a million elements."""
    out = ["## Generating a million elements", "", "| lattice | elements | bonds | build_system (s) | "
           "whole plan incl. the data file's text (s) |", "|---|---|---|---|---|"]
    for r in e["rows"]:
        out.append(f"| {r['lattice']} | {r['elements']:,} | {r['bonds']:,} | {r['build_system_s']:.1f} | "
                   f"{r['plan_s']:.1f} |")
    out += ["", "The lattice, types, placement and centre-of-mass frame take seconds; the rest is "
            "`workflow/datafile.py` formatting the data file with `numpy.savetxt` (row by row). "
            + _stamp(e), ""]
    return out


def _wave_speed_doc(e):
    """Section of docs/bodies.md: the longitudinal front speed on both lattices."""
    out = ["## Longitudinal wave speed", "", "A block struck face on by a plate of the same lattice at "
           "20 m/s (nothing breaks); the front along the block's axis is where each element first reaches "
           "a fraction of the plateau v/2, fitted against depth.", "",
           "| lattice | elements | cross-section (cells) | l0 sqrt(k/m) (m/s) | leading edge, 10 % | "
           "25 % | 50 % | bar speed (m/s) |", "|---|---|---|---|---|---|---|---|"]
    for r in e["rows"]:
        out.append(f"| {r['lattice']} | {r['elements']:,} | {r['cross_section_cells']} | {r['c_model']:.0f} | "
                   + " | ".join(f"{r[f'c_at_{f}']:.0f} ({100 * r[f'rel_error_at_{f}']:+.1f} %)"
                                for f in ('0.1', '0.25', '0.5'))
                   + f" | {r['c_bar']:.0f} |")
    out += ["", "The leading edge travels at the derived speed on both lattices (within the dispersive "
            "precursor of the discrete lattice, about 1 %). On the simple cubic "
            "lattice every row of the block is an independent chain (no lateral coupling), and the "
            "half-plateau point lags by the chain's dispersion. On the fcc lattice (Poisson's ratio 1/3 "
            "along a cube axis) the free sides of the block release the front: behind a longitudinal "
            "precursor the rest of the step arrives later, towards the bar speed `sqrt(2/3) l0 sqrt(k/m)`, "
            "so the half-plateau point is not a wave speed there. The long-wave speed of the generated "
            "bonds is checked exactly by `tests/test_workflow_shapes.py` (dynamical matrix). "
            + _stamp(e), ""]
    return out


def _energy_doc(e):
    """Section of docs/bodies.md: an unbreaking block's energy with inelastic contacts."""
    out = ["## An unbreaking block with inelastic contacts", "", "No damping, `eta = 0.2`, every element "
           "displaced by 1e-3 l0, 1e5 steps at the workflow's T_spring/50, overlap 0.2 (the accuracy "
           "study's vibrating block).", "", "| lattice | elements | steps | energy at the end / start | "
           "bonds broken |", "|---|---|---|---|---|"]
    for r in e["rows"]:
        out.append(f"| {r['lattice']} | {r['elements']} | {r['steps']:,} | {r['energy_end_over_start']:.3f} | "
                   f"{r['bonds_broken']} |")
    out += ["", "![energy](bodies_energy.png)", "", "The simple cubic block shears into diagonal contacts "
            "(no restoring force against shear) and the inelastic contacts take its energy; the fcc "
            "block's springs resist shear and its cores never meet. " + _stamp(e), ""]
    return out


def _weibull_cost_doc(e):
    """Section of docs/bodies.md: loop time with 1 and with 32 bond types."""
    out = ["## The cost of Weibull strengths", "", "A 46^3 block, 600 steps, one rank, the two cases "
           "interleaved repeat by repeat.", "", "| bond types | LAMMPS loop time (s) | loop CPU time (s) |",
           "|---|---|---|"]
    for r in e["rows"]:
        cpu = r.get("cpu_times")
        out.append(f"| {r['bond_types']} | {', '.join(f'{x:.2f}' for x in r['loop_times'])} | "
                   + (", ".join(f"{x:.2f}" for x in cpu) if cpu else "-") + " |")
    one, many = e["rows"][0], e["rows"][1]
    # CPU time where recorded: it discounts the other sessions' load
    key = "cpu_times" if one.get("cpu_times") else "loop_times"
    ratios = sorted(b / a for a, b in zip(one[key], many[key]))
    out += ["", f"Paired ratios (32 types over 1, {key.replace('_', ' ')}): "
            + ", ".join(f"{x:.2f}" for x in ratios) + f"; median {statistics.median(ratios):.2f}, "
            f"fastest against fastest {min(many[key]) / min(one[key]):.2f}. The bond style looks its "
            "coefficients up by type, so the types cost a table of 32 rows; without Weibull strengths "
            "no type is added. " + _stamp(e), ""]
    return out


def _qstar_lines(rows):
    """Q* of each target, interpolated in ln Q between the bracketing speeds."""
    out = []
    for target in ("block sc", "sphere sc", "sphere sc offset", "sphere fcc"):
        sel = sorted((r for r in rows if r["target"] == target), key=lambda r: r["Q_J_kg"])
        q = None
        for a, b in zip(sel, sel[1:]):
            if a["largest_fraction"] >= 0.5 > b["largest_fraction"]:
                f = (a["largest_fraction"] - 0.5) / (a["largest_fraction"] - b["largest_fraction"])
                q = math.exp(math.log(a["Q_J_kg"]) + f * (math.log(b["Q_J_kg"]) - math.log(a["Q_J_kg"])))
        out.append(f"* {target}: " + (f"{q:.3g} J/kg" if q else "not bracketed by the speeds run"))
    return out


def _sc_plug_note(rows):
    """Why the head-on simple cubic sphere keeps its mass, if it did at every speed."""
    plug = [r for r in rows if r["target"] == "sphere sc"]
    if not (plug and max(r["largest_fraction"] for r in plug) - min(r["largest_fraction"] for r in plug) < 0.01):
        return []
    return ["", f"The simple cubic sphere hit head on keeps {plug[0]['largest_fraction']:.3f} of the mass at "
            "every speed: its rows of sites line up with the projectile's (a site at the sphere's "
            "centre, the projectile on the line through it), and the projectile punches out the 3 x 3 "
            "column ahead of it, whose lateral bonds offer no resistance to sliding (no shear "
            "stiffness, docs/model.md section 1.1), in slabs of 9 elements. "
            "The block's even N puts its rows between the projectile's; offset by half a spacing "
            "(`impact.offset = [l0/2, l0/2]`, 'sphere sc offset') the sphere breaks as the block does. "
            "The fcc sphere has no such plug, and breaks up at a lower specific energy than both "
            "(one reading, not measured here: its springs carry shear stresses to the bonds, where on "
            "the simple cubic lattice sliding and inelastic contacts take up part of the energy)."]


def _outcome_doc(e):
    """Section of docs/bodies.md: the largest fragment against specific energy, and Q*."""
    out = ["## Outcome against specific energy: a block and a sphere on both lattices", "",
           "Reference-case aluminium (`r0 = 0.45 l0`, `lbar = 1.016 l0`, `tau = 20 l0/vs`, `eta = 0.2`), "
           "a 3x3x3 projectile head-on along +x; the target a 10x10x10 block (sc), or the sphere of the "
           "same volume (radius 6.2 l0) on the sc or the fcc lattice; auto-stop on. `Q = m_p v^2 / "
           "(2 M_t)`.", "", "![outcome](bodies_outcome.png)", "",
           "| target | elements | speed (m/s) | Q (J/kg) | largest | second | fragments | median b/a |",
           "|---|---|---|---|---|---|---|---|"]
    for r in sorted(e["rows"], key=lambda r: (r["target"], r["speed"])):
        ba = "-" if r["median_b_over_a"] is None else f"{r['median_b_over_a']:.2f}"
        out.append(f"| {r['target']} | {r['elements']} | {r['speed']:.0f} | {r['Q_J_kg']:.3g} | "
                   f"{r['largest_fraction']:.3f} | {r['second_fraction']:.3f} | {r['n_fragments']} | {ba} |")
    out += ["", "Q* (the largest fragment at half the mass), by linear interpolation in ln Q between the "
            "two speeds that bracket it:", ""]
    out += _qstar_lines(e["rows"])
    out += _sc_plug_note(e["rows"])
    out += ["", "One member per point (fragmentation is chaotic: the accuracy study's spread of the largest "
            "fraction on the reference case is 0.02); `workflow qstar` runs ensembles. " + _stamp(e), ""]
    return out


def _pictures_doc(e):
    """Section of docs/bodies.md: the cost of drawing a snapshot."""
    out = ["## Pictures", "", "Drawing one panel and saving it (matplotlib, Agg, 6 x 5 in at 110 dpi), "
           "random positions: the cut through a plane (`analysis.pictures.slice_panel`, a slab of 5 % of "
           "the spread) against a 3-D scatter of every element.", "",
           "| elements | cut (s) | 3-D scatter (s) |", "|---|---|---|"]
    for r in e["rows"]:
        out.append(f"| {r['elements']:,} | {r['slice_s']:.2f} | {r['scatter3d_s']:.2f} |")
    out += ["", f"OVITO 3.17.2 (PyPI, in a separate environment) imports the 1e6-element `{files.FRAGMENT_DUMP_FILE}` "
            "in 2.1 s, but rendered nothing on this machine: without a Vulkan loader it refuses to render "
            "(also with Tachyon), and with Debian's `libvulkan1` and `mesa-vulkan-drivers` (software "
            "Vulkan) a Tachyon render of 1e4 elements did not finish in 300 s under a load average of 15. "
            f"`{files.FRAGMENT_DUMP_FILE}` is there for OVITO on a desktop. " + _stamp(e), ""]
    return out


#: The record's parts in the order of docs/bodies.md, each with its section
#: (``outcome_offset`` has none: its rows are in ``outcome``'s).
_DOC_SECTIONS = (("volumes", _volumes_doc), ("generate", _generation_doc), ("wave", _wave_speed_doc),
                ("energy", _energy_doc), ("weibull", _weibull_cost_doc), ("outcome", _outcome_doc),
                ("render", _pictures_doc))


def render_doc(record):
    """docs/bodies.md from the record: every number computed here."""
    out = ["# Bodies, lattices and strengths: measurements", "",
           "Written by `python -m benchmarks bodies` (`make bench-bodies`) from its record",
           "`docs/bench/bodies.json`; the decisions they",
           "support are docs/decisions.md 5.2.25 to 5.2.33. Every run goes through the workflow on one rank",
           "with the spring-dashpot contact of docs/model.md section 2.4.", ""]
    for part, doc in _DOC_SECTIONS:
        if part in record:
            out += doc(record[part])
    return "\n".join(out + materials_sources())


#: Units of the figures of workflow.materials.TABLE in the sources table.
_UNITS = dict(density=(1.0, "kg/m^3"), vs=(1.0, "m/s"), E=(1e-9, "GPa"), eps=(1e-9, "GPa"),
              mu=(1e-9, "GPa"), lam=(1.0, "1/C"), Tf=(1.0, "C"))


def materials_sources():
    """The section on the figures of the built-in materials, from
    ``workflow.materials.TABLE`` (values, sources) and ``CHECKED``."""
    from workflow.materials import CHECKED, TABLE
    out = ["## Sources of the built-in materials", "",
           "The table entries `iron`, `basalt`, `ice` and `glass_pyrex` (docs/model.md section 1.4) "
           "carry one source string per figure (`TABLE[...]['sources']` in `workflow/materials.py`, "
           f"printed in `{files.DERIVATION_FILE}`). Each figure was checked against the public pages listed; "
           "where only a transcription or a secondary page could be read, the last column says so. "
           "Benz & Asphaug (1999) give cgs units (1 dyn/cm^2 = 0.1 Pa).", "",
           "| entry | figure | value | the page gives | checked against | matches |",
           "|---|---|---|---|---|---|"]
    for name, figures in CHECKED.items():
        for key, (found, urls, verdict) in figures.items():
            scale, unit = _UNITS[key]
            value = f"{TABLE[name][key] * scale:g} {unit}"
            pages = ", ".join(f"<{u}>" for u in urls) or "none"
            out.append(f"| `{name}` | `{key}` | {value} | {found} | {pages} | {verdict} |")
    out += ["", "Not readable here: the tables of Benz & Asphaug (1999) (only the opening of the "
            "arXiv version was), Corning's own 7740 sheet, and the CRC rows other than the metals of "
            "the speed-of-sound table. The CRC's own tables for the density, moduli and melting point "
            "of iron were not seen; the pages quoted give the figures used.", ""]
    return out


def add_arguments(ap):
    ap.add_argument("--only", nargs="*", choices=PARTS, default=None, metavar="PART",
                    help=f"parts to measure (default: all; {', '.join(PARTS)})")


def measure(args, workdir, command):
    """Measure the parts asked for into the record (the others kept)."""
    record = json.loads(RECORD.read_text()) if RECORD.exists() else {}
    record = {k: v for k, v in record.items() if k in PARTS}
    work = Path(workdir)
    parts = dict(volumes=lambda: volumes(), generate=lambda: generate_time(), wave=lambda: wave(work),
                 energy=lambda: energy(work), weibull=lambda: weibull(work), outcome=lambda: outcome(work),
                 outcome_offset=lambda: outcome(work, ("sphere sc offset",)), render=lambda: render(work))
    for name in args.only or PARTS:
        t0 = time.perf_counter()
        rows = parts[name]()
        if name == "outcome_offset":    # rows of the outcome table
            old = record["outcome"]
            old["rows"] = [r for r in old["rows"] if r["target"] != "sphere sc offset"] + rows
            old["wall_s"] += time.perf_counter() - t0
        else:
            record[name] = dict(stamp=machine_stamp(), rows=rows, wall_s=time.perf_counter() - t0)
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    return dict(record, benchmark=NAME, command=command)


def section(record, out_dir):
    """docs/bodies.md and its figures next to ``out_dir``'s benchmarks.md,
    and the section that points to them."""
    out_dir = Path(out_dir)
    if "outcome" in record:
        outcome_figure(record["outcome"]["rows"], out_dir / "bodies_outcome.png")
    if "energy" in record:
        energy_figure(record["energy"]["rows"], out_dir / "bodies_energy.png")
    atomic_write_text(out_dir / "bodies.md", render_doc(record) + "\n")
    parts = [p for p in PARTS if p in record and p != "outcome_offset"]
    lines = ["## Bodies, lattices and strengths", "",
             "Rendered into [docs/bodies.md](bodies.md) (volumes, generation time, wave speeds, energy on "
             "the sc and fcc lattices, the cost of Weibull strengths, outcome against specific energy, "
             "picture cost) from `docs/bench/bodies.json` (`make bench-bodies`). Parts measured:", ""]
    lines += [f"* `{p}`: {_stamp(record[p])}" for p in parts]
    return "\n".join(lines) + "\n"
