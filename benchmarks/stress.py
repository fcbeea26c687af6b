"""Stability stress test (issue 5 item 3): ``make stress``.

A matrix of small impacts (a 2 x 2 x 2 projectile on a 6 x 6 x 6 target,
reference-case material, short runs; a few cases on a 10 x 10 x 10 target)
runs through the workflow, varying one setting at a time around a base
case: impact speed, angle, restitution ``eta``, damping, neighbour
weakening ``f``, flaw fraction, and the time step as a multiple of the
rule's. A grid of speed against time-step factor (damped and undamped
elastic material) maps the stable region.

Every case ends in one of three ways:

* ``ok``: the run completed and passed every check below;
* ``detected``: the run was refused or stopped with one of the project's
  stability messages (the generator's time-step error, the deck's move
  limit / energy rise / NaN checks, the pair style's overlap limit);
* ``FAILED``: anything else, including a completed run that fails a check.

Checks of a completed run (from the run directory): no NaN in thermo.txt;
no lost atom (the last snapshot has every atom; the deck also sets
``thermo_modify lost error``); no surviving bond longer than its breakup
length (``lbar f^n`` with ``n`` the breaks next to it before the last step,
from dump.bonds, dump.atoms and breaks.txt); total momentum of the last
snapshot equal to that of the first to 1e-9 of ``sum m |v|``; total energy
never above its initial value by more than ``energy_tolerance`` (the
largest rise is reported).

    python -m benchmarks.stress --out docs/benchmarks.md [--quick] [--np 2]
"""
import argparse
import copy
import json
import math
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

import numpy as np

from . import common

SECTION = "stress"
MOMENTUM_TOL = 1e-9

BASE = {
    "title": "stress base: 2x2x2 on 6x6x6, reference-case material",
    "materials": {"al": {"table": "Al", "density": 2700.0, "vs": 2500.0, "l0": 0.02,
                         "r0_over_l0": 0.45, "lbar_over_l0": 1.016,
                         "tau_over_l0_vs": 20.0, "eta": 0.2, "f": 1.0}},
    "bodies": {"target": {"material": "al", "elements": [6, 6, 6], "flaws": 0.0},
               "projectile": {"material": "al", "elements": [2, 2, 2]}},
    "impact": {"projectile": "projectile", "target": "target", "speed": 3162.0,
               "azimuth_deg": 0.0},
    "numerics": {"duration": 3.0e-5, "seed": 3, "auto_stop": False},
    "output": {},
}


# ---------------------------------------------------------------- scenes

def make_case(name, group, speed=3162.0, angle=0.0, eta=0.2, tau=20.0, f=1.0,
              flaws=0.0, dt_factor=1.0, target=(6, 6, 6), np_=2, **extra):
    """One case: its parameters and its scene dict. ``tau`` is tau/(l0/vs)
    (0: no damping); ``dt_factor`` multiplies the rule's time step."""
    s = copy.deepcopy(BASE)
    m = s["materials"]["al"]
    m.update(eta=eta, tau_over_l0_vs=tau, f=f)
    s["bodies"]["target"].update(elements=list(target), flaws=flaws)
    s["impact"].update(speed=speed, azimuth_deg=angle)
    # long enough to cross the gap and run the impact at low speed too
    s["numerics"]["duration"] = extra.pop("duration", 2 * 0.02 / speed + 2.5e-5)
    s["numerics"].update(extra)
    s["title"] = f"stress {name}"
    params = dict(speed=speed, angle=angle, eta=eta, tau=tau, f=f, flaws=flaws,
                  dt_factor=dt_factor, elements=int(np.prod(target)) + 8)
    return dict(name=name, group=group, scene=s, params=params, np=np_)


def _contact_limit_factor():
    """Time step / the rule's at which the contact reaches the pair style's
    stability limit (w0 dt 0.5) when the contact sets the rule's step."""
    from workflow.scene import numerics_defaults
    return 0.5 / numerics_defaults()["contact_w0_dt"]


# time step / the rule's: up to the contact's limit (just inside it) and
# beyond it (refused): with the default w0 dt 0.2, 1 to 2.475 run, 2.97
# and 4.455 are refused
LIMIT_FACTOR = 0.99 * _contact_limit_factor()
DT_FACTORS = (1.0, round(1 + (LIMIT_FACTOR - 1) / 2, 3), round(LIMIT_FACTOR, 3),
              round(1.2 * LIMIT_FACTOR, 3), round(1.8 * LIMIT_FACTOR, 3))


