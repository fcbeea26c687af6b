"""Running a generated run directory under mpirun: progress, run.json,
checkpoints, clean stops on signals, and resuming.

LAMMPS runs in a process group of its own, started with a parent-death
signal, so that it never outlives the workflow: SIGINT, SIGTERM and SIGHUP
ask it to stop at its next check with a checkpoint (the deck watches for
``DIR/STOP``), a second signal or a grace period that runs out ends the
group, and the death of the workflow (even by SIGKILL) sends mpirun
SIGTERM. ``run.json`` says at every moment what the directory holds
(:mod:`rundir.state`).
"""
import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time

from rundir.atomic import atomic_write_bytes, create_new
from rundir.exits import ExitStatus
from rundir.files import OUTCOME_FILE, RESERVE_FILE, RUN_JSON, STOP_FILE, THERMO_FILE
from rundir.state import RunLock, read_state, write_state
from rundir.styles import OVERLAP_ERROR
from rundir import files
from rundir.formats import RunFileError

from .errors import EnvironmentProblem
from .lammps_text import lammps_path
from .launch import (driver_args, find_driver, find_mpirun, launch, mpi_env,  # noqa: F401
                     mpirun_command)
from .rundir import REPO

#: Space kept free (RESERVE_FILE) for the last word: deleted if run.json
#: cannot be written.
RESERVE_BYTES = 256 * 1024
#: Seconds a stop request may take before the process group is ended.
STOP_GRACE_S = 60.0
_CHECKPOINT = re.compile(r"checkpoint\.(\d+)\.restart(\.part)?$")
KEEP_CHECKPOINTS = 2


def lammps_command(run_dir, np_, driver=None, extra_vars=None, mpirun="mpirun"):
    """The mpirun command line that runs ``impact.in`` in the run directory,
    started there: every path LAMMPS sees is a name the project chose,
    relative to it, so that the directory's own path (a space, a quote, $,
    non-ASCII) never reaches LAMMPS's input parser."""
    args = driver_args(files.DECK_FILE, files.LOG_FILE,
                       dict({"run_dir": "."}, **(extra_vars or {})))
    return mpirun_command(np_, args, driver=driver, mpirun=mpirun)


# ---------------------------------------------------------------- progress
def read_thermo(path):
    """The complete rows of a thermo.txt still being written
    (:func:`rundir.formats.read_thermo` with ``growing``)."""
    from rundir.formats import read_thermo as read
    return read(path, growing=True)


def read_thermo_ends(path):
    """The first and last rows of a thermo.txt still being written
    (:func:`rundir.formats.read_thermo_ends`)."""
    from rundir.formats import read_thermo_ends as read
    return read(path)


def last_step(path):
    """The step of thermo.txt's last complete row; 0 without one (or in a
    damaged or unreadable file, which the run's end reports)."""
    try:
        last = read_thermo_ends(path)[1]
    except (ValueError, OSError):
        return 0
    return last["step"] if last else 0


class Progress:
    """Progress lines from thermo.txt: simulated time, steps/s, breaks, ETA."""

    def __init__(self, thermo, nsteps, dt, stream=None, every=10.0, start_step=0):
        self.thermo, self.nsteps, self.dt = Path(thermo), nsteps, dt
        self.stream, self.every = stream or sys.stdout, every
        self.t0 = time.monotonic()
        # (wall, step) the rate is measured from: a resumed segment's own steps
        self.first = (self.t0, start_step)
        self.last_print = -1e9
        self.last_step = None

    def line(self, now, row):
        step, t, broken = int(row["step"]), row["time_s"], int(row["bonds_broken"])
        wall0, step0 = self.first
        rate = (step - step0) / (now - wall0) if now > wall0 and step > step0 else 0.0
        eta = (self.nsteps - step) / rate if rate > 0 else float("nan")
        return (f"[{now - self.t0:7.1f} s] t = {t:.4g} of {self.nsteps * self.dt:.4g} s"
                f" ({100.0 * step / self.nsteps:5.1f} %), step {step}/{self.nsteps},"
                f" {rate:.0f} steps/s, bonds broken {broken}, ETA "
                + (f"{eta:.0f} s" if eta == eta else "?"))

    def poll(self, force=False):
        now = time.monotonic()
        if not force and now - self.last_print < self.every:
            return
        try:
            last = read_thermo_ends(self.thermo)[1]
        except ValueError:      # a damaged file: the run's end will say more
            return
        if last is None:
            return
        if force or last["step"] != self.last_step:
            print(self.line(now, last), file=self.stream, flush=True)
            self.last_step = last["step"]
        self.last_print = now


