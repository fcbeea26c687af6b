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

What is cut away is kept in ``DIR/.resume-undo`` (:class:`ResumeUndo`) while
the resumed segment runs: a segment that fails before it gets as far as the
run had been leaves the directory byte for byte as it was.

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
import re
import shutil
import stat

from rundir.state import FINAL_STATES, read_state
from rundir import files

from .errors import SceneError
from .lammps_text import lammps_path
from .runner import (checkpoints, promote_checkpoints, read_thermo,
                     restart_contents)

__all__ = ["plan_resume", "cut_outputs", "cut_points", "regenerate", "ResumeUndo"]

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


def _from_the_start(run_dir, state, nsteps, generated, undo):
    """A run killed or failed before its first checkpoint runs again from
    step 0 in its directory: the same data file, seed and binary give the
    same outputs again, so the partial ones are cut away (the log is kept as
    log.N.lammps)."""
    names = (files.THERMO_FILE, files.ATOM_DUMP_FILE, files.BOND_DUMP_FILE, files.BREAKS_FILE,
             files.OUTCOME_FILE, files.STOP_FILE)
    if undo is not None:
        undo.save({}, moved=names[:4])      # moved, not copied: a dump can be gigabytes
    for name in names:
        (run_dir / name).unlink(missing_ok=True)
    if undo is not None:
        undo.keep_log()
    else:
        _keep_log(run_dir)
    segment = dict(kind="restart", from_step=0, checkpoint=None, previous_state=state)
    return {}, nsteps, segment, generated


