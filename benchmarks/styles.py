"""The project's styles against stock LAMMPS (``python -m benchmarks styles``,
``make bench-styles``; issue 2 item 6).

A simple-cubic block of ``n^3`` elements (125,000 by default) of the
reference material, run for 500 steps by ``build/lmp`` with

* **new**: ``bond_style harmonic/break`` + ``pair_style hardcore/inelastic``;
* **stock**: ``bond_style harmonic`` (``K = k/2``: stock LAMMPS has
  ``E = K (r - r0)^2``) + ``pair_style zero`` with the same cut-off ``d``;

and the same lattice, bonds, neighbour and ghost settings, ``special_bonds
lj/coul 1 1 1`` and ``comm_modify vel yes``. Variants price each feature:
``tau = 0`` (no dashpot), ``f = 0.9`` (weakening bookkeeping on), a stock
``pair_style soft`` with ``A = 0`` (a stock pair loop over the same
neighbour list, no force) and a pair list sized for contacts (skin 0.05 l0).

Two scenes: **quiet**, every element displaced at random by up to
``0.002 l0`` per component (seeded, independent of the number of ranks), at
rest: no bond breaks, no contact forms, the run measures the styles'
per-step overhead (the targets' scene); **hot**, velocities uniform per
component with r.m.s. 200 m/s from a hash of the atom ID: bonds break and
contacts form, as where an impact shatters the body.

The material, the contact and the numerics (time step, skin, ghost cut-off)
are those the workflow plans for the reference impact
(``workflow.rundir.plan`` of ``inputs/paper_test_case.toml``: the rule's
time step). The deck here exists because the comparison runs stock styles,
which the workflow's deck (``inputs/impact.in``) does not; ``scaling`` runs
the same decks at other sizes.
"""
from dataclasses import asdict, dataclass
import math
import os
from pathlib import Path
import re

from rundir import files

from .common import PAPER, LammpsFailed, finite, loadavg, machine_stamp, run_deck, run_interleaved

NAME = "styles"
HELP = "the project's styles against stock LAMMPS on a block at rest and shattering (make bench-styles)"
TIME = "/usr/bin/time"


def reference():
    """Material, contact and numerics of the reference impact as the
    workflow plans them (the target's material; the rule's time step)."""
    from workflow.rundir import plan
    p = plan(PAPER)
    mat, num = p.placed[0].material, p.numerics
    contact = num.pair[(p.placed[0].index, p.placed[0].index)]
    return dict(l0=mat.l0, m=mat.m, k=mat.k, lbar=mat.lbar, tau=mat.tau, f=mat.f,
                d=contact["d"], eta=contact["eta"], dt=num.dt_rule,
                w0_dt=num.w0_max * num.dt_rule, vmax=num.vmax, overlap=num.overlap,
                skin=num.skin, comm=num.comm_cutoff, impact_speed=p.scene.impact.speed)


@dataclass(frozen=True)
class Block:
    """An ``n^3`` block, its scene and the run length."""
    n: int = 50
    steps: int = 500
    kind: str = "quiet"             # "quiet" or "hot"
    displace_over_l0: float = 0.002  # quiet: max random displacement per component
    sigma: float = 200.0            # hot: r.m.s. velocity per component (m/s)
    seed: int = 4928

    def __post_init__(self):
        if self.kind not in ("quiet", "hot"):
            raise ValueError(f"scene kind must be 'quiet' or 'hot', not {self.kind!r}")
        if self.n < 2:
            raise ValueError(f"block size n must be >= 2, not {self.n}")


@dataclass(frozen=True)
class Case:
    """One measured configuration: styles, feature switches, ranks."""
    label: str
    styles: str = "new"          # "new", "stock", "stock-soft" or "impulse"
    ranks: int = 1
    kind: str = "quiet"
    tau: float | None = None     # None: the material's
    f: float | None = None
    skin_over_l0: float | None = None   # pair list's skin after create_bonds (None: the rule's)
    dt: float | None = None      # time step (None: the rule's for the reference impact)

    def __str__(self):
        return f"{self.label} ({self.kind}, {self.ranks} rank{'s' if self.ranks > 1 else ''})"


