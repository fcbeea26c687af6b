"""``make bench-sorting``: LAMMPS's spatial sorting of atoms, on or off.

    python -m benchmarks.sorting --out docs/benchmarks.md

Issue 9 item 5. LAMMPS sorts atoms by default every 1000 steps into bins of
half the neighbour cut-off spanning the whole box. With shrink-wrapped
boundaries the box follows the fastest fragment, so the number of bins
grows with the cube of the time: sorting costs more and more memory and
time, and a body placed far away fails at once ("Too many atom sorting
bins"). The deck therefore turns sorting off (``atom_modify sort 0 0.0``).
Measured here, through the workflow (``generate`` and ``run_lammps``), on
the reference case (``inputs/paper_test_case.toml``, auto-stop off):

* the whole run (2e-3 s), sorting off and LAMMPS's default: loop time per
  step and peak memory;
* a run to 10x the reference duration with sorting off: the cost per step
  in each tenth of the run (it must stay flat), and the same with
  LAMMPS's default for as long as ``--wall-limit`` allows;
* a projectile placed 100 m from the target along each axis
  (``placement = 'given'``).

Cost per step per window comes from the thermo table's ``CPU`` column in
``log.lammps``; peak memory is the largest ``VmHWM`` of the ranks, sampled
while they run.
"""
import argparse
import copy
import io
from pathlib import Path
import re
import tempfile
import threading
import time
import tomllib

from .common import loadavg, machine_stamp, replace_section, stamp_line

SECTION = "sorting"
REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "inputs" / "paper_test_case.toml"
LAMMPS_DEFAULT_SORT = 1000   # steps; atom_modify's default


def _scene(duration_factor=1.0, far=False):
    with open(SCENE, "rb") as fh:
        data = tomllib.load(fh)
    data = copy.deepcopy(data)
    data["numerics"]["duration"] *= duration_factor
    data["numerics"]["auto_stop"] = False
    data["output"]["snapshot_interval"] = data["numerics"]["duration"] / 4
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
    return data


def _peak_memory(run_dir, stop, peak):
    deck = str(Path(run_dir).resolve() / "impact.in")
    while not stop.is_set():
        for proc in Path("/proc").glob("[0-9]*"):
            try:
                if deck.encode() not in (proc / "cmdline").read_bytes().split(b"\0"):
                    continue
                for line in (proc / "status").read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        peak[0] = max(peak[0], int(line.split()[1]) * 1024)
            except OSError:
                continue
        stop.wait(0.5)


def _windows(log, nwin=10):
    """Loop time per step in ``nwin`` windows of the thermo table."""
    rows, header = [], None
    for line in Path(log).read_text(errors="replace").splitlines():
        words = line.split()
        if words[:2] == ["Step", "Time"]:
            header = words
            continue
        if header and words and words[0] == "Loop":
            header = None
        elif header and len(words) == len(header):
            try:
                rows.append((int(words[0]), float(words[header.index("CPU")])))
            except ValueError:
                pass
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


def measure(name, data, sort_every, wall_limit, work):
    """One run; returns a dict of what it measured."""
    from workflow.rundir import generate
    from workflow.runner import run_lammps
    from workflow.runstate import read_state

    out = Path(work) / name
    gen = generate(data, out, force=True)
    num = gen.numerics
    stop, peak = threading.Event(), [0]
    watcher = threading.Thread(target=_peak_memory, args=(out, stop, peak), daemon=True)
    watcher.start()
    log = io.StringIO()
    t0 = time.perf_counter()
    timer = threading.Timer(wall_limit, lambda: (out / "STOP").touch())
    timer.start()
    try:
        status = run_lammps(out, 1, num.nsteps, num.dt, stream=log,
                            extra_vars={"sort_every": sort_every})
    finally:
        timer.cancel()
        stop.set()
        watcher.join()
    wall = time.perf_counter() - t0
    info = read_state(out)
    loop = None
    m = re.findall(r"Loop time of (\S+) on \d+ procs for (\d+) steps",
                   (out / "log.lammps").read_text(errors="replace"))
    if m:
        loop = float(m[0][0]) / max(int(m[0][1]), 1)
    error = next((ln for ln in (out / "log.lammps").read_text(errors="replace").splitlines()
                  if ln.startswith("ERROR")), None)
    return dict(name=name, sort_every=sort_every, elements=gen.derived["system"]["atoms"],
                lammps=info.get("lammps_version"),
                nsteps=num.nsteps, steps=info.get("steps"), state=info["state"],
                exit_status=int(status), wall_s=wall, loop_s_per_step=loop,
                windows=_windows(out / "log.lammps"), peak_bytes=peak[0], error=error,
                stopped_by_wall_limit=info.get("signal") is not None
                or "INTERRUPTED" in (info.get("detail") or ""))


