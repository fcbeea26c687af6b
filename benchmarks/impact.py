"""A million-element impact end to end (``python -m benchmarks impact``;
``make bench-scaling FULL=1`` runs it after the blocks; issue 11 item 2).

The scene is the reference case scaled up: the target and the projectile
of ``inputs/paper_test_case.toml`` with ``--scale`` times as many elements
along each edge (12.6 by default: a 63x126x126 target, 1,000,188
elements, hit by a 38^3 projectile, 54,872 elements), the same material,
speed and angle, so the same specific energy: a shattering impact, the hard
case, not a block at rest. It runs through the workflow as a user runs it
(``generate``, then :func:`workflow.runner.run_lammps` on ``--np auto``
ranks with the balance that goes with them, checkpoints on), then ``python
-m analysis DIR --pictures`` in its own process. Simulated time: ``--duration``
(5e-4 s by default, the projectile's penetration, a sixth of the crossing
time of the scaled target's sound waves; the reference case's 2 ms scaled
with the size would be 25 ms, some 2 million steps).

The record keeps the time of each stage, the peak resident set (the largest
rank of LAMMPS, and the analysis), LAMMPS's per-rank memory, its timing
breakdown and its elements per rank at the end, and the cost per
element-step beside the stock baseline measured in the same run: stock and
new styles on a 100^3 block, quiet and hot, on the same ranks
(:mod:`benchmarks.styles`), and the impact's first ``PREFIX_DURATION``
run on 1 rank, on 2 ranks with the fixed brick decomposition and on 2
ranks with rcb balance (parallel efficiency without three full runs).
"""
import copy
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time
import tomllib

from rundir import RunDir, files

from .common import PAPER, QUICK, RECORDS, loadavg, machine_stamp, run_generated
from .styles import TIME, Block, Case, measure_cases

NAME = "impact"
HELP = "a 1e6-element impact through the workflow, with its analysis, against stock (make bench-scaling FULL=1)"
DEFAULT_SCALE = 12.6
DEFAULT_DURATION = 5.0e-4
SLICES = "impact_slices.png"    # next to docs/benchmarks.md
BASELINE_N = 100
BASELINE_STEPS = 200
#: the first stretch of the impact, run on 1 rank, on 2 ranks with the fixed
#: brick decomposition and on 2 ranks with rcb balance: parallel efficiency
#: and balance without three full runs
PREFIX_DURATION = 2.0e-5
PREFIX_CASES = (("1 rank", 1, 0), ("2 ranks", 2, 0), ("2 ranks, rcb", 2, None))


def scene(scale=DEFAULT_SCALE, duration=DEFAULT_DURATION):
    """The reference case with ``scale`` times as many elements per edge."""
    data = copy.deepcopy(tomllib.loads(PAPER.read_text()))
    for body in data["bodies"].values():
        body["elements"] = [max(1, round(e * scale)) for e in body["elements"]]
    data["title"] = (f"the reference case scaled {scale:g}x per edge "
                     f"({'x'.join(map(str, data['bodies']['target']['elements']))} target)")
    data["numerics"]["duration"] = duration
    data["numerics"]["auto_stop"] = False
    data["output"]["snapshot_interval"] = duration / 2
    return data


def _timed(cmd, cwd):
    """Run ``cmd``; (wall s, peak resident set in bytes or None, output tail)."""
    wrap = [TIME, "-f", "maxrss_kb %M"] if os.access(TIME, os.X_OK) else []
    t0 = time.perf_counter()
    done = subprocess.run(wrap + cmd, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with status {done.returncode}: "
                           f"{done.stderr.strip()[-500:]}")
    kb = re.findall(r"maxrss_kb (\d+)", done.stderr)
    return wall, (int(kb[-1]) * 1024 if kb else None), done.stdout.strip().splitlines()[-5:]


def _prefix_runs(data, workdir, duration):
    """The impact's first ``duration`` seconds in each of :data:`PREFIX_CASES`."""
    from rundir.formats import read_log
    from workflow.ranks import balance_every
    from workflow.rundir import generate
    short = copy.deepcopy(data)
    short["numerics"]["duration"] = duration
    short["output"]["snapshot_interval"] = duration
    short["output"]["checkpoint_interval"] = 0.0
    out = []
    for name, np_, every in PREFIX_CASES:
        gen = generate(short, Path(workdir) / f"prefix_{np_}_{every}", force=True)
        every = balance_every(np_) if every is None else every
        info = run_generated(gen, np_, extra_vars={"balance_every": every})
        if info["state"] != "complete":
            raise RuntimeError(f"{gen.out}: ended {info['state']}: {info.get('detail')}")
        blk = read_log(gen.out / files.LOG_FILE).finished_runs[0]
        out.append(dict(case=name, np=np_, balance_every=every, nsteps=blk.nsteps, duration=duration,
                        loop_time=blk.loop_time, sections=blk.sections, cpu_percent=blk.cpu_percent,
                        atoms_per_rank=list(blk.atoms_per_rank or [])))
        print(f"impact: first {duration:g} s, {name}: loop {blk.loop_time:.1f} s", flush=True)
        shutil.rmtree(gen.out, ignore_errors=True)
    return out


def _dir_bytes(path):
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())


