"""Small ensembles of the accuracy scenes at any numerics, to look before a
benchmark measures (``python -m benchmarks.probe``): not a measurement that
docs/benchmarks.md renders.

    python -m benchmarks.probe --scene fine --members 2 \\
        contact_method=spring,contact_overlap=0.00625,contact_w0_dt=0.05 \\
        contact_method=subcycle,contact_overlap=0.00625,contact_w0_dt=0.05

Each CASE is comma-separated ``[numerics]`` keys of the scene; members
differ as in ``make bench-hardcore`` (perturbation 1e-6 l0, seeds 1000 +
member), run on one rank, ``--workers`` at a time, interleaved. Prints each
ensemble's mean fragment count, largest fraction, final KE ratio and loop
time with their standard errors, and writes them to
``results/bench-quick/probe.json``.
"""
import argparse
from pathlib import Path
import sys
import tempfile

import numpy as np

from .accuracy import ensemble_runs, impact_scene, with_numerics
from .common import QUICK, machine_stamp, write_record

SCENES = {"paper": 1, "fine": 2}
#: [numerics] keys whose values are text
TEXT_KEYS = {"contact_method", "neighbor_style"}


def parse_case(text):
    """``key=value,key=value`` as numerics overrides (numbers but for TEXT_KEYS)."""
    out = {}
    for item in filter(None, text.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"probe: {item!r} in {text!r} is not key=value")
        out[key] = value if key in TEXT_KEYS else float(value)
    return out


def summary(runs):
    """Mean and standard error of each statistic over an ensemble's members."""
    out = {}
    for key in ("n_fragments", "largest_fraction", "ke_ratio", "loop_time"):
        values = np.array([r[key] for r in runs], float)
        se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else float("nan")
        out[key] = dict(mean=float(values.mean()), se=float(se))
    out["members"] = len(runs)
    out["nsteps"] = runs[0]["nsteps"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.probe", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="+", metavar="CASE", help="key=value,... numerics overrides")
    ap.add_argument("--scene", choices=sorted(SCENES), default="paper",
                    help="paper (the reference case) or fine (the 2x finer lattice)")
    ap.add_argument("--members", type=int, default=2, help="members per ensemble (2)")
    ap.add_argument("--workers", type=int, default=2, help="one-rank members run at once (2)")
    ap.add_argument("--out", type=Path, default=QUICK / "probe.json", help="the record written")
    args = ap.parse_args(argv)
    base = impact_scene(SCENES[args.scene])
    cases = [(c, with_numerics(base, **parse_case(c))) for c in args.cases]
    with tempfile.TemporaryDirectory(prefix="probe-") as tmp:
        runs = ensemble_runs(cases, args.members, Path(tmp), workers=args.workers)
    results = {name: summary(rs) for name, rs in runs.items()}
    for name, s in results.items():
        print(f"{name}: {s['members']} members, {s['nsteps']} steps: "
              + ", ".join(f"{k} {s[k]['mean']:.4g} ± {s[k]['se']:.2g}"
                          for k in ("n_fragments", "largest_fraction", "ke_ratio", "loop_time")))
    write_record(args.out, dict(benchmark="probe", scene=args.scene, stamp=machine_stamp(),
                                results=results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