def git_commit(short=False):
    """HEAD of the repository, with ``-dirty`` if tracked files changed;
    None outside a git checkout."""
    try:
        rev = ["rev-parse", "--short=12", "HEAD"] if short else ["rev-parse", "HEAD"]
        sha = subprocess.run(["git", "-C", str(REPO)] + rev,
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True,
                               text=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def lammps_version(log):
    """The LAMMPS version a log names (None if it names none)."""
    from rundir.formats import read_log
    try:
        return read_log(log).version
    except (OSError, ValueError):
        return None


# ---------------------------------------------------------------- outcomes
def run_end(run_dir, output=()):
    """How the run ended: ``(end, message, limit)`` with ``end`` one of
    ``duration``, ``settled``, ``stopped``, ``interrupted``, ``failed``.

    ``end`` and ``limit`` come from the deck's ``outcome.txt``; without one
    the run failed, with the first ERROR line of the log or of the
    ``output`` of mpirun (another rank's) as the message, except the pair
    style's overlap stop (``limit = 'overlap'``). ``message`` is the deck's
    explanation, its last ``impact.in:`` line in the log."""
    from rundir.formats import read_log, read_outcome
    run_dir = Path(run_dir)
    try:
        outcome = read_outcome(run_dir / OUTCOME_FILE)
    except (OSError, ValueError):
        outcome = None
    try:
        log = run_dir / files.LOG_FILE
        words = [ln.strip() for ln in open(log, errors="replace") if ln.startswith(f"{files.DECK_FILE}: ")]
        errors = read_log(log).errors
    except (OSError, ValueError):
        words, errors = [], []
    errors += [ln.strip() for ln in output if ln.startswith("ERROR")]
    if outcome is not None:
        return outcome["end"], (words[-1] if words else None), outcome["limit"]
    if not errors:
        return "failed", None, None
    if OVERLAP_ERROR in errors[0]:
        return "stopped", errors[0], "overlap"
    return "failed", errors[0], None


# ---------------------------------------------------------------- checkpoints
def checkpoints(run_dir):
    """``[(step, path, complete)]`` of the checkpoints, oldest first."""
    out = []
    for p in Path(run_dir).iterdir():
        m = _CHECKPOINT.fullmatch(p.name)
        if m:
            out.append((int(m.group(1)), p, m.group(2) is None))
    return sorted(out)


def promote_checkpoints(run_dir, ended=False):
    """Rename each ``.part`` checkpoint that is complete (a later one exists,
    or LAMMPS has ended: ``ended``) and not empty to its final name; keep
    the newest KEEP_CHECKPOINTS complete ones, delete the older."""
    found = checkpoints(run_dir)
    parts = [(s, p) for s, p, done in found if not done]
    newest_part = parts[-1][0] if parts else None
    for step, path in parts:
        if step == newest_part and not ended:
            continue
        try:
            if path.stat().st_size > 0:
                os.replace(path, path.with_name(f"checkpoint.{step}.restart"))
        except FileNotFoundError:
            pass
    done = [(s, p) for s, p, ok in checkpoints(run_dir) if ok]
    for step, path in done[:-KEEP_CHECKPOINTS]:
        path.unlink(missing_ok=True)
    for step, path, ok in checkpoints(run_dir):    # parts older than a complete one
        if not ok and done and step <= done[-1][0]:
            path.unlink(missing_ok=True)


def _one_header(path):
    """thermo.txt with its first header line only: LAMMPS's ``fix print``
    writes its title again when a resumed run appends to the file. Left as it
    is when it cannot be rewritten (a full disk): its readers skip comments."""
    try:
        lines = Path(path).read_bytes().split(b"\n")
    except OSError:
        return
    headers = [i for i, line in enumerate(lines) if line.startswith(b"#")]
    if len(headers) < 2:
        return
    drop = set(headers[1:])
    try:
        atomic_write_bytes(path, b"\n".join(line for i, line in enumerate(lines) if i not in drop))
    except OSError:
        pass


def restart_contents(path, driver=None, attempts=2):
    """``(atoms, step)`` that the restart file ``path`` holds if LAMMPS
    reads it to its end, else None: LAMMPS judged the file (an ``ERROR``
    line of its own; the check runs nothing but ``read_restart``). LAMMPS
    runs in the file's directory and is given its name only (a checkpoint's
    name, ``checkpoint.STEP.restart``): what the directory's path holds (a
    space, a quote, ``$``) never reaches LAMMPS's parser.

    A check that ends without LAMMPS's word (MPI failed to start, a signal,
    the driver missing) says nothing of the file: it is tried ``attempts``
    times, then :class:`EnvironmentProblem` is raised, so that a good
    checkpoint is never set aside for a busy or broken machine."""
    driver = driver or find_driver()
    path = Path(path)
    why = ""
    for _ in range(attempts):
        with tempfile.TemporaryDirectory() as tmp:
            deck = Path(tmp) / "check.in"
            deck.write_text(f"read_restart {lammps_path('checkpoint', path.name)}\n"
                            'print "restart holds $(atoms) $(step)"\n')
            try:
                proc = subprocess.run([str(driver), "-in", str(deck), "-log", "none", "-nocite"],
                                      cwd=path.parent, capture_output=True, timeout=600,
                                      env=mpi_env())
            except (OSError, subprocess.TimeoutExpired) as exc:
                why = str(exc)
                continue
        out = (proc.stdout + proc.stderr).decode("utf-8", "replace").splitlines()
        if proc.returncode == 0:
            for line in out:
                words = line.split()
                if words[:2] == ["restart", "holds"] and len(words) == 4:
                    try:
                        return int(words[2]), int(words[3])
                    except ValueError:
                        return None
            return None
        if any(line.startswith("ERROR") for line in out):
            return None
        why = f"exit status {proc.returncode}" + (f": {out[-1].strip()[:200]}" if out else "")
    raise EnvironmentProblem(f"{path}: LAMMPS could not check this checkpoint ({why}); "
                             "it is left as it is: try again")


def restart_readable(path, driver=None):
    """True if LAMMPS reads the restart file ``path`` to its end
    (:func:`restart_contents`)."""
    return restart_contents(path, driver) is not None


# ---------------------------------------------------------------- running
class _Signals:
    """SIGINT / SIGTERM / SIGHUP while LAMMPS runs: the first asks for a
    clean stop (DIR/STOP), a second ends the process group at once."""

    def __init__(self, run_dir, stream):
        self.stop_file = Path(run_dir) / STOP_FILE
        self.stream = stream
        self.received = None
        self.requested_at = None
        self.hard = False
        self.previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.stop_file.unlink(missing_ok=True)

    def _handle(self, signum, frame):
        if self.received is None:
            self.received = signal.Signals(signum).name
            self.requested_at = time.monotonic()
            try:
                self.stop_file.touch()
            except OSError:
                self.hard = True
            print(f"\n{self.received}: stopping LAMMPS at its next check with a "
                  f"checkpoint (a second signal ends it at once)", file=self.stream,
                  flush=True)
        else:
            self.hard = True


def _disk_full(path):
    try:
        st = os.statvfs(path)
        return st.f_bavail * st.f_frsize < 64 * 1024
    except OSError:
        return False


def end_state(run_dir, end, message, limit, status, signame=None):
    """How a LAMMPS run that ended is recorded: ``(state, exit code, extra
    run.json fields, message)`` from the deck's outcome (``end``,
    ``message``, ``limit`` of :func:`run_end`), LAMMPS's exit ``status``
    (0 through the Python module) and the signal the workflow received, if
    any. The one rule for :func:`run_lammps` and the sweep's library engine."""
    if end in ("duration", "settled"):
        final = Path(run_dir) / files.FINAL_RESTART
        if not final.is_file() or final.stat().st_size == 0:
            end, message = "failed", (f"{final.name} is missing or empty"
                                      + (" (disk full)" if _disk_full(run_dir) else ""))
    if end in ("duration", "settled") and status == 0:
        return ("complete" if end == "duration" else "settled"), ExitStatus.OK, {}, message
    if end == "stopped":
        return "stopped", ExitStatus.STOPPED, dict(limit=limit), message
    if end == "interrupted" or signame is not None:
        return ("killed", ExitStatus.INTERRUPTED, dict(signal=signame or "unknown"),
                message or f"ended by {signame} before it could write a checkpoint")
    full = _disk_full(run_dir)
    if message is None:
        message = (f"mpirun exited with status {status}"
                   + (f" (signal {signal.Signals(-status).name})" if status < 0 else "")
                   + "; a rank died or LAMMPS failed without an ERROR line")
    if full:
        message = f"the disk is full: {message}"
    return "failed", (ExitStatus.FILESYSTEM if full else ExitStatus.LAMMPS_FAILED), \
        dict(error=message), message


def run_lammps(run_dir, np_, nsteps=None, *, seed=None, progress_every=10.0,
               stream=None, driver=None, lock=None, extra_vars=None,
               segment=None):
    """Run LAMMPS on ``run_dir`` under ``mpirun -np np_``; keep ``run.json``
    truthful throughout. Returns an :class:`~rundir.exits.ExitStatus`.

    The time step and the planned steps are the directory's own
    (``derived.json``, which generate wrote with the deck's settings);
    ``nsteps`` is given only where a segment ends elsewhere (``resume
    --extend``). ``lock``: the directory's :class:`RunLock` if the caller
    holds it; ``extra_vars``: more ``-var`` settings (a resume's);
    ``segment``: what this segment is, recorded in ``run.json``
    (``{'kind': 'resume', ...}``).
    """
    from rundir import RunDir
    from .ranks import balance_every
    run_dir = Path(run_dir).resolve()
    run = RunDir(run_dir)
    numerics = run.derived().numerics
    if numerics.dt is None or numerics.nsteps is None:
        raise RunFileError(run.path / files.DERIVED_FILE, "numerics.dt or numerics.nsteps is missing")
    dt = numerics.dt
    nsteps = numerics.nsteps if nsteps is None else int(nsteps)
    mpirun = find_mpirun()
    driver = driver or find_driver()
    if np_ > 1:     # fragments fly apart unevenly: rebalance (workflow.ranks)
        extra_vars = dict({"balance_every": balance_every(np_)}, **(extra_vars or {}))
    own_lock = lock is None
    if own_lock:
        lock = RunLock(run_dir).acquire()
    try:
        return _run(run_dir, np_, nsteps, dt, seed, progress_every, stream, driver,
                    lock, extra_vars or {}, segment, mpirun)
    finally:
        if own_lock:
            lock.release()


def _run(run_dir, np_, nsteps, dt, seed, progress_every, stream, driver, lock,
         extra_vars, segment, mpirun):
    """:func:`run_lammps` with the lock held: run.json and the reserve
    before LAMMPS starts, the run under its signals, how it ended."""
    cmd = lammps_command(run_dir, np_, driver=driver, extra_vars=extra_vars,
                         mpirun=mpirun)
    info, seg = _record_start(run_dir, cmd, np_, nsteps, dt, seed, segment)
    reserve = _reserve_space(run_dir, info)
    print("running: " + " ".join(shlex.quote(c) for c in cmd), file=stream, flush=True)

    (run_dir / STOP_FILE).unlink(missing_ok=True)
    (run_dir / OUTCOME_FILE).unlink(missing_ok=True)     # an earlier segment's
    prog = Progress(run_dir / THERMO_FILE, nsteps, dt, stream=stream, every=progress_every,
                    start_step=(segment or {}).get("from_step", 0))
    done, signame = _launch_watched(run_dir, cmd, prog, info, stream)
    status, tail = done.returncode, done.output
    prog.poll(force=True)
    if seg["kind"] in ("resume", "extend"):
        _one_header(run_dir / THERMO_FILE)
    promote_checkpoints(run_dir, ended=status in (0, 9))
    steps = last_step(run_dir / THERMO_FILE)
    end, message, limit = run_end(run_dir, tail)
    _record_outputs(run_dir, info, seg, done, steps, end, message)

    state, code, fields, message = end_state(run_dir, end, message, limit, status, signame)
    written = _write_end(run_dir, info, state, code, fields, message, reserve, stream)
    if written is None:
        return ExitStatus.FILESYSTEM
    state, code, message = written
    reserve.unlink(missing_ok=True)
    _say_end(run_dir, info, state, message, status, tail, stream)
    return code


def _record_start(run_dir, cmd, np_, nsteps, dt, seed, segment):
    """run.json at the start of a segment (``running``, the segments
    before it kept for a resume): ``(info, seg)``, the fields to record
    and this segment's entry in ``info['segments']``."""
    previous = read_state(run_dir) if segment else {"state": None}
    info = {k: v for k, v in previous.items() if k not in ("detail",)}
    segments = info.get("segments", [])
    start = time.time()
    seg = dict(segment or {"kind": "run"}, command=cmd, np=np_,
               started=time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(start)))
    segments.append(seg)
    info.update(command=cmd, np=np_, seed=seed, nsteps_planned=nsteps, dt=dt,
                git_commit=git_commit(), host=os.uname().nodename, pid=os.getpid(),
                segments=segments)
    info.setdefault("started", seg["started"])
    for key in ("error", "limit", "signal"):    # of an earlier segment
        info.pop(key, None)
    write_state(run_dir, info, "running", detail=f"LAMMPS started {seg['started']}")
    return info, seg


