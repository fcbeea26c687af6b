"""``python -m analysis DIR [--pictures]``: rebuild the outputs of one run."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis",
        description="Rebuild fragments.csv, summary.json, checks.json, the figures and the sheet "
                    "(and with --pictures the snapshots and the movie) of one run directory.",
    )
    parser.add_argument("run_dir", help="run directory (dump.atoms, dump.bonds, thermo.txt, ...)")
    parser.add_argument("--pictures", action="store_true",
                        help="also render snapshots.png and impact.gif (slower)")
    parser.add_argument("--small-fraction", type=float, default=0.1,
                        help="fragments lighter than this fraction of the total mass are fitted "
                             "by the power law (default 0.1)")
    args = parser.parse_args(argv)

    from .io import RunFileError
    from .pipeline import run_analysis

    try:
        s = run_analysis(args.run_dir, pictures=args.pictures, small_fraction=args.small_fraction)
    except (FileNotFoundError, RunFileError) as exc:
        print(f"analysis: error: {exc}", file=sys.stderr)
        return 2
    pl = s["mass_power_law"]
    fit = (f"N(>=m) ~ m^-{pl['exponent']:.2f}+/-{pl['uncertainty']:.2f}"
           if pl["exponent"] is not None else "no power-law fit")
    print(f"{args.run_dir}: {s['n_fragments']} fragments of {s['n_elements']} elements, "
          f"largest {s['largest_fraction']:.3f}, median speed {s['median_speed_m_s']:.3g} m/s, {fit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
