"""``python -m benchmarks SUBCOMMAND``: measure, write the record, render.

    python -m benchmarks styles     # make bench-styles
    python -m benchmarks scaling    # make bench-scaling
    python -m benchmarks impact     # make bench-impact (and make bench-scaling FULL=1)
    python -m benchmarks accuracy   # make bench-accuracy
    python -m benchmarks sorting    # make bench-sorting
    python -m benchmarks stress     # make stress
    python -m benchmarks balance    # make bench-balance
    python -m benchmarks record-cost  # make bench-record-cost
    python -m benchmarks hardcore   # make bench-hardcore
    python -m benchmarks reproducibility  # make bench-reproducibility
    python -m benchmarks bodies     # make bench-bodies (docs/bodies.md)
    python -m benchmarks sweep      # make bench-sweep
    python -m benchmarks analysis   # make bench-analysis
    python -m benchmarks render     # docs/benchmarks.md and the README from the records

A measurement writes its record (``docs/bench/NAME.json``; with ``--quick``
``results/bench-quick/NAME.json``) and renders its section of
``docs/benchmarks.md`` and the README's block from the records next to it
(``--quick``: ``results/bench-quick/benchmarks.md`` only, the committed
files are left alone).
"""
import argparse
from pathlib import Path
import sys
import tempfile

from . import (accuracy, analysis_cost, balance, bodies, hardcore, impact, record_cost, render, reproducibility,
               scaling, sorting, stress, styles, sweep)
from .common import QUICK, RECORDS, REPO, record_path, write_record

MEASUREMENTS = {m.NAME: m for m in (styles, scaling, impact, accuracy, sorting, stress, hardcore,
                                    balance, record_cost, reproducibility, bodies, sweep, analysis_cost)}


def _parser():
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")
    for name, mod in MEASUREMENTS.items():
        p = sub.add_parser(name, help=mod.HELP, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.add_argument("--records", type=Path, help=f"the record to write (docs/bench/{name}.json; "
                       f"with --quick results/bench-quick/{name}.json)")
        p.add_argument("--out", type=Path, help="the Markdown file its section is rendered into "
                       "(docs/benchmarks.md; with --quick results/bench-quick/benchmarks.md)")
        p.add_argument("--no-render", action="store_true", help="write the record only")
        p.add_argument("--workdir", type=Path, help="keep the run directories here (default: a "
                       "temporary directory, removed at the end)")
    p = sub.add_parser("render", help="render docs/benchmarks.md and the README's numbers from the records",
                       description=render.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--records", type=Path, default=RECORDS, help="directory of the records (docs/bench)")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks.md",
                   help="Markdown file of the sections (docs/benchmarks.md)")
    p.add_argument("--readme", type=Path, default=REPO / "README.md",
                   help="file with the generated block of numbers (README.md)")
    p.add_argument("--no-readme", action="store_true", help="leave the README alone")
    p.add_argument("--only", default="", help="comma-separated record names (default: all present)")
    return ap


def _command(argv):
    """The measurement's command line, for its record (without --no-render)."""
    return "python -m benchmarks " + " ".join(a for a in argv if a != "--no-render")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    if args.command == "render":
        done = render.render(args.records, args.out, None if args.no_readme else args.readme,
                             only=set(filter(None, args.only.split(","))) or None)
        print(f"rendered {', '.join(done) or 'nothing'} into {args.out}")
        return 0
    mod = MEASUREMENTS[args.command]
    quick = bool(getattr(args, "quick", False))
    path = args.records or record_path(mod.NAME, quick)
    out = args.out or ((QUICK if quick else REPO / "docs") / "benchmarks.md")
    with tempfile.TemporaryDirectory(prefix=f"bench-{mod.NAME}-") as tmp:
        workdir = args.workdir or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        if mod is accuracy:
            record = mod.measure(args, workdir, _command(argv), path)
        else:
            record = mod.measure(args, workdir, _command(argv))
    write_record(path, record)
    print(f"wrote {path}")
    if not args.no_render:
        # the committed README only from the committed records
        readme = REPO / "README.md" if Path(path).parent.resolve() == RECORDS.resolve() else None
        render.render(Path(path).parent, out, readme, only={mod.NAME})
        print(f"rendered section {render.SECTIONS[mod.NAME]!r} of {out}"
              + (f" and the numbers of {readme}" if readme else ""))
    return getattr(mod, "exit_status", lambda r: 0)(record)


if __name__ == "__main__":
    sys.exit(main())
