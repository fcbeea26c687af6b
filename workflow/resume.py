"""``python -m workflow resume DIR``: continue a run from its last checkpoint.

A stopped, killed or failed run continues from the newest checkpoint that
LAMMPS reads to its end (``checkpoint.STEP.restart``, or an unrenamed
``.part`` that passes the same test; a run killed or failed before its
first checkpoint runs again from step 0); ``--extend DURATION`` lengthens a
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

A run directory is untrusted input (it may come from anyone): before
anything is cut, :func:`regenerate` generates the directory's files again
from its own ``scene.toml`` through the validated path of ``generate``, and
refuses the directory when a deck, settings or data file differs from what
that scene gives, or when a file the resumed run would write is a symbolic
link. The time step and the planned steps come from that regeneration, not
from ``run.json``.
"""
import math
import os
from pathlib import Path
import shutil

from rundir.state import FINAL_STATES, read_state
from rundir import files

from .errors import SceneError
from .lammps_text import lammps_path
from .runner import (checkpoints, promote_checkpoints, read_thermo,
                     restart_readable)

__all__ = ["plan_resume", "cut_outputs", "regenerate"]

#: LAMMPS counts a run's steps in a C int.
MAX_RUN_STEPS = 2**31 - 1


def regenerate(run_dir, limits):
    """The :class:`~workflow.rundir.Plan` of ``run_dir/scene.toml``, checked
    against the directory: every generated file must be a regular file (no
    link) that holds exactly what the scene generates, and no output that a
    resumed run writes, truncates or appends to may be a link. SceneError
    naming the file otherwise."""
    from .rundir import plan
    run_dir = Path(run_dir)
    scene_path = run_dir / files.SCENE_FILE
    for name in files.GENERATED + files.PRODUCED:
        path = run_dir / name
        if path.is_symlink():
            raise SceneError(f"{path}: a symbolic link; a run directory holds its own files "
                             "(resume writes through none)")
    for path in sorted(run_dir.glob(files.CHECKPOINT_GLOB)) + sorted(run_dir.glob("log.*.lammps")):
        if path.is_symlink():
            raise SceneError(f"{path}: a symbolic link; a run directory holds its own files "
                             "(resume writes through none)")
    if not scene_path.is_file():
        raise SceneError(f"{scene_path}: missing; resume regenerates the run's files from it")
    generated = plan(scene_path, limits)
    for name, text in generated.files.items():
        path = run_dir / name
        try:
            same = path.read_bytes() == text.encode("utf-8")
        except FileNotFoundError:
            raise SceneError(f"{path}: missing; `python -m workflow run {scene_path} --out NEW_DIR` "
                             "runs the scene again") from None
        if not same:
            raise SceneError(
                f"{path}: not what {files.SCENE_FILE} generates (edited, or written by another "
                "version of this tool); resume runs only what it generates itself: "
                f"`python -m workflow run {scene_path} --out NEW_DIR` runs the scene again")
    return generated


def _from_the_start(run_dir, state, nsteps, generated):
    """A run killed or failed before its first checkpoint runs again from
    step 0 in its directory: the same data file, seed and binary give the
    same outputs again, so the partial ones are cut away (the log is kept as
    log.N.lammps)."""
    for name in (files.THERMO_FILE, files.ATOM_DUMP_FILE, files.BOND_DUMP_FILE, files.BREAKS_FILE,
                 files.OUTCOME_FILE, files.STOP_FILE):
        (run_dir / name).unlink(missing_ok=True)
    _keep_log(run_dir)
    segment = dict(kind="restart", from_step=0, checkpoint=None, previous_state=state)
    return {}, nsteps, segment, generated


def _run_int(info, key, lo, hi):
    """``run.json``'s integer ``key`` in [lo, hi], or SceneError naming it."""
    value = info.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SceneError(f"run.json: {key} = {str(value)[:40]}: must be an integer in [{lo}, {hi}]")
    return value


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
    _cut_lines(run_dir / files.THERMO_FILE, lambda f: _int(f[0]) < step)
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


def plan_resume(run_dir, extend=None, driver=None, limits=None):
    """Check the directory (:func:`regenerate`), choose the checkpoint, cut
    the outputs back and return ``(extra_vars, nsteps, segment, plan)``
    for :func:`workflow.runner.run_lammps`. The caller holds the directory's
    lock. Nothing is cut or renamed before every check has passed."""
    from .limits import DEFAULT_LIMITS
    limits = limits or DEFAULT_LIMITS
    run_dir = Path(run_dir).resolve()
    try:
        info = read_state(run_dir)
    except ValueError as exc:
        raise SceneError(str(exc)) from None
    state = info.get("state")
    if state == "running":    # the caller holds the lock: its workflow died
        state = "killed"
    if state is None:
        raise SceneError(f"{run_dir}: no run.json, so no run to resume (run it "
                         "with `python -m workflow run`)")
    generated = regenerate(run_dir, limits)
    num = generated.numerics
    dt, nsteps, snapshot_every = num.dt, num.nsteps, num.snapshot_every
    if extend is not None:
        if state not in FINAL_STATES:
            raise SceneError(f"--extend: the run is {state}, not finished; resume "
                             "it first (without --extend)")
        final = run_dir / files.FINAL_RESTART
        if not final.is_file() or final.stat().st_size == 0:
            raise SceneError(f"--extend: {final} is missing or empty")
        step = _run_int(info, "steps", 0, MAX_RUN_STEPS)
        room = min(limits.max_steps, MAX_RUN_STEPS) - step
        longest = room // snapshot_every * snapshot_every * dt
        if not (math.isfinite(extend) and 0 < extend <= longest):
            raise SceneError(f"--extend {extend:g}: must be in (0, {longest:.4g}] s (the run is at "
                             f"step {step} of dt = {dt:.4g} s; at most "
                             f"{min(limits.max_steps, MAX_RUN_STEPS):,} steps)")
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
            if state == "stopped":
                raise SceneError(f"{run_dir}: the run stopped (a stability check) before its "
                                 "first checkpoint; from step 0 it would stop again: change "
                                 "the scene and run it anew")
            return _from_the_start(run_dir, state, nsteps, generated)
        step = int(source.name.split(".")[1])
    try:
        rows = read_thermo(run_dir / files.THERMO_FILE)
    except ValueError as exc:
        raise SceneError(f"{exc}; the run cannot be resumed") from None
    if rows.empty or rows["step"].iloc[0] != 0:
        raise SceneError(f"{run_dir / files.THERMO_FILE}: no line for step 0, needed for "
                         "the energy check of the resumed run")
    e_initial = rows["etotal_J"].iloc[0]
    met_before = int((rows.loc[rows["step"] <= step, "bonds_broken"] > 0).any())
    cut_outputs(run_dir, step, keep_snapshot=step % snapshot_every != 0)
    _keep_log(run_dir)
    extra_vars = dict(resume=1, restart_file=lammps_path("checkpoint", source.name), print_mode="append",
                      dump_append="yes", e_initial=repr(float(e_initial)),
                      met_before=met_before, first_step=step, nsteps=nsteps)
    segment = dict(kind="extend" if extend is not None else "resume",
                   from_step=step, checkpoint=source.name, previous_state=state)
    return extra_vars, nsteps, segment, generated
