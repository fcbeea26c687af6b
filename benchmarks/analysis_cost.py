"""What the analysis of a run costs, and ``make paper`` warm
(``python -m benchmarks analysis``, ``make bench-analysis``; issue 22 item 6).

One run of the reference case (LAMMPS, no analysis), then, interleaved
with the code of an earlier commit (``--before``, checked out in a git
worktree under ``--workdir`` with its styles built):

* the analysis of that run in a fresh interpreter, its stages timed in
  CPU time (``time.process_time``) after the imports: load, catalog,
  summarise, write the tables, draw the figures (no pictures), and the
  pictures on their own;
* ``make paper``'s two commands warm (the single run with pictures, the
  8-member ensemble compared with it), wall time, each tree with its own
  code and build.

Targets (issue 22 item 6): the analysis without pictures <= 1 s of CPU
beyond the imports; ``make paper`` <= 20 s warm on 2 cores.
"""
import json
import os
from pathlib import Path
import subprocess
import sys
import time

from .common import PAPER, REPO, built_worktree, lammps_version_of, loadavg, machine_stamp, remove_worktree

NAME = "analysis"
HELP = "the analysis of one run by stages, and make paper warm, against an earlier commit (make bench-analysis)"
#: the last commit before issue 22's work on the analysis (0494b22 began it)
BEFORE = "bea2729"
TARGET_ANALYSIS_CPU_S = 1.0
TARGET_PAPER_S = 20.0
STAGES = ("load", "catalog", "summarise", "write", "draw_figures")

#: run in a fresh interpreter with the tree under test first on sys.path
_TIMER = r"""
import json, sys, time
t0 = time.process_time()
from analysis.pipeline import RunAnalysis
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot, analysis.figures, analysis.pictures  # noqa: E401,F401
imports = time.process_time() - t0
stages = {}
analysis = RunAnalysis(sys.argv[1])
for name in sys.argv[2].split(","):
    t = time.process_time()
    getattr(analysis, name)()
    stages[name] = time.process_time() - t
print(json.dumps(dict(imports=imports, stages=stages)))
"""


def add_arguments(ap):
    ap.add_argument("--before", default=BEFORE, help=f"the commit to compare with ({BEFORE})")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved repeats of the analysis (5)")
    ap.add_argument("--paper-repeats", type=int, default=3, help="interleaved repeats of make paper (3)")
    ap.add_argument("--quick", action="store_true", help="one repeat of each: a check")


