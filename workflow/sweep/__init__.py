"""Sweeps, ensembles and their tables (``python -m workflow sweep|ensemble``).

* :mod:`.spec`: the sweep file and its members;
* :mod:`.member`: one member's run directory, engines;
* :mod:`.schedule`: local pool of mpirun jobs, or mpi4py groups of ranks;
* :mod:`.study`: the output directory, resuming, status;
* :mod:`.table`: member table and per-point aggregate (the columns);
* :mod:`.figures`: figures against the swept axes and Q.
"""
import time

from .spec import Member, Point, SweepSpec, ensemble_spec, parse_sweep, read_toml  # noqa: F401
from .study import Study  # noqa: F401

__all__ = ["execute", "Study", "SweepSpec", "Member", "Point", "parse_sweep", "ensemble_spec",
           "read_toml"]

#: Seconds between rewrites of the tables while members finish, at least;
#: and at least WRITE_COST_FACTOR times the last rewrite took, so that the
#: rewrites (the lines are kept, but the file is copied whole: 0.5 s at
#: 100,000 members) hold the coordinator at most 1/WRITE_COST_FACTOR of
#: its time.
WRITE_EVERY_S = 5.0
WRITE_COST_FACTOR = 20.0


def _row_line(row, done, total):
    text = f"{done}/{total} {row['name']}: {row['status']}"
    if row.get("member_wall_s") is not None:
        text += f" in {row['member_wall_s']:.1f} s"
    if row["status"] == "done":
        text += (f", largest {row.get('largest_fraction', float('nan')):.3f}, "
                 f"{row.get('n_fragments')} fragments")
    elif row.get("error"):
        text += f": {' '.join(str(row['error']).split())[:200]}"
    if row.get("limit"):
        text += f" (limit {row['limit']})"
    return text


def run_members(study, scheduler, members):
    """Run the unfinished of ``members`` on ``scheduler``; tables rewritten
    as they finish (at most every WRITE_EVERY_S)."""
    last, every = [0.0], [WRITE_EVERY_S]
    names = {m.name for m in study.spec.members()}
    total = len(names)
    finished = [sum(1 for n in names if n in study.rows)]    # counted once, then kept

    def on_row(row):
        if row["name"] not in study.rows and row["name"] in names:
            finished[0] += 1
        study.add_row(row)
        scheduler.say(_row_line(row, finished[0], total))
        if time.monotonic() - last[0] > every[0]:
            t0 = time.monotonic()
            study.write("running")
            if last[0]:     # the first write makes every pending line: once
                every[0] = max(WRITE_EVERY_S, WRITE_COST_FACTOR * (time.monotonic() - t0))
            last[0] = time.monotonic()
    scheduler.map(study, members, on_row)


def execute(study, scheduler, force=False, job=None):
    """Run a study: on the coordinator open the directory, run ``job(study,
    scheduler)`` (default: every member of the spec), write the tables,
    status and figures; on every other rank serve members until told to
    stop. Returns the status dict (None on other ranks)."""
    if not scheduler.is_coordinator:
        scheduler.serve(study)
        return None
    try:
        study.open(force)
        study.mode, study.slots = scheduler.mode, scheduler.slots
        c = study.counts()
        scheduler.say(f"{study.kind} {study.out}: {c['members']} members, "
                      f"{c['members'] - c['pending']} finished before; {scheduler.slots} "
                      f"slots ({scheduler.mode}, {scheduler.ranks} rank(s) per member, "
                      f"engine {scheduler.engine_name})")
        study.write("running", tables=False)
        try:
            if job is None:
                run_members(study, scheduler, study.spec.members())
            else:
                job(study, scheduler)
        except BaseException:
            try:
                study.write("incomplete", figures=True)
            except Exception:
                pass
            raise
        status = study.write("complete", figures=True)
        scheduler.say(f"{study.kind} done: {status['done']} done, {status['failed']} failed, "
                      f"{status['stopped']} stopped; tables in {study.out}")
        return status
    finally:
        try:
            scheduler.close()
        finally:
            study.close()
