"""LAMMPS's spatial sorting of atoms, on or off (``python -m benchmarks
sorting``, ``make bench-sorting``; issue 9 item 5).

LAMMPS sorts atoms by default every 1000 steps into bins of half the
neighbour cut-off spanning the whole box. With shrink-wrapped boundaries
the box follows the fastest fragment, so the number of bins grows with the
cube of the time: sorting costs more and more memory and time, and a body
placed far away fails at once ("Too many atom sorting bins"). The deck
therefore turns sorting off (``atom_modify sort 0 0.0``; its ``-var
sort_every`` sets LAMMPS's default back). Measured through the workflow on
the reference case (``inputs/paper_test_case.toml``, auto-stop off):

* the whole run (2e-3 s), sorting off and LAMMPS's default: loop time per
  step and peak memory;
* a run to 10x the reference duration with sorting off: the cost per step
  in each tenth of the run (it must stay flat), and the same with
  LAMMPS's default for as long as ``--wall-limit`` allows (then a stop
  request, the workflow's DIR/STOP, ends it);
* a projectile placed 100 m from the target along each axis
  (``placement = 'given'``).

Cost per step per window comes from the thermo table's ``CPU`` column in
``log.lammps`` (:func:`rundir.formats.read_log`); peak memory is the largest
``VmHWM`` of the processes running the run directory's deck
(:func:`rundir.state.live_processes`), sampled while they run.
"""
import copy
from pathlib import Path
import shutil
import threading
import time
import tomllib

from rundir import files

from .common import PAPER, loadavg, machine_stamp, run_generated

NAME = "sorting"
HELP = "LAMMPS's atom sorting on or off on the reference case (make bench-sorting)"
LAMMPS_DEFAULT_SORT = 1000   # steps; atom_modify's default


def scene(duration_factor=1.0, far=False):
    """The reference case (auto-stop off, a few snapshots, no checkpoints),
    ``duration_factor`` times as long, or with the projectile 100 m away."""
    data = copy.deepcopy(tomllib.loads(PAPER.read_text()))
    data["numerics"]["duration"] *= duration_factor
    data["numerics"]["auto_stop"] = False
    data["output"]["checkpoint_interval"] = 0.0
    if far:
        imp = data["impact"]
        imp["placement"] = "given"
        for key in ("gap", "impact_parameter"):
            imp.pop(key, None)
        # 100 m from the target along each axis, flying at it
        imp["azimuth_deg"], imp["elevation_deg"] = 45.0, 35.264389682754654
        data["bodies"]["projectile"]["center"] = [-100.0, -100.0, -100.0]
        data["numerics"]["duration"] = 2e-5
    data["output"]["snapshot_interval"] = data["numerics"]["duration"] / 4
    return data


def cases(quick=False, repeats=3):
    """``(name, scene, sort_every)`` in the order they run; ``quick``: a
    tenth of each duration. The two short runs repeat ``repeats`` times,
    interleaved (the report takes the fastest of each: a few seconds each,
    one load spike on a shared machine would decide the comparison)."""
    k = 0.1 if quick else 1.0
    short = [("reference", scene(k), 0), ("reference, LAMMPS default", scene(k), LAMMPS_DEFAULT_SORT)]
    return [c for r in range(repeats) for c in (short if r % 2 == 0 else short[::-1])] + [
        ("10x reference", scene(10 * k), 0),
        ("10x reference, LAMMPS default", scene(10 * k), LAMMPS_DEFAULT_SORT),
        ("body 100 m away", scene(far=True), 0),
        ("body 100 m away, LAMMPS default", scene(far=True), LAMMPS_DEFAULT_SORT)]


def _peak_memory(run_dir, stop, peak):
    from rundir.state import live_processes
    while not stop.is_set():
        for pid in live_processes(run_dir):
            try:
                for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        peak[0] = max(peak[0], int(line.split()[1]) * 1024)
            except OSError:
                continue
        stop.wait(0.5)


def windows(block, nwin=10):
    """``(loop time per step, last step)`` in ``nwin`` windows of the thermo
    table of a run block (its ``CPU`` column)."""
    h = block.thermo_header
    rows = [(int(r[h.index("Step")]), r[h.index("CPU")]) for r in block.thermo_rows]
    if len(rows) < nwin + 1:
        return []
    out = []
    step0, cpu0 = rows[0]
    for k in range(1, nwin + 1):
        step1, cpu1 = rows[min(len(rows) - 1, round(k * (len(rows) - 1) / nwin))]
        if step1 > step0:
            out.append(((cpu1 - cpu0) / (step1 - step0), step1))
        step0, cpu0 = step1, cpu1
    return out


def measure_one(name, data, sort_every, wall_limit, work):
    """One run through the workflow; what it measured, as a dict."""
    from rundir.formats import read_log
    from workflow.rundir import generate

    out = Path(work) / name.replace(",", "").replace(" ", "_")
    if out.exists():    # a repeat
        shutil.rmtree(out)
    gen = generate(data, out, force=True)
    num = gen.numerics
    stop, peak = threading.Event(), [0]
    watcher = threading.Thread(target=_peak_memory, args=(out, stop, peak), daemon=True)
    watcher.start()
    limited = threading.Event()

    def wall_limit_reached():
        limited.set()
        (out / files.STOP_FILE).touch()     # the workflow's stop request: ends at the next check

    t0 = time.perf_counter()
    timer = threading.Timer(wall_limit, wall_limit_reached)
    timer.start()
    try:
        info = run_generated(gen, 1, extra_vars={"sort_every": sort_every})
    finally:
        timer.cancel()
        stop.set()
        watcher.join()
    wall = time.perf_counter() - t0
    log = read_log(out / files.LOG_FILE)
    block = log.finished_runs[0] if log.finished_runs else None
    return dict(name=name, sort_every=sort_every, elements=gen.derived.system.atoms,
                lammps=info.get("lammps_version"), nsteps=num.nsteps, steps=info.get("steps"),
                state=info["state"], wall_s=wall,
                loop_s_per_step=block.loop_time / max(block.nsteps, 1) if block else None,
                windows=windows(block) if block else [], peak_bytes=peak[0],
                error=log.errors[0] if log.errors else None,
                stopped_by_wall_limit=limited.is_set() and info["state"] == "killed")


def add_arguments(ap):
    ap.add_argument("--wall-limit", type=float, default=240.0,
                    help="seconds each run may take before it is stopped (240)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each short case (3)")
    ap.add_argument("--quick", action="store_true",
                    help="a tenth of each duration, wall limit 20 s, one run each: a check, not a measurement")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks sorting``."""
    wall_limit = min(args.wall_limit, 20.0) if args.quick else args.wall_limit
    load = loadavg()
    results = []
    for name, data, sort_every in cases(args.quick, 1 if args.quick else args.repeats):
        print(f"sorting: {name} ...", flush=True)
        r = measure_one(name, data, sort_every, wall_limit, workdir)
        print(f"  {r['state']}, {r['steps']} of {r['nsteps']} steps, {r['wall_s']:.1f} s, "
              f"peak {r['peak_bytes'] / 2**20:.0f} MiB {r['error'] or ''}", flush=True)
        results.append(r)
    version = next((r["lammps"] for r in results if r["lammps"]), None)
    return dict(benchmark=NAME, command=command, quick=args.quick, wall_limit_s=wall_limit,
                stamp=machine_stamp(version, load=load), runs=results)
