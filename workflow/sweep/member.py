"""One member of a sweep: its run directory, from the scene to the marker.

:func:`run_member` takes the member's directory lock (waiting for any rank
of a killed run that is still ending), removes whatever an unfinished
earlier attempt left, generates the run directory, runs LAMMPS with an
*engine*, analyses the run and writes the marker ``member.json`` (the
member's row of the table) last, atomically: a member is finished exactly
when its marker exists. A member that cannot be planned, fails or is
stopped by a stability check gets a marker too (status ``failed`` or
``stopped``), so it is recorded once and not run again; one interrupted by
a stop request gets none and is run again when the sweep is started again.

Engines:

:class:`ProcessEngine` (``mpirun``)
    :func:`workflow.runner.run_lammps`, exactly as ``python -m workflow
    run``: ``mpirun -np R build/lmp``, run.json, checkpoints, signals.
:class:`LibraryEngine` (``library``)
    The deck through the LAMMPS Python module, on the communicator of the
    member's group of MPI ranks (:func:`open_lammps`), the styles
    registered by :func:`workflow.lammps_styles.load_styles`. Debian's
    LAMMPS's ``quit`` ends the whole process, so the deck's early ends (a
    stability check, a stop request) jump to its last line instead
    (``stop_checked``, ``stop_interrupted``) and the member is recorded
    from ``outcome.txt`` as with ``mpirun``. Debian's LAMMPS (29 Sep 2021)
    is built without C++ exceptions: a member that meets a LAMMPS ERROR
    (a too deep overlap, for one) still ends the whole MPI job. The sweep
    then resumes like any killed one, but see README ("Sweeps over MPI").
"""
import ctypes
from dataclasses import dataclass
import io
import json
import os
from pathlib import Path
import shutil
import socket
import time

from rundir.atomic import atomic_write_json
from rundir.state import FINAL_STATES, RunLock, read_state, write_state
from rundir.files import LOCK, OUTCOME_FILE
from rundir import files

from ..errors import EnvironmentProblem, SceneError
from .table import MARKER, member_row

__all__ = ["ProcessEngine", "LibraryEngine", "MemberInterrupted", "run_member",
           "read_marker", "open_lammps", "run_library", "MemberContext"]


@dataclass(frozen=True)
class MemberContext:
    """What running a member needs of its sweep (picklable, for worker
    processes): the members' directory, the base scene, the table's keys."""
    members_dir: Path
    base: dict
    base_source: str
    keys: tuple
    limits: object
    figures: bool = False     # each member's fig_*.png and sheet.png
    base_dir: str | None = None    # where the base scene's mask files are

    def member_scene(self, member):
        from ..overrides import scene_with_overrides
        return scene_with_overrides(self.base, member.overrides, source=self.base_source,
                                    limits=self.limits, where=f"sweep member {member.name}",
                                    base_dir=self.base_dir)


class MemberInterrupted(Exception):
    """The member was stopped by a stop request (no marker written)."""


def read_marker(run_dir):
    """The row in ``run_dir/member.json``, or None if the member is not
    finished (no marker, or one that does not read)."""
    try:
        with open(Path(run_dir) / MARKER, encoding="utf-8") as fh:
            row = json.load(fh)
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and row.get("status") else None


# ---------------------------------------------------------------- engines
class ProcessEngine:
    """Runs a member as ``mpirun -np ranks build/lmp`` (the ``run``
    command's path). ``cores``: the CPUs its processes may use (the calling
    thread's affinity while it starts them; mpirun is told not to bind)."""
    name = "mpirun"

    def __init__(self, ranks, cores=None):
        self.ranks, self.cores = ranks, (sorted(cores) if cores else None)

    def run(self, run_dir, plan, lock):
        from ..runner import find_driver, run_lammps
        previous = None
        if self.cores:
            previous = os.sched_getaffinity(0)
            os.sched_setaffinity(0, self.cores)    # this thread: inherited by mpirun
        try:
            run_lammps(run_dir, self.ranks,
                       seed=plan.scene.numerics.seed, progress_every=1e9,
                       stream=io.StringIO(), driver=find_driver(), lock=lock)
        finally:
            if previous is not None:
                os.sched_setaffinity(0, previous)


