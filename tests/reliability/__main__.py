# SPDX-License-Identifier: GPL-2.0-or-later
"""``python -m tests.reliability``: run the cases, write the table.

    .venv/bin/python -m tests.reliability --out docs/reliability.md
    .venv/bin/python -m tests.reliability --kind signals --out /tmp/signals.md
    .venv/bin/python -m tests.reliability --list
"""
import argparse
from pathlib import Path
import signal
import sys
import tempfile
import time

from . import all_cases
from .judging import CLASSES
from .registry import KINDS
from .report import markdown, property_tests
from .runner import begin, end, run_case


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m tests.reliability",
        description="Reliability table: hostile and new-user cases against the real tools.")
    parser.add_argument("--out", default="docs/reliability.md", help="Markdown file to write")
    parser.add_argument("--only", default=None, help="run only cases whose name holds this text")
    parser.add_argument("--kind", default=None, choices=[k for k, _, _ in KINDS],
                        help="run only the cases of this kind")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    args = parser.parse_args(argv)
    cases = all_cases()
    if args.list:
        for _, k, n, _ in cases:
            print(f"{k:10s} {n}")
        return 0
    if args.kind:
        cases = [c for c in cases if c[1] == args.kind]
    if args.only:
        cases = [c for c in cases if args.only.lower() in c[2].lower()]
    out_path = Path(args.out)
    if not out_path.is_absolute():
        out_path = Path.cwd() / out_path
    begin(tempfile.mkdtemp(prefix="reliability-"))

    def _terminate(signum, frame):     # so that the finally below cleans up
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _terminate)
    # The Ctrl-C cases send SIGINT to the tools. Started in the background
    # of a non-interactive shell this process inherits SIGINT ignored, and
    # so would the tools (the two cases then ran to the end as if no Ctrl-C
    # came): restore the default, as tests/conftest.py does for the suite.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    rows = []
    t0 = time.monotonic()
    try:
        for i, kind, name, fn in cases:
            row = run_case(i, kind, name, fn)
            rows.append(row)
            print(f"[{time.monotonic() - t0:6.1f} s] {row.cls:15s} {kind:9s} {name} "
                  f"({row.wall:.1f} s)", flush=True)
            if row.trace:
                print(row.trace, file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print("interrupted: writing the cases done so far", file=sys.stderr)
    finally:
        end()
    total = time.monotonic() - t0
    text = markdown(rows, property_tests(), total)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(text)
    counts = {c: sum(1 for r in rows if r.cls == c) for c in CLASSES + ["not run"]}
    print(f"{len(rows)} cases in {total:.0f} s: " +
          ", ".join(f"{c} {n}" for c, n in counts.items() if n) + f"; wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

