"""``make bench-scaling``: cost per element-step and memory from 1e3 to 1e6
elements, on 1 and 2 MPI ranks, the project's styles against stock LAMMPS.

    python -m benchmarks.scaling --out docs/benchmarks.md

Issue 5 item 2. The scene, the numerics and the two decks are those of
``make bench-styles`` (:mod:`benchmarks.styles`): a simple-cubic block of
``n^3`` elements with the reference material, the project's numerics rule
(``workflow.numerics`` defaults) for the reference impact, and

* **new**: ``bond_style harmonic/break`` + ``pair_style hardcore/inelastic``;
* **stock**: ``bond_style harmonic`` (``K = k/2``) + ``pair_style zero``
  with the same cut-off ``d``; the same lattice, bonds, neighbour and ghost
  settings.

Block edges 10, 22, 46, 100 (1,000 to 1,000,000 elements). The number of
steps of each size is chosen for a fixed budget of element-steps (so every
run lasts a few seconds), at least ``--min-steps``; results are per
element-step. Every (size, ranks, styles) case runs ``--repeats`` times,
interleaved in one invocation (:func:`benchmarks.common.run_interleaved`:
each repeat runs all cases, alternate repeats in reverse order, new and
stock of one size and rank count side by side), and the report uses the
minimum over repeats (the least disturbed run on a shared machine) with
medians and per-repeat paired ratios alongside.

Scene *quiet* (the targets' scene: no break, no contact) at every size;
scene *hot* (bonds break, contacts form) at the 1e5 size, unless
``--no-hot``.

Memory: LAMMPS's "Per MPI rank memory allocation" of the timed run, and the
peak resident set of each rank over the whole run (``/usr/bin/time -f %M``
around the driver, under mpirun on 2 ranks; the largest rank is reported;
without ``/usr/bin/time``, ``ru_maxrss`` from ``os.wait4``, which has the
forking Python's resident set as a floor). Linearity is judged on one rank from the increments between sizes
(bytes per added element) and a least-squares line ``a + b N``.
"""
import argparse
from dataclasses import dataclass, asdict
import json
import math
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile
import time

from workflow.errors import EnvironmentProblem

from .common import (LammpsFailed, lammps_command, loadavg, machine_stamp, mpi_env,
                     parse_log, replace_section, run_interleaved, stamp_line,
                     wait_for_driver)
from .styles import Case, Scene, SOURCE_S_PER_ELEMENT_STEP, deck

SECTION = "scaling"
TARGET_RATIO = 1.3            # new / stock per element-step
TARGET_EFFICIENCY = 0.80      # 2-rank parallel efficiency, from 1e5 elements up
EFFICIENCY_FROM = 1e5 * 0.9   # "from 1e5 elements up" (46^3 = 97,336 counts)
LINEAR_TOLERANCE = 0.25       # increments of bytes/element agree within 25 %
DEFAULT_SIZES = (10, 22, 46, 100)
DEFAULT_BUDGET = 5e7          # element-steps per run
HOT_N = 46
TIME = "/usr/bin/time"

_MEMORY_AVG = re.compile(r"^Per MPI rank memory allocation \(min/avg/max\) = "
                         r"(\S+) \| (\S+) \| (\S+) Mbytes")


@dataclass(frozen=True)
class Point:
    """One measured case: block edge, steps, scene and the styles' case."""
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


def _run_with_rusage(cmd, cwd, timeout):
    """Run ``cmd``; (status, stderr, wall s, peak RSS of the process tree in
    bytes, cores busy with other work on average during the run).
    ``ru_maxrss`` of a reaped child is the largest of its own and of its
    reaped descendants' (KiB on Linux); the other work is the machine's busy
    CPU time less the CPU time of the run's process tree, over the wall time."""
    busy0 = _busy_cpu_seconds()
    t0 = time.perf_counter()
    with tempfile.TemporaryFile(mode="w+") as err:
        proc = subprocess.Popen(cmd, cwd=cwd, env=mpi_env(), stdout=subprocess.DEVNULL,
                                stderr=err, text=True)
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                break
            if time.perf_counter() - t0 > timeout:
                proc.kill()
                os.wait4(proc.pid, 0)
                proc.returncode = -9
                raise subprocess.TimeoutExpired(cmd, timeout)
            time.sleep(0.02)
        wall = time.perf_counter() - t0
        busy1 = _busy_cpu_seconds()
        foreign = None
        if busy0 is not None and busy1 is not None and wall > 0:
            foreign = max(0.0, (busy1 - busy0 - ru.ru_utime - ru.ru_stime) / wall)
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        stderr = err.read()
    return proc.returncode, stderr, wall, ru.ru_maxrss * 1024, foreign