def matrix(quick=False):
    """The cases of ``make stress`` (``quick``: the subset of make test)."""
    if quick:
        return [make_case("base", "base"),
                make_case("v20000", "speed", speed=20000.0),
                make_case("angle85_eta1_tau0", "angle", angle=85.0, eta=1.0, tau=0.0),
                make_case("flaws0.5_f0.98", "flaws", flaws=0.5, f=0.98),
                # the largest step the contact allows (w0 dt just below 0.5)
                make_case("dt_limit", "dt", dt_factor=round(LIMIT_FACTOR, 3))]
    cases = [make_case("base", "base")]
    for v in (100.0, 500.0, 1000.0, 7000.0, 12000.0, 20000.0):
        cases.append(make_case(f"v{v:g}", "speed", speed=v))
    for a in (30.0, 60.0, 85.0):
        cases.append(make_case(f"angle{a:g}", "angle", angle=a))
    for e in (0.0, 0.5, 1.0):
        cases.append(make_case(f"eta{e:g}", "eta", eta=e))
    for t in (0.0, 1.0, 0.1, 0.01):
        cases.append(make_case(f"tau{t:g}", "damping", tau=t))
    for fl in (0.1, 0.3, 0.5):
        cases.append(make_case(f"flaws{fl:g}", "flaws", flaws=fl))
    cases.append(make_case("flaws0.5_f0.95", "flaws", flaws=0.5, f=0.95))
    for a, e, t in ((85.0, 1.0, 0.0), (0.0, 0.0, 0.01)):
        cases.append(make_case(f"angle{a:g}_eta{e:g}_tau{t:g}", "combined",
                               angle=a, eta=e, tau=t))
    # unstable on purpose: dashpots with tau = 1.6e-8 s at dt = 3e-8 s > tau
    cases.append(make_case("tau0.002_dt3e-8", "damping", tau=0.002, dt=3e-8))
    cases.append(make_case("v20000_1000el", "size", speed=20000.0, target=(10, 10, 10)))
    cases.append(make_case("v3162_1000el_angle60", "size", angle=60.0, target=(10, 10, 10)))
    # stable region: speed x time-step factor, damped and undamped elastic
    for mat, (e, t) in (("damped", (0.2, 20.0)), ("elastic", (1.0, 0.0))):
        for v in (500.0, 3162.0, 20000.0):
            for k in DT_FACTORS:
                cases.append(make_case(f"grid_{mat}_v{v:g}_dt{k:g}", f"grid_{mat}",
                                       speed=v, eta=e, tau=t, dt_factor=k))
    # neighbour weakening: bonds broken against f (1 km/s, few breaks at f = 1)
    for f in (1.0, 0.998, 0.996, 0.995, 0.994, 0.993, 0.9925, 0.9922, 0.992,
              0.9918, 0.99, 0.985, 0.984, 0.98, 0.95, 0.9):
        cases.append(make_case(f"f{f:g}", "weakening", speed=1000.0, f=f,
                               duration=8e-5))
    return cases


# ---------------------------------------------------------------- one case

def _rule_dt(scene):
    from workflow.rundir import plan
    return plan(scene).numerics.dt_rule


def run_case(case, workdir):
    """Generate and run one case in ``workdir/name``; return its record."""
    from workflow.errors import SceneError
    from workflow.rundir import generate
    from workflow.runner import run_lammps

    out = Path(workdir) / case["name"]
    out.mkdir(parents=True, exist_ok=True)
    scene = copy.deepcopy(case["scene"])
    if case["params"]["dt_factor"] != 1.0:
        scene["numerics"]["dt"] = case["params"]["dt_factor"] * _rule_dt(scene)
    rec = dict(name=case["name"], group=case["group"], **case["params"])
    t0 = time.perf_counter()
    try:
        gen = generate(scene, out, force=True)
    except SceneError as exc:
        msg = str(exc)
        rec.update(outcome="detected" if "too large" in msg else "FAILED",
                   reason="refused: " + msg, wall_s=0.0)
        return rec
    num = gen.numerics
    rec.update(dt=num.dt, nsteps=num.nsteps, w0_dt=num.w0_max * num.dt,
               natoms=gen.derived["system"]["atoms"],
               bonds0=gen.derived["system"]["bonds"], tolerance=num.energy_tolerance)
    with open(os.devnull, "w") as devnull:
        status = run_lammps(out, case["np"], num.nsteps, num.dt, progress_every=1e9,
                            stream=devnull)
    rec["wall_s"] = time.perf_counter() - t0
    info = json.loads((out / "run.json").read_text())
    rec["end"] = info.get("end")
    if status != 0:
        msg = info.get("end_message") or ""
        known = ("STOPPED" in msg) or ("overlap of atoms" in msg)
        rec.update(outcome="detected" if known else "FAILED",
                   reason=(msg or f"exit status {status}")[:300])
        return rec
    rec.update(check_run(out, gen))
    return rec


