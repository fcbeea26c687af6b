"""Cost per element-step and memory from 1e3 to 1e6 elements, on 1 and 2
MPI ranks, the project's styles against stock LAMMPS (``python -m
benchmarks scaling``, ``make bench-scaling``; issue 5 item 2).

The blocks, the two decks and the measurement of one run are those of
:mod:`benchmarks.styles` (the reference material and the workflow's
numerics for the reference impact). Block edges 10, 22, 46, 100; the steps
of each size give a fixed budget of element-steps (every run lasts a few
seconds), at least ``--min-steps``. Every (size, ranks, styles) point runs
``--repeats`` times, interleaved (each repeat runs all points, alternate
repeats in reverse order, new and stock of one size and rank count side by
side). Scene *quiet* at every size, *hot* at 46^3 unless ``--no-hot``.

Memory: LAMMPS's "Per MPI rank memory allocation" of the timed run and the
peak resident set of each rank over the whole run (``/usr/bin/time -f %M``
around each rank; the largest rank is reported). Linearity is judged on one
rank from the increments between sizes and a least-squares line ``a + b N``
(:mod:`benchmarks.render`).
"""
from dataclasses import asdict, dataclass
import math

from .common import loadavg, machine_stamp
from .styles import Block, Case, measure_cases

NAME = "scaling"
HELP = "cost per element-step and memory from 1e3 to 1e6 elements, 1 and 2 ranks (make bench-scaling)"
DEFAULT_SIZES = (10, 22, 46, 100)
DEFAULT_BUDGET = 5e7          # element-steps per run
HOT_N = 46


@dataclass(frozen=True)
class Point:
    """One measured case: block edge, steps, scene, styles, ranks."""
    n: int
    steps: int
    kind: str
    styles: str
    ranks: int

    @property
    def natoms(self):
        return self.n ** 3

    def __str__(self):
        return (f"{self.styles} {self.n}^3 x {self.steps} steps ({self.kind}, "
                f"{self.ranks} rank{'s' if self.ranks > 1 else ''})")


def steps_for(n, budget=DEFAULT_BUDGET, min_steps=100, max_steps=50000):
    """Steps for an ``n^3`` block: ``budget`` element-steps, rounded to two
    significant figures and clamped."""
    s = budget / n ** 3
    p = 10 ** max(0, int(math.floor(math.log10(s))) - 1)
    return int(min(max_steps, max(min_steps, round(s / p) * p)))


def points(sizes, ranks, budget, min_steps, hot=True, hot_n=HOT_N):
    out = []
    for n in sizes:
        st = steps_for(n, budget, min_steps)
        for r in ranks:
            out += [Point(n, st, "quiet", "new", r), Point(n, st, "quiet", "stock", r)]
    if hot:
        st = steps_for(hot_n, budget, min_steps)
        for r in ranks:
            out += [Point(hot_n, st, "hot", "new", r), Point(hot_n, st, "hot", "stock", r)]
    return out


def add_arguments(ap):
    ap.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), help="block edges (10,22,46,100)")
    ap.add_argument("--ranks", default="1,2", help="MPI rank counts, first is the base (1,2)")
    ap.add_argument("--budget", type=float, default=DEFAULT_BUDGET, help="element-steps per run (5e7)")
    ap.add_argument("--min-steps", type=int, default=100, help="fewest steps per run (100)")
    ap.add_argument("--repeats", type=int, default=4, help="repeats of every case (4)")
    ap.add_argument("--no-hot", action="store_true", help="skip the hot scene at 46^3")
    ap.add_argument("--quick", action="store_true",
                    help="sizes 6,10, 2e5 element-steps, 1 repeat, no hot: a check, not a measurement")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks scaling``."""
    if args.quick:
        args.sizes, args.budget, args.repeats, args.no_hot, args.min_steps = "6,10", 2e5, 1, True, 20
    sizes = [int(x) for x in args.sizes.split(",")]
    ranks = [int(x) for x in args.ranks.split(",")]
    pts = points(sizes, ranks, args.budget, args.min_steps, hot=not args.no_hot)
    print(f"scaling: {len(pts)} cases x {args.repeats} repeats", flush=True)
    load0 = loadavg()
    cases = [(Block(n=p.n, steps=p.steps, kind=p.kind), Case(p.styles, p.styles, p.ranks, p.kind))
             for p in pts]
    ref, runs = measure_cases(cases, args.repeats, workdir)
    return dict(benchmark=NAME, command=command, quick=args.quick, repeats=args.repeats,
                sizes=sizes, ranks=ranks, budget=args.budget, min_steps=args.min_steps,
                hot_n=HOT_N, block=asdict(Block()), reference=ref,
                points=[asdict(p) for p in pts], runs=runs,
                stamp=machine_stamp(runs[0]["version"],
                                    load=f"{load0} at the start, {loadavg()} at the end"))