def run_point(p, workdir, scene_kw=None, timeout=900, retries=1):
    """Run one point in ``workdir``; its record as a dict."""
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    scene = Scene(n=p.n, steps=p.steps, kind=p.kind, **(scene_kw or {}))
    case = Case(p.styles, p.styles, p.ranks, p.kind)
    path = workdir / "in.lammps"
    path.write_text(deck(scene, case))
    log = workdir / "log.lammps"
    for attempt in range(retries + 1):
        try:
            load = os.getloadavg()[0]
            lmp = wait_for_driver()
            cmd = lammps_command(path, log, p.ranks, lmp)
            memfile = workdir / "maxrss.txt"
            if os.access(TIME, os.X_OK):
                # each rank under /usr/bin/time: its own peak RSS, not the
                # forking Python's (ru_maxrss survives fork + exec)
                memfile.unlink(missing_ok=True)
                i = cmd.index(str(lmp))
                cmd[i:i] = [TIME, "-a", "-o", str(memfile), "-f", "maxrss_kb %M"]
            rc, stderr, wall, rss, foreign = _run_with_rusage(cmd, workdir, timeout)
            rss_sum = rss * p.ranks
            if memfile.exists():
                kb = [int(x) for x in re.findall(r"maxrss_kb (\d+)", memfile.read_text())]
                if kb:
                    rss, rss_sum = max(kb) * 1024, sum(kb) * 1024
            text = log.read_text() if log.exists() else ""
            if rc != 0 or "ERROR" in text:
                err = [ln for ln in text.splitlines() if "ERROR" in ln] or \
                    stderr.strip().splitlines()[-5:]
                raise LammpsFailed(f"{' '.join(cmd)} failed (status {rc}): "
                                   + " | ".join(err))
            break
        except (LammpsFailed, FileNotFoundError, EnvironmentProblem, subprocess.TimeoutExpired) as exc:
            if attempt == retries:
                raise
            print(f"warning: {exc}; retrying", flush=True)
            time.sleep(5)
    out = parse_log(text)
    runs = out["runs"]
    if len(runs) != 2:
        raise LammpsFailed(f"{p}: expected 2 runs in the log, found {len(runs)}")
    main, diag = runs
    mem = [m.groups() for m in map(_MEMORY_AVG.match, text.splitlines()) if m]
    first, last = main.thermo(0), diag.thermo(-1)
    return dict(loop_time=main.loop_time, cpu_percent=main.cpu_percent,
                nprocs=main.nprocs, nsteps=main.nsteps, natoms=main.natoms,
                sections=main.sections, memory_mb=main.memory_mb,
                memory_avg_mb=float(mem[0][1]) if mem else None,
                rss_bytes=rss, rss_sum_bytes=rss_sum, neighbor_builds=main.neighbor_builds,
                bonds0=first["Bonds"], bonds=last["Bonds"], contacts=last["v_contacts"],
                wall_s=wall, load1=load, foreign=foreign, version=out["version"])


def measure(pts, repeats, workroot, progress=print, timeout=900):
    workroot = Path(workroot)

    def one(p, r):
        i = pts.index(p)
        return run_point(p, workroot / f"p{i:02d}_rep{r}", timeout=timeout)

    return run_interleaved(pts, repeats, one, progress)


# ---------------------------------------------------------------- summary