def _reserve_space(run_dir, info):
    """Write the reserve (RESERVE_BYTES kept for the last word); its path.
    Without room for it the run fails before LAMMPS starts (OSError)."""
    reserve = run_dir / RESERVE_FILE
    try:
        reserve.unlink(missing_ok=True)     # never written through a link
        with create_new(reserve) as fh:
            fh.write(b"\0" * RESERVE_BYTES)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        reserve.unlink(missing_ok=True)
        write_state(run_dir, info, "failed", error="no space for the run's outputs")
        raise OSError(exc.errno, f"{exc.strerror} (no room for the run's outputs)",
                      str(run_dir)) from None
    return reserve


def _launch_watched(run_dir, cmd, prog, info, stream):
    """Run ``cmd`` under :func:`launch` with progress, checkpoints promoted
    as they come and signals handled: ``(done, the name of the signal
    received or None)``."""
    def poll():
        prog.poll()
        promote_checkpoints(run_dir)

    with _Signals(run_dir, stream) as sigs:
        def should_stop():
            return sigs.hard or (sigs.requested_at is not None
                                 and time.monotonic() - sigs.requested_at > STOP_GRACE_S)
        try:
            done = launch(cmd, cwd=run_dir, on_poll=poll, should_stop=should_stop)
        except EnvironmentProblem as exc:
            write_state(run_dir, info, "failed", error=str(exc))
            raise
        signame = sigs.received
    return done, signame