_LIB = None


def _liblammps():
    global _LIB
    if _LIB is None:
        for name in ("liblammps.so", "liblammps.so.0"):
            try:
                _LIB = ctypes.CDLL(name, mode=ctypes.RTLD_GLOBAL)
                break
            except OSError:
                continue
        else:
            raise EnvironmentProblem("liblammps.so not found: install liblammps-dev "
                                     "(make deps)")
    return _LIB


def open_lammps(comm, args):
    """A ``lammps.lammps`` instance on the mpi4py communicator ``comm``.

    Debian's module (LAMMPS 29 Sep 2021) accepts a communicator only from
    mpi4py 2 or 3 (``lammps(comm=...)`` raises "Python mpi4py version is
    not 2 or 3" with mpi4py 4); its C library takes any. So the instance is
    opened with ``lammps_open(argc, argv, comm, NULL)`` here and handed to
    the module as a pointer, which then owns it (``close()`` ends it). The
    mpi4py wheel uses the same Open MPI as Debian's LAMMPS (checked: the
    size of ``MPI_Comm`` must match)."""
    from mpi4py import MPI
    import lammps
    lib = _liblammps()
    if MPI._sizeof(MPI.Comm) != lib.lammps_config_has_mpi_support():
        raise EnvironmentProblem("mpi4py and LAMMPS use different MPI libraries "
                                 f"(MPI_Comm of {MPI._sizeof(MPI.Comm)} and "
                                 f"{lib.lammps_config_has_mpi_support()} bytes)")
    argv = [b"lammps"] + [str(a).encode() for a in args]
    carr = (ctypes.c_char_p * len(argv))(*argv)
    lib.lammps_open.restype = ctypes.c_void_p
    lib.lammps_open.argtypes = [ctypes.c_int, ctypes.c_char_p * len(argv), ctypes.c_void_p,
                                ctypes.c_void_p]
    handle = lib.lammps_open(len(argv), carr, ctypes.c_void_p(MPI._handleof(comm)), None)
    if not handle:
        raise EnvironmentProblem("lammps_open failed")
    capsule_new = ctypes.pythonapi.PyCapsule_New
    capsule_new.restype = ctypes.py_object
    capsule_new.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_void_p]
    lmp = lammps.lammps(ptr=capsule_new(handle, None, None))
    lmp.opened = 1      # the module closes it
    return lmp


def run_library(run_dir, comm, plan=None):
    """Run ``run_dir/impact.in`` through the LAMMPS Python module on
    ``comm`` (every rank of the group calls it; rank 0 keeps run.json, as
    :func:`workflow.runner.run_lammps` does)."""
    from ..lammps_styles import load_styles
    from ..runner import (checkpoints, end_state, git_commit, lammps_version,
                          last_step, promote_checkpoints, run_end)
    run_dir = Path(run_dir).resolve()
    leader = comm.Get_rank() == 0
    # the deck's early ends jump to its last line: 'quit' would end the process
    # started in the run directory, every path relative to it (as runner.lammps_command)
    args = ["-log", files.LOG_FILE, "-screen", "none", "-nocite",
            "-var", "run_dir", ".", "-var", "stop_checked", "jump SELF deck_end",
            "-var", "stop_interrupted", "jump SELF deck_end"]
    if leader:
        started = time.strftime("%Y-%m-%dT%H:%M:%S")
        command = ["lammps.lammps(comm)", "file", files.DECK_FILE] + [str(a) for a in args]
        seg = dict(kind="run", command=command, np=comm.Get_size(), started=started)
        info = dict(command=command, np=comm.Get_size(), seed=plan.scene.numerics.seed,
                    nsteps_planned=plan.numerics.nsteps, dt=plan.numerics.dt,
                    git_commit=git_commit(), host=socket.gethostname(), pid=os.getpid(),
                    segments=[seg], started=started, engine="library")
        write_state(run_dir, info, "running", detail=f"LAMMPS started {started} (library)")
        (run_dir / OUTCOME_FILE).unlink(missing_ok=True)
    comm.Barrier()
    t0 = time.monotonic()
    cwd = os.getcwd()
    os.chdir(run_dir)
    try:
        lmp = open_lammps(comm, args)
        try:
            load_styles(lmp)
            lmp.file(files.DECK_FILE)
        finally:
            lmp.close()
    finally:
        os.chdir(cwd)
    wall = time.monotonic() - t0
    comm.Barrier()
    if not leader:
        return None
    promote_checkpoints(run_dir, ended=True)
    steps = last_step(run_dir / files.THERMO_FILE)
    end, message, limit = run_end(run_dir)
    state, _, fields, message = end_state(run_dir, end, message, limit, 0)
    seg.update(wall_time_s=wall, exit_status=0, end=end)
    info.update(wall_time_s=wall, steps=steps, end=end, end_message=message, exit_status=0,
                lammps_version=lammps_version(run_dir / files.LOG_FILE),
                checkpoints=[p.name for _, p, ok in checkpoints(run_dir) if ok])
    write_state(run_dir, info, state, detail=message, **fields)
    return info


