"""Shared machinery of the benchmarks: run LAMMPS, read its log, stamp the
machine, and own one marked section of ``docs/benchmarks.md``.

Timings are LAMMPS's own "Loop time" (the time of the ``run`` command's time
steps, without set-up). The machine the benchmarks are meant for is small
and shared, so every benchmark runs the cases it compares interleaved in one
invocation (:func:`run_interleaved`) and reports ratios.
"""
from dataclasses import dataclass, field
import datetime as _dt
import os
from pathlib import Path
import platform
import re
import subprocess
import tempfile
import time

from workflow.errors import EnvironmentProblem

REPO = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- running

def driver():
    """The project's LAMMPS driver (``build/lmp``): :func:`workflow.runner.find_driver`."""
    from workflow.runner import find_driver
    return Path(find_driver())


def mpi_env():
    """The environment for ``mpirun``: :func:`workflow.runner.mpi_env`."""
    from workflow.runner import mpi_env as env
    return env()


def lammps_command(deck, log, np_=1, lmp=None, variables=None):
    """The command line that runs ``deck`` on ``np_`` ranks, logging to ``log``
    (:func:`workflow.runner.mpirun_command`; one rank runs the driver
    directly, without MPI start-up in the timing)."""
    from workflow.runner import mpirun_command
    args = ["-in", str(deck), "-log", str(log), "-screen", "none", "-nocite"]
    for k, v in (variables or {}).items():
        args += ["-var", str(k), str(v)]
    return mpirun_command(np_, args, driver=lmp or driver(), direct=True)


class LammpsFailed(RuntimeError):
    pass


def wait_for_driver(wait=180.0, poll=2.0):
    """The driver, waiting up to ``wait`` seconds if it is missing (on a
    shared checkout another session may be rebuilding it)."""
    t0 = time.perf_counter()
    while True:
        try:
            return driver()
        except (FileNotFoundError, EnvironmentProblem):
            if time.perf_counter() - t0 > wait:
                raise
            time.sleep(poll)


def run_lammps(deck, workdir, np_=1, lmp=None, variables=None, timeout=600, retries=1):
    """Run ``deck`` in ``workdir``; return the parsed log (:func:`parse_log`)
    with the wall time of the whole process in ``wall_s``. A run that fails
    is retried ``retries`` times once the driver exists (it may have been
    rebuilt under the run); a deck that fails every time raises."""
    for attempt in range(retries + 1):
        try:
            return _run_lammps_once(deck, workdir, np_, lmp or wait_for_driver(),
                                    variables, timeout)
        except (LammpsFailed, FileNotFoundError, EnvironmentProblem, subprocess.TimeoutExpired) as exc:
            if attempt == retries:
                raise
            print(f"warning: {exc}; retrying", flush=True)
            time.sleep(5)


def _run_lammps_once(deck, workdir, np_, lmp, variables, timeout):
    workdir, deck = Path(workdir).resolve(), Path(deck).resolve()
    log = workdir / "log.lammps"
    cmd = lammps_command(deck, log, np_, lmp, variables)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=workdir, env=mpi_env(), capture_output=True,
                          text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    text = log.read_text() if log.exists() else ""
    if proc.returncode != 0 or "ERROR" in text:
        err = [ln for ln in text.splitlines() if "ERROR" in ln] or \
            (proc.stderr.strip().splitlines()[-5:] if proc.stderr else [])
        raise LammpsFailed(f"{' '.join(cmd)} failed (status {proc.returncode}): "
                           + " | ".join(err))
    out = parse_log(text)
    out["wall_s"] = wall
    out["command"] = cmd
    return out


# ---------------------------------------------------------------- logs

_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_SECTION = re.compile(r"^(Pair|Bond|Kspace|Neigh|Comm|Output|Modify|Other)\s*\|(.*)$")
_MEMORY = re.compile(r"^Per MPI rank memory allocation \(min/avg/max\) = "
                     r"(\S+) \| (\S+) \| (\S+) Mbytes")
_VERSION = re.compile(r"^LAMMPS \((.*)\)")
_BUILDS = re.compile(r"^Neighbor list builds = (\d+)")
_CPU = re.compile(r"^(\S+)% CPU use with")


@dataclass
class RunBlock:
    """One ``run`` command of a log: its loop time, sections and thermo."""
    loop_time: float
    nprocs: int
    nsteps: int
    natoms: int
    sections: dict = field(default_factory=dict)   # name -> average time (s)
    memory_mb: float | None = None                 # max per rank
    neighbor_builds: int | None = None
    cpu_percent: float | None = None               # CPU time / loop time, per rank

    @property
    def cpu_time(self):
        """CPU time of the loop per rank (s): the loop time less the time the
        rank was descheduled (MPI ranks that wait spin, and count)."""
        return None if self.cpu_percent is None else self.loop_time * self.cpu_percent / 100
    thermo_header: list = field(default_factory=list)
    thermo_rows: list = field(default_factory=list)

    def thermo(self, row=-1):
        """A thermo row as a dict keyed by the header."""
        return dict(zip(self.thermo_header, self.thermo_rows[row]))


