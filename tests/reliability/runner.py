# SPDX-License-Identifier: GPL-2.0-or-later
"""Running one case: its sandbox, the sentinels around it, its row.

:func:`begin` sets where a session's cases and fixtures go, :func:`run_case`
runs one case (in ``ROOT/cases/SLUG``, removed afterwards, with whatever it
started ended and whatever it mounted unmounted; beside the other cases of
the session or alone, :func:`turn`), :func:`end` ends everything the
session left.
"""
from contextlib import contextmanager
from dataclasses import dataclass
import fcntl
import os
from pathlib import Path
import re
import shutil
import time
import traceback

from rundir.files import (ATOM_DUMP_FILE, BOND_DUMP_FILE, BREAKS_FILE, CATALOG_FILE,
                          CHECKPOINT_NAME, CHECKS_FILE, DATA_FILE, DERIVATION_FILE,
                          DERIVED_FILE, FINAL_RESTART, LOCK, LOG_FILE, PARTIAL_DIR,
                          RESERVE_FILE, RUN_JSON, SCENE_FILE, SETTINGS_FILE, STOP_FILE,
                          SUMMARY_FILE, THERMO_FILE)

from .context import SESSION, Ctx, NotRun
from .process import REPO, end_started, kill_all, processes_under
from .registry import ALONE, CASES, EXPECT_OK, KIND_ORDER
from .tmpfs import umount_under


@dataclass
class Row:
    """A line of the table."""
    kind: str
    name: str
    command: str = ""
    exit: str = ""
    happened: str = ""
    cls: str = ""
    note: str = ""
    wall: float = 0.0
    trace: str = ""       # the harness's own traceback when it failed (not in the table)


def sorted_cases():
    """Every registered case as ``(index, kind, name, fn)``, by kind and name."""
    cases = sorted(CASES, key=lambda c: (KIND_ORDER[c[0]], c[1].lower()))
    names = [(k, n) for k, n, _ in cases]
    assert len(set(names)) == len(names), "duplicate case names"
    return [(i, k, n, fn) for i, (k, n, fn) in enumerate(cases)]


def begin(root, shared=None):
    """Cases go to ``root/cases``; fixtures and locks to ``shared``
    (``root``): a directory that every process running cases of this
    session shares (the workers of a parallel pytest)."""
    SESSION.root = Path(root)
    SESSION.shared = Path(shared) if shared is not None else SESSION.root
    SESSION.fixtures = SESSION.shared / "fixtures"
    SESSION.root.mkdir(parents=True, exist_ok=True)
    SESSION.shared.mkdir(parents=True, exist_ok=True)


@contextmanager
def turn(alone):
    """Hold the session's case lock while a case runs: shared by the
    cases that may run side by side, exclusive for one that runs alone
    (:data:`~.registry.ALONE`). A case waiting to run alone holds the gate,
    so that no new case starts before it (flock has no writer priority of
    its own); the gate is always taken before the case lock."""
    with open(SESSION.shared / "gate.lock", "a") as gate, \
            open(SESSION.shared / "cases.lock", "a") as cases:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(cases, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        finally:
            fcntl.flock(gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(cases, fcntl.LOCK_UN)


def end(remove=True):
    """End what the session started, unmount what it mounted, remove ``root``."""
    end_started()
    umount_under(None)
    if SESSION.root is not None:
        kill_all(processes_under(SESSION.root))
        if remove:
            shutil.rmtree(SESSION.root, ignore_errors=True)


def slugify(i, name):
    s = re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-").lower()[:40]
    return f"c{i:03d}-{s}"


#: Names that a misdirected run or analysis would leave (impact.in is not
#: among them: inputs/ holds one).
RUN_FILE_NAMES = {SCENE_FILE, DERIVED_FILE, DERIVATION_FILE, DATA_FILE, SETTINGS_FILE,
                  LOG_FILE, THERMO_FILE, ATOM_DUMP_FILE, BOND_DUMP_FILE, BREAKS_FILE,
                  FINAL_RESTART, RUN_JSON, STOP_FILE, LOCK, RESERVE_FILE, CATALOG_FILE,
                  SUMMARY_FILE, CHECKS_FILE, "sheet.png", PARTIAL_DIR}
_CHECKPOINT_PREFIX = CHECKPOINT_NAME.split("{step}")[0]


def sentinels():
    """What a case must never change (other engineers edit the repository
    meanwhile, so only what a misdirected run would do is looked at): files
    of inputs/ disappearing, run files appearing in inputs/, at the top of
    the repository, in workflow/, analysis/ or in /."""
    inputs = set(os.listdir(REPO / "inputs"))
    runfiles = []
    for d in (REPO, REPO / "inputs", REPO / "workflow", REPO / "analysis", Path("/")):
        try:
            names = set(os.listdir(d))
        except OSError:
            continue
        runfiles += [str(d / n) for n in sorted(names & RUN_FILE_NAMES)]
        runfiles += [str(d / n) for n in sorted(names) if n.startswith(_CHECKPOINT_PREFIX)
                     or n.startswith("fig_")]
    return inputs, set(runfiles)


def run_case(i, kind, name, fn):
    """Run case ``i`` in a sandbox of its own; its :class:`Row`."""
    with turn((kind, name) in ALONE):
        return _run_case(i, kind, name, fn)


def _run_case(i, kind, name, fn):
    slug = slugify(i, name)
    ctx = Ctx(SESSION.root / "cases", slug)
    before = sentinels()
    t0 = time.monotonic()
    trace = ""
    try:
        fields = fn(ctx)
    except NotRun as exc:
        fields = dict(command="", exit="-", happened=f"not run: {exc}", cls="not run", note="")
    except Exception as exc:   # noqa: BLE001 - a bug of the harness, shown in the table
        fields = dict(command="", exit="-", happened=f"the harness failed: "
                      f"{type(exc).__name__}: {exc}", cls="not run", note="")
        trace = traceback.format_exc()
    wall = time.monotonic() - t0
    after = sentinels()
    changed = []
    if before[0] - after[0]:
        changed.append("removed from inputs/: " + ", ".join(sorted(before[0] - after[0])))
    if after[1] - before[1]:
        changed.append("run files appeared: " + ", ".join(sorted(after[1] - before[1])))
    if changed and fields["cls"] != "not run":
        fields["cls"] = "silently wrong"
        fields["note"] = (fields.get("note", "") + "; " if fields.get("note") else "") + \
            "changed: " + ", ".join(changed)
    kill_all(processes_under(ctx.dir))    # anything of ours still running
    umount_under(ctx.dir)
    if name in EXPECT_OK and fields["cls"] not in ("correct run", "marked partial", "not run"):
        fields["note"] = (fields.get("note", "") + "; " if fields.get("note") else "") + \
            "expected a correct run"
    fields["wall"] = wall
    shutil.rmtree(ctx.dir, ignore_errors=True)
    return Row(kind=kind, name=name, trace=trace,
               **{k: fields.get(k, "") for k in ("command", "exit", "happened", "cls", "note",
                                                 "wall")})
