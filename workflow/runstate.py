"""What a run directory holds: the states of ``run.json``, the lock, the
list of every file a run or its analysis writes.

``run.json`` is written atomically when the run starts (``running``), on
every change of state and at the end. Its ``state`` is one of

``running``
    LAMMPS is (or was, see below) running. A ``running`` directory whose
    lock is free belongs to a workflow process that died without a word
    (SIGKILL, power loss): :func:`read_state` reports it as ``killed``.
``complete``
    The run reached the end of its planned duration.
``settled``
    Auto-stop ended it early: the fragment catalog no longer changes.
``stopped``
    A stability check crossed its limit (``limit``: ``move``, ``energy``,
    ``nan``, ``overlap``); ``detail`` is the deck's explanation.
``killed``
    Ended by a signal (``signal``) or by the death of the workflow; when a
    checkpoint was written ``python -m workflow resume DIR`` continues it.
``failed``
    LAMMPS or the machine failed (``error``: the first error line); a run
    that failed after a checkpoint can be resumed too.

Only ``complete`` and ``settled`` runs are final (:data:`FINAL_STATES`).
"""
import errno
import fcntl
import json
import os
from pathlib import Path
import time

from .atomic import atomic_write_json

__all__ = ["STATES", "FINAL_STATES", "RESUMABLE_STATES", "RUN_JSON", "LOCK",
           "GENERATED", "PRODUCED", "ANALYSIS", "PARTIAL_DIR", "run_outputs",
           "RunLock", "RunLocked", "read_state", "write_state", "live_processes",
           "wait_for_orphans"]

STATES = ("running", "complete", "settled", "stopped", "killed", "failed")
FINAL_STATES = ("complete", "settled")
RESUMABLE_STATES = ("killed", "failed", "stopped", "running")

RUN_JSON = "run.json"
LOCK = ".lock"
#: Written by ``generate``.
GENERATED = ("scene.toml", "derived.json", "derivation.txt", "system.data",
             "settings.in", "impact.in")
#: Written by the run (checkpoints match ``checkpoint.*.restart``).
PRODUCED = ("log.lammps", "thermo.txt", "dump.atoms", "dump.bonds",
            "breaks.txt", "final.restart", "outcome.txt", RUN_JSON, "STOP")
CHECKPOINT_GLOB = "checkpoint.*.restart*"
#: Written by the analysis (final outputs; partial ones go to PARTIAL_DIR).
ANALYSIS = ("fragments.csv", "summary.json", "checks.json", "fig_energy.png",
            "fig_speed.png", "fig_mass.png", "fig_angles.png",
            "fig_speed_mass.png", "sheet.png", "snapshots.png", "impact.gif",
            "fig_distributions.png", "size_distribution.csv",
            "mass_speed.csv", "fragments.dump", "fragment_labels.csv", "slices.png")
PARTIAL_DIR = "partial"


# ---- the formats of the files the deck writes (inputs/impact.in); every
# reader and writer takes the columns from here
#: thermo.txt (``fix print``): one line per thermo step, step 0 included.
THERMO_FILE = "thermo.txt"
THERMO_COLUMNS = ("step", "time_s", "ke_J", "pe_J", "etotal_J", "bonds_left", "bonds_broken")
#: breaks.txt (bond_style harmonic/break): one line per broken bond.
BREAKS_FILE = "breaks.txt"
BREAK_COLUMNS = ("step", "time", "id1", "id2", "x", "y", "z", "length")
#: dump.atoms (``dump custom``) and dump.bonds (``dump local`` of
#: ``compute property/local batom1 batom2 btype``).
ATOM_DUMP_FILE, ATOM_DUMP_COLUMNS = "dump.atoms", ("id", "type", "mass", "x", "y", "z",
                                                   "vx", "vy", "vz")
BOND_DUMP_FILE, BOND_DUMP_COLUMNS = "dump.bonds", ("batom1", "batom2", "btype")
#: outcome.txt: how the deck ended the run, one line of key-value pairs
#: ``end E limit L step N``, written by the deck as its last act on each
#: way out (a run that dies earlier has none).
OUTCOME_FILE = "outcome.txt"
OUTCOME_KEYS = ("end", "limit", "step")
#: ``end``: what the deck saw (``duration``: all planned steps; ``settled``:
#: auto-stop; ``stopped``: a stability check, ``limit`` says which;
#: ``interrupted``: a stop request, checkpoint written).
OUTCOME_ENDS = ("duration", "settled", "stopped", "interrupted")
OUTCOME_LIMITS = ("none", "nan", "move", "energy")
#: The one stop the deck cannot report: the pair style ends LAMMPS with an
#: ERROR on a too deep overlap (inside the force computation); its message
#: starts with this (lammps_plugin/src/pair_hardcore_inelastic.cpp).
OVERLAP_ERROR = "pair hardcore/inelastic: overlap of atoms"


