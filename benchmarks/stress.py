"""Stability stress test (``python -m benchmarks stress``, ``make stress``;
issue 5 item 3).

A matrix of small impacts (a 2 x 2 x 2 projectile on a 6 x 6 x 6 target,
reference-case material, short runs; a few cases on a 10 x 10 x 10 target)
runs through the workflow (``plan``/``generate`` of a scene dict,
``run_lammps``), varying one setting at a time around a base case: impact
speed, angle, restitution ``eta``, damping, neighbour weakening ``f``, flaw
fraction, and the time step as a multiple of the rule's. A grid of speed
against time-step factor (damped and undamped elastic material) maps the
stable region. Every case ends in one of three ways:

* ``ok``: the run is complete (or settled) and passes the validation every
  run gets (:func:`analysis.validation.validate_run`: mass, momentum, bond
  accounting with weakened breakup lengths, energy);
* ``detected``: refused by the generator because the time step is beyond
  the contact's stability limit (``rundir.styles.W0_DT_MAX``), or
  stopped by a stability check (``run.json`` state ``stopped``, its
  ``limit`` naming it);
* ``FAILED``: anything else, including a complete run that fails validation.

The auto-stop measurement runs the reference case with and without
auto-stop and replays other settle criteria on the full run's thermo log,
and the same on a large remnant that keeps vibrating (an 8,000-element
target), where a criterion summed over pairs never fires.
"""
import copy
import math
from pathlib import Path
import time
import tomllib

import numpy as np

from rundir import files

from .common import PAPER, machine_stamp, run_generated

NAME = "stress"
HELP = "stability stress matrix of small impacts, and auto-stop on the reference case (make stress)"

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
    s["materials"]["al"].update(eta=eta, tau_over_l0_vs=tau, f=f)
    s["bodies"]["target"].update(elements=list(target), flaws=flaws)
    s["impact"].update(speed=speed, azimuth_deg=angle)
    # long enough to cross the gap and run the impact at low speed too
    s["numerics"]["duration"] = extra.pop("duration", 2 * 0.02 / speed + 2.5e-5)
    s["numerics"].update(extra)
    s["title"] = f"stress {name}"
    params = dict(speed=speed, angle=angle, eta=eta, tau=tau, f=f, flaws=flaws,
                  dt_factor=dt_factor, elements=int(np.prod(target)) + 8)
    return dict(name=name, group=group, scene=s, params=params, np=np_)


def _limit_factor():
    """Time step / the rule's just inside the contact's stability limit,
    where the contact sets the rule's step (w0 dt = contact_w0_dt)."""
    from rundir.styles import W0_DT_MAX
    from workflow.scene import numerics_defaults
    return 0.99 * (W0_DT_MAX / numerics_defaults()["contact_w0_dt"])


# time step / the rule's: up to the contact's limit (just inside it) and
# beyond it (refused): with the default w0 dt 0.2, 1 to 2.475 run, 2.97
# and 4.455 are refused
LIMIT_FACTOR = _limit_factor()
DT_FACTORS = (1.0, round(1 + (LIMIT_FACTOR - 1) / 2, 3), round(LIMIT_FACTOR, 3),
              round(1.2 * LIMIT_FACTOR, 3), round(1.8 * LIMIT_FACTOR, 3))


def matrix(quick=False):
    """The cases of ``make stress`` (``quick``: the subset of make test)."""
    if quick:
        # the base case on 2 ranks, the extremes on 1: 224 elements on 2
        # ranks wait on each other every step, 2-5 s each in a loaded suite
        return [make_case("base", "base"),
                make_case("v20000", "speed", speed=20000.0, np_=1),
                make_case("angle85_eta1_tau0", "angle", angle=85.0, eta=1.0, tau=0.0, np_=1),
                make_case("flaws0.5_f0.98", "flaws", flaws=0.5, f=0.98, np_=1),
                # the largest step the contact allows (w0 dt just below the limit)
                make_case("dt_limit", "dt", dt_factor=round(LIMIT_FACTOR, 3), np_=1)]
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
        cases.append(make_case(f"angle{a:g}_eta{e:g}_tau{t:g}", "combined", angle=a, eta=e, tau=t))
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
        cases.append(make_case(f"f{f:g}", "weakening", speed=1000.0, f=f, duration=8e-5))
    return cases


# ---------------------------------------------------------------- one case

