"""Command line: ``python -m workflow generate|run|resume``.

Every error ends in one line on stderr and an exit status of
:class:`~workflow.errors.ExitStatus` (``--debug`` shows the traceback).
"""
import argparse
import importlib
import math
import signal
import sys
import threading

from .errors import EnvironmentProblem, ExitStatus, SceneError
from .limits import DEFAULT_LIMITS, Limits
from .runstate import FINAL_STATES, RunLocked


def _analyse(run_dir, pictures=False, stream=sys.stdout):
    """Call ``analysis.run_analysis(run_dir, pictures)``; returns an exit
    status (OK, or INTERNAL if the analysis failed: the run's files stay)."""
    try:
        analysis = importlib.import_module("analysis")
        run_analysis = analysis.run_analysis
    except (ImportError, AttributeError) as exc:
        print(f"analysis skipped: analysis.run_analysis is not available ({exc})",
              file=stream)
        return ExitStatus.OK
    print(f"analysis: analysis.run_analysis({str(run_dir)!r}, pictures={pictures})",
          file=stream, flush=True)
    try:
        run_analysis(run_dir, pictures=pictures)
    except OSError as exc:
        where = exc.filename or run_dir
        print(f"analysis failed: {where}: {exc.strerror or exc}", file=stream)
        return ExitStatus.FILESYSTEM
    except Exception as exc:  # report, keep the run's files
        print(f"analysis failed: {type(exc).__name__}: {exc}; the run is kept, "
              f"retry with: python -m analysis {run_dir}", file=stream)
        return ExitStatus.INTERNAL
    return ExitStatus.OK


def _int_in(lo, hi):
    """An argparse type: an integer in [lo, hi]."""
    def check(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} must be in [{lo}, {hi}]")
        return value
    return check


_positive_int = _int_in(1, DEFAULT_LIMITS.max_flag_value)
_ranks = _int_in(1, 4096)


def _seconds(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def _parser():
    parser = argparse.ArgumentParser(
        prog="python -m workflow",
        description="Lattice-spring impact simulations from a scene file.")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("generate", "write the run directory, do not run"),
                       ("run", "generate, run LAMMPS under mpirun, analyse"),
                       ("resume", "continue a stopped, killed or failed run from its "
                                  "last checkpoint, or lengthen a finished one")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the Python traceback of an error")
        if name == "resume":
            p.add_argument("run_dir", help="run directory of an earlier run")
            p.add_argument("--extend", type=_seconds, metavar="DURATION",
                           help="run a finished run DURATION seconds (simulated) longer")
        else:
            p.add_argument("scene", help="scene file (TOML), see inputs/README.md")
            p.add_argument("--out", required=True, help="run directory")
            p.add_argument("--force", action="store_true",
                           help="remove every output of an earlier run in --out first")
            p.add_argument("--max-elements", type=_positive_int,
                           default=DEFAULT_LIMITS.max_elements,
                           help=f"refuse larger scenes (default {DEFAULT_LIMITS.max_elements:,})")
            p.add_argument("--max-steps", type=_positive_int, default=DEFAULT_LIMITS.max_steps,
                           help=f"refuse longer runs (default {DEFAULT_LIMITS.max_steps:,})")
        if name in ("run", "resume"):
            p.add_argument("--np", type=_ranks, default=1, help="MPI ranks (default 1)")
            p.add_argument("--progress", type=_seconds, default=10.0,
                           help="seconds between progress lines (default 10)")
            p.add_argument("--no-analysis", action="store_true",
                           help="do not call analysis.run_analysis afterwards")
            p.add_argument("--pictures", action="store_true",
                           help="also render snapshots and the movie of the impact")
    return parser


def _finish(args, run_dir, status, state):
    """The analysis of a finished run; a note for one that is not final."""
    if status != ExitStatus.OK:
        return status
    if state not in FINAL_STATES:
        return status
    if args.no_analysis:
        return ExitStatus.OK
    return _analyse(run_dir, pictures=args.pictures)


def _generate_and_run(args):
    from .rundir import generate
    limits = Limits(max_elements=args.max_elements, max_steps=args.max_steps)
    if args.command == "run":     # before anything is written
        from .runner import find_driver, find_mpirun
        driver = find_driver()
        find_mpirun()
    gen = generate(args.scene, args.out, force=args.force, limits=limits,
                   keep_lock=args.command == "run")
    num = gen.numerics
    for w in num.warnings:
        print(f"warning: {w}", file=sys.stderr)
    d = gen.derived["system"]
    print(f"generated {gen.out}: {d['atoms']} elements, {d['bonds']} bonds, "
          f"dt = {num.dt:.4g} s, {num.nsteps} steps ({num.duration:.4g} s)")
    if args.command == "generate":
        return ExitStatus.OK
    from .runner import run_lammps
    from .runstate import read_state
    try:
        status = run_lammps(gen.out, args.np, num.nsteps, num.dt,
                            seed=gen.scene.numerics.seed, progress_every=args.progress,
                            driver=driver, lock=gen.lock)
        return _finish(args, gen.out, status, read_state(gen.out)["state"])
    finally:
        gen.lock.release()


def _resume(args):
    from pathlib import Path
    from .resume import plan_resume
    from .runner import find_driver, find_mpirun, run_lammps
    from .runstate import RunLock, read_state
    run_dir = Path(args.run_dir).resolve()
    if not (run_dir / "settings.in").is_file():
        raise SceneError(f"{args.run_dir}: not a run directory (no settings.in)")
    driver = find_driver()
    find_mpirun()
    with RunLock(run_dir) as lock:
        extra_vars, nsteps, dt, segment = plan_resume(run_dir, args.extend, driver)
        print(f"resuming {run_dir} from step {segment['from_step']} "
              f"({segment['checkpoint']}) to step {nsteps}")
        status = run_lammps(run_dir, args.np, nsteps, dt,
                            seed=read_state(run_dir).get("seed"),
                            progress_every=args.progress, driver=driver, lock=lock,
                            extra_vars=extra_vars, segment=segment)
        return _finish(args, run_dir, status, read_state(run_dir)["state"])


def _terminated(signum, frame):
    raise KeyboardInterrupt    # SIGTERM outside a run: as Ctrl-C, one line, no traceback


def main(argv=None):
    args = _parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    try:
        if args.command == "resume":
            return int(_resume(args))
        return int(_generate_and_run(args))
    except KeyboardInterrupt:
        if debug:
            raise
        print("interrupted", file=sys.stderr)
        return int(ExitStatus.INTERRUPTED)
    except Exception as exc:
        if debug:
            raise
        status, text = _classify(exc)
        text = " ".join(text.split("\n"))     # one line, whatever the message holds
        print(f"error: {text}", file=sys.stderr)
        return int(status)


def _classify(exc):
    """(exit status, one-line message) of an exception."""
    if isinstance(exc, SceneError):
        return ExitStatus.INVALID_INPUT, str(exc)
    if isinstance(exc, RunLocked):
        return ExitStatus.BUSY, str(exc)
    if isinstance(exc, EnvironmentProblem):
        return ExitStatus.ENVIRONMENT, str(exc)
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return ExitStatus.FILESYSTEM, f"{where}{exc.strerror or exc}"
    if isinstance(exc, MemoryError):
        return ExitStatus.INVALID_INPUT, ("out of memory while generating the scene; "
                                          "lower the element count")
    first = str(exc).splitlines()[0] if str(exc) else ""
    return ExitStatus.INTERNAL, (f"internal error {type(exc).__name__}: {first} "
                                 "(a bug: rerun with --debug and report the traceback)")