def render(results, stamp):
    by = {r["name"]: r for r in results}
    lines = ["## Atom sorting (`make bench-sorting`)", "",
             stamp_line(stamp), "",
             "LAMMPS sorts atoms every 1000 steps by default into bins spanning the whole "
             "shrink-wrapped box; the deck turns sorting off (`atom_modify sort 0 0.0`). "
             "The reference case (527 elements) through the workflow, 1 rank; cost per step "
             "from the thermo table's CPU column, peak memory the largest resident set of the "
             "ranks.", "",
             "| run | sorting | steps done | state | loop time / step | peak memory | note |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        per = f"{r['loop_s_per_step'] * 1e6:.1f} us" if r["loop_s_per_step"] else "-"
        note = r["error"] or ("stopped at the wall limit" if r["stopped_by_wall_limit"] else "")
        lines.append(f"| {r['name']} | {'every %d' % r['sort_every'] if r['sort_every'] else 'off'} "
                     f"| {r['steps']:,} of {r['nsteps']:,} | {r['state']} | {per} | "
                     f"{r['peak_bytes'] / 2**20:.0f} MiB | {note[:90]} |")
    lines += ["", "Cost per step in each tenth of the run (us/step):", ""]
    for name in ("10x reference", "10x reference, LAMMPS default"):
        r = by.get(name)
        if r and r["windows"]:
            lines.append(f"- {name}: " + ", ".join(f"{c * 1e6:.1f}" for c, _ in r["windows"])
                         + f" (last/first {r['windows'][-1][0] / r['windows'][0][0]:.2f})")
    off, on = by.get("reference"), by.get("reference, LAMMPS default")
    if off and on and off["loop_s_per_step"] and on["loop_s_per_step"]:
        lines += ["", f"Over the reference duration sorting costs "
                  f"{on['loop_s_per_step'] / off['loop_s_per_step']:.2f}x the loop time of no "
                  "sorting (at 527 elements the whole system fits in cache either way)."]
    long_off, long_on = by.get("10x reference"), by.get("10x reference, LAMMPS default")
    if long_off and long_on and long_off["windows"] and long_on["windows"]:
        lines.append(f"Over 10x the duration the cost per step without sorting stays flat "
                     f"(last tenth / first {long_off['windows'][-1][0] / long_off['windows'][0][0]:.2f}); "
                     f"with LAMMPS's default it grows {long_on['windows'][-1][0] / long_on['windows'][0][0]:.0f}x "
                     f"by step {long_on['windows'][-1][1]:,} and the memory to "
                     f"{long_on['peak_bytes'] / 2**20:.0f} MiB, as the sort bins fill the growing box.")
    far = by.get("body 100 m away, LAMMPS default")
    if far:
        lines.append("A body 100 m away with LAMMPS's default: "
                     + (f"`{far['error']}`." if far["error"] else f"{far['state']}."))
    lines.append("Sorting stays off: on a short run it changes the loop time by a few percent "
                 "either way, on long ones its cost has no bound.")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sorting", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/benchmarks.md")
    ap.add_argument("--wall-limit", type=float, default=240.0,
                    help="seconds each run may take before it is stopped (240)")
    args = ap.parse_args(argv)
    cases = [("reference", _scene(), 0), ("reference, LAMMPS default", _scene(), LAMMPS_DEFAULT_SORT),
             ("10x reference", _scene(10), 0),
             ("10x reference, LAMMPS default", _scene(10), LAMMPS_DEFAULT_SORT),
             ("body 100 m away", _scene(far=True), 0),
             ("body 100 m away, LAMMPS default", _scene(far=True), LAMMPS_DEFAULT_SORT)]
    results = []
    with tempfile.TemporaryDirectory(prefix="bench-sorting-") as work:
        for name, data, sort_every in cases:
            print(f"sorting: {name} ...", flush=True)
            r = measure(name.replace(",", "").replace(" ", "_"), data, sort_every,
                        args.wall_limit, work)
            r["name"] = name
            print(f"  {r['state']}, {r['steps']} of {r['nsteps']} steps, {r['wall_s']:.1f} s, "
                  f"peak {r['peak_bytes'] / 2**20:.0f} MiB {r['error'] or ''}", flush=True)
            results.append(r)
    stamp = dict(machine_stamp(results[0].get("lammps")), load=loadavg())
    replace_section(args.out, SECTION, render(results, stamp))
    print(f"wrote section {SECTION} of {args.out}")


if __name__ == "__main__":
    main()
