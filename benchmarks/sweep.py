"""What a sweep's coordinator costs (issue 21): the record
``docs/bench/sweep.json`` and its section of docs/benchmarks.md
(``make bench-sweep``).

    python -m benchmarks sweep [--only PART ...] [--seconds S]

Parts (``--only``, default all):

``coordinator``
    the coordinator's own code on a study of 100,000 members (1,000 points
    of 100), in this process and without LAMMPS: opening the directory
    (validation, ``sweep.json``), recording a finished member's row (a row
    of a real member of the small scene, under each member's name) and
    rewriting the whole tables.
``start``
    a real 100,000-member sweep of the small scene (``python -m workflow
    sweep``, 2 slots): seconds from the command to its first member's
    start and end; then Ctrl-C, and the seconds until it has written its
    tables and exited.
``busy``
    a real 1,000 x 10 sweep for ``--seconds`` (default 40), then Ctrl-C:
    members finished, how busy the two slots were (members' wall time over
    wall time x slots, from ``status.json``), and the coordinator's CPU
    time per member (its process alone, not the members').
"""
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from rundir import RunDir, files

from .common import REPO, machine_stamp, read_record, record_path, stamp_line

NAME = "sweep"
HELP = "a sweep's coordinator: its cost per member, time to the first member, busy slots (make bench-sweep)"
PARTS = ("coordinator", "start", "busy")
SMALL = REPO / "inputs" / "small_test.toml"
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_NUM_THREADS="1")


def add_arguments(p):
    p.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS),
                   help="parts to measure (default all); the record keeps the others")
    p.add_argument("--seconds", type=float, default=40.0,
                   help="how long the 1,000 x 10 sweep of part busy runs (default 40)")


def sweep_file(path, points, members):
    """A sweep of the small scene over ``points`` speeds, ``members`` each."""
    speeds = ", ".join(f"{2000.0 + 1000.0 * i / max(points - 1, 1):.6g}" for i in range(points))
    scene = ["[scene." + ln[1:] if ln.startswith("[") else ln for ln in SMALL.read_text().splitlines()]
    Path(path).write_text(f'title = "bench sweep"\nmembers = {members}\n[axes]\n'
                          f'"impact.speed" = [{speeds}]\n[scene]\n' + "\n".join(scene) + "\n")
    return Path(path)


# ---------------------------------------------------------------- coordinator

def coordinator(work, members_per_point=100, points=1000):
    """The coordinator's code on a study of points x members_per_point."""
    from workflow.sweep import Study, parse_sweep, read_toml
    from workflow.sweep.table import member_row

    path = sweep_file(work / "coordinator.toml", points, members_per_point)
    t0 = time.perf_counter()
    spec = parse_sweep(read_toml(path, "sweep file")[0], base_dir=str(path.parent))
    members = spec.members()
    t_parse = time.perf_counter() - t0
    study = Study(work / "coordinator", spec, "sweep")
    t0 = time.perf_counter()
    study.open()
    t_open = time.perf_counter() - t0
    try:
        # one real member's outputs, recorded under every member's name
        one = _one_member(work)
        rows = [member_row(m, spec.keys, "done", derived=one["derived"], summary=one["summary"],
                           wall_s=1.0) for m in members]     # as the members send them
        half = len(rows) // 2
        t0 = time.perf_counter()
        for row in rows[:half]:
            study.add_row(row)
        t_rows = time.perf_counter() - t0
        t0 = time.perf_counter()
        study.write("running")         # the first: every pending line made
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        study.add_row(rows[half])
        t_rows += time.perf_counter() - t0
        t0 = time.perf_counter()
        study.write("running")         # as while members finish
        t_rewrite = time.perf_counter() - t0
        t0 = time.perf_counter()
        for row in rows[half + 1:]:
            study.add_row(row)
        t_rows += time.perf_counter() - t0
        t0 = time.perf_counter()
        study.write("complete")        # the end of a call: members.parquet too
        t_end = time.perf_counter() - t0
    finally:
        study.close()
    n = len(members)
    return dict(members=n, points=points, parse_s=t_parse, open_s=t_open,
                row_us=1e6 * t_rows / n, rows_per_s=n / t_rows, first_write_s=t_first,
                tables_write_s=t_rewrite, end_write_s=t_end,
                sweep_json_bytes=(work / "coordinator" / "sweep.json").stat().st_size,
                members_csv_bytes=(work / "coordinator" / "members.csv").stat().st_size)


def _one_member(work):
    """derived.json and summary.json of one real run of the small scene."""
    out = work / "one"
    proc = subprocess.run([sys.executable, "-m", "workflow", "run", str(SMALL), "--out", str(out),
                           "--no-figures", "--force"], capture_output=True, text=True, env=ENV,
                          cwd=REPO)
    if proc.returncode != 0:
        raise RuntimeError(f"{out}: {proc.stderr[-1500:]}")
    run = RunDir(out)
    return dict(derived=run.derived(), summary=run.summary().as_document())


# ---------------------------------------------------------------- real sweeps