def default_cases(ranks=(1, 2), hot=True):
    """The cases of ``make bench-styles``."""
    one = ranks[0]
    cases = [Case("new", "new", one), Case("stock", "stock", one),
             Case("new, tau = 0", "new", one, tau=0.0),
             Case("new, f = 0.9", "new", one, f=0.9),
             Case("stock + soft", "stock-soft", one),
             Case("new, skin 0.05 l0", "new", one, skin_over_l0=0.05),
             Case("stock, skin 0.05 l0", "stock", one, skin_over_l0=0.05)]
    for r in ranks[1:]:
        cases += [Case("new", "new", r), Case("stock", "stock", r)]
    if hot:
        for r in ranks:
            cases += [Case("new", "new", r, "hot"), Case("stock", "stock", r, "hot")]
    return cases


def _g(x):
    return f"{x:.10g}"


def deck(block, case, ref, record=files.BREAKS_FILE):
    """The LAMMPS input of ``case`` on ``block`` (a string); ``ref`` is
    :func:`reference`."""
    bond = _bond_lines(case, ref, record)
    lo, hi = -0.5, block.n - 0.5
    # a pair list sized for contacts (d + skin < l0): bonded neighbours at
    # rest are not in it; create_bonds above still used the rule's skin
    skin = ([f"neighbor        {_g(case.skin_over_l0 * ref['l0'])} bin"]
            if case.skin_over_l0 is not None else [])
    lines = [
        f"# bench-styles: {case} on a {block.n}^3 simple-cubic block",
        "units           si",
        "atom_style      bond",
        "boundary        s s s",
        "newton          on",
        "atom_modify     map array",
        f"lattice         sc {_g(ref['l0'])}",
        f"region          block block {lo} {hi} {lo} {hi} {lo} {hi}",
        "create_box      1 block bond/types 1 extra/bond/per/atom 6",
        "create_atoms    1 box",
        f"mass            1 {_g(ref['m'])}",
        f"comm_modify     vel yes cutoff {_g(ref['comm'])}",
        *bond,
        # create_bonds needs a pair style, a neighbour cut-off beyond the
        # bond search and 1-2 special weights of 0; hardcore/inelastic
        # refuses the latter, so it comes after
        f"pair_style      zero {_g(ref['d'])}",
        "pair_coeff      * *",
        f"neighbor        {_g(ref['skin'])} bin",
        "neigh_modify    every 1 delay 0 check yes",
        "special_bonds   lj/coul 0.0 1.0 1.0",
        f"create_bonds    many all all 1 {_g(0.95 * ref['l0'])} {_g(1.05 * ref['l0'])}",
        "special_bonds   lj/coul 1.0 1.0 1.0",
        *skin,
        *_pair_lines(case, ref),
        *_start_lines(case.kind, block, ref),
        f"timestep        {_g(ref['dt'] if case.dt is None else case.dt)}",
        "fix             integrate all nve",
        "thermo_style    custom step atoms bonds ke pe",
        "thermo_modify   norm no",
        f"thermo          {block.steps}",
        f"run             {block.steps}",
        "# diagnostics after the timed run: pairs closer than d",
        "compute         pairs all pair/local dist",
        "compute         dsum all reduce sum c_pairs",
        "compute         dave all reduce ave c_pairs",
        "variable        contacts equal round(c_dsum/(c_dave+1e-300))",
        "thermo_style    custom step atoms bonds ke pe v_contacts",
        "run             0",
    ]
    return "\n".join(lines) + "\n"


