# SPDX-License-Identifier: GPL-2.0-or-later
"""Reliability cases: hostile and new-user cases against the real tools.

    .venv/bin/python -m tests.reliability --out docs/reliability.md   # the table
    .venv/bin/python -m pytest -m slow tests/test_reliability.py       # the same cases as tests

Every case runs the real command-line entries (``python -m workflow``,
``python -m analysis``, ``build/lmp`` on tiny decks) in a temporary
directory of its own and records what the tool does *now*, classified as

* ``clean error``: non-zero exit, the tool's own one-line message (``error:``
  on stderr, or the workflow's ``run stopped|failed|killed`` line) that names
  the parameter or the cause; no traceback; nothing outside the run
  directory touched;
* ``correct run``: exit 0 and the run directory's ``run.json`` says
  complete/settled (``generate``: every file written, and the files agree
  with the input), with no sign in the files that contradicts the input;
* ``marked partial``: an analysis result in ``DIR/partial`` with
  ``"final": false``;
* ``traceback``, ``crash`` (a signal, a segfault, an MPI abort without a
  message), ``unclear error`` (non-zero exit but no message that names the
  parameter or cause, or an "internal error"), ``silently wrong`` (exit 0
  but the result contradicts the input; or anything touched outside the run
  directory), ``hang`` (no exit within the case's timeout, <= 120 s).

The harness: :mod:`.context` (a case's sandbox), :mod:`.process` (running
a command), :mod:`.judging` (its class), :mod:`.reading` (what the checks
read of a run directory, through :mod:`rundir`), :mod:`.fixtures` (run
directories prepared once), :mod:`.tmpfs` (read-only and full disks),
:mod:`.registry` (the kinds and the register), :mod:`.runner` (one case),
:mod:`.report` (the Markdown). The cases: :mod:`.cases`, one module per
kind, each case its data and a small function.

Deterministic: fixed scenes and seeds, cases sorted by kind and name.
Needs root for the tmpfs cases (read-only and full disks); without it those
cases are "not run" (skipped as tests). Temporary directories are removed
and every tmpfs is unmounted in ``finally``.

Importing this package registers nothing and runs nothing;
:func:`all_cases` imports the case modules.
"""
import importlib

__all__ = ["all_cases"]


def all_cases():
    """Every case as ``(index, kind, name, fn)``, in the order of the table."""
    from .registry import KINDS
    from .runner import sorted_cases
    for kind, _, _ in KINDS:
        importlib.import_module(f"{__name__}.cases.{kind}")
    return sorted_cases()