def run_outputs(run_dir):
    """Every path of ``run_dir`` that a previous run or analysis wrote."""
    run_dir = Path(run_dir)
    paths = [run_dir / f for f in GENERATED + PRODUCED + ANALYSIS]
    paths += sorted(run_dir.glob(CHECKPOINT_GLOB))
    paths += sorted(run_dir.glob(".*.tmp"))    # left by a killed atomic write
    paths += [run_dir / ".reserve"]
    paths.append(run_dir / PARTIAL_DIR)
    return [p for p in paths if p.exists() or p.is_symlink()]


class RunLocked(RuntimeError):
    """Another process holds the run directory."""


class RunLock:
    """An exclusive ``flock`` on ``DIR/.lock``, held for as long as the
    workflow lives; the kernel frees it when it dies, however it dies. A
    rank that outlives a killed workflow for a moment is found by its
    command line (:func:`live_processes`), and taking the lock waits for it."""

    def __init__(self, run_dir):
        self.path = Path(run_dir) / LOCK
        self.fd = None

    def acquire(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise RunLocked(f"{self.path.parent}: another run is writing this "
                                "directory (its lock is held); wait for it or "
                                "stop it first") from None
            raise
        self.fd = fd
        try:
            wait_for_orphans(self.path.parent)
        except BaseException:
            self.release()
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return self

    def release(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()

    @staticmethod
    def is_held(run_dir):
        """True if some process holds the lock of ``run_dir``."""
        path = Path(run_dir) / LOCK
        try:
            fd = os.open(path, os.O_RDONLY)
        except FileNotFoundError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return True
        finally:
            os.close(fd)
        return False


def live_processes(run_dir):
    """PIDs of processes still running this directory's deck (mpirun or a
    rank of a run whose workflow died): their command lines name
    ``DIR/impact.in``."""
    deck = str(Path(run_dir).resolve() / "impact.in").encode()
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            args = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if deck in args and int(proc.name) != os.getpid():
            pids.append(int(proc.name))
    return pids


def wait_for_orphans(run_dir, timeout=30.0):
    """Wait until no process runs ``run_dir``'s deck (a killed workflow's
    mpirun ends its ranks within seconds); RunLocked if some still do."""
    deadline = time.monotonic() + timeout
    while True:
        pids = live_processes(run_dir)
        if not pids:
            return
        if time.monotonic() > deadline:
            raise RunLocked(f"{run_dir}: processes {', '.join(map(str, pids))} still "
                            "run this directory's deck; end them first "
                            f"(kill {' '.join(map(str, pids))})")
        time.sleep(0.5)


def write_state(run_dir, info, state, **fields):
    """Set ``info['state']`` (and ``fields``) and write ``run.json``
    atomically; returns ``info``."""
    if state not in STATES:
        raise ValueError(f"unknown run state {state!r}")
    info.update(fields, state=state)
    atomic_write_json(Path(run_dir) / RUN_JSON, info)
    return info


def read_state(run_dir):
    """``run.json`` of ``run_dir`` as a dict with a trustworthy ``state``:
    a ``running`` run whose lock is free is reported ``killed`` (``detail``
    says so). A directory without ``run.json`` gives ``{'state': None}``;
    an unreadable one raises ValueError naming the file."""
    from analysis.io import read_json    # the one reader of run.json
    path = Path(run_dir) / RUN_JSON
    try:
        info = read_json(path)
    except FileNotFoundError:
        return {"state": None}
    state = info.get("state")
    if state is None and "end" in info:    # written before run states existed
        state = {"duration": "complete"}.get(info["end"], info["end"])
        info["state"] = state
    if state not in STATES:
        raise ValueError(f"{path}: unknown state {state!r}")
    if state == "running" and not RunLock.is_held(run_dir) and not live_processes(run_dir):
        info.update(state="killed", detail="the workflow process died while the "
                    "run was going (run.json still said 'running')")
    return info