def _bond_lines(case, ref, record):
    """The bond style of ``case.styles`` (ValueError for an unknown one)."""
    tau = ref["tau"] if case.tau is None else case.tau
    f = ref["f"] if case.f is None else case.f
    stock_bond = ["bond_style      harmonic",
                  f"bond_coeff      1 {_g(ref['k'] / 2)} {_g(ref['l0'])}    # E = K (r-r0)^2: K = k/2"]
    styles = {
        "new": [f"bond_style      harmonic/break file {record}",
                f"bond_coeff      1 {_g(ref['k'])} {_g(ref['l0'])} {_g(ref['lbar'])} {_g(tau)} {_g(f)}"],
        "stock": stock_bond,
        "stock-soft": stock_bond,
    }
    styles["impulse"] = styles["new"]
    if case.styles not in styles:
        raise ValueError(f"unknown styles {case.styles!r}")
    return styles[case.styles]


def _pair_lines(case, ref):
    """The contact pair style of ``case.styles``, set after create_bonds."""
    pair = {
        "new": [f"pair_style      hardcore/inelastic vmax {_g(ref['vmax'])} overlap {_g(ref['overlap'])}",
                f"pair_coeff      1 1 {_g(ref['d'])} {_g(ref['eta'])}"],
        "stock": [],      # pair_style zero with the contact cut-off, from create_bonds on
        "stock-soft": [f"pair_style      soft {_g(ref['d'])}",
                       "pair_coeff      * * 0.0    # A = 0: the loop without a force"],
        # perfectly hard cores, collisions resolved within each step
        "impulse": ["pair_style      hardcore/impulse",
                    f"pair_coeff      1 1 {_g(ref['d'])} {_g(ref['eta'])}"],
    }
    return pair[case.styles]


def _start_lines(kind, block, ref):
    """The start of scene ``kind``: quiet (displaced at random, at rest) or
    hot (velocities from a hash of the atom ID)."""
    if kind == "quiet":
        a = block.displace_over_l0 * ref["l0"]
        return [f"# quiet: random displacement up to {block.displace_over_l0:g} l0 per component, at rest",
                f"displace_atoms  all random {_g(a)} {_g(a)} {_g(a)} {block.seed} units box"]
    start = [f"# hot: velocities uniform per component, r.m.s. {block.sigma:g} m/s, "
             "from a hash of the atom ID (the same on any number of ranks)"]
    for c, (mult, shift) in zip("xyz", ((12.9898, 0.1), (78.233, 0.2), (37.719, 0.3))):
        h = f"43758.5453*sin({mult}*id+{shift})"
        start.append(f"variable        h{c} atom 2*({h}-floor({h}))-1")
        start.append(f"variable        v{c} atom {_g(block.sigma * math.sqrt(3))}*v_h{c}")
    start.append("velocity        all set v_vx v_vy v_vz")
    return start


# ---------------------------------------------------------------- running

