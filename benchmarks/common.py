"""Shared machinery of the benchmarks: records, running LAMMPS through the
workflow's launcher, the machine stamp, interleaving.

A benchmark measures and writes one JSON *record* (``docs/bench/NAME.json``,
committed: ``docs/benchmarks.md`` and the README's numbers are rendered from
it by :mod:`benchmarks.render`). Run directories are generated and run by the
workflow (``workflow.rundir.plan``/``generate`` on a scene dict,
``workflow.runner.run_lammps``; their outcome is ``run.json``); the decks of
the comparison with stock styles, which the workflow's deck cannot express,
run through :func:`workflow.launch.launch`. Timings are LAMMPS's own "Loop
time" (:func:`rundir.formats.read_log`); on a small shared machine every
benchmark runs the cases it compares interleaved (:func:`run_interleaved`)
and reports ratios.
"""
import datetime as _dt
import json
import os
from pathlib import Path
import platform
import time

from rundir.atomic import atomic_write_text
from rundir import files
from workflow.errors import EnvironmentProblem

REPO = Path(__file__).resolve().parent.parent
#: The committed records.
RECORDS = REPO / "docs" / "bench"
#: Records (and their rendering) of ``--quick`` checks: not measurements.
QUICK = REPO / "results" / "bench-quick"
#: The reference case of docs/model.md section 3.
PAPER = REPO / "inputs" / "paper_test_case.toml"


class LammpsFailed(RuntimeError):
    pass


# ---------------------------------------------------------------- records

def record_path(name, quick=False):
    return (QUICK if quick else RECORDS) / f"{name}.json"


def write_record(path, record):
    """Write ``record`` as JSON, atomically (a torn or NaN-holding record is
    never left behind)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(record, indent=1, allow_nan=False) + "\n")
    return path


def read_record(path):
    return json.loads(Path(path).read_text())


def finite(x):
    """``x`` for a JSON record: None if it is not a finite number."""
    return x if isinstance(x, (int, float)) and x == x and abs(x) != float("inf") else None


# ---------------------------------------------------------------- running

def wait_for_driver(wait=180.0, poll=2.0):
    """The driver (:func:`workflow.launch.find_driver`), waiting up to
    ``wait`` seconds while it is missing (another session may be
    rebuilding it on a shared checkout)."""
    from workflow.launch import find_driver
    t0 = time.monotonic()
    while True:
        try:
            return find_driver()
        except EnvironmentProblem:
            if time.monotonic() - t0 > wait:
                raise
            time.sleep(poll)


def run_deck(deck, workdir, np_=1, variables=None, timeout=900, wrap=(), retries=1):
    """Run the input ``deck`` (a file in ``workdir``) on ``np_`` ranks with
    the project's driver, logging to ``workdir/log.lammps``; one rank runs
    the driver without mpirun (no MPI start-up), ``wrap`` is a command each
    rank runs under. Returns ``(Launched, LammpsLog)``. A failed run is
    retried ``retries`` times once the driver exists (it may have been
    rebuilt under the run); then :class:`LammpsFailed`."""
    from rundir.formats import read_log
    from workflow.launch import driver_args, launch, mpirun_command
    workdir = Path(workdir).resolve()
    log = workdir / files.LOG_FILE
    for attempt in range(retries + 1):
        args = driver_args(Path(deck).resolve(), log, variables, screen=False)
        cmd = mpirun_command(np_, args, driver=wait_for_driver(), direct=True, wrap=wrap)
        log.unlink(missing_ok=True)
        done = launch(cmd, cwd=workdir, timeout=timeout)
        parsed = read_log(log) if log.exists() else None
        if done.ok and parsed is not None and not parsed.errors:
            return done, parsed
        why = done.describe() + (" | " + " | ".join(parsed.errors[:2]) if parsed and parsed.errors else "")
        if attempt == retries:
            raise LammpsFailed(why)
        print(f"warning: {why}; retrying", flush=True)
        time.sleep(5)


def run_generated(gen, np_=1, extra_vars=None):
    """Run ``gen`` (what :func:`workflow.rundir.generate` returned) through
    the workflow (:func:`workflow.runner.run_lammps`: run.json, checkpoints,
    the deck's outcome) without progress lines; returns its ``run.json``
    (:func:`rundir.state.read_state`)."""
    from workflow.runner import run_lammps
    from rundir.state import read_state
    with open(os.devnull, "w") as devnull:
        run_lammps(gen.out, np_, progress_every=1e9,
                   stream=devnull, driver=wait_for_driver(), extra_vars=extra_vars)
    return read_state(gen.out)


def run_interleaved(cases, repeats, run_one, progress=print, label=str):
    """Run every case ``repeats`` times, interleaved: repeat r runs all cases
    in order, the next repeat in reverse order, so that no case always
    follows the same neighbour on a noisy machine. ``run_one(index, case,
    repeat)`` returns a dict; the result is the list of those dicts, each
    with ``case`` (the index) and ``repeat`` added; ``label(case)`` names
    it in the progress lines."""
    out = []
    total = repeats * len(cases)
    t0 = time.perf_counter()
    for r in range(repeats):
        order = list(enumerate(cases))
        for i, case in (order if r % 2 == 0 else order[::-1]):
            rec = dict(run_one(i, case, r), case=i, repeat=r)
            out.append(rec)
            if progress:
                progress(f"[{len(out)}/{total} {time.perf_counter() - t0:6.0f} s] "
                         f"{label(case)}: loop {rec.get('loop_time') or float('nan'):.3f} s")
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


def loadavg():
    """The 1, 5 and 15 min load averages as "a/b/c" ("?" if unknown)."""
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"


def blas_kernel():
    """numpy's BLAS and the kernel it picked for this CPU ("OpenBLAS 0.3.23
    Zen"), which rounds its reductions in its own way (docs/reproducibility.md)."""
    try:
        from threadpoolctl import threadpool_info
        import numpy  # noqa: F401  (loads its BLAS)
        blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    except ImportError:
        return "unknown"
    if not blas:
        return "unknown"
    b = blas[0]
    return f"{b.get('internal_api', '?')} {b.get('version', '?')} {b.get('architecture', '?')}"


def built_worktree(commit, workdir):
    """``commit`` checked out in a git worktree ``workdir/before-src`` with
    its styles built in its ``build/``; the worktree's root (remove it with
    :func:`remove_worktree`)."""
    import subprocess
    src = Path(workdir) / "before-src"
    if not (src / "lammps_plugin").is_dir():
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "-f", "--detach", str(src), commit],
                       check=True, capture_output=True)
    build = src / "build"
    subprocess.run(["cmake", "-S", str(src / "lammps_plugin"), "-B", str(build),
                    "-DCMAKE_BUILD_TYPE=Release"], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(build), "-j", "2"], check=True, capture_output=True)
    return src