class LibraryEngine:
    """Runs a member through the LAMMPS Python module on the group's
    communicator. The leader calls :meth:`run`; ``tell_peers(run_dir)``
    makes the other ranks of the group join the same run."""
    name = "library"

    def __init__(self, comm, tell_peers):
        self.comm, self.tell_peers = comm, tell_peers
        self.ranks = comm.Get_size()

    def run(self, run_dir, plan, lock):
        self.tell_peers(str(run_dir))
        run_library(run_dir, self.comm, plan)


# ---------------------------------------------------------------- a member
def _clear(run_dir):
    """Remove everything in a member's directory but its lock."""
    for p in Path(run_dir).iterdir():
        if p.name == LOCK:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def _catalog(run_dir):
    from rundir import RunDir
    return RunDir(run_dir).catalog()


def run_member(ctx, member, engine, stop=None):
    """Run ``member`` of the sweep of :class:`MemberContext` ``ctx`` with
    ``engine``; its row (also written as the marker). Raises
    MemberInterrupted for a stop request: ``stop`` (an event) set before
    LAMMPS starts, or the STOP file while it runs."""
    from ..rundir import generate, plan as make_plan
    t0 = time.monotonic()
    out = ctx.members_dir / member.name
    out.mkdir(parents=True, exist_ok=True)
    fields = dict(engine=engine.name, ranks=engine.ranks)
    with RunLock(out) as lock:
        _clear(out)

        def finish(status, **kw):
            row = member_row(member, ctx.keys, status,
                             wall_s=time.monotonic() - t0, **fields, **kw)
            atomic_write_json(out / MARKER, row)      # last: the member is finished
            return row
        try:
            p = make_plan(ctx.member_scene(member), ctx.limits)
        except (SceneError, MemoryError) as exc:
            return finish("failed", error=f"{type(exc).__name__}: {exc}"
                          if not isinstance(exc, SceneError) else str(exc))
        derived = p.derived
        generate(p, out, lock=lock)
        if stop is not None and stop.is_set():
            raise MemberInterrupted(f"{member.name}: the sweep stopped before it started")
        try:
            engine.run(out, p, lock)
        except EnvironmentProblem:
            raise              # the machine, not the member: stop the sweep
        info = read_state(out)
        state = info.get("state")
        if state in FINAL_STATES:
            try:
                from analysis import run_analysis
                summary = run_analysis(out, figures=ctx.figures)
                catalog = _catalog(out)
            except Exception as exc:    # recorded: the run's files stay
                return finish("failed", derived=derived,
                              error=f"analysis failed: {type(exc).__name__}: {exc}")
            return finish("done", derived=derived, summary=summary, catalog=catalog)
        if state == "stopped":
            return finish("stopped", derived=derived, limit=info.get("limit"),
                          error=info.get("detail"))
        if state == "killed":
            raise MemberInterrupted(f"{member.name}: {info.get('detail')}")
        return finish("failed", derived=derived,
                      error=info.get("error") or info.get("detail") or f"run {state}")
