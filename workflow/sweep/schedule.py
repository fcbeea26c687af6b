"""Running the members of a sweep: a local pool of ``mpirun`` jobs, or the
ranks of an MPI job split into groups (mpi4py).

Both schedulers are dynamic: a slot (a worker of the pool, a group of
ranks) that finishes a member takes the next one, so uneven costs balance;
a member that fails is recorded (:func:`workflow.sweep.member.run_member`)
and the others go on. ``map(study, members, on_row)`` runs the members not
finished yet and calls ``on_row(row)`` in the coordinating thread for each
one that finishes.

:class:`LocalPool` (without ``mpirun``)
    ``jobs`` worker processes (default: the cores this process may use
    divided by the ranks per member), each pinned to its own cores and
    running its members as ``mpirun -np R build/lmp`` (mpirun is told not
    to bind: concurrent ``mpirun``s would each bind their rank 0 to core 0).
:class:`MPIScheduler` (under ``mpirun -np P python -m workflow ...``)
    ``MPI.COMM_WORLD`` is split per node (``COMM_TYPE_SHARED``) into groups
    of ``R`` ranks; world rank 0 coordinates (its main thread hands out
    members, polling without spinning) and its group runs members too (a
    worker thread). The leader of a group asks rank 0 for a member, runs
    it with the group's engine and returns its row with the next request.
    Engines: ``mpirun`` (default: each member is ``mpirun -np R
    build/lmp``, started by the group's leader on the group's cores, in an
    environment without the outer job's MPI variables) or ``library``
    (the LAMMPS Python module on the group's communicator).
"""
from collections import deque
import itertools
import os
from pathlib import Path
import queue
import sys
import threading
import time

from rundir.state import RunLock

from ..errors import EnvironmentProblem, SceneError
from .member import LibraryEngine, MemberInterrupted, ProcessEngine, run_library, run_member

__all__ = ["LocalPool", "MPIScheduler", "launched_by_mpi", "make_scheduler", "ENGINES"]

ENGINES = ("mpirun", "library")
_POLL_S = 0.02
#: Environment variables an MPI launcher sets for its processes.
_MPI_LAUNCH_VARS = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS",
                    "MV2_COMM_WORLD_SIZE")
#: Kept when the outer job's variables are removed for a member's mpirun.
_KEEP = ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "OMPI_MCA_btl",
         "OMPI_MCA_btl_vader_single_copy_mechanism", "OMPI_MCA_hwloc_base_binding_policy")


def launched_by_mpi():
    """True when this process is a rank of a job started by mpirun/srun."""
    return any(v in os.environ for v in _MPI_LAUNCH_VARS)


def _no_binding():
    os.environ.setdefault("OMPI_MCA_hwloc_base_binding_policy", "none")


def _progress(stream=None):
    """Timed progress lines on ``stream`` (None: sys.stdout as it is when
    a line is said, not when this was made)."""
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:7.1f} s] {text}", file=stream or sys.stdout, flush=True)
    return say


def _touch_stop(study, names):
    """STOP into the directories of those of ``names`` whose LAMMPS run has
    started (run.json ``running``). A member still generating its directory
    would refuse one holding STOP: it sees the pool's stop event before it
    starts LAMMPS instead (or, on another rank, runs to its end)."""
    from rundir.files import STOP_FILE
    from rundir.state import read_state
    for n in names:
        try:
            if read_state(study.members_dir / n).get("state") != "running":
                continue
        except Exception:     # no or an unreadable run.json: not started
            continue
        try:
            (study.members_dir / n / STOP_FILE).touch()
        except OSError:
            pass


def _end_live(study, names):
    """SIGTERM to the processes still running these members' decks."""
    import signal
    from rundir.state import live_processes
    for n in names:
        for pid in live_processes(study.members_dir / n):
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass


def _outcome(study, member, engine, stop=None):
    """``('row', row)``, ``('interrupted', name)`` or ``('error', name, text, kind)``."""
    try:
        return ("row", run_member(study, member, engine, stop=stop))
    except (MemberInterrupted, KeyboardInterrupt):    # no marker: run again next time
        return ("interrupted", member.name)
    except BaseException as exc:    # the machine, the disk or a bug: stop the sweep
        kind = ("environment" if isinstance(exc, EnvironmentProblem) else
                "filesystem" if isinstance(exc, OSError) else
                "input" if isinstance(exc, SceneError) else "internal")
        return ("error", member.name, f"member {member.name}: {type(exc).__name__}: {exc}",
                kind)


def _raise(error):
    text, kind = error
    if kind == "environment":
        raise EnvironmentProblem(text)
    if kind == "filesystem":
        raise OSError(text)
    if kind == "input":
        raise SceneError(text)
    raise RuntimeError(text)


_SLOT = {}


def _pool_init(slots, stop):
    """A worker process of the pool: its own cores (inherited by mpirun)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the coordinator asks members to stop
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})    # blocked while forked
    cores = slots.get()
    _SLOT.update(cores=cores, stop=stop)
    if cores:
        os.sched_setaffinity(0, cores)


def _pool_run(ctx, member, ranks):
    if _SLOT["stop"].is_set():      # queued before the sweep was stopped: not started
        return ("interrupted", member.name)
    return _outcome(ctx, member, ProcessEngine(ranks), stop=_SLOT["stop"])


class LocalPool:
    """Members as ``mpirun`` jobs from a pool of ``jobs`` worker processes
    (processes, not threads: the analysis is Python and matplotlib, which
    threads would serialise and do not share safely)."""
    mode = "local"
    is_coordinator = True

    def __init__(self, ranks=1, jobs=None, stream=None):
        cpus = sorted(os.sched_getaffinity(0))
        self.ranks = ranks
        self.jobs = jobs or max(1, len(cpus) // ranks)
        self.slots = self.jobs
        pin = self.jobs * ranks <= len(cpus)
        self.cores = [cpus[i * ranks:(i + 1) * ranks] if pin else None for i in range(self.jobs)]
        self.engine_name = ProcessEngine.name
        self.say = _progress(stream)
        self._pool = None
        _no_binding()

    def _start(self):
        if self._pool is None:
            import multiprocessing as mp
            import analysis.pipeline  # noqa: F401  (imported once, before the workers fork)
            from concurrent.futures import ProcessPoolExecutor
            ctx = mp.get_context("fork")
            slots = ctx.Queue()
            for c in self.cores:
                slots.put(c)
            self._stop = ctx.Event()
            self._pool = ProcessPoolExecutor(self.jobs, mp_context=ctx, initializer=_pool_init,
                                             initargs=(slots, self._stop))
        return self._pool

    def map(self, study, members, on_row):
        from concurrent.futures import FIRST_COMPLETED, wait
        todo = [m for m in members if m.name not in study.rows]
        if not todo:
            return
        import signal
        pool = self._start()
        ctx = study.context()
        # submit forks the workers; a KeyboardInterrupt raised in an at-fork
        # handler is printed and dropped ("Exception ignored in
        # _releaseLock"), so SIGINT waits until the first wait below
        unmask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        # a few members per worker in the pool's queue, one more as each ends:
        # submitting all of 100,000 at once took seconds before the first ran
        waiting = iter(todo)
        futures = {}

        def submit(n):
            new = {pool.submit(_pool_run, ctx, m, self.ranks): m for m in itertools.islice(waiting, n)}
            futures.update(new)
            return set(new)
        try:
            pending = submit(2 * self.jobs + 2)
        except BaseException:
            signal.pthread_sigmask(signal.SIG_SETMASK, unmask)
            raise
        interrupted, error, signals = False, None, 0
        while pending:
            try:
                if unmask is not None:
                    mask, unmask = unmask, None
                    signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            except KeyboardInterrupt:
                signals += 1
                interrupted = True
                self._stop.set()
                for f in pending:
                    f.cancel()
                names = [futures[f].name for f in pending if not f.cancelled()]
                pending = {f for f in pending if not f.cancelled()}
                running = [n for n in names if RunLock.is_held(study.members_dir / n)]
                if signals == 1:
                    self.say(f"stopping: members {', '.join(running) or '-'} end at their next "
                             "check with a checkpoint (a second signal ends them at once)")
                    _touch_stop(study, names)
                else:
                    _end_live(study, names)
                continue
            for f in done:
                try:
                    item = f.result()
                except Exception as exc:     # a worker process died
                    item = ("error", futures[f].name, f"member {futures[f].name}: worker "
                            f"process failed: {type(exc).__name__}: {exc}", "internal")
                if item[0] == "row":
                    on_row(item[1])
                else:
                    if item[0] == "error":
                        error = error or item[2:]
                    interrupted = interrupted or item[0] == "interrupted"
                    self._stop.set()
                    for g in pending:
                        g.cancel()
                    pending = {g for g in pending if not g.cancelled()}
                futures.pop(f, None)
            if done and not (interrupted or error or self._stop.is_set()):
                pending |= submit(len(done))
        if error:
            _raise(error)
        if interrupted:
            raise KeyboardInterrupt

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class MPIScheduler:
    """Members over the ranks of an MPI job (see the module notes)."""
    mode = "mpi"
    TAG_REQ, TAG_TASK, TAG_GROUP = 71, 72, 73

    def __init__(self, ranks=1, engine="mpirun", stream=None):
        from mpi4py import MPI
        self.MPI = MPI
        world = self.world = MPI.COMM_WORLD
        node = world.Split_type(MPI.COMM_TYPE_SHARED, key=world.Get_rank())
        bad = node.Get_size() % ranks
        if world.allreduce(bad, op=MPI.MAX):
            raise SceneError(f"--ranks-per-member {ranks}: the ranks of each node "
                             f"({node.Get_size()} here) must be a multiple of it")
        self.group = node.Split(node.Get_rank() // ranks, node.Get_rank())
        self.leader = self.group.Get_rank() == 0
        self.leaders = world.Split(0 if self.leader else MPI.UNDEFINED, world.Get_rank())
        self.is_coordinator = world.Get_rank() == 0
        self.ranks = ranks
        self.slots = world.Get_size() // ranks
        cpus = self.group.allgather(sorted(os.sched_getaffinity(0)))
        self.cores = sorted(set().union(*map(set, cpus)))
        self.engine_name = engine
        self.say = _progress(stream)
        if engine == "mpirun":
            # the member's mpirun is a job of its own: without the variables
            # that made this process a rank of the outer job
            for k in [k for k in os.environ if k.startswith(("OMPI_", "PMIX_", "PMI_"))
                      and k not in _KEEP]:
                del os.environ[k]
            _no_binding()
        self._local = None

    # ---- helpers
    def _wait(self, req):
        """The message of ``req``, polled without spinning; a signal while
        waiting is left to the coordinator, which stops every rank."""
        while True:
            try:
                done, msg = req.test()
                if done:
                    return msg
                time.sleep(_POLL_S)
            except KeyboardInterrupt:
                continue

    def _engine(self):
        if self.engine_name == "library":
            return LibraryEngine(self.group, self._tell_peers)
        return ProcessEngine(self.ranks, self.cores)

    def _tell_peers(self, message):
        for r in range(1, self.group.Get_size()):
            self.group.send(message, dest=r, tag=self.TAG_GROUP)

    def _peer_loop(self):
        while True:
            msg = self._wait(self.group.irecv(source=0, tag=self.TAG_GROUP))
            if msg is None:
                return
            run_library(Path(msg), self.group)

    # ---- every rank but the coordinator
    def serve(self, study):
        """The loop of a rank that is not the coordinator, until told to stop."""
        if not self.leader:
            return self._peer_loop()
        engine = self._engine()
        ctx = study.context()
        outcome = None
        while True:
            self.leaders.send(outcome, dest=0, tag=self.TAG_REQ)
            member = self._wait(self.leaders.irecv(source=0, tag=self.TAG_TASK))
            if member is None:
                break
            outcome = _outcome(ctx, member, engine)
        self._tell_peers(None)

    # ---- the coordinator
    def _start_local(self, study):
        if self._local is not None:
            return
        tasks, results = queue.Queue(), queue.Queue()
        engine = self._engine()
        ctx = study.context() if study is not None else None

        def loop():
            while True:
                member = tasks.get()
                if member is None:
                    self._tell_peers(None)
                    return
                results.put(_outcome(ctx, member, engine))
        thread = threading.Thread(target=loop, daemon=True, name="sweep-rank0")
        thread.start()
        self._local = (tasks, results, thread)
        self._waiting = deque()
        self._stopped = set()

    def _requests(self):
        """Receive every pending request: ``[(source, outcome)]``."""
        st = self.MPI.Status()
        out = []
        while self.leaders.Iprobe(source=self.MPI.ANY_SOURCE, tag=self.TAG_REQ, status=st):
            src = st.Get_source()
            out.append((src, self.leaders.recv(source=src, tag=self.TAG_REQ)))
        return out

    def map(self, study, members, on_row):
        self._start_local(study)
        tasks, results, _ = self._local
        todo = deque(m for m in members if m.name not in study.rows)
        in_flight = {}
        local_busy = False
        interrupted, error, signals = False, None, 0

        def handle(outcome):
            nonlocal interrupted, error
            if outcome is None:
                return
            if outcome[0] == "row":
                in_flight.pop(outcome[1]["name"], None)
                on_row(outcome[1])
            elif outcome[0] == "interrupted":
                in_flight.pop(outcome[1], None)
                interrupted = True
                todo.clear()
            else:
                in_flight.pop(outcome[1], None)
                error = error or outcome[2:]
                todo.clear()

        while todo or in_flight:
            try:
                busy = False
                for src, outcome in self._requests():
                    handle(outcome)
                    self._waiting.append(src)
                    busy = True
                while True:
                    try:
                        outcome = results.get_nowait()
                    except queue.Empty:
                        break
                    handle(outcome)
                    local_busy = False
                    busy = True
                while todo and self._waiting:
                    m = todo.popleft()
                    src = self._waiting.popleft()
                    in_flight[m.name] = src
                    self.leaders.send(m, dest=src, tag=self.TAG_TASK)
                    busy = True
                if todo and not local_busy:
                    m = todo.popleft()
                    in_flight[m.name] = 0
                    tasks.put(m)
                    local_busy = True
                    busy = True
                if not busy:
                    time.sleep(_POLL_S)
            except KeyboardInterrupt:
                signals += 1
                interrupted = True
                todo.clear()
                if signals == 1:
                    self.say(f"stopping: members {', '.join(in_flight) or '-'} end at their "
                             "next check with a checkpoint (a second signal ends them at once)")
                    _touch_stop(study, list(in_flight))
                else:
                    _end_live(study, list(in_flight))
        if error:
            _raise(error)
        if interrupted:
            raise KeyboardInterrupt

    def close(self):
        """Tell every rank to stop (the coordinator, once its work is done)."""
        if not self.is_coordinator:
            return
        if self._local is None:
            self._start_local(None)
        tasks, results, thread = self._local
        remaining = set(range(1, self.leaders.Get_size()))
        for src in list(self._waiting):
            self.leaders.send(None, dest=src, tag=self.TAG_TASK)
            remaining.discard(src)
        self._waiting.clear()
        while remaining:
            got = self._requests()
            for src, _ in got:
                self.leaders.send(None, dest=src, tag=self.TAG_TASK)
                remaining.discard(src)
            if not got:
                time.sleep(_POLL_S)
        tasks.put(None)
        thread.join()


def make_scheduler(mode="auto", ranks=1, jobs=None, engine="mpirun", stream=None):
    """The scheduler for ``mode`` (``auto``: MPI when this process is a rank
    of an MPI job, else a local pool)."""
    if engine not in ENGINES:
        raise SceneError(f"--engine {engine}: must be one of {', '.join(ENGINES)}")
    use_mpi = mode == "mpi" or (mode == "auto" and launched_by_mpi())
    if use_mpi:
        if jobs is not None:
            raise SceneError("--jobs: only without mpirun (under mpirun the ranks "
                             "are the slots)")
        return MPIScheduler(ranks, engine, stream)
    if engine == "library":
        raise SceneError("--engine library: only under mpirun (python -m workflow ... "
                         "run by mpirun -np P)")
    return LocalPool(ranks, jobs, stream)
