"""Running a generated run directory under mpirun: progress, run.json,
checkpoints, clean stops on signals, and resuming.

LAMMPS runs in a process group of its own, started with a parent-death
signal, so that it never outlives the workflow: SIGINT, SIGTERM and SIGHUP
ask it to stop at its next check with a checkpoint (the deck watches for
``DIR/STOP``), a second signal or a grace period that runs out ends the
group, and the death of the workflow (even by SIGKILL) sends mpirun
SIGTERM. ``run.json`` says at every moment what the directory holds
(:mod:`workflow.runstate`).
"""
from collections import deque
import ctypes
import os
from pathlib import Path
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from .errors import EnvironmentProblem, ExitStatus
from .rundir import REPO
from .runstate import (DECK_ENDS, RUN_JSON, THERMO_COLUMNS, RunLock, read_state,
                       write_state)

STOP_FILE = "STOP"
#: Space kept free for the last word: deleted if run.json cannot be written.
RESERVE_FILE = ".reserve"
RESERVE_BYTES = 256 * 1024
#: Seconds a stop request may take before the process group is ended.
STOP_GRACE_S = 60.0
_CHECKPOINT = re.compile(r"checkpoint\.(\d+)\.restart(\.part)?$")
KEEP_CHECKPOINTS = 2


# ---------------------------------------------------------------- environment
def find_driver():
    """Path of the project's LAMMPS driver (build/lmp)."""
    from .lammps_styles import build_dir
    path = build_dir() / "lmp"
    if not path.is_file() or not os.access(path, os.X_OK):
        raise EnvironmentProblem(f"LAMMPS driver {path} not found: run `make build`")
    return path


def find_mpirun():
    """Path of a working ``mpirun``, checked before anything is written."""
    path = shutil.which("mpirun")
    if path is None:
        raise EnvironmentProblem("mpirun not found on PATH: install OpenMPI "
                                 "(`make deps` does) or put it on PATH")
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True,
                              timeout=60, env=mpi_env(), errors="replace")
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EnvironmentProblem(f"{path} does not start: {exc}") from None
    if proc.returncode != 0:
        last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise EnvironmentProblem(f"{path} --version failed (exit status "
                                 f"{proc.returncode}): {last[0]}")
    return path


def mpi_env():
    """The environment for mpirun (root allowed, as in containers and CI;
    one OpenMP thread per rank)."""
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def mpirun_command(np_, args, driver=None, mpirun="mpirun", direct=False):
    """The command line that runs the driver with ``args`` on ``np_`` ranks
    (``--oversubscribe`` beyond the cores); ``direct``: one rank runs the
    driver without mpirun (no MPI start-up in a timing)."""
    driver = str(driver or find_driver())
    if direct and np_ == 1:
        return [driver] + list(args)
    cmd = [mpirun, "-np", str(np_)]
    if np_ > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return cmd + [driver] + list(args)


def lammps_command(run_dir, np_, driver=None, extra_vars=None, mpirun="mpirun"):
    """The mpirun command line that runs ``run_dir/impact.in``."""
    run_dir = Path(run_dir).resolve()
    args = ["-in", str(run_dir / "impact.in"), "-var", "run_dir", str(run_dir),
            "-log", str(run_dir / "log.lammps"), "-nocite"]
    for k, v in (extra_vars or {}).items():
        args += ["-var", k, str(v)]
    return mpirun_command(np_, args, driver=driver, mpirun=mpirun)