def run_case(case, workdir):
    """Plan, generate and run one case in ``workdir/name``; its record."""
    from analysis.validation import validate_run
    from workflow.errors import SceneError
    from rundir.styles import W0_DT_MAX
    from workflow.rundir import generate, plan

    out = Path(workdir) / case["name"]
    scene = copy.deepcopy(case["scene"])
    rec = dict(name=case["name"], group=case["group"], **case["params"])
    t0 = time.perf_counter()
    rule_scene = copy.deepcopy(scene)
    rule_scene["numerics"].pop("dt", None)
    rule = plan(rule_scene).numerics          # the rule's step and contact frequency
    if case["params"]["dt_factor"] != 1.0:
        scene["numerics"]["dt"] = case["params"]["dt_factor"] * rule.dt_rule
    try:
        p = plan(scene)
    except SceneError as exc:
        dt = scene["numerics"].get("dt")
        beyond = dt is not None and rule.w0_max * dt > W0_DT_MAX
        rec.update(outcome="detected" if beyond else "FAILED", state="refused",
                   reason=f"refused: {exc}", wall_s=time.perf_counter() - t0)
        return rec
    num = p.numerics
    rec.update(dt=num.dt, nsteps=num.nsteps, w0_dt=num.w0_max * num.dt,
               natoms=p.derived.system.atoms, bonds0=p.derived.system.bonds)
    gen = generate(p, out, force=True)
    info = run_generated(gen, case["np"])
    rec.update(wall_s=time.perf_counter() - t0, state=info["state"], end=info.get("end"),
               limit=info.get("limit"))
    if info["state"] == "stopped":
        rec.update(outcome="detected", reason=info.get("detail") or f"stopped ({info.get('limit')})")
        return rec
    if info["state"] not in ("complete", "settled"):
        rec.update(outcome="FAILED", reason=str(info.get("error") or info.get("detail") or info["state"]))
        return rec
    v = validate_run(out)
    failures = list(v["failures"])
    if v["step"] != info.get("steps"):
        failures.append(f"last snapshot at step {v['step']}, {files.RUN_JSON} says {info.get('steps')}")
    rec.update(outcome="FAILED" if failures else "ok", reason="; ".join(failures),
               energy_rise=v["energy"]["max_rise"], energy_tolerance=v["energy"]["tolerance"],
               momentum=v["momentum"]["relative_change"],
               momentum_tolerance=v["momentum"]["tolerance"],
               bond_ratio_max=v["bonds"]["longest_over_breakup"], broken=v["bonds"]["broken"],
               steps=v["step"], lost=v["mass"]["atoms_initial"] - v["mass"]["atoms_final"],
               lammps=info.get("lammps_version"))
    return rec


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


# ---------------------------------------------------------------- auto-stop

def with_and_without_autostop(data, workdir, prefix, np_):
    """Run the scene dict ``data`` with auto-stop and without, each in
    ``workdir/PREFIX_auto_BOOL`` through the workflow, and analyse it:
    ``{auto: (generated, run.json, summary, loop time s, catalog)}``."""
    import pandas as pd
    from analysis import read_log, run_analysis
    from workflow.rundir import generate
    done = {}
    for auto in (True, False):
        data = dict(data, numerics=dict(data["numerics"], auto_stop=auto))
        run = Path(workdir) / f"{prefix}_auto_{auto}"
        gen = generate(data, run, force=True)
        info = run_generated(gen, np_)
        if info["state"] not in ("complete", "settled"):
            raise RuntimeError(f"{run}: ended {info['state']}: {info.get('detail')}")
        summ = run_analysis(run)
        loop = sum(b.loop_time for b in read_log(run / files.LOG_FILE).finished_runs)
        done[auto] = (gen, info, summ, loop, pd.read_csv(run / files.CATALOG_FILE))
    return done


def autostop_measurement(workdir, np_=2):
    """The reference case with and without auto-stop: simulated time, loop
    time, the catalog of each, and (from the full run's log) when other
    settle criteria would have stopped it and whether a bond broke later."""
    from analysis import read_breaks, read_log

    data = tomllib.loads(PAPER.read_text())
    out = {}
    for auto, (gen, info, summ, loop, cat) in with_and_without_autostop(data, workdir, "paper", np_).items():
        out[auto] = dict(steps=info["steps"], t=info["steps"] * info["dt"],
                         nsteps=info["nsteps_planned"], end=info["end"], loop_s=loop,
                         settle_time=gen.numerics.settle_time, settle_epair=gen.numerics.settle_epair,
                         catalog={k: summ[k] for k in ("n_fragments", "largest_fraction", "n_by_size")},
                         future_contacts=summ["future_contacts"], validation_ok=summ["validation"]["ok"])
    # other criteria, replayed on the thermo log of the full run
    run = Path(workdir) / "paper_auto_False"
    blk = read_log(run / files.LOG_FILE).finished_runs[0]
    rows, h = np.array(blk.thermo_rows), blk.thermo_header
    t, nb = rows[:, h.index("Time")], rows[:, h.index("v_bonds_broken")]
    # the settle criterion's energy: the largest energy of one pair within
    # contact range (its overlap's elastic energy plus its approach energy)
    epair, ep = rows[:, h.index("c_epair")], rows[:, h.index("c_epair[4]")]
    breaks = read_breaks(run / files.BREAKS_FILE)["time"].to_numpy()
    e_break = out[True]["settle_epair"] / gen.scene.numerics.settle_contact_energy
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
    return dict(runs={"auto": out[True], "full": out[False]}, replay=replay,
                last_break=float(breaks.max()) if len(breaks) else 0.0, e_break=e_break,
                late_contact_fraction=float((epair[late] > 0).mean()),
                late_epair_max=float(epair[late].max()))


