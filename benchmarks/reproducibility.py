"""Where a LAMMPS run of one data file is bit-identical, and where not.

The reference case (its ``system.data`` is the same bytes on every machine,
workflow/reproducible.py) run to its settled end, as a baseline and as
variants that a user meets: the same run again; the same binary with
glibc's other libm variants (``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``,
what a CPU without FMA selects); 2 ranks instead of 1; ``newton off``
instead of on; and a run killed after its first checkpoint and resumed
from it. Each is compared with the baseline: the last snapshot bit for bit,
the first break that differs, and the catalog's statistics beside the
spread of an ensemble of perturbed members run in the same measurement
(docs/reproducibility.md renders the record).
"""
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

from rundir import RunDir
from rundir import files

from .common import PAPER, REPO, lammps_version_of, loadavg, machine_stamp

NAME = "reproducibility"
HELP = "where a run of one data file is bit-identical and where not (make bench-reproducibility)"
STATISTICS = ("n_fragments", "largest_fraction", "kinetic_energy_ratio_final", "bonds_broken")
NO_FMA = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"}


def add_arguments(ap):
    ap.add_argument("--members", type=int, default=8,
                    help="ensemble members for the spread (default 8)")
    ap.add_argument("--quick", action="store_true", help="4 members (a check, not a measurement)")


