"""The break record's cost before and after it left the force computation
(``python -m benchmarks record-cost``, ``make bench-record-cost``; issue 10
item 5).

Until commit 8e8835d the bond style gathered, sorted and wrote the break
record on rank 0 inside the force computation of every step with breaks;
since then fix HARMONIC_BREAK buffers it and writes it at thermo steps.
This builds the styles of the commit before (``8e8835d^``, in a git
worktree under ``--workdir``) and runs the shattering 46^3 block of ``make
bench-scaling`` (``benchmarks.styles.deck``, the "new" styles, 118,755
breaks) with both builds, interleaved, on 1 and 2 ranks. Both write the
same record.
"""
import os
from pathlib import Path
import time

from rundir import files

from .common import REPO, built_worktree, loadavg, machine_stamp, remove_worktree, run_deck

NAME = "record-cost"
HELP = "the break record's cost before and after it left the force computation (make bench-record-cost)"
BEFORE = "8e8835d^"
N, STEPS = 46, 510      # the shattering block of bench-scaling


def add_arguments(ap):
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats (3)")
    ap.add_argument("--quick", action="store_true", help="one repeat of a 20^3 block: a check")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks record-cost``."""
    from .styles import Block, Case, deck, reference
    load = loadavg()
    workdir = Path(workdir)
    before = built_worktree(BEFORE, workdir)
    builds = {"before": before / "build", "after": REPO / "build"}
    ref = reference()
    block = Block(n=20 if args.quick else N, steps=STEPS, kind="hot")
    repeats = 1 if args.quick else args.repeats
    runs = []
    old_env = os.environ.get("FRAGMENT_BUILD_DIR")
    t0 = time.perf_counter()
    try:
        for r in range(repeats):
            for np_ in (1, 2):
                order = list(builds.items()) if r % 2 == 0 else list(builds.items())[::-1]
                for name, build in order:
                    work = workdir / f"{name}_{np_}_{r}"
                    work.mkdir(parents=True, exist_ok=True)
                    (work / "in.lammps").write_text(deck(block, Case("new", "new", np_, "hot"), ref))
                    os.environ["FRAGMENT_BUILD_DIR"] = str(build)
                    done, log = run_deck(work / "in.lammps", work, np_)
                    blk = max(log.finished_runs, key=lambda b: b.nsteps)
                    breaks = sum(1 for ln in open(work / files.BREAKS_FILE) if ln[:1].isdigit())
                    runs.append(dict(build=name, np=np_, repeat=r, loop_time=blk.loop_time,
                                     nsteps=blk.nsteps, natoms=blk.natoms, sections=blk.sections,
                                     cpu_percent=blk.cpu_percent, breaks=breaks))
                    print(f"record-cost: {name}, {np_} rank(s), repeat {r}: loop {blk.loop_time:.2f} s, "
                          f"Bond {blk.sections.get('Bond', float('nan')):.2f} s", flush=True)
    finally:
        if old_env is None:
            os.environ.pop("FRAGMENT_BUILD_DIR", None)
        else:
            os.environ["FRAGMENT_BUILD_DIR"] = old_env
        remove_worktree(before)
    return dict(benchmark=NAME, command=command, quick=args.quick, before=BEFORE, n=block.n,
                repeats=repeats, stamp=machine_stamp(load=load), wall_s=time.perf_counter() - t0,
                runs=runs)