#: The large remnant of issue 11: the reference projectile on a 20x20x20
#: target at 5 km/s, long enough (3 ms) for the breaking to end.
REMNANT = dict(side=20, speed=5000.0, duration=3.0e-3)


def remnant_autostop_measurement(workdir, np_=1):
    """A target of 8,000 elements whose remnant keeps vibrating, with and
    without auto-stop: when each ends, the catalogs (members and masses),
    and, replayed on the full run's log, the sum over pairs of the approach
    energy (the first criterion) and the largest single pair (today's)
    after the last break."""
    from analysis import read_breaks, read_log

    data = tomllib.loads(PAPER.read_text())
    data["bodies"]["target"]["elements"] = [REMNANT["side"]] * 3
    data["impact"]["speed"] = REMNANT["speed"]
    data["numerics"]["duration"] = REMNANT["duration"]
    data["output"]["snapshot_interval"] = REMNANT["duration"] / 6
    data["output"]["checkpoint_interval"] = 0.0
    data["title"] = "reference projectile on a 20x20x20 target at 5 km/s"
    out, members = {}, {}
    for auto, (gen, info, summ, loop, cat) in with_and_without_autostop(data, workdir, "remnant", np_).items():
        members[auto] = sorted(zip(cat["first_atom_id"].tolist(), cat["n_elements"].tolist()))
        out[auto] = dict(steps=info["steps"], t=info["steps"] * info["dt"], end=info["end"],
                         loop_s=loop, elements=gen.derived.system.atoms,
                         settle_time=gen.numerics.settle_time, settle_epair=gen.numerics.settle_epair,
                         catalog={k: summ[k] for k in ("n_fragments", "largest_fraction")},
                         largest_elements=int(cat["n_elements"].max()),
                         validation_ok=summ["validation"]["ok"])
    run = Path(workdir) / "remnant_auto_False"
    blk = read_log(run / files.LOG_FILE).finished_runs[0]
    rows, h = np.array(blk.thermo_rows), blk.thermo_header
    t = rows[:, h.index("Time")]
    summed, largest = rows[:, h.index("c_epair[2]")], rows[:, h.index("c_epair[4]")]
    breaks = read_breaks(run / files.BREAKS_FILE)["time"].to_numpy()
    last = float(breaks.max()) if len(breaks) else 0.0
    quiet = t >= last
    return dict(runs={"auto": out[True], "full": out[False]}, np=np_, scene=REMNANT,
                same_members=members[True] == members[False], last_break=last,
                summed_after_last_break=[float(summed[quiet].min()), float(summed[quiet].max())],
                largest_after_last_break=[float(largest[quiet].min()), float(largest[quiet].max())])


# ---------------------------------------------------------------- command line

def add_arguments(ap):
    ap.add_argument("--quick", action="store_true",
                    help="the quick subset (as in make test), no auto-stop measurement")
    ap.add_argument("--autostop-only", action="store_true",
                    help="measure auto-stop only (reference case and large remnant); the "
                         "matrix's cases are kept from the existing record")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks stress``."""
    from workflow.launch import find_driver
    find_driver()
    t0 = time.perf_counter()
    if args.autostop_only:
        from .common import read_record, record_path
        previous = read_record(args.records or record_path(NAME))
        cases, stamp, wall = previous["cases"], previous["stamp"], previous["wall_s"]
    else:
        cases = run_matrix(matrix(quick=args.quick), workdir)
    auto = None if args.quick else autostop_measurement(workdir)
    remnant = None if args.quick else remnant_autostop_measurement(workdir)
    version = next((r["lammps"] for r in cases if r.get("lammps")), None)
    if not args.autostop_only:
        stamp, wall = machine_stamp(version), time.perf_counter() - t0
    return dict(benchmark=NAME, command=command, quick=args.quick, stamp=stamp, wall_s=wall,
                cases=cases, autostop=auto, remnant_autostop=remnant,
                autostop_stamp=machine_stamp(version))


def exit_status(record):
    """1 if a case FAILED."""
    return 1 if any(r["outcome"] == "FAILED" for r in record["cases"]) else 0