def _env(tree):
    env = dict(os.environ, PYTHONPATH=str(tree), FRAGMENT_BUILD_DIR=str(Path(tree) / "build"),
               MPLBACKEND="Agg", OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    env.pop("PYTHONHASHSEED", None)
    return env


def _time_analysis(tree, run_dir, stages):
    out = subprocess.run([sys.executable, "-c", _TIMER, str(run_dir), ",".join(stages)], cwd=tree,
                         env=_env(tree), check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _time_paper(tree, out):
    """``make paper``'s two commands in ``tree`` (its code, its build), wall s each."""
    py = [sys.executable, "-m", "workflow"]
    commands = {"run": py + ["run", str(PAPER), "--np", "auto", "--out", str(out), "--force", "--pictures"],
                "ensemble": py + ["ensemble", str(PAPER), "--members", "8", "--out", str(out / "ensemble"),
                                  "--force", "--compare", str(out)]}
    times = {}
    for name, cmd in commands.items():
        t = time.perf_counter()
        subprocess.run(cmd, cwd=tree, env=_env(tree), check=True, capture_output=True)
        times[name] = time.perf_counter() - t
    return times


def measure(args, workdir, command):
    """The record of ``python -m benchmarks analysis``."""
    workdir = Path(workdir)
    load = [loadavg()]
    t0 = time.perf_counter()
    trees = {"before": built_worktree(args.before, workdir), "after": REPO}
    run_dir = workdir / "ref"
    subprocess.run([sys.executable, "-m", "workflow", "run", str(PAPER), "--np", "1", "--out", str(run_dir),
                    "--force", "--no-analysis"], cwd=REPO, env=_env(REPO), check=True, capture_output=True)
    repeats = 1 if args.quick else args.repeats
    paper_repeats = 1 if args.quick else args.paper_repeats
    analysis, paper = [], []
    try:
        for r in range(repeats):
            for side in (("before", "after") if r % 2 == 0 else ("after", "before")):
                figures = _time_analysis(trees[side], run_dir, STAGES)
                pictures = _time_analysis(trees[side], run_dir, STAGES[:-1] + ("draw_pictures",))
                analysis.append(dict(side=side, repeat=r, imports=figures["imports"], stages=figures["stages"],
                                     pictures=pictures["stages"]["draw_pictures"]))
                print(f"analysis: {side}, repeat {r}: {sum(figures['stages'].values()):.2f} s of CPU, "
                      f"pictures {pictures['stages']['draw_pictures']:.2f} s", flush=True)
        for r in range(paper_repeats):
            for side in (("before", "after") if r % 2 == 0 else ("after", "before")):
                times = _time_paper(trees[side], workdir / f"paper-{side}")
                paper.append(dict(side=side, repeat=r, **times))
                print(f"make paper: {side}, repeat {r}: {sum(times.values()):.1f} s", flush=True)
    finally:
        remove_worktree(trees["before"])
    load.append(loadavg())
    return dict(benchmark=NAME, command=command, quick=args.quick, before=args.before,
                stamp=machine_stamp(lammps_version_of(run_dir), load=f"{load[0]} at the start, {load[1]} at the end"),
                wall_s=time.perf_counter() - t0, analysis=analysis, paper=paper)


def _median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def section(record, out_dir):
    """docs/benchmarks.md's section of the record."""
    from .common import stamp_line
    rows = record["analysis"]
    by = {side: [r for r in rows if r["side"] == side] for side in ("before", "after")}
    L = ["## The analysis of a run, and `make paper` (`make bench-analysis`)", "",
         stamp_line(record["stamp"]), "",
         f"`python -m benchmarks analysis`: the reference case run once (1 rank, no analysis), then "
         f"analysed in a fresh interpreter by the code of commit `{record['before']}` (*before*, in a "
         f"git worktree with its styles built) and of this commit (*after*), interleaved, "
         f"{len(by['after'])} repeats each; CPU time (`time.process_time`) of each stage after the "
         "imports, median (minimum in brackets). *figures* draws and writes the seven PNGs "
         "(the six figures and the sheet); the pictures (snapshots and the GIF of `--pictures`) "
         "are timed in a run of their own.", "",
         "| stage | before (s) | after (s) | after / before |", "|---|---|---|---|"]

    def cell(side, get):
        values = [get(r) for r in by[side]]
        return _median(values), min(values)

    def row(label, get, bold=False):
        (mb, nb), (ma, na) = cell("before", get), cell("after", get)
        star = "**" if bold else ""
        L.append(f"| {star}{label}{star} | {mb:.3f} ({nb:.3f}) | {star}{ma:.3f}{star} ({na:.3f}) | "
                 f"{ma / mb:.2f} |" if mb > 0 else f"| {label} | {mb:.3f} | {ma:.3f} | - |")

    for stage in STAGES:
        row("figures" if stage == "draw_figures" else stage, lambda r, s=stage: r["stages"][s])
    row("analysis without pictures", lambda r: sum(r["stages"].values()), bold=True)
    row("pictures (alone)", lambda r: r["pictures"])
    row("imports (for scale)", lambda r: r["imports"])
    total = _median([sum(r["stages"].values()) for r in by["after"]])
    verdict = "met" if total <= TARGET_ANALYSIS_CPU_S else "missed"
    L += ["", f"The analysis without pictures, after: **{total:.2f} s** of CPU beyond the imports "
          f"(target <= {TARGET_ANALYSIS_CPU_S:g} s: **{verdict}**).", ""]
    paper = record.get("paper") or []
    if paper:
        pb = {side: [p for p in paper if p["side"] == side] for side in ("before", "after")}
        L += [f"`make paper`'s two commands warm (wall time, s; {len(pb['after'])} interleaved repeats, "
              "median; each tree with its own code and build, 2 ranks for the single run as "
              "`--np auto` chooses):", "",
              "| part | before | after | after / before |", "|---|---|---|---|"]
        for part, get in (("single run with `--pictures`", lambda p: p["run"]),
                          ("8-member ensemble with `--compare`", lambda p: p["ensemble"]),
                          ("**make paper**", lambda p: p["run"] + p["ensemble"])):
            b, a = (_median([get(p) for p in pb[s]]) for s in ("before", "after"))
            L.append(f"| {part} | {b:.1f} | {a:.1f} | {a / b:.2f} |")
        after = _median([p["run"] + p["ensemble"] for p in pb["after"]])
        verdict = "met" if after <= TARGET_PAPER_S else "missed"
        L += ["", f"`make paper` warm, after: **{after:.1f} s** (target <= {TARGET_PAPER_S:g} s on 2 cores: "
              f"**{verdict}**).", ""]
    return "\n".join(L) + "\n"
