"""Command line: ``python -m workflow run|generate SCENE.toml --out DIR``."""
import argparse
import importlib
import sys

from .errors import SceneError


def _analyse(run_dir, pictures=False, stream=sys.stdout):
    """Call ``analysis.run_analysis(run_dir, pictures)`` if the analysis
    package has it; return 0 on success or absence, 1 if it failed."""
    try:
        analysis = importlib.import_module("analysis")
        run_analysis = analysis.run_analysis
    except (ImportError, AttributeError) as exc:
        print(f"analysis skipped: analysis.run_analysis is not available ({exc})",
              file=stream)
        return 0
    print(f"analysis: analysis.run_analysis({str(run_dir)!r}, pictures={pictures})",
          file=stream, flush=True)
    try:
        run_analysis(run_dir, pictures=pictures)
    except Exception as exc:  # report, keep the run's files
        print(f"analysis failed: {type(exc).__name__}: {exc}", file=stream)
        return 1
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m workflow",
        description="Lattice-spring impact simulations from a scene file.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("generate", "write the run directory, do not run"),
                       ("run", "generate, run LAMMPS under mpirun, analyse")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("scene", help="scene file (TOML), see inputs/README.md")
        p.add_argument("--out", required=True, help="run directory")
        p.add_argument("--force", action="store_true",
                       help="replace the run files of an existing run in --out")
        if name == "run":
            p.add_argument("--np", type=int, default=1, help="MPI ranks (default 1)")
            p.add_argument("--progress", type=float, default=10.0,
                           help="seconds between progress lines (default 10)")
            p.add_argument("--no-analysis", action="store_true",
                           help="do not call analysis.run_analysis afterwards")
            p.add_argument("--pictures", action="store_true",
                           help="also render snapshots and the movie of the impact")
    args = parser.parse_args(argv)

    from .rundir import generate
    try:
        if args.command == "run":
            if args.np < 1:
                raise SceneError(f"--np = {args.np}: must be >= 1")
            from .runner import find_driver
            driver = find_driver()
        gen = generate(args.scene, args.out, force=args.force)
    except (SceneError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    num = gen.numerics
    for w in num.warnings:
        print(f"warning: {w}", file=sys.stderr)
    d = gen.derived["system"]
    print(f"generated {gen.out}: {d['atoms']} elements, {d['bonds']} bonds, "
          f"dt = {num.dt:.4g} s, {num.nsteps} steps ({num.duration:.4g} s)")
    if args.command == "generate":
        return 0
    from .runner import run_lammps
    status = run_lammps(gen.out, args.np, num.nsteps, num.dt,
                        seed=gen.scene.numerics.seed, progress_every=args.progress,
                        driver=driver)
    if status != 0:
        return status
    if not args.no_analysis:
        return _analyse(gen.out, pictures=args.pictures)
    return 0