def add_arguments(ap):
    ap.add_argument("--scale", type=float, default=DEFAULT_SCALE,
                    help=f"elements per edge relative to the reference case ({DEFAULT_SCALE:g})")
    ap.add_argument("--duration", type=float, default=DEFAULT_DURATION,
                    help=f"simulated seconds ({DEFAULT_DURATION:g})")
    ap.add_argument("--np", default="auto", help="MPI ranks, or auto (workflow.ranks)")
    ap.add_argument("--reuse-run", type=Path, metavar="DIR",
                    help="take the LAMMPS stage from this complete run directory of the same scene "
                         "(a kept earlier run of this benchmark), time the rest")
    ap.add_argument("--quick", action="store_true",
                    help="scale 2, a tenth of the duration, a 20^3 baseline: a check, not a measurement")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks impact``."""
    from rundir.formats import read_log
    from workflow.ranks import auto_ranks, parse_ranks
    from workflow.rundir import generate
    from rundir.state import read_state
    scale, duration, base_n = ((2.0, args.duration / 10, 20) if args.quick
                               else (args.scale, args.duration, BASELINE_N))
    load0 = loadavg()
    data = scene(scale, duration)
    run_dir = Path(workdir) / "impact"
    t0 = time.perf_counter()
    gen = generate(data, run_dir, force=True)
    generate_s = time.perf_counter() - t0
    elements = gen.derived.system.atoms
    np_ = auto_ranks(elements) if args.np == "auto" else parse_ranks(args.np)
    print(f"impact: {elements:,} elements, {gen.numerics.nsteps:,} steps on {np_} ranks "
          f"(generated in {generate_s:.1f} s)", flush=True)

    if args.reuse_run:
        kept = Path(args.reuse_run)
        if RunDir(kept).derived().document != RunDir(run_dir).derived().document:
            raise RuntimeError(f"{kept}: not a run of this scene (its {files.DERIVED_FILE} differs)")
        shutil.rmtree(run_dir)
        run_dir = kept
        info = read_state(run_dir)
        run_s = info.get("wall_time_s")
        np_ = info.get("np", np_)
    else:
        t0 = time.perf_counter()
        info = run_generated(gen, np_)
        run_s = time.perf_counter() - t0
    if info["state"] != "complete":
        raise RuntimeError(f"{run_dir}: ended {info['state']}: {info.get('detail')}")
    seg = info["segments"][-1]
    blk = read_log(run_dir / files.LOG_FILE).finished_runs[0]
    print(f"impact: LAMMPS loop {blk.loop_time:.0f} s, run {run_s:.0f} s", flush=True)

    analysis_s, analysis_rss, _ = _timed([sys.executable, "-m", "analysis", str(run_dir), "--pictures"],
                                         cwd=Path(__file__).resolve().parents[1])
    summary = RunDir(run_dir).summary()
    # the cut through the impact plane, beside the record's section (256
    # colours: a million points compress poorly in full colour)
    from PIL import Image
    figure = (QUICK if args.quick else RECORDS.parent) / SLICES
    figure.parent.mkdir(parents=True, exist_ok=True)    # results/bench-quick/ of a fresh clone
    with Image.open(run_dir / files.SLICES_FILE) as im:
        im.convert("RGB").quantize(256).save(figure, optimize=True)
    print(f"impact: analysis {analysis_s:.0f} s, {summary.n_fragments} fragments", flush=True)

    prefix = _prefix_runs(data, workdir, duration * PREFIX_DURATION / DEFAULT_DURATION
                          if args.quick else PREFIX_DURATION)

    baseline = [(Block(n=base_n, steps=BASELINE_STEPS, kind=kind), Case(styles, styles, np_, kind))
                for kind in ("quiet", "hot") for styles in ("new", "stock")]
    ref, base_runs = measure_cases(baseline, 1, Path(workdir) / "baseline")

    return dict(
        benchmark=NAME, command=command, reused_run=bool(args.reuse_run),
        run_started=info["segments"][-1].get("started"), quick=args.quick, scale=scale, duration=duration,
        scene=data, elements=elements, np=np_, nsteps=blk.nsteps, dt=gen.numerics.dt,
        generate_s=generate_s, run_s=run_s, lammps_wall_s=seg.get("wall_time_s"),
        lammps_cpu_s=seg.get("cpu_s"), lammps_max_rss_bytes=seg.get("max_rss_bytes"),
        loop_time=blk.loop_time, sections=blk.sections, cpu_percent=blk.cpu_percent,
        memory_mb=blk.memory_mb, atoms_per_rank=list(blk.atoms_per_rank or []),
        neighbor_builds=blk.neighbor_builds,
        analysis_s=analysis_s, analysis_max_rss_bytes=analysis_rss,
        run_dir_bytes=_dir_bytes(run_dir),
        summary={k: v for k, v in summary.as_document().items() if isinstance(v, (int, float, str))},
        validation=summary.validation, prefix=prefix,
        baseline=dict(n=base_n, steps=BASELINE_STEPS, reference=ref,
                      cases=[dict(kind=b.kind, styles=c.styles, ranks=c.ranks) for b, c in baseline],
                      runs=base_runs),
        stamp=machine_stamp(info.get("lammps_version"),
                            load=f"{load0} at the start, {loadavg()} at the end"))