def remove_worktree(src):
    """Remove a worktree of :func:`built_worktree` (what is left of it)."""
    import subprocess
    subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(src)], capture_output=True)


def lammps_version_of(run_dir):
    """The LAMMPS version a run directory's log names ("29 Sep 2021 - Update 2"), or None."""
    from rundir import RunDir
    first = RunDir(run_dir).log_path.read_text().split("\n", 1)[0]
    return first[first.find("(") + 1:first.find(")")] if "(" in first else None


def machine_stamp(lammps_version=None, load=None):
    """Date, machine, software and commit of a measurement, as a dict
    (``load``: the load averages to quote, e.g. at the start and the end)."""
    from workflow.runner import git_commit
    stamp = {
        "date": _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        "nproc": os.cpu_count(),
        "cpu": cpu_model(),
        "os": f"{platform.system()} {platform.release()}",
        "lammps": lammps_version or "unknown",
        "commit": git_commit(short=True) or "unknown",
        "blas": blas_kernel(),
    }
    if load:
        stamp["load"] = load
    return stamp


def measured(stamp):
    """When and on what a README number was measured, in a few words:
    "2026-12-13, commit 536a5211aa0b" (and numpy's BLAS kernel where the
    record has it: records made before the generation became independent
    of the kernel, commit e0c45d2, do not)."""
    return (f"{stamp['date'].split()[0]}, commit {stamp.get('commit') or 'unknown'}"
            + (f", {stamp['blas']}" if stamp.get("blas") else ""))


#: the first commit whose generated files are the same under every BLAS
#: kernel (issue 19): a run from an earlier record is one sample of its
#: ensemble, but another machine's kernel gave other last bits, so another one
REPRODUCIBLE_GENERATION = "e0c45d2"
#: the records that report fragment statistics of generated scenes (the
#: others measure costs)
RECORDS_WITH_FRAGMENTS = ("accuracy", "bodies", "hardcore", "impact", "reproducibility", "stress")


def stamp_line(stamp):
    """One sentence of a record's machine stamp, for the section that renders it."""
    return (f"Measured {stamp['date']} on {stamp['nproc']} cores of "
            f"{stamp['cpu']} ({stamp['os']}); LAMMPS {stamp['lammps']}; "
            f"commit {stamp['commit']}"
            + (f"; numpy's BLAS {stamp['blas']}" if stamp.get("blas") else "")
            + (f"; load average (1/5/15 min) {stamp['load']}" if stamp.get("load") else "")
            + ".")
