"""Command line: ``python -m workflow generate|run|resume|sweep|ensemble|qstar``.

Every error ends in one line on stderr and an exit status of
:class:`~rundir.exits.ExitStatus` (``--debug`` shows the traceback).
"""
import argparse
import importlib
import math
import signal
import sys
import threading

from rundir.exits import ExitStatus
from rundir.state import FINAL_STATES, RunLocked
from rundir import files

from .errors import EnvironmentProblem, SceneError
from .limits import DEFAULT_LIMITS, Limits


def _analyse(run_dir, pictures=False, stream=None, figures=True):
    """Call ``analysis.run_analysis(run_dir, pictures, figures)``; returns an exit
    status (OK, or INTERNAL if the analysis failed: the run's files stay)."""
    try:
        analysis = importlib.import_module("analysis")
        run_analysis = analysis.run_analysis
    except (ImportError, AttributeError) as exc:
        print(f"analysis skipped: analysis.run_analysis is not available ({exc})",
              file=stream)
        return ExitStatus.OK
    print(f"analysis: analysis.run_analysis({str(run_dir)!r}, pictures={pictures}, "
          f"figures={figures})", file=stream, flush=True)
    try:
        run_analysis(run_dir, pictures=pictures, figures=figures)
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


def _np(text):
    """``--np``: ``auto`` (:func:`workflow.ranks.auto_ranks`) or a number of ranks."""
    from .ranks import parse_ranks
    try:
        return parse_ranks(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _resolve_np(np_, n_elements):
    """The ranks for ``--np``: ``auto`` by the scene's size."""
    from .ranks import auto_ranks
    if np_ != "auto":
        return np_
    chosen = auto_ranks(n_elements)
    print(f"ranks: {chosen} (--np auto for {n_elements} elements, workflow.ranks)")
    return chosen


def _seconds(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def _set_option(p):
    p.add_argument("--set", action="append", default=[], dest="overrides",
                   metavar="KEY=VALUE",
                   help="override a scene key, e.g. impact.speed=5000 or "
                        "bodies.target.elements=[10,10,10] (repeatable; validated as "
                        "the scene file)")


def _limit_options(p):
    p.add_argument("--max-elements", type=_positive_int,
                   default=DEFAULT_LIMITS.max_elements,
                   help=f"refuse larger scenes (default {DEFAULT_LIMITS.max_elements:,})")
    p.add_argument("--max-steps", type=_positive_int, default=DEFAULT_LIMITS.max_steps,
                   help=f"refuse longer runs (default {DEFAULT_LIMITS.max_steps:,})")


def _study_options(p):
    """Options of sweep, ensemble and qstar."""
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the Python traceback of an error")
    p.add_argument("--out", required=True, help="output directory (members under DIR/members)")
    p.add_argument("--force", action="store_true",
                   help="remove the members and tables of an earlier sweep in --out first")
    p.add_argument("--ranks-per-member", type=_ranks, default=1, metavar="R",
                   help="MPI ranks of each member (default 1)")
    p.add_argument("--jobs", type=_ranks, default=None, metavar="N",
                   help="without mpirun: members run at once (default: cores / R)")
    p.add_argument("--engine", choices=("mpirun", "library"), default="mpirun",
                   help="under mpirun: run each member as its own mpirun job (default) or "
                        "through the LAMMPS Python module on the group's communicator")
    p.add_argument("--figures", action="store_true",
                   help=f"draw each member's fig_*.png and {files.SHEET_FILE} too (default: its "
                        "tables only)")
    p.add_argument("--no-figures", action="store_true",
                   help="the study's tables only: no fig_*.png of the study (a second of "
                        "every call; the figures of an earlier call are removed)")
    p.add_argument("--mode", choices=("auto", "local", "mpi"), default="auto",
                   help="auto (default): mpi4py groups when started by mpirun, else a "
                        "local pool of mpirun jobs")
    _set_option(p)
    _limit_options(p)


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
            _limit_options(p)    # the run's files are generated again from its scene.toml
        else:
            p.add_argument("scene", help="scene file (TOML), see inputs/README.md")
            p.add_argument("--out", required=True, help="run directory")
            p.add_argument("--force", action="store_true",
                           help="remove every output of an earlier run in --out first")
            _limit_options(p)
            _set_option(p)
        if name in ("run", "resume"):
            p.add_argument("--np", type=_np, default="auto",
                           help="MPI ranks, or 'auto' (default): by the scene's size, "
                                "at most the cores (workflow.ranks)")
            p.add_argument("--progress", type=_seconds, default=10.0,
                           help="seconds between progress lines (default 10)")
            p.add_argument("--no-analysis", action="store_true",
                           help="do not call analysis.run_analysis afterwards")
            p.add_argument("--pictures", action="store_true",
                           help="also render snapshots and the movie of the impact")
            p.add_argument("--no-figures", action="store_true",
                           help=f"analyse without fig_*.png and {files.SHEET_FILE} (the tables only)")
    text = "run a sweep file: a base scene at parameter points, members per point"
    p = sub.add_parser("sweep", help=text, description=text)
    p.add_argument("sweep", help="sweep file (TOML), see inputs/README.md")
    p.add_argument("--scene", help="base scene file (instead of the sweep file's [scene])")
    _study_options(p)
    text = "run an ensemble: members of one scene that differ by a seeded perturbation"
    p = sub.add_parser("ensemble", help=text, description=text)
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--members", type=_int_in(1, 10_000), required=True, metavar="N",
                   help="members of the ensemble")
    p.add_argument("--perturbation", type=_seconds, default=None, metavar="X",
                   help="numerics.perturbation (l0) of the members when the scene has "
                        "none (default 1e-6)")
    p.add_argument("--compare", metavar="RUN_DIR", default=None,
                   help="a finished single run of the same scene: its values beside the "
                        "ensemble's (DIR/comparison.csv, DIR/sheet_ensemble.png)")
    _study_options(p)
    text = "find Q*, the specific energy at which the largest fragment holds half the target"
    p = sub.add_parser("qstar", help=text, description=text)
    p.add_argument("scene", help="scene file (TOML) of the impact; its speed starts the search")
    p.add_argument("--axis", default="impact.speed", metavar="KEY",
                   help="scene key varied (default impact.speed; a positive number)")
    p.add_argument("--members", type=_int_in(1, 10_000), default=4, metavar="N",
                   help="members of the ensemble at each energy (default 4)")
    p.add_argument("--factor", type=_seconds, default=1.5, metavar="F",
                   help="bracketing step: the axis value times or over F (default 1.5)")
    p.add_argument("--refine", type=_int_in(0, 50), default=3, metavar="K",
                   help="refinement points after bracketing (default 3)")
    p.add_argument("--max-points", type=_int_in(2, 200), default=16, metavar="N",
                   help="at most this many energies (default 16)")
    p.add_argument("--bootstrap", type=_int_in(100, 100_000), default=2000, metavar="B",
                   help="bootstrap resamples of the interval (default 2000)")
    _study_options(p)
    return parser


def _finish(args, run_dir, status, state):
    """The analysis of a finished run; a note for one that is not final."""
    if status != ExitStatus.OK:
        return status
    if state not in FINAL_STATES:
        return status
    if args.no_analysis:
        return ExitStatus.OK
    return _analyse(run_dir, pictures=args.pictures, figures=not args.no_figures)


def _scene_arg(args, limits):
    """The scene file's path, or its validated Scene with the --set overrides."""
    if not getattr(args, "overrides", None):
        return args.scene
    from .overrides import parse_overrides, scene_data, scene_with_overrides
    overrides = parse_overrides(args.overrides)
    data, text, scene = scene_data(args.scene, limits)
    return scene_with_overrides(data, overrides, source=text, limits=limits, base_dir=scene.base_dir)


def _base_scene(path, args, limits):
    """``(dict, source text, directory)`` of a base scene file with the --set
    overrides (the directory: where its mask files are)."""
    from .overrides import apply_overrides, parse_overrides, scene_data, scene_with_overrides
    data, text, scene = scene_data(path, limits)
    overrides = parse_overrides(args.overrides)
    if overrides:
        scene = scene_with_overrides(data, overrides, source=text, limits=limits,
                                     base_dir=scene.base_dir)
        return apply_overrides(data, overrides), scene.source, scene.base_dir
    return data, text, scene.base_dir


def _study(args):
    """sweep, ensemble, qstar."""
    from . import sweep as sw
    from .sweep.schedule import make_scheduler
    limits = Limits(max_elements=args.max_elements, max_steps=args.max_steps)
    if args.command == "sweep":
        from .overrides import apply_overrides, parse_overrides
        import os
        data, _ = sw.read_toml(args.sweep, "sweep file", limits)
        base = source = None
        base_dir = os.path.dirname(os.path.abspath(args.sweep))    # of a [scene] table's masks
        if args.scene:
            base, source, base_dir = _base_scene(args.scene, args, limits)
        elif args.overrides:
            scene = data.get("scene")
            if isinstance(scene, dict):
                data = dict(data, scene=apply_overrides(scene, parse_overrides(args.overrides)))
        spec = sw.parse_sweep(data, base=base, base_source=source, limits=limits, base_dir=base_dir)
        kind = "sweep"
    else:
        base, source, base_dir = _base_scene(args.scene, args, limits)
        if args.command == "ensemble":
            if args.perturbation is not None and not 0 < args.perturbation <= 0.01:
                raise SceneError(f"--perturbation {args.perturbation}: must be in (0, 0.01]")
            spec = sw.ensemble_spec(base, source, args.members,
                                    args.perturbation or sw.spec.DEFAULT_PERTURBATION,
                                    limits=limits, base_dir=base_dir)
        kind = args.command
    if args.command != "qstar":
        from .runner import find_driver, find_mpirun
        find_driver()
        find_mpirun()
    sched = make_scheduler(args.mode, args.ranks_per_member, args.jobs, args.engine)
    if args.command == "qstar":
        from .qstar import run_qstar
        return run_qstar(args, base, source, limits, sched, base_dir=base_dir)
    study = sw.Study(args.out, spec, kind, limits, member_figures=args.figures,
                     figures=not args.no_figures)
    status = sw.execute(study, sched, force=args.force)
    if status is not None and args.command == "ensemble" and args.compare:
        from .sweep.paper import compare_with_single
        compare_with_single(study, args.compare)
    return ExitStatus.OK


def _generate_and_run(args):
    from .rundir import generate
    limits = Limits(max_elements=args.max_elements, max_steps=args.max_steps)
    if args.command == "run":     # before anything is written
        from .runner import find_driver, find_mpirun
        driver = find_driver()
        find_mpirun()
    gen = generate(_scene_arg(args, limits), args.out, force=args.force, limits=limits,
                   keep_lock=args.command == "run")
    num = gen.numerics
    for w in num.warnings:
        print(f"warning: {w}", file=sys.stderr)
    system = gen.derived.system
    print(f"generated {gen.out}: {system.atoms} elements, {system.bonds} bonds, "
          f"dt = {num.dt:.4g} s, {num.nsteps} steps ({num.duration:.4g} s)")
    if args.command == "generate":
        return ExitStatus.OK
    from .runner import run_lammps
    from rundir.state import read_state
    try:
        status = run_lammps(gen.out, _resolve_np(args.np, system.atoms),
                            seed=gen.scene.numerics.seed, progress_every=args.progress,
                            driver=driver, lock=gen.lock)
        return _finish(args, gen.out, status, read_state(gen.out)["state"])
    finally:
        gen.lock.release()


def _resume(args):
    from pathlib import Path
    from .resume import ResumeUndo, plan_resume
    from .runner import find_driver, find_mpirun, run_lammps
    from rundir.state import RunLock, read_state
    run_dir = Path(args.run_dir).resolve()
    if not (run_dir / files.SETTINGS_FILE).is_file():
        raise SceneError(f"{args.run_dir}: not a run directory (no {files.SETTINGS_FILE})")
    driver = find_driver()
    find_mpirun()
    limits = Limits(max_elements=args.max_elements, max_steps=args.max_steps)
    with RunLock(run_dir) as lock:
        undo = ResumeUndo(run_dir)
        undo.settle()       # a resume whose workflow died: undone if it got no further
        try:
            extra_vars, nsteps, segment, generated = plan_resume(run_dir, args.extend, driver,
                                                                 limits, undo)
        except BaseException:
            undo.settle()      # refused after it began to cut: put back
            raise
        print(f"resuming {run_dir} from step {segment['from_step']} "
              f"({segment['checkpoint'] or 'no checkpoint: from the start'}) to step {nsteps}")
        atoms = generated.derived.system.atoms
        try:
            status = run_lammps(run_dir, _resolve_np(args.np, atoms), nsteps,
                                seed=generated.scene.numerics.seed,
                                progress_every=args.progress, driver=driver, lock=lock,
                                extra_vars=extra_vars, segment=segment)
        except BaseException:
            undo.settle()      # e.g. a broken pipe: undone unless it got further
            raise
        state = read_state(run_dir)["state"]
        if undo.settle(state):
            print(f"error: the resumed run ended {state} before it got further than the run had "
                  f"been; {run_dir} is left as it was before this resume", file=sys.stderr)
            return status
        return _finish(args, run_dir, status, state)


def _terminated(signum, frame):
    raise KeyboardInterrupt    # SIGTERM outside a run: as Ctrl-C, one line, no traceback


def _quiet_rank():
    """True on a rank other than 0 of an MPI job (its errors are rank 0's)."""
    import os
    for var in ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"):
        if var in os.environ:
            return os.environ[var] != "0"
    return False


def main(argv=None):
    args = _parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    quiet = _quiet_rank()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    try:
        if args.command == "resume":
            return int(_resume(args))
        if args.command in ("sweep", "ensemble", "qstar"):
            return int(_study(args))
        return int(_generate_and_run(args))
    except KeyboardInterrupt:
        if debug:
            raise
        if not quiet:
            print("interrupted", file=sys.stderr)
        return int(ExitStatus.INTERRUPTED)
    except Exception as exc:
        if debug:
            raise
        status, text = _classify(exc)
        text = " ".join(text.split("\n"))     # one line, whatever the message holds
        if not quiet:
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
