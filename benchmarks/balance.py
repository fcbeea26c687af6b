"""Ranks and load balance (``python -m benchmarks balance``, ``make
bench-balance``; issue 11 item 3).

Impact scenes of growing size run through the workflow on 1 rank, on 2
ranks with LAMMPS's fixed brick decomposition, and on 2 ranks with
recursive coordinate bisection (``balance_every``: ``comm_style tiled``,
``balance 1.0 rcb`` at the start and ``fix balance`` every ``balance_every``
steps), interleaved. Each record keeps LAMMPS's loop time, the time in
communication, CPU use, and the elements per rank at the end of the run
(``Nlocal`` of the log, :func:`rundir.formats.read_log`): the fragments of a
shattering target fly apart unevenly, and a fixed decomposition leaves one
rank with the remnant.

The scenes are the reference case and larger targets hit by its
projectile (3x3x3) at 5 km/s, auto-stop off, one snapshot at the end. The
renderer derives from the record the element count above which a second
rank pays (:data:`workflow.ranks.MIN_ELEMENTS_PER_RANK`) and whether
balancing pays (:data:`workflow.ranks.BALANCE_EVERY`).
"""
import copy
import time
import tomllib

from rundir import files

from .common import PAPER, loadavg, machine_stamp, run_generated, run_interleaved

NAME = "balance"
HELP = "1 rank, 2 ranks, 2 ranks with rcb balance on scenes of growing size (make bench-balance)"
BALANCE_EVERY = 1000          # steps between rebalancing in the balanced case
#: (name, target elements per side or None for the reference case, speed m/s, duration s)
SCENES = [("reference case", None, None, None),
          ("10x10x10 target, 5 km/s", 10, 5000.0, 1.0e-3),
          ("20x20x20 target, 5 km/s", 20, 5000.0, 1.0e-3),
          ("30x30x30 target, 5 km/s", 30, 5000.0, 5.0e-4)]
CASES = [("1 rank", 1, 0), ("2 ranks", 2, 0), ("2 ranks, rcb", 2, BALANCE_EVERY)]


def scene(side, speed, duration, quick=False):
    """The reference case, or its projectile on a ``side``^3 target."""
    data = copy.deepcopy(tomllib.loads(PAPER.read_text()))
    if side is not None:
        data["bodies"]["target"]["elements"] = [side, side, side]
        data["impact"]["speed"] = speed
        data["numerics"]["duration"] = duration
        data["title"] = f"{side}x{side}x{side} target, reference projectile at {speed:g} m/s"
    if quick:
        data["numerics"]["duration"] /= 20
    data["numerics"]["auto_stop"] = False
    data["output"]["checkpoint_interval"] = 0.0
    data["output"]["snapshot_interval"] = data["numerics"]["duration"]
    return data


def run_one(scene_data, np_, balance_every, workdir, tag):
    from rundir.formats import read_log
    from workflow.rundir import generate
    gen = generate(scene_data, workdir / tag, force=True)
    t0 = time.perf_counter()
    info = run_generated(gen, np_, extra_vars={"balance_every": balance_every})
    wall = time.perf_counter() - t0
    if info["state"] != "complete":
        raise RuntimeError(f"{gen.out}: ended {info['state']}: {info.get('detail')}")
    blk = read_log(gen.out / files.LOG_FILE).finished_runs[0]
    return dict(elements=gen.derived.system.atoms, nsteps=blk.nsteps, np=np_,
                balance_every=balance_every, loop_time=blk.loop_time, wall_s=wall,
                comm_s=blk.sections.get("Comm"), cpu_percent=blk.cpu_percent,
                atoms_per_rank=list(blk.atoms_per_rank) if blk.atoms_per_rank else None,
                lammps=info.get("lammps_version"))


def add_arguments(ap):
    ap.add_argument("--repeats", type=int, default=2, help="interleaved repeats of each case (2)")
    ap.add_argument("--quick", action="store_true",
                    help="a twentieth of each duration, one repeat: a check, not a measurement")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks balance``."""
    load = loadavg()
    repeats = 1 if args.quick else args.repeats
    t0 = time.perf_counter()
    runs = []
    for name, side, speed, duration in SCENES:
        data = scene(side, speed, duration, args.quick)
        recs = run_interleaved(
            CASES, repeats,
            lambda i, case, r: run_one(data, case[1], case[2], workdir,
                                       f"{name.split(',')[0].replace(' ', '_')}_{i}_{r}"),
            label=lambda case: f"{name}, {case[0]}")
        for rec in recs:
            rec.update(scene=name, case_name=CASES[rec["case"]][0])
        runs += recs
    version = next((r["lammps"] for r in runs if r.get("lammps")), None)
    return dict(benchmark=NAME, command=command, quick=args.quick, repeats=repeats,
                stamp=machine_stamp(version, load=load), wall_s=time.perf_counter() - t0,
                cases=[c[0] for c in CASES], scenes=[s[0] for s in SCENES], runs=runs)