def _busy_cpu_seconds():
    """CPU seconds the whole machine has been busy (``/proc/stat``), or None."""
    try:
        with open("/proc/stat") as fh:
            f = [int(x) for x in fh.readline().split()[1:]]
        # user nice system idle iowait irq softirq steal: busy = all but idle, iowait
        return (sum(f[:8]) - f[3] - f[4]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def run_case(block, case, ref, workdir, timeout=900):
    """Run ``case`` on ``block`` in ``workdir``; what it measured, as a dict:
    LAMMPS's timings and counts of the timed run, the bonds and contacts
    after it, each rank's peak resident set (``/usr/bin/time`` around each
    rank; without it the process tree's largest), and the cores other work
    took during the run (the machine's busy CPU time less the run's own,
    per second of wall time)."""
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / "in.lammps"
    path.write_text(deck(block, case, ref))
    memfile = workdir / "maxrss.txt"
    memfile.unlink(missing_ok=True)
    wrap = [TIME, "-a", "-o", str(memfile), "-f", "maxrss_kb %M"] if os.access(TIME, os.X_OK) else []
    load = os.getloadavg()[0]
    busy0 = _busy_cpu_seconds()
    done, log = run_deck(path, workdir, case.ranks, timeout=timeout, wrap=wrap)
    busy1 = _busy_cpu_seconds()
    foreign = None
    if None not in (busy0, busy1, done.cpu_s) and done.wall_s > 0:
        foreign = max(0.0, (busy1 - busy0 - done.cpu_s) / done.wall_s)
    kb = [int(x) for x in re.findall(r"maxrss_kb (\d+)", memfile.read_text())] if memfile.exists() else []
    rss, rss_sum = ((max(kb) * 1024, sum(kb) * 1024) if kb
                    else (done.max_rss_bytes, (done.max_rss_bytes or 0) * case.ranks))
    runs = log.finished_runs
    if len(runs) != 2:
        raise LammpsFailed(f"{case}: expected 2 runs in {workdir / files.LOG_FILE}, found {len(runs)}")
    main, diag = runs
    first, last = main.thermo(0), diag.thermo(-1)
    return dict(loop_time=main.loop_time, cpu_percent=main.cpu_percent, nprocs=main.nprocs,
                nsteps=main.nsteps, natoms=main.natoms, sections=main.sections,
                memory_mb=main.memory_mb, neighbor_builds=main.neighbor_builds,
                bonds0=first["Bonds"], bonds=last["Bonds"], contacts=last["v_contacts"],
                ke0=first["KinEng"], wall_s=done.wall_s, rss_bytes=rss, rss_sum_bytes=rss_sum,
                load1=load, foreign=finite(foreign), version=log.version)


def measure_cases(points, repeats, workroot, progress=print, timeout=900):
    """Every ``(block, case)`` of ``points`` ``repeats`` times, interleaved
    (:func:`benchmarks.common.run_interleaved`); the list of run dicts."""
    ref = reference()

    def one(i, point, r):
        block, case = point
        return run_case(block, case, ref, Path(workroot) / f"case{i:02d}_rep{r}", timeout)

    return ref, run_interleaved(points, repeats, one, progress,
                                label=lambda p: f"{p[1].label} {p[0].n}^3 x {p[0].steps} ({p[0].kind}, "
                                                f"{p[1].ranks} rank{'s' if p[1].ranks > 1 else ''})")


def quiet_warnings(record):
    """Runs of the quiet scene that broke a bond or formed a contact."""
    kinds = {i: c["kind"] for i, c in enumerate(record["cases"])}
    return [r for r in record["runs"] if kinds[r["case"]] == "quiet"
            and (r["bonds"] != r["bonds0"] or r["contacts"] > 0)]


# ---------------------------------------------------------------- command line

def add_arguments(ap):
    ap.add_argument("--n", type=int, default=50, help="elements per block edge (50)")
    ap.add_argument("--steps", type=int, default=500, help="time steps per run (500)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of every case (5)")
    ap.add_argument("--ranks", default="1,2", help="MPI rank counts, first is the base (1,2)")
    ap.add_argument("--no-hot", action="store_true", help="skip the hot scene")
    ap.add_argument("--quick", action="store_true",
                    help="a 20^3 block, 100 steps, 1 repeat: a check, not a measurement")


def measure(args, workdir, command):
    """The record of ``python -m benchmarks styles``."""
    if args.quick:
        args.n, args.steps, args.repeats = 20, 100, 1
    ranks = tuple(int(x) for x in args.ranks.split(","))
    cases = default_cases(ranks, hot=not args.no_hot)
    blocks = {kind: Block(n=args.n, steps=args.steps, kind=kind) for kind in ("quiet", "hot")}
    print(f"styles: {len(cases)} cases x {args.repeats} repeats on a {args.n}^3 block, "
          f"{args.steps} steps", flush=True)
    load0 = loadavg()
    ref, runs = measure_cases([(blocks[c.kind], c) for c in cases], args.repeats, workdir)
    record = dict(benchmark=NAME, command=command, quick=args.quick, repeats=args.repeats,
                  ranks=list(ranks), block=asdict(blocks["quiet"]), reference=ref,
                  cases=[asdict(c) for c in cases], runs=runs,
                  stamp=machine_stamp(runs[0]["version"],
                                      load=f"{load0} at the start, {loadavg()} at the end"))
    if quiet_warnings(record):
        print(f"warning: the quiet scene broke bonds or formed contacts in "
              f"{len(quiet_warnings(record))} runs", flush=True)
    return record

