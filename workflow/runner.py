"""Running a generated run directory under mpirun, with progress and run.json."""
from collections import deque
import json
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
import threading
import time

from .rundir import REPO


def find_driver():
    """Path of the project's LAMMPS driver (build/lmp)."""
    try:
        from .lammps_styles import driver_path
        path = Path(driver_path())
    except (ImportError, OSError):
        path = REPO / "build" / "lmp"
    if not path.is_file() or not os.access(path, os.X_OK):
        raise FileNotFoundError(f"LAMMPS driver {path} not found: run `make build`")
    return path


def mpi_env():
    """The environment for mpirun (root allowed, as in containers and CI)."""
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    return env


def lammps_command(run_dir, np_, driver=None, extra_vars=None):
    """The mpirun command line that runs ``run_dir/impact.in``."""
    run_dir = Path(run_dir).resolve()
    driver = driver or find_driver()
    cmd = ["mpirun", "-np", str(np_)]
    if np_ > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    cmd += [str(driver), "-in", str(run_dir / "impact.in"), "-var", "run_dir",
            str(run_dir), "-log", str(run_dir / "log.lammps"), "-nocite"]
    for k, v in (extra_vars or {}).items():
        cmd += ["-var", k, str(v)]
    return cmd


def read_thermo(path):
    """Rows of thermo.txt as lists of floats (header and partial lines skipped)."""
    rows = []
    try:
        with open(path) as fh:
            for ln in fh:
                if ln.startswith("#") or not ln.endswith("\n"):
                    continue
                parts = ln.split()
                if len(parts) == 7:
                    rows.append([float(x) for x in parts])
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
        with open(log) as fh:
            for ln in fh:
                m = re.match(r"LAMMPS \((.*)\)", ln)
                if m:
                    return m.group(1)
    except FileNotFoundError:
        pass
    return None


def run_end(log, output=()):
    """How the run ended, from the deck's last words in ``log`` (and the
    ``output`` lines of mpirun, where another rank's error appears):
    ``("duration" | "settled" | "stopped" | "failed", message)``."""
    end, message = "failed", None
    try:
        with open(log) as fh:
            for ln in list(fh) + [ln for ln in output if ln.startswith("ERROR")]:
                if ln.startswith("impact.in: STOPPED"):
                    end, message = "stopped", ln.strip()
                elif ln.startswith("impact.in: settled"):
                    end, message = "settled", ln.strip()
                elif ln.startswith("impact.in: finished") and end == "failed":
                    end, message = "duration", ln.strip()
                elif ln.startswith("ERROR") and end == "failed":
                    message = ln.strip()
    except FileNotFoundError:
        pass
    return end, message


def run_lammps(run_dir, np_, nsteps, dt, seed=None, progress_every=10.0,
               stream=sys.stdout, driver=None):
    """Run LAMMPS on ``run_dir`` under ``mpirun -np np_``; write run.json.
    Returns the exit status of mpirun."""
    run_dir = Path(run_dir).resolve()
    cmd = lammps_command(run_dir, np_, driver=driver)
    print("running: " + " ".join(shlex.quote(c) for c in cmd), file=stream, flush=True)
    tail = deque(maxlen=40)
    start = time.time()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=mpi_env(), cwd=run_dir)
    reader = threading.Thread(target=lambda: [tail.append(ln) for ln in proc.stdout],
                              daemon=True)
    reader.start()
    prog = Progress(run_dir / "thermo.txt", nsteps, dt, stream=stream,
                    every=progress_every)
    while proc.poll() is None:
        time.sleep(0.5)
        prog.poll()
    reader.join(timeout=5)
    status = proc.returncode
    wall = time.time() - start
    prog.poll(force=True)
    rows = read_thermo(run_dir / "thermo.txt")
    end, message = run_end(run_dir / "log.lammps", list(tail))
    info = dict(command=cmd, np=np_, seed=seed, wall_time_s=wall,
                steps=int(rows[-1][0]) if rows else 0, nsteps_planned=nsteps,
                end=end, end_message=message,
                dt=dt, lammps_version=lammps_version(run_dir / "log.lammps"),
                git_commit=git_commit(), exit_status=status,
                started=time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(start)),
                host=os.uname().nodename)
    with open(run_dir / "run.json", "w") as fh:
        json.dump(info, fh, indent=2)
        fh.write("\n")
    if end == "settled":
        print(message, file=stream, flush=True)
    if status != 0:
        print(f"LAMMPS failed (exit status {status}); last output:", file=stream)
        print("".join(tail), file=stream, end="", flush=True)
    return status