class ResumeUndo:
    """What a resume changes in its run directory, kept in
    ``DIR/.resume-undo`` while its segment runs, so that a resume that gets
    no further than the run had been puts the directory back byte for byte:
    the bytes cut away from each output (outputs deleted to run from step 0
    are moved there whole), ``run.json``, ``outcome.txt`` and ``STOP`` as they
    were, hard links to the checkpoints (the segment prunes old ones), the
    name the log was kept under and the names there were. Checkpoints set
    aside as unreadable before (a judgement of their content) stay so.

    The record is read back as untrusted input (a run directory may come
    from anyone): names only from the fixed lists here, never a path, and
    every file opened without following a link."""

    WHOLE = (files.RUN_JSON, files.OUTCOME_FILE, files.STOP_FILE)
    OUTPUTS = (files.THERMO_FILE, files.BREAKS_FILE, files.ATOM_DUMP_FILE, files.BOND_DUMP_FILE)
    RECORD = "undo.json"
    _LOG = re.compile(r"log\.[1-9][0-9]{0,8}\.lammps")
    _CHECKPOINT = re.compile(r"checkpoint\.[0-9]{1,10}\.restart")

    def __init__(self, run_dir):
        self.run_dir = Path(run_dir)
        self.dir = self.run_dir / files.RESUME_UNDO_DIR

    # ---- before the cut
    def save(self, cuts, moved=()):
        """Keep the bytes beyond each ``{name: offset}`` of ``cuts`` before
        they are cut away; the outputs in ``moved`` are moved here whole
        (they are to be deleted)."""
        from rundir.atomic import atomic_write_json, create_new
        from .runner import last_step
        self.discard()
        self.dir.mkdir()
        names = sorted(p.name for p in self.run_dir.iterdir()
                       if p.name not in (files.LOCK, files.RESUME_UNDO_DIR))
        step = last_step(self.run_dir / files.THERMO_FILE)
        kept = {}
        for name, offset in dict({n: 0 for n in self.WHOLE}, **cuts).items():
            path = self.run_dir / name
            if not _regular(path):
                continue
            with _open_nofollow(path, os.O_RDONLY) as src, create_new(self.dir / name) as dst:
                src.seek(offset)
                shutil.copyfileobj(src, dst)
                dst.flush()
                os.fsync(dst.fileno())
            kept[name] = dict(offset=offset, size=path.stat().st_size)
        moved = [n for n in moved if _regular(self.run_dir / n)]
        for name in moved:
            kept[name] = dict(offset=0, size=(self.run_dir / name).stat().st_size)
        links = sorted(p.name for p in self.run_dir.glob(files.CHECKPOINT_GLOB)
                       if self._CHECKPOINT.fullmatch(p.name) and _regular(p))
        # the record first: a move or link it lists but that did not happen
        # is skipped by restore, and a record that could not be written
        # leaves only copies to discard
        atomic_write_json(self.dir / self.RECORD, dict(files=kept, names=names, last_step=step,
                                                       checkpoints=links, log=None))
        for name in moved:
            os.rename(self.run_dir / name, self.dir / name)
        for name in links:
            try:
                os.link(self.run_dir / name, self.dir / name, follow_symlinks=False)
            except OSError:      # no hard links here: a pruned checkpoint stays pruned
                pass

    def keep_log(self):
        """``log.lammps`` kept as ``log.N.lammps`` (:func:`_keep_log`), remembered."""
        from rundir.atomic import atomic_write_json
        kept_as = _keep_log(self.run_dir)
        if kept_as:
            atomic_write_json(self.dir / self.RECORD, dict(self._record(), log=kept_as))

    # ---- after the segment
    def settle(self, state=None):
        """After the segment (or before a resume, for one whose workflow
        died): undo it if it got no further than the run had been and did
        not finish (a LAMMPS error, a rank killed, a disk full, the workflow
        killed just after the cut); keep it otherwise (progress, with its own
        checkpoints). True if it was undone. A record that is not one this
        class wrote is discarded, never acted on."""
        from .runner import last_step
        try:
            record = self._record()
        except (OSError, ValueError):
            self.discard()
            return False
        undo = (state not in ("complete", "settled", "stopped")
                and (record.get("restoring")
                     or last_step(self.run_dir / files.THERMO_FILE) <= record["last_step"]))
        if undo:
            self.restore(record)
        self.discard()
        return bool(undo)

    def restore(self, record=None):
        """Put the directory back as :meth:`save` found it. Marked in the
        record first, so that a restore cut short is finished by the next
        :meth:`settle` (each step may be done twice)."""
        from rundir.atomic import atomic_write_json
        try:
            record = record or self._record()
        except FileNotFoundError:      # nothing was cut yet
            return
        atomic_write_json(self.dir / self.RECORD, dict(record, restoring=True))
        log = record["log"]
        if log and _regular(self.run_dir / log):
            os.replace(self.run_dir / log, self.run_dir / files.LOG_FILE)
        for name in record["checkpoints"]:      # pruned by the segment
            if not os.path.lexists(self.run_dir / name) and _regular(self.dir / name):
                os.link(self.dir / name, self.run_dir / name, follow_symlinks=False)
        for p in list(self.run_dir.iterdir()):   # what the segment added
            if p.name not in record["names"] and p.name != files.LOCK and _regular(p):
                p.unlink()
        for name, kept in record["files"].items():
            path, saved = self.run_dir / name, self.dir / name
            if kept["offset"] == 0:
                if _regular(saved):            # not yet put back
                    os.replace(saved, path)
                continue
            with _open_nofollow(path, os.O_RDWR) as dst, _open_nofollow(saved, os.O_RDONLY) as src:
                dst.truncate(kept["offset"])
                dst.seek(kept["offset"])
                shutil.copyfileobj(src, dst)
                dst.flush()
                os.fsync(dst.fileno())
            if path.stat().st_size != kept["size"]:
                raise OSError(f"{path}: restored to {path.stat().st_size} bytes, not {kept['size']}")

    def discard(self):
        if self.dir.is_symlink() or (os.path.lexists(self.dir) and not self.dir.is_dir()):
            self.dir.unlink()
        elif self.dir.exists():
            shutil.rmtree(self.dir)

    def _record(self):
        """The record, checked: ValueError unless every name is one of this
        class's and every number a count."""
        import json
        if self.dir.is_symlink() or not self.dir.is_dir():
            raise FileNotFoundError(self.dir)
        with _open_nofollow(self.dir / self.RECORD, os.O_RDONLY) as fh:
            record = json.loads(fh.read().decode("utf-8"))

        def count(v):
            return isinstance(v, int) and not isinstance(v, bool) and v >= 0
        ok = (isinstance(record, dict)
              and isinstance(record.get("files"), dict)
              and all(n in self.WHOLE + self.OUTPUTS and isinstance(k, dict)
                      and count(k.get("offset")) and count(k.get("size"))
                      for n, k in record["files"].items())
              and isinstance(record.get("names"), list)
              and all(isinstance(n, str) and n not in ("", ".", "..") and "/" not in n
                      and "\0" not in n for n in record["names"])
              and isinstance(record.get("checkpoints"), list)
              and all(isinstance(n, str) and self._CHECKPOINT.fullmatch(n) for n in record["checkpoints"])
              and (record.get("log") is None
                   or (isinstance(record["log"], str) and self._LOG.fullmatch(record["log"])))
              and count(record.get("last_step"))
              and isinstance(record.get("restoring", False), bool))
        if not ok:
            raise ValueError(f"{self.dir / self.RECORD}: not a record this tool wrote")
        return record