def summarize(records):
    by = {}
    for rec in records:
        by.setdefault(rec["case"], []).append(rec)
    out = {}
    for p, recs in by.items():
        es = p.natoms * p.steps
        loops = {r["repeat"]: r["loop_time"] for r in recs}
        best = min(recs, key=lambda r: r["loop_time"])
        out[p] = dict(
            min=min(loops.values()) / es, median=statistics.median(loops.values()) / es,
            by_repeat={k: v / es for k, v in loops.items()},
            sections={k: v / es for k, v in best["sections"].items()},
            memory_mb=max(r["memory_mb"] or 0 for r in recs),
            memory_avg_mb=max(r["memory_avg_mb"] or 0 for r in recs),
            rss=max(r["rss_bytes"] for r in recs),
            rss_min=min(r["rss_bytes"] for r in recs),
            rss_sum=max(r["rss_sum_bytes"] for r in recs),
            broken=statistics.median(r["bonds0"] - r["bonds"] for r in recs),
            bonds0=recs[0]["bonds0"],
            contacts=statistics.median(r["contacts"] for r in recs),
            builds=statistics.median(r["neighbor_builds"] or 0 for r in recs),
            cpu=min(r["cpu_percent"] or 0 for r in recs),
            wall=statistics.median(r["wall_s"] for r in recs),
            loop_min=min(loops.values()), load=[r["load1"] for r in recs],
            foreign_best=best["foreign"],
            foreign={r["repeat"]: r["foreign"] for r in recs})
    return out


def _get(summary, n, kind, styles, ranks):
    for p, s in summary.items():
        if (p.n, p.kind, p.styles, p.ranks) == (n, kind, styles, ranks):
            return p, s
    return None, None


def _paired(a, b):
    common = sorted(set(a["by_repeat"]) & set(b["by_repeat"]))
    return statistics.median(a["by_repeat"][r] / b["by_repeat"][r] for r in common)


def _fit(xs, ys):
    """Least-squares a + b x."""
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    return my - b * mx, b


def analyse(summary, sizes, ranks):
    """Ratios, efficiencies and the memory analysis, as a dict."""
    one = ranks[0]
    v = dict(ratio={}, efficiency={}, memory={})
    for kind in ("quiet", "hot"):
        for n in sizes + [HOT_N]:
            for r in ranks:
                _, a = _get(summary, n, kind, "new", r)
                _, b = _get(summary, n, kind, "stock", r)
                if a and b:
                    v["ratio"][(kind, n, r)] = dict(min=a["min"] / b["min"],
                                                    median=a["median"] / b["median"],
                                                    paired=_paired(a, b))
            if len(ranks) > 1:
                r2 = ranks[1]
                for styles in ("new", "stock"):
                    _, a = _get(summary, n, kind, styles, one)
                    _, b = _get(summary, n, kind, styles, r2)
                    if a and b:
                        # per element-step times: T1 / (r T_r) of the loop
                        v["efficiency"][(kind, n, styles)] = dict(
                            min=a["min"] * one / (b["min"] * r2),
                            median=a["median"] * one / (b["median"] * r2))
    for styles in ("new", "stock"):
        rows = []
        for n in sizes:
            _, s = _get(summary, n, "quiet", styles, one)
            if s:
                rows.append((n ** 3, s["rss"], s["memory_mb"] * 2 ** 20))
        if len(rows) >= 2:
            N = [r[0] for r in rows]
            a_rss, b_rss = _fit(N, [r[1] for r in rows])
            a_lmp, b_lmp = _fit(N, [r[2] for r in rows])
            inc_rss = [(rows[i][1] - rows[i - 1][1]) / (rows[i][0] - rows[i - 1][0])
                       for i in range(1, len(rows))]
            inc_lmp = [(rows[i][2] - rows[i - 1][2]) / (rows[i][0] - rows[i - 1][0])
                       for i in range(1, len(rows))]
            # linear: the increments over the upper sizes (where the fixed
            # part no longer dominates) agree, and the fit's residuals are small
            upper = inc_rss[-2:] if len(inc_rss) >= 2 else inc_rss
            spread = (max(upper) - min(upper)) / max(upper) if max(upper) > 0 else float("nan")
            resid = max(abs(r[1] - (a_rss + b_rss * r[0])) / r[1] for r in rows)
            v["memory"][styles] = dict(rows=rows, rss_fit=(a_rss, b_rss),
                                       lmp_fit=(a_lmp, b_lmp), inc_rss=inc_rss,
                                       inc_lmp=inc_lmp, spread=spread, resid=resid,
                                       linear=spread <= LINEAR_TOLERANCE)
    return v


# ---------------------------------------------------------------- report