def check_run(out, gen):
    """The checks of a completed run directory (see the module notes)."""
    from analysis.io import read_atom_dump, read_bond_dump, read_breaks

    failures = []
    thermo = np.loadtxt(out / "thermo.txt", ndmin=2)
    if not np.all(np.isfinite(thermo)):
        failures.append("NaN in thermo.txt")
    e = thermo[:, 4]
    e0 = e[0]
    rise = float((e.max() - e0) / abs(e0)) if e0 else 0.0
    tol = gen.numerics.energy_tolerance
    if rise > tol:
        failures.append(f"energy rose {rise:.3g} > {tol:g}")
    traj = read_atom_dump(out / "dump.atoms")
    last = int(traj.steps[-1])
    if last != int(thermo[-1, 0]):
        failures.append(f"last snapshot {last} != last thermo step {int(thermo[-1, 0])}")
    x0, v0 = traj.frame(0)[:2]
    x1, v1 = traj.frame(traj.n_frames - 1)[:2]
    natoms = gen.derived["system"]["atoms"]
    if len(x1) != natoms:
        failures.append(f"lost atoms: {len(x1)} of {natoms}")
    m = np.asarray(traj.masses, dtype=float)
    scale = float(np.sum(m * np.linalg.norm(v0, axis=1)))
    # total momentum at full precision from the log's thermo (the dumps
    # carry 10 digits, whose rounding alone is ~1e-9 of sum m|v|)
    runs = common.parse_log((out / "log.lammps").read_text())["runs"]
    first, final = runs[0].thermo(0), runs[-1].thermo(-1)
    p0 = np.array([first[f"v_p{c}"] for c in "xyz"])
    p1 = np.array([final[f"v_p{c}"] for c in "xyz"])
    dp = float(np.linalg.norm(p1 - p0) / scale) if scale else 0.0
    if not dp <= MOMENTUM_TOL:
        failures.append(f"momentum changed by {dp:.3g} of sum m|v|")
    # surviving bonds against their (weakened) breakup lengths
    bonds = read_bond_dump(out / "dump.bonds", steps={last}).at(last)
    brk = read_breaks(out / "breaks.txt")
    index = {int(i): k for k, i in enumerate(traj.ids)}
    mat = next(iter(gen.materials.values()))
    lbar, f = mat.lbar, mat.f
    before = brk[brk["step"] < last]
    nbreak = np.zeros(len(traj.ids), dtype=np.int64)
    for col in ("id1", "id2"):
        np.add.at(nbreak, [index[int(i)] for i in before[col]], 1)
    bad_bonds, worst = 0, 0.0
    if len(bonds):
        a = np.array([index[int(i)] for i in bonds[:, 0]])
        b = np.array([index[int(i)] for i in bonds[:, 1]])
        length = np.linalg.norm(x1[a] - x1[b], axis=1)
        # breaks of the bond's own elements (the bond itself is not among them)
        allowed = lbar * f ** (nbreak[a] + nbreak[b])
        ratio = length / allowed
        worst = float(ratio.max())
        bad_bonds = int(np.sum(ratio > 1 + 1e-9))
    if bad_bonds:
        failures.append(f"{bad_bonds} surviving bonds longer than their breakup length")
    return dict(outcome="FAILED" if failures else "ok", reason="; ".join(failures),
                energy_rise=rise, momentum=dp, bond_ratio_max=worst,
                broken=int(len(brk)), steps=last, lost=natoms - len(x1))


# ---------------------------------------------------------------- auto-stop

PAPER = common.REPO / "inputs" / "paper_test_case.toml"