def _regular(path):
    """A regular file at ``path`` itself (a link is not followed)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def _open_nofollow(path, flags):
    """``path`` opened as a binary file, never through a link."""
    return os.fdopen(os.open(path, flags | os.O_NOFOLLOW), "r+b" if flags & os.O_RDWR else "rb")


def _run_int(info, key, lo, hi):
    """``run.json``'s integer ``key`` in [lo, hi], or SceneError naming it."""
    value = info.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SceneError(f"{files.RUN_JSON}: {key} = {str(value)[:40]}: must be an integer in [{lo}, {hi}]")
    return value


def _lines_cut(path, keep):
    """Where the text file ``path`` is cut: before its first data line for
    which ``keep(fields)`` is false (comment lines are kept); None without
    the file."""
    path = Path(path)
    if not path.exists():
        return None
    offset = 0
    with open(path, "rb") as fh:
        for raw in fh:
            line = raw.decode("ascii", "replace")
            if not line.startswith("#") and line.strip():
                if not raw.endswith(b"\n") or not keep(line.split()):
                    break
            offset += len(raw)
    return offset


def _dump_cut(path, step):
    """Where a LAMMPS text dump is cut: before its first snapshot of a step
    >= ``step`` (or an unreadable one); None without the file."""
    path = Path(path)
    if not path.exists():
        return None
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
            return pos
    return block[0]


def cut_points(run_dir, step, keep_snapshot=False):
    """``{name: offset}``: where each output of ``run_dir`` is cut back to
    checkpoint step ``step``. The resumed run writes the thermo line of
    ``step`` again, and its snapshot only if ``step`` is a snapshot step:
    ``keep_snapshot`` keeps the one a settled run wrote at its last step."""
    run_dir = Path(run_dir)
    cuts = {files.THERMO_FILE: _lines_cut(run_dir / files.THERMO_FILE, lambda f: _int(f[0]) < step),
            files.BREAKS_FILE: _lines_cut(run_dir / files.BREAKS_FILE, lambda f: _int(f[0]) <= step)}
    for name in (files.ATOM_DUMP_FILE, files.BOND_DUMP_FILE):
        cuts[name] = _dump_cut(run_dir / name, step + 1 if keep_snapshot else step)
    return {name: offset for name, offset in cuts.items() if offset is not None}


def cut_outputs(run_dir, step, keep_snapshot=False, undo=None):
    """Cut every output of ``run_dir`` back to checkpoint step ``step``
    (:func:`cut_points`), the bytes cut away kept by ``undo`` first."""
    cuts = cut_points(run_dir, step, keep_snapshot)
    if undo is not None:
        undo.save(cuts)
    for name, offset in cuts.items():
        os.truncate(Path(run_dir) / name, offset)


def _int(text):
    try:
        return int(float(text))
    except ValueError:
        return math.inf


def _keep_log(run_dir):
    """``log.lammps`` renamed ``log.N.lammps`` (N = 1, 2, ...); its new name,
    or None without one."""
    log = Path(run_dir) / files.LOG_FILE
    if not log.exists():
        return None
    n = 1
    while (Path(run_dir) / f"log.{n}.lammps").exists():
        n += 1
    os.rename(log, Path(run_dir) / f"log.{n}.lammps")
    return f"log.{n}.lammps"


def _extend_source(run_dir, info, state, extend, num, atoms, limits, driver):
    """``(final.restart, its step, the steps planned)`` to run a finished
    run ``extend`` seconds longer, every bound checked first."""
    if state not in FINAL_STATES:
        raise SceneError(f"--extend: the run is {state}, not finished; resume "
                         "it first (without --extend)")
    final = run_dir / files.FINAL_RESTART
    if not final.is_file() or final.stat().st_size == 0:
        raise SceneError(f"--extend: {final} is missing or empty")
    step = _run_int(info, "steps", 0, MAX_RUN_STEPS)
    holds = restart_contents(final, driver)
    if holds != (atoms, step):
        raise SceneError(f"--extend: {final} " + ("is not a restart file LAMMPS reads" if holds is None
                         else f"holds {holds[0]} elements at step {holds[1]}, not this run's "
                              f"{atoms} at its last step {step} (another run's?)"))
    dt, snapshot_every = num.dt, num.snapshot_every
    room = min(limits.max_steps, MAX_RUN_STEPS) - step
    longest = room // snapshot_every * snapshot_every * dt
    if not (math.isfinite(extend) and 0 < extend <= longest):
        raise SceneError(f"--extend {extend:g}: must be in (0, {longest:.4g}] s (the run is at "
                         f"step {step} of dt = {dt:.4g} s; at most "
                         f"{min(limits.max_steps, MAX_RUN_STEPS):,} steps)")
    extra = math.ceil(extend / (dt * snapshot_every) * (1 - 1e-12)) * snapshot_every
    return final, step, step + extra    # from where it ended (a settled run ended early)


