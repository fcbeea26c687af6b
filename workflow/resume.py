"""``python -m workflow resume DIR``: continue a run from its last checkpoint.

A stopped, killed or failed run continues from the newest checkpoint that
LAMMPS reads to its end (``checkpoint.STEP.restart``, or an unrenamed
``.part`` that passes the same test); ``--extend DURATION`` lengthens a
finished run from its ``final.restart``. Before LAMMPS starts, every output
is cut back to what it held when the checkpoint was written, so the resumed
run continues them without a duplicated or a missing line:

* ``thermo.txt``, ``dump.atoms``, ``dump.bonds``: entries of steps before the
  checkpoint's (the resumed run writes that step again);
* ``breaks.txt``: breaks up to and including the checkpoint's step (the
  bonds broken in that step are already gone in the checkpoint);
* ``log.lammps`` is kept as ``log.N.lammps`` (N = 1, 2, ...).

The simulated time, the step count, the bonds broken so far and the
per-bond state come from the checkpoint; the energy at step 0 (for the
energy check) from ``thermo.txt``.
"""
import math
import os
from pathlib import Path
import shutil

from rundir.state import FINAL_STATES, read_state
from rundir.files import THERMO_FILE
from rundir import files

from .errors import SceneError
from .runner import (checkpoints, promote_checkpoints, read_thermo,
                     restart_readable)

__all__ = ["plan_resume", "cut_outputs"]


def _cut_lines(path, keep):
    """Truncate the text file ``path`` before its first data line for which
    ``keep(fields)`` is false (comment lines are kept)."""
    path = Path(path)
    if not path.exists():
        return
    offset = 0
    with open(path, "rb") as fh:
        for raw in fh:
            line = raw.decode("ascii", "replace")
            if not line.startswith("#") and line.strip():
                if not raw.endswith(b"\n") or not keep(line.split()):
                    break
            offset += len(raw)
    os.truncate(path, offset)


def _cut_dump(path, step):
    """Truncate a LAMMPS text dump before its first snapshot of a step >=
    ``step`` (or an unreadable one)."""
    path = Path(path)
    if not path.exists():
        return
    pos, block = 0, None
    with open(path, "rb") as fh:
        for raw in fh:
            if block is not None and block[1] is None:
                try:
                    block = (block[0], int(raw.split()[0]))
                except (ValueError, IndexError):
                    break
                if block[1] >= step:
                    break
            if raw.startswith(b"ITEM: TIMESTEP"):
                block = (pos, None)
            pos += len(raw)
        else:
            return
    os.truncate(path, block[0])


def cut_outputs(run_dir, step, keep_snapshot=False):
    """Cut every output of ``run_dir`` back to checkpoint step ``step``. The
    resumed run writes the thermo line of ``step`` again, and its snapshot
    only if ``step`` is a snapshot step: ``keep_snapshot`` keeps the one a
    settled run wrote at its last step."""
    run_dir = Path(run_dir)
    _cut_lines(run_dir / THERMO_FILE, lambda f: _int(f[0]) < step)
    _cut_lines(run_dir / files.BREAKS_FILE, lambda f: _int(f[0]) <= step)
    for name in (files.ATOM_DUMP_FILE, files.BOND_DUMP_FILE):
        _cut_dump(run_dir / name, step + 1 if keep_snapshot else step)


def _int(text):
    try:
        return int(float(text))
    except ValueError:
        return math.inf


def _keep_log(run_dir):
    log = Path(run_dir) / files.LOG_FILE
    if log.exists():
        n = 1
        while (Path(run_dir) / f"log.{n}.lammps").exists():
            n += 1
        shutil.move(log, Path(run_dir) / f"log.{n}.lammps")


def plan_resume(run_dir, extend=None, driver=None):
    """Choose the checkpoint, cut the outputs back and return
    ``(extra_vars, nsteps, dt, segment)`` for :func:`workflow.runner.run_lammps`.
    The caller holds the directory's lock."""
    run_dir = Path(run_dir).resolve()
    info = read_state(run_dir)
    state = info.get("state")
    if state == "running":    # the caller holds the lock: its workflow died
        state = "killed"
    if state is None:
        raise SceneError(f"{run_dir}: no run.json, so no run to resume (run it "
                         "with `python -m workflow run`)")
    dt = float(info["dt"])
    nsteps = int(info["nsteps_planned"])
    snapshot_every, = _settings_ints(run_dir, "snapshot_every")
    if extend is not None:
        if state not in FINAL_STATES:
            raise SceneError(f"--extend: the run is {state}, not finished; resume "
                             "it first (without --extend)")
        final = run_dir / files.FINAL_RESTART
        if not final.is_file() or final.stat().st_size == 0:
            raise SceneError(f"--extend: {final} is missing or empty")
        step = int(info["steps"])
        extra = math.ceil(extend / (dt * snapshot_every) * (1 - 1e-12)) * snapshot_every
        nsteps = step + extra    # from where it ended (a settled run ended early)
        source = final
    else:
        if state in FINAL_STATES:
            raise SceneError(f"{run_dir}: the run is already {state}; use --extend "
                             "DURATION to run it longer")
        promote_checkpoints(run_dir)
        candidates = sorted(checkpoints(run_dir), reverse=True)
        source = None
        for step, path, complete in candidates:
            if restart_readable(path, driver):
                if not complete:
                    path = path.rename(path.with_name(f"checkpoint.{step}.restart"))
                source = path
                break
            # truncated (killed while writing, or disk full): kept, not used
            path.rename(path.with_name(path.name + ".unreadable"))
        if source is None:
            raise SceneError(f"{run_dir}: the run is {state} and has no readable "
                             "checkpoint; start it again with `python -m workflow run "
                             "--force`")
        step = int(source.name.split(".")[1])
    try:
        rows = read_thermo(run_dir / THERMO_FILE)
    except ValueError as exc:
        raise SceneError(f"{exc}; the run cannot be resumed") from None
    if rows.empty or rows["step"].iloc[0] != 0:
        raise SceneError(f"{run_dir / THERMO_FILE}: no line for step 0, needed for "
                         "the energy check of the resumed run")
    e_initial = rows["etotal_J"].iloc[0]
    met_before = int((rows.loc[rows["step"] <= step, "bonds_broken"] > 0).any())
    cut_outputs(run_dir, step, keep_snapshot=step % snapshot_every != 0)
    _keep_log(run_dir)
    extra_vars = dict(resume=1, restart_file=source, print_mode="append",
                      dump_append="yes", e_initial=repr(float(e_initial)),
                      met_before=met_before, first_step=step, nsteps=nsteps)
    segment = dict(kind="extend" if extend is not None else "resume",
                   from_step=step, checkpoint=source.name, previous_state=state)
    return extra_vars, nsteps, dt, segment


def _settings_ints(run_dir, *names):
    """Integer index variables of ``settings.in``."""
    values = {}
    with open(Path(run_dir) / files.SETTINGS_FILE, encoding="utf-8") as fh:
        for line in fh:
            words = line.split()
            if len(words) >= 4 and words[0] == "variable" and words[2] == "index":
                values[words[1]] = words[3]
    try:
        return tuple(int(values[n]) for n in names)
    except (KeyError, ValueError):
        raise SceneError(f"{run_dir / 'settings.in'}: lacks {', '.join(names)}") from None
