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
import os
from pathlib import Path
import time

from .atomic import atomic_write_json
from .files import (ANALYSIS, CHECKPOINT_GLOB, DECK_FILE, GENERATED, LOCK, PARTIAL_DIR,
                    PRODUCED, RESERVE_FILE, RESUME_UNDO_DIR, RUN_JSON)

__all__ = ["STATES", "FINAL_STATES", "RESUMABLE_STATES", "run_outputs",
           "RunLock", "RunLocked", "read_state", "write_state", "live_processes",
           "wait_for_orphans"]

STATES = ("running", "complete", "settled", "stopped", "killed", "failed")
FINAL_STATES = ("complete", "settled")
RESUMABLE_STATES = ("killed", "failed", "stopped", "running")

def run_outputs(run_dir):
    """Every path of ``run_dir`` that a previous run or analysis wrote."""
    run_dir = Path(run_dir)
    paths = [run_dir / f for f in GENERATED + PRODUCED + ANALYSIS]
    paths += sorted(run_dir.glob(CHECKPOINT_GLOB))
    paths += sorted(run_dir.glob(".*.tmp"))    # left by a killed atomic write
    paths += [run_dir / RESERVE_FILE]
    paths += [run_dir / PARTIAL_DIR, run_dir / RESUME_UNDO_DIR]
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
        try:      # never through a link: a run directory may come from anyone
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise RunLocked(f"{self.path}: a symbolic link; a run directory holds its "
                                "own files (remove the link)") from None
            raise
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
    rank of a run whose workflow died): started in ``DIR`` with
    ``impact.in`` on their command line (as the workflow starts them), or
    naming ``DIR/impact.in`` (by hand)."""
    run_dir = Path(run_dir).resolve()
    deck = str(run_dir / DECK_FILE).encode()
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            args = (proc / "cmdline").read_bytes().split(b"\0")
            # started in DIR as the workflow starts it: "-in impact.in" (not an
            # editor or pager of the file in that directory)
            relative = any(a == b"-in" and n == DECK_FILE.encode() for a, n in zip(args, args[1:]))
            if deck not in args and not (relative and Path(os.readlink(proc / "cwd")) == run_dir):
                continue
        except OSError:      # gone, or another user's
            continue
        if int(proc.name) != os.getpid():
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
    from .formats import read_json    # the one reader of run.json (pandas: imported when needed)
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
                    f"run was going ({RUN_JSON} still said 'running')")
    return info