def _newest_checkpoint(run_dir, atoms, driver):
    """The newest checkpoint LAMMPS reads to its end (a ``.part`` that does
    is renamed complete; one that does not is set aside ``.unreadable``), or
    None. One that reads but holds another element count or step than its
    name and the scene say is refused: another run's."""
    promote_checkpoints(run_dir)
    for step, path, complete in sorted(checkpoints(run_dir), reverse=True):
        holds = restart_contents(path, driver)
        if holds is None:
            # truncated (killed while writing, or disk full): kept, not used
            path.rename(path.with_name(path.name + ".unreadable"))
            continue
        if holds != (atoms, step):
            raise SceneError(f"{path}: holds {holds[0]} elements at step {holds[1]}, not this "
                             f"run's {atoms} at step {step} (a checkpoint of another run?); "
                             "move it out of the directory to resume from an earlier one")
        if not complete:
            path = path.rename(path.with_name(f"checkpoint.{step}.restart"))
        return path
    return None


def plan_resume(run_dir, extend=None, driver=None, limits=None, undo=None):
    """Check the directory (:func:`regenerate`), choose the checkpoint, cut
    the outputs back and return ``(extra_vars, nsteps, segment, plan)``
    for :func:`workflow.runner.run_lammps`. The caller holds the directory's
    lock. Nothing is cut or renamed before every check has passed; what is
    cut is kept by ``undo`` (a :class:`ResumeUndo`, whose ``settle`` the
    caller calls when the segment has ended), if given."""
    from .limits import DEFAULT_LIMITS
    limits = limits or DEFAULT_LIMITS
    run_dir = Path(run_dir).resolve()
    try:
        info = read_state(run_dir)
    except ValueError as exc:
        raise SceneError(str(exc)) from None
    state = info.get("state")
    segments = info.get("segments", [])
    if not isinstance(segments, list) or not all(isinstance(x, dict) for x in segments):
        raise SceneError(f"{run_dir / files.RUN_JSON}: segments = {str(segments)[:40]}: must be "
                         "a list of segment records (JSON objects)")
    if state == "running":    # the caller holds the lock: its workflow died
        state = "killed"
    if state is None:
        raise SceneError(f"{run_dir}: no {files.RUN_JSON}, so no run to resume (run it "
                         "with `python -m workflow run`)")
    generated = regenerate(run_dir, limits)
    num = generated.numerics
    nsteps, snapshot_every = num.nsteps, num.snapshot_every
    atoms = generated.derived.system.atoms
    if extend is not None:
        source, step, nsteps = _extend_source(run_dir, info, state, extend, num, atoms, limits, driver)
    else:
        if state in FINAL_STATES:
            raise SceneError(f"{run_dir}: the run is already {state}; use --extend "
                             "DURATION to run it longer")
        source = _newest_checkpoint(run_dir, atoms, driver)
        if source is None:
            if state == "stopped":
                raise SceneError(f"{run_dir}: the run stopped (a stability check) before its "
                                 "first checkpoint; from step 0 it would stop again: change "
                                 "the scene and run it anew")
            return _from_the_start(run_dir, state, nsteps, generated, undo)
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
    cut_outputs(run_dir, step, keep_snapshot=step % snapshot_every != 0, undo=undo)
    if undo is not None:
        undo.keep_log()
    else:
        _keep_log(run_dir)
    extra_vars = dict(resume=1, restart_file=lammps_path("checkpoint", source.name), print_mode="append",
                      dump_append="yes", e_initial=repr(float(e_initial)),
                      met_before=met_before, first_step=step, nsteps=nsteps)
    segment = dict(kind="extend" if extend is not None else "resume",
                   from_step=step, checkpoint=source.name, previous_state=state)
    return extra_vars, nsteps, segment, generated