def _ok(flag):
    return "**met**" if flag else "**missed**"


def _f(x):
    return "?" if x is None else f"{x:.2f}"


def _mb(x):
    return x / 2 ** 20


def report(pts, summary, v, stamp, repeats, command, sizes, ranks, budget):
    one = ranks[0]
    quiet_sizes = sizes
    L = []
    L.append("## Cost and scaling, 1e3 to 1e6 elements (`make bench-scaling`)")
    L.append("")
    sc = Scene()
    nm = sc.numerics()
    L.append(stamp_line(stamp) + f" Command: `{command}`; {repeats} repeats of every "
             "case, interleaved (each repeat runs all cases, alternate repeats in "
             "reverse order, new and stock of one size and rank count side by side). "
             "Times are LAMMPS's \"Loop time\" of the timed run divided by elements x "
             "steps; the tables use the minimum over repeats (the least disturbed run "
             "on a shared machine), with medians and the median of per-repeat paired "
             "ratios alongside.")
    L.append("")
    L.append("**Scene and decks** are those of `make bench-styles` "
             "(`benchmarks.styles.deck`): simple-cubic n^3 blocks, l0 = "
             f"{sc.l0:g} m, m = {sc.m:g} kg, k = {sc.k:g} N/m, lbar = "
             f"{sc.lbar_over_l0:g} l0, tau = {sc.tau:g} s, f = {sc.f:g}, d = "
             f"{sc.d:g} m, eta = {sc.eta:g}; dt = {nm['dt']:.4g} s, skin "
             f"{nm['skin']:.4g} m, ghost cut-off {nm['comm']:.4g} m (the project's "
             "numerics defaults for the reference impact); new = `harmonic/break` + "
             "`hardcore/inelastic`, stock = `harmonic` (K = k/2) + `pair_style zero` "
             "with cut-off d, everything else identical. *quiet*: random "
             f"displacements up to {sc.displace_over_l0:g} l0, at rest (no break, no "
             f"contact: checked, see the table); *hot*: r.m.s. {sc.sigma:g} m/s per "
             "component, bonds break and contacts form. Steps per size: "
             f"about {budget:.0e} element-steps per run (" + ", ".join(
                 f"{n}^3: {steps_for(n, budget, min(p.steps for p in pts))}"
                 for n in quiet_sizes) + ").")
    L.append("")
    # ---- time table
    L.append("**Time per element-step** (s; quiet scene unless marked). \"Other work\" "
             "is the machine's busy CPU time during the fastest repeat less the run's "
             "own, per second of wall time: the cores other jobs took (of "
             f"{os.cpu_count()}).")
    L.append("")
    L.append("| elements | steps | ranks | new (min) | stock (min) | new / stock (min) | "
             "(median) | (paired) | new median | stock median | % CPU new / stock | "
             "other work, cores (new / stock) | bonds broken | contacts |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for kind in ("quiet", "hot"):
        for n in (quiet_sizes if kind == "quiet" else [HOT_N]):
            for r in ranks:
                pa, a = _get(summary, n, kind, "new", r)
                pb, b = _get(summary, n, kind, "stock", r)
                if not (a and b):
                    continue
                rr = v["ratio"][(kind, n, r)]
                tag = "" if kind == "quiet" else " (**hot**)"
                L.append(f"| {n}^3 = {n ** 3:,}{tag} | {pa.steps} | {r} | {a['min']:.3g} | "
                         f"{b['min']:.3g} | **{rr['min']:.2f}** | {rr['median']:.2f} | "
                         f"{rr['paired']:.2f} | {a['median']:.3g} | {b['median']:.3g} | "
                         f"{a['cpu']:.0f} / {b['cpu']:.0f} | {_f(a['foreign_best'])} / "
                         f"{_f(b['foreign_best'])} | {a['broken']:,.0f} | "
                         f"{a['contacts']:,.0f} |")
    L.append("")
    # ---- efficiency
    if len(ranks) > 1:
        r2 = ranks[1]
        L.append(f"**{r2}-rank parallel efficiency** T1 / ({r2} T{r2}) (per element-step "
                 "times; from the minima, medians in brackets):")
        L.append("")
        L.append("| elements | scene | new | stock |")
        L.append("|---|---|---|---|")
        for kind in ("quiet", "hot"):
            for n in (quiet_sizes if kind == "quiet" else [HOT_N]):
                en = v["efficiency"].get((kind, n, "new"))
                es = v["efficiency"].get((kind, n, "stock"))
                if en and es:
                    L.append(f"| {n ** 3:,} | {kind} | {100 * en['min']:.0f} % "
                             f"({100 * en['median']:.0f} %) | {100 * es['min']:.0f} % "
                             f"({100 * es['median']:.0f} %) |")
        L.append("")
    # ---- memory
    L.append(f"**Memory** (quiet, {one} rank unless stated; peak RSS = largest rank's "
             "`/usr/bin/time` maximum resident set over the whole run, start-up and "
             "set-up included, LAMMPS = \"Per MPI rank memory "
             "allocation\", max over ranks, of the timed run):")
    L.append("")
    L.append("| elements | ranks | styles | LAMMPS (MB) | LAMMPS bytes/element | "
             "peak RSS (MB) | RSS bytes/element | RSS increment from the previous size "
             "(bytes/added element) | RSS all ranks (MB) | all ranks bytes/element |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in ranks:
        for styles in ("new", "stock"):
            prev = None
            for n in quiet_sizes:
                _, s = _get(summary, n, "quiet", styles, r)
                if not s:
                    continue
                N = n ** 3
                lm = s["memory_mb"] * 2 ** 20
                inc = (f"{(s['rss'] - prev[1]) / (N - prev[0]):.0f}" if prev else "")
                L.append(f"| {N:,} | {r} | {styles} | {s['memory_mb']:.1f} | "
                         f"{lm / N:,.0f} | {_mb(s['rss']):.1f} | {s['rss'] / N:,.0f} | "
                         f"{inc} | {_mb(s['rss_sum']):.1f} | {s['rss_sum'] / N:,.0f} |")
                prev = (N, s["rss"])
    L.append("")
    # ---- section breakdown
    big = max(quiet_sizes)
    L.append(f"**Where the time goes** (s per element-step by LAMMPS timer section, "
             f"quiet, fastest repeat):")
    L.append("")
    names = ["Pair", "Bond", "Neigh", "Comm", "Modify", "Output", "Other"]
    cols = [(n, styles, r) for n in quiet_sizes for r in ranks for styles in ("new", "stock")]
    cols = [c for c in cols if _get(summary, c[0], "quiet", c[1], c[2])[1]]
    L.append("| section | " + " | ".join(f"{n}^3 {st} {r}r" for n, st, r in cols) + " |")
    L.append("|---|" + "---|" * len(cols))
    for name in names:
        L.append(f"| {name} | " + " | ".join(
            f"{_get(summary, n, 'quiet', st, r)[1]['sections'].get(name, 0.0):.2e}"
            for n, st, r in cols) + " |")
    L.append("| **loop** | " + " | ".join(
        f"{_get(summary, n, 'quiet', st, r)[1]['min']:.2e}" for n, st, r in cols) + " |")
    L.append("")
    # ---- targets
    L.append("**Against the targets** (issue 5 item 2):")
    L.append("")
    rq = {(n, r): v["ratio"][("quiet", n, r)] for n in quiet_sizes for r in ranks
          if ("quiet", n, r) in v["ratio"]}
    for r in ranks:
        rs = {n: rq[(n, r)] for n in quiet_sizes if (n, r) in rq}
        if not rs:
            continue
        worst = max(max(x["min"], x["paired"]) for x in rs.values())
        busy = [_get(summary, n, "quiet", st, r)[1]["foreign_best"]
                for n in rs for st in ("new", "stock")]
        busy = max((b for b in busy if b is not None), default=0.0)
        L.append(f"* new / stock per element-step, quiet, {r} rank{'s' if r > 1 else ''}: "
                 + ", ".join(f"{rs[n]['min']:.2f}x (paired {rs[n]['paired']:.2f}x) at "
                             f"{n ** 3:,}" for n in rs)
                 + f"; target <= {TARGET_RATIO}x at every size (the larger of the two "
                 f"estimates): {_ok(worst <= TARGET_RATIO)}"
                 + (f" (other jobs took up to {busy:.2f} cores during the fastest "
                    "repeats: with a rank sharing a core, the 2-rank ratios measure "
                    "contention more than the styles; the 1-rank ratios are the "
                    "reliable ones)" if r > 1 and busy > 0.25 else "") + ".")
    if ("hot", HOT_N, one) in v["ratio"]:
        L.append(f"* hot scene at {HOT_N ** 3:,}: new / stock " + ", ".join(
            f"{v['ratio'][('hot', HOT_N, r)]['min']:.2f}x ({r}r)" for r in ranks
            if ("hot", HOT_N, r) in v["ratio"]) + " (breaks and contacts cost extra; "
            "not the target's scene).")
    if len(ranks) > 1:
        eff = {n: v["efficiency"][("quiet", n, "new")] for n in quiet_sizes
               if n ** 3 >= EFFICIENCY_FROM and ("quiet", n, "new") in v["efficiency"]}
        effs = {n: v["efficiency"][("quiet", n, "stock")] for n in eff}
        if eff:
            lo = min(e["min"] for e in eff.values())
            busy = [_get(summary, n, "quiet", st, ranks[1])[1]["foreign_best"]
                    for n in eff for st in ("new", "stock")]
            busy = [b for b in busy if b is not None]
            L.append(f"* {ranks[1]}-rank parallel efficiency of the new styles from 1e5 "
                     "elements up: " + ", ".join(
                         f"{100 * eff[n]['min']:.0f} % at {n ** 3:,} (stock "
                         f"{100 * effs[n]['min']:.0f} %)" for n in eff)
                     + f"; target >= {100 * TARGET_EFFICIENCY:.0f} %: "
                     f"{_ok(lo >= TARGET_EFFICIENCY)}.")
            if busy and max(busy) > 0.25:
                L.append(f"  **Caution:** other jobs took up to {max(busy):.2f} cores during "
                         f"even the fastest {ranks[1]}-rank repeats, so on this "
                         f"{os.cpu_count()}-core machine a rank shared its core and the "
                         "efficiencies above are lower bounds set by the machine, not the "
                         "code's; the new/stock ratio at equal ranks and the stock "
                         "efficiency alongside are the fair comparison.")
    for styles in ("new", "stock"):
        m = v["memory"].get(styles)
        if not m:
            continue
        a, b = m["rss_fit"]
        al, bl = m["lmp_fit"]
        L.append(f"* memory, {styles}: peak RSS = {_mb(a):.1f} MB + {b:,.0f} bytes x N "
                 f"(largest residual {100 * m['resid']:.1f} %); increments "
                 + ", ".join(f"{x:,.0f}" for x in m["inc_rss"])
                 + f" bytes per added element (upper two differ by "
                 f"{100 * m['spread']:.0f} %); LAMMPS's own count {bl:,.0f} bytes x N + "
                 f"{_mb(al):.1f} MB. Linear in elements (upper increments within "
                 f"{100 * LINEAR_TOLERANCE:.0f} %): {_ok(m['linear'])}.")
    if "new" in v["memory"] and "stock" in v["memory"]:
        bn, bs = v["memory"]["new"]["rss_fit"][1], v["memory"]["stock"]["rss_fit"][1]
        if bs > 0:
            L.append(f"* new / stock memory per element (slopes of RSS): {bn / bs:.2f}x.")
    _, s1 = _get(summary, big, "quiet", "new", one)
    _, t1 = _get(summary, big, "quiet", "stock", one)
    if s1 and t1:
        L.append(f"* at {big ** 3:,} elements on {one} rank: new {s1['min']:.3g} s, stock "
                 f"{t1['min']:.3g} s per element-step; the source quotes "
                 f"{SOURCE_S_PER_ELEMENT_STEP:g} s (Pentium 166 MHz), "
                 f"{SOURCE_S_PER_ELEMENT_STEP / s1['min']:,.0f} times the new styles' "
                 "time here.")
    loads = [x for s in summary.values() for x in s["load"]]
    L.append(f"* load average (1 min) at the start of the runs: {min(loads):.1f} to "
             f"{max(loads):.1f}; the machine is shared, so on 2 ranks a rank can lose its "
             "core to other work (\"% CPU\" below 100 in the table shows it).")
    L.append("")
    L.append("Time per element-step of every repeat (s), with the cores other work "
             "took during it in brackets:")
    L.append("")
    L.append("| case | " + " | ".join(f"#{i + 1}" for i in range(repeats)) + " |")
    L.append("|---|" + "---|" * repeats)
    for p in pts:
        s = summary[p]
        L.append(f"| {p} | " + " | ".join(
            f"{s['by_repeat'].get(i, float('nan')):.3g} ({_f(s['foreign'].get(i))})"
            for i in range(repeats)) + " |")
    return "\n".join(L) + "\n"



def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.scaling", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/benchmarks.md",
                    help="markdown file whose scaling section is (re)written")
    ap.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)),
                    help="block edges (10,22,46,100)")
    ap.add_argument("--ranks", default="1,2", help="MPI rank counts, first is the base")
    ap.add_argument("--budget", type=float, default=DEFAULT_BUDGET,
                    help="element-steps per run (5e7)")
    ap.add_argument("--min-steps", type=int, default=100, help="fewest steps per run (100)")
    ap.add_argument("--repeats", type=int, default=4, help="repeats of every case (4)")
    ap.add_argument("--no-hot", action="store_true", help="skip the hot scene at 46^3")
    ap.add_argument("--workdir", help="keep the run directories here (default: a "
                    "temporary directory, removed at the end)")
    ap.add_argument("--json", default="results/bench-scaling/records.json",
                    help="write the raw run records here (results/bench-scaling/"
                    "records.json; '' for none)")
    ap.add_argument("--from-json", help="re-render the report from records written by "
                    "--json instead of running")
    ap.add_argument("--quick", action="store_true",
                    help="sizes 6,10, 2e5 element-steps, 1 repeat, no hot (a check)")
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.budget, a.repeats, a.no_hot, a.min_steps = "6,10", 2e5, 1, True, 20
    sizes = [int(x) for x in a.sizes.split(",")]
    ranks = tuple(int(x) for x in a.ranks.split(","))
    pts = points(sizes, ranks, a.budget, a.min_steps, hot=not a.no_hot)
    command = "python -m benchmarks.scaling " + " ".join(argv if argv is not None
                                                         else sys.argv[1:])
    print(f"bench-scaling: {len(pts)} cases x {a.repeats} repeats: "
          + ", ".join(str(p) for p in pts), flush=True)
    if a.from_json:
        data = json.loads(Path(a.from_json).read_text())
        records = [dict(r, case=Point(**r["case"])) for r in data["records"]]
        stamp, a.repeats = data["stamp"], data["repeats"]
        command = data["command"]
        sizes, ranks, a.budget = data["sizes"], tuple(data["ranks"]), data["budget"]
        pts = [Point(**c) for c in data["points"]]
    else:
        load0 = loadavg()
        if a.workdir:
            records = measure(pts, a.repeats, Path(a.workdir))
        else:
            with tempfile.TemporaryDirectory(prefix="bench-scaling-") as tmp:
                records = measure(pts, a.repeats, Path(tmp))
        stamp = machine_stamp(records[0]["version"])
        stamp["load"] = f"{load0} at the start, {loadavg()} at the end"
        if a.json:
            jp = Path(a.json)
            jp.parent.mkdir(parents=True, exist_ok=True)
            raw = [dict(r, case=asdict(r["case"])) for r in records]
            jp.write_text(json.dumps(dict(stamp=stamp, command=command, repeats=a.repeats,
                                          sizes=sizes, ranks=ranks, budget=a.budget,
                                          points=[asdict(p) for p in pts], records=raw),
                                     indent=1, default=str))
    bad = [r for r in records if r["case"].kind == "quiet"
           and (r["bonds"] != r["bonds0"] or r["contacts"] > 0)]
    if bad:
        print(f"warning: the quiet scene broke bonds or formed contacts in {len(bad)} "
              "runs", file=sys.stderr)
    summary = summarize(records)
    v = analyse(summary, sizes, ranks)
    text = report(pts, summary, v, stamp, a.repeats, command, sizes, ranks, a.budget)
    out = Path(a.out)
    if not out.is_absolute():
        out = Path.cwd() / out
    replace_section(out, SECTION, text)
    print(text)
    print(f"wrote section {SECTION!r} of {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
