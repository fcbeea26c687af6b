# SPDX-License-Identifier: GPL-2.0-or-later
"""Running the tools: a command in a session of its own (ended whole on
timeout), a command in the background, the processes of a run directory."""
from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from rundir.state import live_processes

from .reading import thermo_step

REPO = Path(__file__).resolve().parents[2]
PY = str(REPO / ".venv" / "bin" / "python") if (REPO / ".venv" / "bin" / "python").exists() \
    else sys.executable
LMP = REPO / "build" / "lmp"
#: No command of a case runs longer than this.
MAX_TIMEOUT = 120.0

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1", OMP_NUM_THREADS="1",
           PYTHONDONTWRITEBYTECODE="1", OMPI_MCA_pml="ob1")
ENV.pop("FRAGMENT_BUILD_DIR", None)

#: Popen objects started in the background (ended when the session ends).
STARTED = []


@dataclass
class Res:
    """What a command did."""
    cmd: list
    rc: int = None
    out: str = ""
    err: str = ""
    timed_out: bool = False
    timeout: float = 0.0
    wall: float = 0.0
    cwd: str = ""


def run(cmd, timeout=60.0, env=None, cwd=REPO, stdin=None, preexec_fn=None):
    """Run ``cmd`` in a session of its own; on timeout end the session."""
    timeout = min(timeout, MAX_TIMEOUT)
    t0 = time.monotonic()
    proc = subprocess.Popen([str(c) for c in cmd], cwd=str(cwd), env=env or ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL if stdin is None else stdin,
                            start_new_session=True, preexec_fn=preexec_fn)
    timed_out = False
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        kill_group(proc.pid)
        out, err = proc.communicate()
    return Res([str(c) for c in cmd], proc.returncode, out.decode("utf-8", "replace"),
               err.decode("utf-8", "replace"), timed_out, timeout, time.monotonic() - t0, str(cwd))


def kill_group(pid, sig=signal.SIGKILL):
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def kill_all(pids):
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def start(cmd, logdir, env=None, cwd=REPO, name="bg"):
    """Start ``cmd`` in the background (session of its own), output to files."""
    logdir = Path(logdir)
    out = open(logdir / f".{name}.out", "wb")
    err = open(logdir / f".{name}.err", "wb")
    proc = subprocess.Popen([str(c) for c in cmd], cwd=str(cwd), env=env or ENV, stdout=out,
                            stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
    proc.files = (out, err, logdir / f".{name}.out", logdir / f".{name}.err")
    proc.cmd = [str(c) for c in cmd]
    proc.t0 = time.monotonic()
    STARTED.append(proc)
    return proc


def finish(proc, timeout=90.0):
    """Wait for a background process; its Res."""
    timed_out = False
    try:
        proc.wait(timeout=min(timeout, MAX_TIMEOUT))
    except subprocess.TimeoutExpired:
        timed_out = True
        kill_group(proc.pid)
        proc.wait()
    for fh in proc.files[:2]:
        fh.close()
    out = proc.files[2].read_bytes().decode("utf-8", "replace")
    err = proc.files[3].read_bytes().decode("utf-8", "replace")
    for p in proc.files[2:]:
        p.unlink(missing_ok=True)
    return Res(proc.cmd, proc.returncode, out, err, timed_out, timeout,
               time.monotonic() - proc.t0)


def end_started():
    """End every background process still running."""
    for p in STARTED:
        if p.poll() is None:
            kill_group(p.pid)


def processes_under(path):
    """PIDs (not ours) whose command line mentions ``path`` or that run in
    it (LAMMPS runs in its run directory, given relative names)."""
    key, path = str(path).encode(), Path(path).resolve()
    pids = []
    for p in Path("/proc").glob("[0-9]*"):
        try:
            args = (p / "cmdline").read_bytes()
            cwd = Path(os.readlink(p / "cwd"))
        except OSError:
            continue
        if (key in args or cwd == path or path in cwd.parents) and int(p.name) != os.getpid():
            pids.append(int(p.name))
    return sorted(pids)


def deck_processes(run_dir):
    """PIDs of mpirun / lmp running ``run_dir``'s deck (rundir.state's rule)."""
    return sorted(live_processes(run_dir))


def wait_gone(run_dir, timeout):
    deadline = time.monotonic() + timeout
    while True:
        pids = deck_processes(run_dir)
        if not pids or time.monotonic() > deadline:
            return pids
        time.sleep(0.2)


def wait_step(run_dir, step, timeout=60.0, proc=None):
    """Wait until the run in ``run_dir`` wrote thermo step ``step``; False
    if it did not in ``timeout`` s or ``proc`` ended first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if thermo_step(run_dir) >= step:
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False
