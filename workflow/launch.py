"""The one way the project starts LAMMPS: find the driver and ``mpirun``,
build the environment and the command line, run it supervised, and return
what happened as a :class:`Launched` record.

Used by the workflow (:mod:`workflow.runner`), the benchmarks and the tests.
LAMMPS runs in a process group of its own with a parent-death signal, so it
never outlives the process that started it; a timeout or a stop request
ends the whole group (mpirun and every rank).
"""
from collections import deque
import ctypes
from dataclasses import dataclass, field
import os
import shutil
import signal
import subprocess
import threading
import time

from .errors import EnvironmentProblem

__all__ = ["find_driver", "find_mpirun", "mpi_env", "mpirun_command", "driver_args",
           "launch", "Launched", "end_group"]


# ---------------------------------------------------------------- environment
def find_driver():
    """Path of the project's LAMMPS driver (``build/lmp``)."""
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
    one OpenMP thread per rank; Open MPI's ob1 messaging over shared memory,
    as the project's mpirun runs on this machine only: without it Open MPI
    first probes for UCX devices, 0.23 s of every start here, 40 % of a
    small sweep member). A setting in the environment wins."""
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    env.setdefault("OMPI_MCA_pml", "ob1")
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def driver_args(deck, log, variables=None, screen=True):
    """LAMMPS command-line arguments: input ``deck``, ``log``, ``-var``
    settings (in order), no citation reminder; ``screen=False`` silences
    the screen output."""
    args = ["-in", str(deck), "-log", str(log)]
    if not screen:
        args += ["-screen", "none"]
    args.append("-nocite")
    for k, v in (variables or {}).items():
        args += ["-var", str(k), str(v)]
    return args


def mpirun_command(np_, args, driver=None, mpirun="mpirun", direct=False, wrap=()):
    """The command line that runs the driver with ``args`` on ``np_`` ranks
    (``--oversubscribe`` beyond the cores); ``direct``: one rank runs the
    driver without mpirun (no MPI start-up in a timing); ``wrap``: a
    command each rank runs the driver under (``/usr/bin/time -f ...``)."""
    driver = str(driver or find_driver())
    if direct and np_ == 1:
        return list(wrap) + [driver] + list(args)
    cmd = [mpirun, "-np", str(np_)]
    if np_ > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return cmd + list(wrap) + [driver] + list(args)


# ---------------------------------------------------------------- supervision
def _set_parent_death_signal():
    """In the child: SIGTERM when the parent dies (Linux prctl)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def end_group(pid, reap, grace=5.0):
    """SIGTERM, then SIGKILL, to the process group ``pid``; ``reap(timeout)``
    waits for the leader and returns True once it has exited."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(pid, sig)
        except ProcessLookupError:
            return
        if reap(grace):
            break
    try:    # the leader is gone; no rank may be left
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@dataclass
class Launched:
    """What happened to one launch of LAMMPS."""
    command: list
    returncode: int | None      # negative: ended by that signal
    wall_s: float
    output: list = field(default_factory=list)   # the last lines of stdout + stderr
    timed_out: bool = False
    stopped: bool = False       # ended by ``should_stop``
    max_rss_bytes: int | None = None   # largest resident set in the process tree
    cpu_s: float | None = None  # user + system CPU time of the process tree

    @property
    def ok(self):
        return self.returncode == 0 and not self.timed_out and not self.stopped

    def describe(self):
        """One line: the command's failure, for an error message."""
        why = ("timed out" if self.timed_out else "was stopped" if self.stopped
               else f"exited with status {self.returncode}")
        errors = [ln.strip() for ln in self.output if ln.startswith("ERROR")]
        last = errors[:1] or [ln.strip() for ln in self.output[-3:] if ln.strip()]
        return f"{' '.join(self.command)} {why}" + (": " + " | ".join(last) if last else "")


def launch(command, cwd=None, timeout=None, on_poll=None, should_stop=None,
           poll_every=0.25, keep_lines=40, stop_grace=5.0):
    """Run ``command`` (from :func:`mpirun_command`) in ``cwd`` in its own
    process group and wait for it.

    ``on_poll()`` is called every ``poll_every`` seconds while it runs;
    ``should_stop()`` returning True ends the group (SIGTERM, then SIGKILL
    after ``stop_grace`` s), as does ``timeout``. Returns a
    :class:`Launched`; raises :class:`EnvironmentProblem` if the command
    cannot start."""
    command = [str(c) for c in command]
    tail = deque(maxlen=keep_lines)
    t0 = time.monotonic()
    try:
        proc = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            errors="replace", env=mpi_env(), cwd=cwd, start_new_session=True,
            preexec_fn=_set_parent_death_signal)
    except OSError as exc:
        raise EnvironmentProblem(f"{command[0]} did not start: {exc}") from None
    reader = threading.Thread(target=lambda: tail.extend(proc.stdout), daemon=True)
    reader.start()
    result = {}

    def reap(wait):
        end = time.monotonic() + wait
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                result.update(status=os.waitstatus_to_exitcode(status), usage=usage)
                proc.returncode = result["status"]
                return True
            if time.monotonic() >= end:
                return False
            time.sleep(min(0.02, max(0.0, end - time.monotonic())))

    timed_out = stopped = False
    try:
        while not reap(poll_every):
            if on_poll is not None:
                on_poll()
            if timeout is not None and time.monotonic() - t0 > timeout:
                timed_out = True
            elif should_stop is not None and should_stop():
                stopped = True
            else:
                continue
            end_group(proc.pid, reap, grace=stop_grace)
            break
    finally:
        if "status" not in result:      # interrupted in Python: end it all
            end_group(proc.pid, reap, grace=stop_grace)
        else:   # ranks of a finished mpirun must not outlive it
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    reader.join(timeout=5)
    usage = result.get("usage")
    return Launched(
        command=command, returncode=result.get("status"),
        wall_s=time.monotonic() - t0, output=list(tail), timed_out=timed_out,
        stopped=stopped,
        max_rss_bytes=usage.ru_maxrss * 1024 if usage is not None else None,
        cpu_s=usage.ru_utime + usage.ru_stime if usage is not None else None)