def _record_outputs(run_dir, info, seg, done, steps, end, message):
    """What the segment did, into its entry ``seg`` and the run's ``info``
    (wall time summed over the segments)."""
    segments = info["segments"]
    seg.update(wall_time_s=done.wall_s, exit_status=done.returncode, end=end,
               max_rss_bytes=done.max_rss_bytes, cpu_s=done.cpu_s)   # the largest rank's peak
    info.update(wall_time_s=sum(s["wall_time_s"] for s in segments
                                if isinstance(s.get("wall_time_s"), (int, float))),
                steps=steps, end=end, end_message=message,
                exit_status=done.returncode, lammps_version=lammps_version(run_dir / files.LOG_FILE),
                checkpoints=[p.name for _, p, ok in checkpoints(run_dir) if ok])


def _write_end(run_dir, info, state, code, fields, message, reserve, stream):
    """run.json at the end: ``(state, code, message)`` as written, a full
    disk turning them into a failure (the reserve freed for that word);
    None when run.json cannot be written at all (said on ``stream``)."""
    try:
        write_state(run_dir, info, state, detail=message, **fields)
    except OSError:
        # the disk filled up under the run: free the reserve, say so
        reserve.unlink(missing_ok=True)
        state, code = "failed", ExitStatus.FILESYSTEM
        if not (message or "").startswith("the disk is full"):
            message = f"the disk is full: {message}" if message else "the disk is full"
        try:
            write_state(run_dir, info, state, detail=message, error=message)
        except OSError as exc:
            print(f"error: cannot write {run_dir / RUN_JSON}: {exc.strerror or exc}",
                  file=stream, flush=True)
            return None
    return state, code, message


def _say_end(run_dir, info, state, message, status, tail, stream):
    """How the run ended, on ``stream`` (nothing for a complete run)."""
    if state == "settled":
        print(message, file=stream, flush=True)
    elif state == "killed":
        resume = ("; continue with: python -m workflow resume " + shlex.quote(str(run_dir))
                  if info["checkpoints"] else "")
        print(f"run {state}: {message}{resume}", file=stream, flush=True)
    elif state in ("stopped", "failed"):
        print(f"run {state} (exit status {status}): {message}", file=stream)
        if state == "failed":
            print("last output:\n" + "".join(tail), file=stream, end="", flush=True)