def autostop_measurement(workdir, np_=2):
    """The reference case with and without auto-stop: simulated time, wall
    time, the catalog of each, and (from the full run's log) when other
    settle criteria would have stopped it and whether a bond broke later."""
    import tomllib
    from analysis import run_analysis
    from workflow.rundir import generate
    from workflow.runner import run_lammps

    data = tomllib.loads(PAPER.read_text())
    out = {}
    for auto in (True, False):
        data["numerics"]["auto_stop"] = auto
        run = Path(workdir) / f"paper_auto_{auto}"
        gen = generate(data, run, force=True)
        with open(os.devnull, "w") as devnull:
            status = run_lammps(run, np_, gen.numerics.nsteps, gen.numerics.dt,
                                progress_every=1e9, stream=devnull)
        if status != 0:
            raise RuntimeError(f"{run}: the reference case failed ({status})")
        info = json.loads((run / "run.json").read_text())
        summ = run_analysis(run)
        loop = sum(b.loop_time for b in common.parse_log((run / "log.lammps").read_text())["runs"])
        out[auto] = dict(steps=info["steps"], t=info["steps"] * info["dt"],
                         nsteps=info["nsteps_planned"], end=info["end"], loop_s=loop,
                         settle_time=gen.numerics.settle_time,
                         settle_epair=gen.numerics.settle_epair,
                         catalog={k: summ[k] for k in ("n_fragments", "largest_fraction",
                                                       "n_by_size")},
                         future_contacts=summ["future_contacts"])
    # other criteria, replayed on the thermo log of the full run
    run = Path(workdir) / "paper_auto_False"
    blk = common.parse_log((run / "log.lammps").read_text())["runs"][0]
    rows = np.array(blk.thermo_rows)
    h = blk.thermo_header
    t, nb = rows[:, h.index("Time")], rows[:, h.index("v_bonds_broken")]
    # the settle criterion's energy: contact energy and approach energy
    # within contact range, each at most x E_break (the larger of the two)
    epair = rows[:, h.index("c_epair")]
    ep = np.maximum(epair, rows[:, h.index("c_epair[2]")])
    breaks = np.loadtxt(run / "breaks.txt", usecols=1, ndmin=1)
    e_break = out[True]["settle_epair"] / 10.0 if out[True]["settle_epair"] else 0.0
    dth = t[1] - t[0]
    replay = []
    for settle in (1e-4, 2e-4, out[True]["settle_time"], 5e-4):
        m = int(math.ceil(settle / dth * (1 - 1e-9))) + 1
        for x in (0.0, 1.0, 10.0, 100.0):
            stop = None
            for i in range(m - 1, len(t)):
                if nb[i] == nb[i - m + 1] and ep[i - m + 1:i + 1].max() <= x * e_break:
                    stop = float(t[i])
                    break
            replay.append(dict(settle=settle, x=x, stop=stop,
                               later=int((breaks > stop).sum()) if stop is not None else 0))
    late = t >= 1.2e-3
    # the contact energy alone: how often fragments still touch late in the run
    return dict(runs=out, replay=replay, last_break=float(breaks.max()) if len(breaks) else 0.0,
                e_break=e_break, late_contact_fraction=float((epair[late] > 0).mean()),
                late_epair_max=float(epair[late].max()))


def autostop_report(a):
    if a is None:
        return []
    on, off = a["runs"][True], a["runs"][False]
    same = on["catalog"] == off["catalog"]
    lines = ["### Auto-stop on the reference case", "",
             "`inputs/paper_test_case.toml` on 2 ranks, with the default auto-stop "
             f"(settle time {on['settle_time']:.3g} s = 4 sound transits of the target, "
             f"contact energy and approach energy within contact range each at most "
             f"10 E_break = {on['settle_epair']:.4g} J) and with "
             "`auto_stop = false`. *Future contacts*: pairs of fragments whose bounding "
             "spheres still meet on straight paths after the last step (`summary.json`; "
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
              "the stop time of other criteria (settle time; contact and approach energy "
              f"at most x E_break at every thermo step, E_break = 0.5 k (lbar - l0)^2 = {a['e_break']:.4g} J) "
              "and the bonds that would break after it:", "",
              "| settle time s | x = 0 | x = 1 | x = 10 | x = 100 |", "|---|---|---|---|---|"]
    for settle in sorted({r["settle"] for r in a["replay"]}):
        cells = []
        for x in (0.0, 1.0, 10.0, 100.0):
            r = next(r for r in a["replay"] if r["settle"] == settle and r["x"] == x)
            cells.append("never" if r["stop"] is None else f"{r['stop']:.3g} s ({r['later']} later breaks)")
        lines.append(f"| {settle:.3g} | " + " | ".join(cells) + " |")
    lines += ["", "Defaults: `settle_transits = 4`, `settle_contact_energy = 10` (no criterion "
              "above lost a break; shorter settle times stop earlier but leave less margin "
              "for late breaks, which occur up to about 6e-4 s here).", ""]
    return lines


# ---------------------------------------------------------------- report