def _cpu_seconds(pid):
    """User + system CPU seconds of the process ``pid`` alone."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _first(out, pattern, proc, deadline):
    while not any(out.glob(pattern)):
        if proc.poll() is not None or time.monotonic() > deadline:
            return None
        time.sleep(0.02)
    return time.monotonic()


def _sweep(path, out, seconds=None):
    """Start ``python -m workflow sweep``; the seconds to its first member's
    start and end; after ``seconds`` (or the first end) Ctrl-C, and the
    seconds until it has exited. Returns the timings and status.json."""
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "workflow", "sweep", str(path), "--out", str(out),
                             "--no-figures"], cwd=REPO, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        started = _first(out, f"members/*/{files.RUN_JSON}", proc, t0 + 300)
        ended = _first(out, "members/*/member.json", proc, t0 + 300)
        if started is None or ended is None:
            raise RuntimeError(f"{path}: no member {'started' if started is None else 'ended'}: "
                               f"{proc.communicate(timeout=60)[1][-1500:]}")
        if seconds:
            time.sleep(max(0.0, t0 + seconds - time.monotonic()))
        cpu = _cpu_seconds(proc.pid)
        stopped = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    status = json.loads((out / "status.json").read_text())
    return dict(first_start_s=started - t0, first_end_s=ended - t0, ran_s=stopped - t0,
                exit_after_interrupt_s=time.monotonic() - stopped, coordinator_cpu_s=cpu,
                exit_status=proc.returncode, status=status)


def start(work):
    path = sweep_file(work / "start.toml", 1000, 100)
    rec = _sweep(path, work / "start")
    rec["members"] = rec["status"]["members"]
    rec["sweep_json_bytes"] = (work / "start" / "sweep.json").stat().st_size
    return rec


def busy(work, seconds):
    path = sweep_file(work / "busy.toml", 1000, 10)
    rec = _sweep(path, work / "busy", seconds=seconds)
    st = rec["status"]
    rec.update(members=st["members"], finished=st["done"] + st["failed"] + st["stopped"],
               busy_fraction=st["busy_fraction"], slots=st["slots"])
    rec["coordinator_ms_per_member"] = 1e3 * rec["coordinator_cpu_s"] / max(rec["finished"], 1)
    return rec


# ---------------------------------------------------------------- record, section

def measure(args, workdir, command):
    work = Path(workdir)
    path = record_path(NAME, False)
    record = read_record(path) if path.exists() else {}
    stamp = machine_stamp()
    for part in args.only:
        t0 = time.monotonic()
        if part == "coordinator":
            rec = coordinator(work)
        elif part == "start":
            rec = start(work)
        else:
            rec = busy(work, args.seconds)
        rec.update(stamp=stamp, command=command, wall_s=time.monotonic() - t0)
        record[part] = rec
        print(f"{part}: done in {rec['wall_s']:.0f} s", flush=True)
    return record


def section(record, out_dir):
    L = ["## A sweep's coordinator", "",
         "What the process that hands out a sweep's members costs, against issue 21's targets "
         "(a 100,000-member sweep starts its first member within 5 s; the coordinator's cost per "
         "member O(1); a 1,000 x 10 sweep keeps both slots busy from its first seconds). "
         "`make bench-sweep` (`python -m benchmarks sweep`), record `docs/bench/sweep.json`.", ""]
    c = record.get("coordinator")
    if c:
        L += [f"* **Its code alone** ({c['members']:,} members over {c['points']:,} points, in one "
              f"process, no LAMMPS): the sweep file read and validated in {c['parse_s']:.2f} s, the "
              f"directory opened (sweep.json, {c['sweep_json_bytes'] / 1e6:.1f} MB) in "
              f"{c['open_s']:.2f} s; a finished member's row recorded in {c['row_us']:.1f} µs "
              f"({c['rows_per_s']:,.0f} members per second of coordinator time: its line of "
              f"members.csv formatted, its point marked for new statistics); the tables "
              + (f"written while members finish ({c['members_csv_bytes'] / 1e6:.1f} MB of "
                 f"members.csv: the lines joined, the statistics of the points whose members "
                 f"arrived made again) in {c['tables_write_s']:.2f} s, the first time (every "
                 f"pending member's line made) in {c['first_write_s']:.2f} s, at the end of a "
                 f"call with members.parquet in {c['end_write_s']:.2f} s; the coordinator writes "
                 f"them at most every 5 s or every 20 times that cost (docs/decisions.md 5.2.54). "
                 if "first_write_s" in c else
                 f"rewritten whole ({c['members_csv_bytes'] / 1e6:.1f} MB of members.csv) in "
                 f"{c['tables_write_s']:.2f} s, which the coordinator does at most every 5 s or "
                 f"every 20 times that cost (docs/decisions.md 5.2.44). ")
              + stamp_line(c['stamp'])]
    s = record.get("start")
    if s:
        ok = "within" if s["first_start_s"] <= 5.0 else "**outside**"
        L += [f"* **A real 100,000-member sweep** ({s['members']:,} members of the small scene, "
              f"2 slots): its first member started {s['first_start_s']:.2f} s after the command "
              f"({ok} the 5 s target) and ended at {s['first_end_s']:.2f} s; after Ctrl-C the "
              f"sweep wrote its tables and exited in {s['exit_after_interrupt_s']:.1f} s (exit "
              f"status {s['exit_status']}). {stamp_line(s['stamp'])}"]
    b = record.get("busy")
    if b:
        L += [f"* **A real 1,000 x 10 sweep** for {b['ran_s']:.0f} s: {b['finished']:,} of "
              f"{b['members']:,} members finished, the first started at {b['first_start_s']:.2f} s; "
              f"the {b['slots']} slots were busy {100 * (b['busy_fraction'] or 0):.0f} % of the wall "
              f"time (members' wall time over wall time x slots, including the start-up before the "
              f"first member); the coordinator used {b['coordinator_cpu_s']:.2f} s of CPU, "
              f"{b['coordinator_ms_per_member']:.1f} ms per finished member. "
              f"{stamp_line(b['stamp'])}"]
    L += ["", "The limits these set are in the README (Sweeps)."]
    return "\n".join(L) + "\n"