def _set_parent_death_signal():
    """In the child: SIGTERM when the workflow dies (Linux prctl)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


# ---------------------------------------------------------------- progress
def read_thermo(path):
    """Rows of thermo.txt as lists of floats (header and partial lines skipped)."""
    rows = []
    try:
        with open(path, errors="replace") as fh:
            for ln in fh:
                if ln.startswith("#") or not ln.endswith("\n"):
                    continue
                parts = ln.split()
                if len(parts) == len(THERMO_COLUMNS):
                    try:
                        rows.append([float(x) for x in parts])
                    except ValueError:
                        continue
    except FileNotFoundError:
        pass
    return rows


class Progress:
    """Progress lines from thermo.txt: simulated time, steps/s, breaks, ETA."""

    def __init__(self, thermo, nsteps, dt, stream=sys.stdout, every=10.0):
        self.thermo, self.nsteps, self.dt = Path(thermo), nsteps, dt
        self.stream, self.every = stream, every
        self.t0 = time.monotonic()
        self.first = (self.t0, 0)   # (wall, step) the rate is measured from
        self.last_print = -1e9
        self.last_step = None

    def line(self, now, row):
        step, t, broken = int(row[0]), row[1], int(row[6])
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
        rows = read_thermo(self.thermo)
        if not rows:
            return
        if self.last_step is None and self.first[1] == 0 and rows[0][0] > 0:
            self.first = (self.t0, int(rows[-1][0]))    # a resumed run
        if force or int(rows[-1][0]) != self.last_step:
            print(self.line(now, rows[-1]), file=self.stream, flush=True)
            self.last_step = int(rows[-1][0])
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
    try:
        with open(log, errors="replace") as fh:
            for ln in fh:
                m = re.match(r"LAMMPS \((.*)\)", ln)
                if m:
                    return m.group(1)
    except FileNotFoundError:
        pass
    return None


# ---------------------------------------------------------------- outcomes
_LIMITS = {"move limit": "move", "energy rise": "energy", "NaN": "nan"}


def run_end(log, output=()):
    """How the run ended, from the deck's last words in ``log`` (and the
    ``output`` lines of mpirun, where another rank's error appears):
    ``(end, message, limit)`` with ``end`` one of ``duration``, ``settled``,
    ``stopped``, ``interrupted``, ``failed``."""
    end, message, limit = "failed", None, None
    try:
        with open(log, errors="replace") as fh:
            lines = list(fh)
    except FileNotFoundError:
        lines = []
    for ln in lines + [ln for ln in output if ln.startswith("ERROR")]:
        if ln.startswith(DECK_ENDS["stopped"]):
            end, message = "stopped", ln.strip()
            m = re.match(r"impact\.in: STOPPED \(([^)]*)\)", ln)
            limit = _LIMITS.get(m.group(1), m.group(1)) if m else None
        elif ln.startswith(DECK_ENDS["interrupted"]):
            end, message = "interrupted", ln.strip()
        elif ln.startswith(DECK_ENDS["settled"]):
            end, message = "settled", ln.strip()
        elif ln.startswith(DECK_ENDS["duration"]) and end == "failed":
            end, message = "duration", ln.strip()
        elif ln.startswith("ERROR") and end == "failed" and message is None:
            message = ln.strip()
            if "hardcore/inelastic" in ln and "overlap" in ln:
                end, limit = "stopped", "overlap"
    return end, message, limit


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


def restart_readable(path, driver=None):
    """True if LAMMPS reads the restart file ``path`` to its end."""
    driver = driver or find_driver()
    with tempfile.TemporaryDirectory() as tmp:
        deck = Path(tmp) / "check.in"
        deck.write_text(f"read_restart {path}\n")
        try:
            proc = subprocess.run([str(driver), "-in", str(deck), "-log", "none",
                                   "-screen", "none", "-nocite"], cwd=tmp,
                                  capture_output=True, timeout=600, env=mpi_env())
        except (OSError, subprocess.TimeoutExpired):
            return False
    return proc.returncode == 0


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


def _end_group(proc, grace=5.0):
    """SIGTERM, then SIGKILL, to the whole process group of ``proc``."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, grace)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
        # mpirun is gone; make sure none of its ranks is left
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return


def _disk_full(path):
    try:
        st = os.statvfs(path)
        return st.f_bavail * st.f_frsize < 64 * 1024
    except OSError:
        return False