def parse_log(text):
    """Version and run blocks of a LAMMPS log (as text).

    Returns a dict with ``version`` (str or None) and ``runs`` (a list of
    :class:`RunBlock`, one per ``run`` command, in order)."""
    version, runs = None, []
    header, rows, memory = [], [], None
    in_thermo = False     # between the memory line of a run and its loop time
    current = None        # the block whose timing table is being read
    for ln in text.splitlines():
        m = _VERSION.match(ln)
        if m and version is None:
            version = m.group(1)
            continue
        m = _MEMORY.match(ln)
        if m:
            memory, header, rows, in_thermo, current = float(m.group(3)), [], [], True, None
            continue
        m = _LOOP.match(ln)
        if m:
            current = RunBlock(float(m.group(1)), int(m.group(2)), int(m.group(3)),
                               int(m.group(4)), memory_mb=memory,
                               thermo_header=header, thermo_rows=rows)
            runs.append(current)
            in_thermo, memory = False, None
            continue
        if in_thermo:
            parts = ln.split()
            if not header and parts[:1] == ["Step"]:
                header = parts
            elif header and len(parts) == len(header):
                try:
                    rows.append([float(p) for p in parts])
                except ValueError:
                    pass
            continue
        if current is not None:
            m = _CPU.match(ln)
            if m:
                current.cpu_percent = float(m.group(1))
                continue
            m = _SECTION.match(ln)
            if m:
                cols = [c.strip() for c in m.group(2).split("|")]
                current.sections[m.group(1)] = float(cols[1])
                continue
            m = _BUILDS.match(ln)
            if m:
                current.neighbor_builds = int(m.group(1))
                current = None
    return {"version": version, "runs": runs}


# ---------------------------------------------------------------- interleaving

def run_interleaved(cases, repeats, run_one, progress=print):
    """Run every case ``repeats`` times, interleaved: repeat r runs all cases
    in order, the next repeat in reverse order, so that no case always
    follows the same neighbour on a noisy machine. ``run_one(case, repeat)``
    returns a dict; the result is the list of those dicts, each with
    ``case`` and ``repeat`` added."""
    out = []
    total = repeats * len(cases)
    t0 = time.perf_counter()
    for r in range(repeats):
        order = list(cases) if r % 2 == 0 else list(reversed(cases))
        for case in order:
            rec = dict(run_one(case, r))
            rec.update(case=case, repeat=r)
            out.append(rec)
            if progress:
                progress(f"[{len(out)}/{total} {time.perf_counter() - t0:6.0f} s] "
                         f"{case}: loop {rec.get('loop_time', float('nan')):.3f} s")
    return out


# ---------------------------------------------------------------- stamp

def cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for ln in fh:
                if ln.startswith("model name"):
                    return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit():
    """Short HEAD of the repository, with ``-dirty`` if tracked files changed."""
    from workflow.runner import git_commit as _commit

    return _commit(short=True) or "unknown"


def machine_stamp(lammps_version=None):
    """Date, machine and software of a benchmark run, as a dict."""
    return {
        "date": _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        "nproc": os.cpu_count(),
        "cpu": cpu_model(),
        "os": f"{platform.system()} {platform.release()}",
        "lammps": lammps_version or "unknown",
        "commit": git_commit(),
    }


def stamp_line(stamp):
    return (f"Measured {stamp['date']} on {stamp['nproc']} cores of "
            f"{stamp['cpu']} ({stamp['os']}); LAMMPS {stamp['lammps']}; "
            f"commit {stamp['commit']}"
            + (f"; load average (1/5/15 min) {stamp['load']}" if stamp.get("load") else "")
            + ".")


# ---------------------------------------------------------------- docs

DOC_TITLE = "# Benchmarks\n\nEach section is written by its `make` target; do not edit by hand.\n"


def markers(name):
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_section(path, name, body):
    """Put ``body`` between the ``name`` markers of ``path`` (appending the
    section if absent, creating the file if missing); other sections are
    left as they are. Written atomically (temporary file + rename)."""
    path = Path(path)
    begin, end = markers(name)
    block = f"{begin}\n{body.rstrip()}\n{end}"
    old = path.read_text() if path.exists() else DOC_TITLE
    i, j = old.find(begin), old.find(end)
    if i >= 0 and j > i:
        new = old[:i] + block + old[j + len(end):]
    elif i >= 0 or j >= 0:
        raise ValueError(f"{path}: unbalanced markers of section {name!r}")
    else:
        new = old.rstrip() + "\n\n" + block + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(new)
        # mkstemp makes the file private; keep the mode a plain file gets
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def loadavg():
    """The 1, 5 and 15 min load averages as "a/b/c" ("?" if unknown)."""
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"
