"""``python -m analysis DIR [--pictures] [--partial] [--debug]``: rebuild the
outputs of one run.

Every error is one line on stderr, ``analysis: error: ...``, and an exit
status of :class:`rundir.exits.ExitStatus`:

``INVALID_INPUT`` (2)
    a file of the run directory is missing or malformed, or a bad option;
``NOT_FINAL`` (8)
    the run is not complete or settled (``--partial`` analyses it anyway);
``FILESYSTEM`` (5)
    an output cannot be written or an input cannot be read (full disk,
    read-only directory, no permission);
``INTERNAL`` (1)
    anything else: a bug (rerun with ``--debug`` for the traceback);
``INTERRUPTED`` (130, 143 for SIGTERM)
    stopped by Ctrl-C or SIGTERM; every output is whole, old or new.

``--debug`` re-raises the error instead, with its traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys

from rundir import files
from rundir.exits import ExitStatus


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the atomic writers clean up."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _line(exc) -> str:
    """The message of ``exc`` on one line."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _fraction(text):
    value = float(text)
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text}: must be in (0, 1]")
    return value


def main(argv=None) -> int:
    """``python -m analysis``: returns the exit status (rundir.exits.ExitStatus)."""
    previous = signal.getsignal(signal.SIGTERM)
    try:
        return _main(argv)
    finally:
        try:
            signal.signal(signal.SIGTERM, previous)
        except (ValueError, TypeError):    # not the main thread, or no handler to restore
            pass


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis",
        description=f"Rebuild {files.CATALOG_FILE}, {files.SUMMARY_FILE}, {files.CHECKS_FILE}, the "
                    "figures and the sheet "
                    "(and with --pictures the snapshots and the movie) of one run directory. "
                    "Only a complete or settled run is analysed unless --partial is given.",
    )
    parser.add_argument("run_dir", help=f"run directory ({files.ATOM_DUMP_FILE}, {files.BOND_DUMP_FILE}, "
                                        f"{files.THERMO_FILE}, {files.RUN_JSON}, ...)")
    parser.add_argument("--pictures", action="store_true",
                        help=f"also render {files.SNAPSHOTS_FILE} and {files.MOVIE_FILE} (slower)")
    parser.add_argument("--no-figures", action="store_true",
                        help=f"write the tables only: no fig_*.png and {files.SHEET_FILE} (most of the "
                             "time of an analysis); old ones are removed")
    parser.add_argument("--partial", action="store_true",
                        help="analyse a run that is not final (killed, stopped, failed, still running) "
                             f"up to its last snapshot; outputs go to DIR/{files.PARTIAL_DIR}/, marked not final")
    parser.add_argument("--small-fraction", type=_fraction, default=0.1,
                        help="fragments lighter than this fraction of the total mass are fitted "
                             "by the power law (default 0.1)")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show the Python traceback instead of one line")
    args = parser.parse_args(argv)

    def fail(status, message):
        print(f"analysis: error: {message}", file=sys.stderr)
        return int(status)

    try:
        from rundir.formats import RunFileError, RunNotFinal
        from .pipeline import run_analysis
    except KeyboardInterrupt:
        print("analysis: error: interrupted while starting; nothing was written", file=sys.stderr)
        return int(ExitStatus.INTERRUPTED)

    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:    # not the main thread
        previous = None
    try:
        s = run_analysis(args.run_dir, pictures=args.pictures, small_fraction=args.small_fraction,
                         partial=args.partial, figures=not args.no_figures)
    except KeyboardInterrupt as exc:
        if args.debug:
            raise
        if isinstance(exc, _Terminated):
            return fail(128 + signal.SIGTERM, "terminated (SIGTERM); every output written is whole")
        return fail(ExitStatus.INTERRUPTED, "interrupted; every output written is whole")
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, RunNotFinal):
            return fail(ExitStatus.NOT_FINAL, _line(exc))
        if isinstance(exc, (FileNotFoundError, RunFileError, ValueError)):
            return fail(ExitStatus.INVALID_INPUT, _line(exc))
        if isinstance(exc, OSError):
            # disk full (ENOSPC, EDQUOT), read-only (EROFS), no permission (EACCES, EPERM), ...
            where = f"{exc.filename}: " if exc.filename else ""
            return fail(ExitStatus.FILESYSTEM, f"{where}{exc.strerror or _line(exc)} "
                                               f"(errno {exc.errno}); outputs written before are whole")
        fail(ExitStatus.INTERNAL, f"internal error: {type(exc).__name__}: {_line(exc)}")
        print("analysis: this is a bug; rerun with --debug for the traceback and please report it",
              file=sys.stderr)
        return int(ExitStatus.INTERNAL)
    finally:
        if previous is not None:    # the summary line below is not interrupted
            signal.signal(signal.SIGTERM, signal.SIG_IGN)

    pl = s["mass_power_law"]
    fit = (f"N(>=m) ~ m^-{pl['exponent']:.2f}+/-{pl['uncertainty']:.2f}"
           if pl["exponent"] is not None else "no power-law fit")
    where = "" if s["final"] else f" [NOT FINAL: {s['run_state'] or 'no ' + files.RUN_JSON}, outputs in " \
                                  f"{args.run_dir.rstrip('/')}/{files.PARTIAL_DIR}/]"
    print(f"{args.run_dir}: {s['n_fragments']} fragments of {s['n_elements']} elements, "
          f"largest {s['largest_fraction']:.3f}, median speed {s['median_speed_m_s']:.3g} m/s, {fit}{where}")
    return 0


if __name__ == "__main__":
    # not main(): its restored default SIGTERM would let a signal that comes
    # after the outputs and the summary line kill the finished process
    sys.exit(_main())