def run_lammps(run_dir, np_, nsteps, dt, seed=None, progress_every=10.0,
               stream=sys.stdout, driver=None, lock=None, extra_vars=None,
               segment=None):
    """Run LAMMPS on ``run_dir`` under ``mpirun -np np_``; keep ``run.json``
    truthful throughout. Returns an :class:`~workflow.errors.ExitStatus`.

    ``lock``: the directory's :class:`RunLock` if the caller holds it;
    ``extra_vars``: more ``-var`` settings (a resume's); ``segment``: what
    this segment is, recorded in ``run.json`` (``{'kind': 'resume', ...}``).
    """
    run_dir = Path(run_dir).resolve()
    mpirun = find_mpirun()
    driver = driver or find_driver()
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
    cmd = lammps_command(run_dir, np_, driver=driver, extra_vars=extra_vars,
                         mpirun=mpirun)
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
    reserve = run_dir / RESERVE_FILE
    try:
        with open(reserve, "wb") as fh:
            fh.write(b"\0" * RESERVE_BYTES)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        reserve.unlink(missing_ok=True)
        write_state(run_dir, info, "failed", error="no space for the run's outputs")
        raise OSError(exc.errno, f"{exc.strerror} (no room for the run's outputs)",
                      str(run_dir)) from None
    print("running: " + " ".join(shlex.quote(c) for c in cmd), file=stream, flush=True)

    tail = deque(maxlen=40)
    (run_dir / STOP_FILE).unlink(missing_ok=True)
    with _Signals(run_dir, stream) as sigs:
        try:
            proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                errors="replace", env=mpi_env(), cwd=run_dir, start_new_session=True,
                preexec_fn=_set_parent_death_signal)
        except OSError as exc:
            write_state(run_dir, info, "failed", error=f"mpirun did not start: {exc}")
            raise EnvironmentProblem(f"mpirun did not start: {exc}") from None
        reader = threading.Thread(target=lambda: [tail.append(ln) for ln in proc.stdout],
                                  daemon=True)
        reader.start()
        prog = Progress(run_dir / "thermo.txt", nsteps, dt, stream=stream,
                        every=progress_every)
        try:
            while proc.poll() is None:
                time.sleep(0.25)
                if sigs.hard or (sigs.requested_at is not None
                                 and time.monotonic() - sigs.requested_at > STOP_GRACE_S):
                    _end_group(proc)
                    break
                prog.poll()
                promote_checkpoints(run_dir)
        finally:
            if proc.poll() is None:
                _end_group(proc)
            else:   # ranks of a failed mpirun must not outlive it
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        reader.join(timeout=5)
        signame = sigs.received
    status = proc.returncode
    wall = time.time() - start
    prog.poll(force=True)
    promote_checkpoints(run_dir, ended=status in (0, 9))
    rows = read_thermo(run_dir / "thermo.txt")
    end, message, limit = run_end(run_dir / "log.lammps", list(tail))
    seg.update(wall_time_s=wall, exit_status=status, end=end)
    info.update(wall_time_s=sum(s.get("wall_time_s", 0.0) for s in segments),
                steps=int(rows[-1][0]) if rows else 0, end=end, end_message=message,
                exit_status=status, lammps_version=lammps_version(run_dir / "log.lammps"),
                checkpoints=[p.name for _, p, ok in checkpoints(run_dir) if ok])

    if end in ("duration", "settled"):
        final = run_dir / "final.restart"
        if not final.is_file() or final.stat().st_size == 0:
            end, message = "failed", (f"{final.name} is missing or empty"
                                      + (" (disk full)" if _disk_full(run_dir) else ""))
    if end in ("duration", "settled") and status == 0:
        state, code, fields = ("complete" if end == "duration" else "settled"), ExitStatus.OK, {}
    elif end == "stopped":
        state, code, fields = "stopped", ExitStatus.STOPPED, dict(limit=limit)
    elif end == "interrupted" or (signame is not None):
        state, code = "killed", ExitStatus.INTERRUPTED
        fields = dict(signal=signame or "unknown")
        message = message or f"ended by {signame} before it could write a checkpoint"
    else:
        state = "failed"
        full = _disk_full(run_dir)
        code = ExitStatus.FILESYSTEM if full else ExitStatus.LAMMPS_FAILED
        if message is None:
            message = (f"mpirun exited with status {status}"
                       + (f" (signal {signal.Signals(-status).name})" if status < 0 else "")
                       + "; a rank died or LAMMPS failed without an ERROR line")
        if full:
            message = f"the disk is full: {message}"
        fields = dict(error=message)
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
            return ExitStatus.FILESYSTEM
    reserve.unlink(missing_ok=True)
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
    return code