def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def figure(records, path):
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
        ax.set_xscale("log")
        ax.set_xlabel("impact speed (km/s)")
        ax.set_ylabel("time step / rule's time step")
        ax.set_title(f"stable region: {title}")
        ax.set_ylim(0.5, 7.2)
        ax.legend(loc="upper center", fontsize=8, ncol=3)
    fr = sorted((r for r in records if r["group"] == "weakening" and "broken" in r),
                key=lambda r: r["f"])
    ax = axes[2]
    if fr:
        ax.plot([r["f"] for r in fr], [r["broken"] / r["bonds0"] for r in fr], "o-")
    for val, lab in ((1 / 1.016, " l0/lbar"), (math.sqrt(1 / 1.016), " sqrt(l0/lbar)")):
        ax.axvline(val, color="grey", ls="--", lw=1)
        ax.text(val, 0.5 if "sqrt" not in lab else 0.3, lab, color="grey", fontsize=8,
                ha="right" if "sqrt" not in lab else "left")
    ax.set_xlim(0.975, 1.001)
    ax.set_xlabel("neighbour weakening factor f")
    ax.set_ylabel("fraction of bonds broken")
    ax.set_title("bonds broken against f (1 km/s, 8e-5 s; f < 0.975 off scale)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def runaway(records):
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


def report(records, stamp, fig_name, wall, auto=None):
    lines = ["## Stability stress test (`make stress`)", "",
             common.stamp_line(stamp) + f" Whole matrix: {len(records)} runs, "
             f"{wall / 60:.1f} min.", "",
             "Small impacts (2x2x2 projectile on a 6x6x6 target of the reference "
             "material; two cases on 10x10x10) through the workflow on 2 MPI ranks, "
             "one setting varied at a time around the base case (3.162 km/s, head-on, "
             "eta 0.2, tau 20 l0/vs, f 1, no flaws, the rule's time step). "
             "`ok`: completed and passed every check (no NaN, no lost atom, no "
             "surviving bond longer than its weakened breakup length `lbar f^n`, "
             "momentum conserved to 1e-9 of `sum m|v|`, total energy never above "
             "its initial value by more than `energy_tolerance`). `detected`: "
             "refused or stopped by one of the stability messages. `FAILED`: "
             "anything else.", "",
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
    last_ok, base, fr = runaway(records)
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
                  "once `f^n lbar < l0`: n = 1 needs `f < l0/lbar = 0.984` (far below the "
                  f"runaway), n = 2 `f < sqrt(l0/lbar) = {math.sqrt(1 / 1.016):.5f}` (the "
                  "full runaway), n = 3 `f < (l0/lbar)^(1/3) = "
                  f"{(1 / 1.016) ** (1 / 3):.5f}` (partial runaways just below it). Keep f "
                  "above `(l0/lbar)^(1/3)` (0.995 for `lbar/l0 = 1.016`).", ""]
    lines += autostop_report(auto)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- main

def run_matrix(cases, workdir, progress=print):
    records = []
    t0 = time.perf_counter()
    for i, case in enumerate(cases):
        rec = run_case(case, workdir)
        records.append(rec)
        if progress:
            progress(f"[{i + 1}/{len(cases)} {time.perf_counter() - t0:5.0f} s] "
                     f"{case['name']}: {rec['outcome']} {rec.get('reason', '')[:120]}")
    return records


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.stress", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="docs/benchmarks.md")
    p.add_argument("--quick", action="store_true", help="the quick subset only")
    p.add_argument("--keep", help="keep the run directories here")
    args = p.parse_args(argv)
    common.wait_for_driver()
    workdir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="stress."))
    t0 = time.perf_counter()
    try:
        records = run_matrix(matrix(quick=args.quick), workdir)
        auto = None if args.quick else autostop_measurement(workdir)
        version = None
        for r in records:
            log = workdir / r["name"] / "log.lammps"
            if log.exists():
                from workflow.runner import lammps_version
                version = lammps_version(log)
                break
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)
    wall = time.perf_counter() - t0
    out = Path(args.out)
    fig_name = "stress.png"
    figure(records, out.parent / fig_name)
    (out.parent / "stress.json").write_text(json.dumps(
        dict(cases=records, autostop=auto), indent=1, default=str) + "\n")
    wall = time.perf_counter() - t0
    common.replace_section(out, SECTION, report(records, common.machine_stamp(version),
                                                fig_name, wall, auto))
    failed = [r["name"] for r in records if r["outcome"] == "FAILED"]
    print(f"wrote {out} ({len(records)} cases, {len(failed)} failed: {', '.join(failed)})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