def _workflow(*args, env=None):
    proc = subprocess.run([sys.executable, "-m", "workflow", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, env=dict(os.environ, **(env or {})))
    if proc.returncode != 0:
        raise RuntimeError(f"workflow {' '.join(map(str, args))}: {proc.stderr[-1500:]}")
    return proc


def _last_frame(run_dir):
    """``(step, positions, velocities)`` of the last snapshot, by atom id
    (rundir.formats.read_atom_dump: the text parsed to doubles exactly)."""
    traj = RunDir(run_dir).atom_dump()
    return (int(traj.steps[-1]),) + tuple(traj.frame(traj.n_frames - 1))


def _breaks(run_dir):
    return RunDir(run_dir).breaks()[["step", "id1", "id2"]].to_numpy().tolist()


def _compare(run_dir, base_dir):
    """What of ``run_dir`` is the same as ``base_dir``'s."""
    step, x, v = _last_frame(run_dir)
    base_step, base_x, base_v = _last_frame(base_dir)
    a, b = _breaks(run_dir), _breaks(base_dir)
    first = next((i for i, (p, q) in enumerate(zip(a, b)) if p != q), None)
    if first is None and len(a) != len(b):
        first = min(len(a), len(b))
    same_end = step == base_step and x.shape == base_x.shape
    out = dict(identical=same_end and np.array_equal(x, base_x) and np.array_equal(v, base_v)
               and a == b,
               last_step=step, base_last_step=base_step, breaks=len(a),
               first_different_break=first,
               first_different_break_step=(int((a if first < len(a) else b)[first][0])
                                           if first is not None else None))
    if same_end:
        out["max_position_difference_m"] = float(np.max(np.abs(x - base_x)))
    summary = RunDir(run_dir).summary()
    out["statistics"] = {k: getattr(summary, k) for k in STATISTICS}
    return out


def _resumed(scene, workdir):
    """A run as if killed after the older of the two checkpoints it keeps
    (the later one and the final restart gone, run.json saying killed),
    resumed from it."""
    from rundir.atomic import atomic_write_json
    from rundir.state import read_state
    out = workdir / "resumed"
    _workflow("run", scene, "--out", out, "--np", 1, "--force", "--no-analysis")
    info = read_state(out)
    kept = sorted(int(n.split(".")[1]) for n in os.listdir(out) if n.startswith("checkpoint."))
    (out / files.FINAL_RESTART).unlink(missing_ok=True)
    for step in kept[1:]:
        (out / f"checkpoint.{step}.restart").unlink()
    atomic_write_json(out / files.RUN_JSON, dict(info, state="killed", detail="killed by the benchmark"))
    _workflow("resume", out, "--np", 1, "--no-figures")
    return out, kept[0]


def measure(args, workdir, command):
    """The record of ``python -m benchmarks reproducibility``."""
    load = loadavg()
    t0 = time.perf_counter()
    workdir = Path(workdir)
    scene = PAPER
    runs = {}

    def run(name, np_=1, env=None, newton="on"):
        out = workdir / name
        if newton == "on":
            _workflow("run", scene, "--out", out, "--np", np_, "--force", "--no-figures", env=env)
        else:
            from workflow.rundir import generate
            from analysis import run_analysis
            from .common import run_generated
            gen = generate(scene, out, force=True)
            run_generated(gen, np_, extra_vars={"newton": "off"})
            run_analysis(out, figures=False)
        print(f"reproducibility: {name} done ({time.perf_counter() - t0:.0f} s)", flush=True)
        return out

    base = run("baseline")
    variants = {
        "the same run again": run("again"),
        "glibc libm without FMA/AVX2 (GLIBC_TUNABLES)": run("no_fma", env=NO_FMA),
        "2 ranks": run("ranks2", np_=2),
        "newton off": run("newton_off", newton="off"),
    }
    resumed, checkpoint = _resumed(scene, workdir)
    variants[f"killed, resumed from its checkpoint at step {checkpoint}"] = resumed
    for name, out in variants.items():
        runs[name] = _compare(out, base)
    members = 4 if args.quick else args.members
    ens = workdir / "ensemble"
    _workflow("ensemble", scene, "--members", members, "--out", ens, "--force")
    import pandas as pd
    df = pd.read_csv(ens / "members.csv")
    spread = {k: dict(mean=float(df[k].mean()), std=float(df[k].std(ddof=1)))
              for k in STATISTICS if k in df}
    base_summary = RunDir(base).summary()
    return dict(benchmark=NAME, command=command, quick=bool(args.quick), members=members,
                stamp=machine_stamp(lammps_version_of(base), load=load), wall_s=time.perf_counter() - t0,
                baseline={k: getattr(base_summary, k) for k in STATISTICS}, variants=runs,
                ensemble=spread)


def _stat(x):
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def section(rec, out_dir=None):
    """The section of docs/benchmarks.md rendered from the record."""
    from .common import stamp_line
    spread = rec["ensemble"]
    lines = [
        "## Reproducibility of a run",
        "",
        f"`{rec['command']}` ({rec['wall_s']:.0f} s). The reference case, one data file "
        "(the same bytes on every machine), run to its settled end as a baseline on 1 rank "
        "and as each variant below; docs/reproducibility.md says what follows.",
        "",
        "| variant | bit-identical | first break that differs (index, step) | "
        "largest position difference at the end | "
        + " | ".join(STATISTICS) + " |",
        "|---|---|---|---|" + "---|" * len(STATISTICS),
        "| baseline | | | | " + " | ".join(_stat(rec["baseline"][k]) for k in STATISTICS) + " |",
    ]
    for name, v in rec["variants"].items():
        first = ("none" if v["first_different_break"] is None
                 else f"{v['first_different_break']} of {v['breaks']}, step "
                      f"{v['first_different_break_step']}")
        diff = v.get("max_position_difference_m")
        lines.append(f"| {name} | {'yes' if v['identical'] else 'no'} | {first} | "
                     + ("0" if diff == 0 else f"{diff:.3g} m" if diff is not None
                        else f"other end step ({v['last_step']})")
                     + " | " + " | ".join(_stat(v["statistics"][k]) for k in STATISTICS) + " |")
    lines.append(f"| ensemble of {rec['members']} perturbed members: mean ± std | | | | "
                 + " | ".join(f"{spread[k]['mean']:.4g} ± {spread[k]['std']:.2g}"
                              if k in spread else "" for k in STATISTICS) + " |")
    lines += ["", stamp_line(rec["stamp"])]
    if rec.get("quick"):
        lines += ["", "**A `--quick` check, not a measurement.**"]
    return "\n".join(lines) + "\n"
