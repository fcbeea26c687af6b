"""The output directory of a sweep, an ensemble or a Q* search, and running
its members.

Layout of ``DIR``:

``sweep.json``
    What the directory holds: kind, title, parameter keys, the base scene
    and every member's identity (name, point, overrides). Written when the
    sweep starts; a later start with the same command finds it and goes on,
    one with a different sweep is refused.
``members/<name>/``
    One complete run directory per member (:mod:`workflow.sweep.member`),
    finished once its ``member.json`` exists.
``members.csv``, ``points.csv``
    The tables (:mod:`workflow.sweep.table`), rewritten as members finish
    (at most every few seconds: ``workflow.sweep.WRITE_EVERY_S``).
``members.parquet``
    members.csv's table at the end of a call (removed when a call records
    its first member, so a call killed after that leaves none; members.csv
    is the table to read while a call runs).
``status.json``
    ``state`` (``running``, ``complete``: every member finished, or
    ``incomplete``: the sweep ended early), the counts by status, the wall
    time, the summed member times and the share of the slots kept busy.
    A table or figure of an unfinished sweep is marked not final.
``fig_*.png``
    Figures (:mod:`workflow.sweep.figures`).
"""
import json
import os
import shutil
import time

from rundir.atomic import atomic_write_json, atomic_write_text
from rundir.files import GENERATED, PRODUCED
from rundir.state import RunLock

from ..errors import SceneError
from ..limits import DEFAULT_LIMITS
from ..rundir import check_out
from .member import MemberContext, read_marker
from .table import Tables, write_parquet

__all__ = ["Study", "OUTPUTS"]

#: Files of DIR that a sweep writes (``--force`` removes them and members/).
OUTPUTS = ("sweep.json", "members.csv", "members.parquet", "points.csv", "status.json",
           "qstar.json")
FIGURE_GLOB = "fig_*.png"


def _study_json(top, members):
    """sweep.json's text: the fields of ``top`` a line each, then one line
    per member. Encoded once, by json's C encoder (an indented file goes
    through its Python one): 100,000 members in 0.6 s instead of 11 s
    (docs/decisions.md 5.2.48). Values JSON lacks are written as text."""
    def enc(v):
        return json.dumps(v, default=str, allow_nan=False)
    lines = ["{"] + [f"  {enc(k)}: {enc(v)}," for k, v in top.items()]
    body = ",\n".join("    " + enc(m) for m in members)
    return "\n".join(lines + ['  "members": [' + ("\n" + body if members else ""), "  ]", "}"]) + "\n"


def _canonical(obj):
    return json.dumps(obj, sort_keys=True, default=str)


class Study:
    """A sweep's directory ``out`` and its :class:`~workflow.sweep.spec.SweepSpec`.
    Only the coordinating process (rank 0 under MPI) calls :meth:`open`,
    :meth:`record` and :meth:`write`; every process can run members."""

    def __init__(self, out, spec, kind="sweep", limits=DEFAULT_LIMITS, member_figures=False,
                 figures=True):
        self.out = check_out(out)
        self.members_dir = self.out / "members"
        self.spec, self.kind, self.limits = spec, kind, limits
        self.member_figures = member_figures
        self.figures = figures      # the study's own fig_*.png
        self.tables = Tables(spec)
        self.rows = self.tables.rows     # name -> row of a finished member
        self.ran = set()      # members run by this invocation (not read back)
        self.lock = None
        self.started = time.monotonic()
        self.slots = 1
        self.mode = None
        self.extra_status = {}
        self._old = {}        # sweep.json's members when the directory was opened
        self._previous = {}   # status.json then

    # ---- members
    def context(self):
        """What a worker needs to run this study's members."""
        return MemberContext(self.members_dir, self.spec.base, self.spec.base_source,
                             tuple(self.spec.keys), self.limits, self.member_figures,
                             self.spec.base_dir)

    def finished(self, member):
        row = read_marker(self.members_dir / member.name)
        return row if row is not None and row.get("name") == member.name else None

    # ---- the directory
    def open(self, force=False):
        """Create ``out``, take its lock, check or write sweep.json;
        finished members are read back."""
        self.out.mkdir(parents=True, exist_ok=True)
        self.lock = RunLock(self.out).acquire()
        try:
            held = [n for n in GENERATED + PRODUCED if (self.out / n).exists()]
            if held:
                raise SceneError(f"--out {self.out}: holds a run ({', '.join(held[:4])}); "
                                 "a sweep needs a directory of its own")
            ours = self._holds_a_study()
            if not ours:
                # without sweep.json, the mark of a study this tool made, a file
                # of a study's name is the user's: not removed, not overwritten
                foreign = [n for n in OUTPUTS if (self.out / n).exists()]
                foreign += sorted(p.name for p in self.out.glob(FIGURE_GLOB))
                if self.members_dir.exists() and any(self.members_dir.iterdir()):
                    foreign.append("members/")
                if foreign:
                    raise SceneError(f"--out {self.out}: holds {', '.join(foreign[:4])}"
                                     f"{' ...' if len(foreign) > 4 else ''} but no sweep.json: not "
                                     "a directory of a sweep, ensemble or Q* search of this tool "
                                     "(even --force removes nothing in it); use another --out")
            if ours and not force:
                try:
                    prev = json.loads((self.out / "status.json").read_text())
                    self._previous = prev if isinstance(prev, dict) else {}
                except (OSError, ValueError):
                    self._previous = {}
            if force and ours:
                if self.members_dir.exists():
                    shutil.rmtree(self.members_dir)
                for name in OUTPUTS:
                    (self.out / name).unlink(missing_ok=True)
                for p in self.out.glob(FIGURE_GLOB):
                    p.unlink()
            for name in OUTPUTS + (FIGURE_GLOB,):     # left by a write that was killed
                for p in self.out.glob(f".{name}.*.tmp"):
                    p.unlink()
            self.members_dir.mkdir(exist_ok=True)
            self._check_record()
            self.record(self.spec.members())
        except BaseException:
            self.close()
            raise
        self._read_finished(self.spec.members())
        return self

    def _read_finished(self, members):
        # only the members whose directory exists (one listing): a marker
        # looked for under each of 100,000 names took 7 s (5.2.48)
        try:
            present = {e.name for e in os.scandir(self.members_dir)
                       if e.is_dir(follow_symlinks=False)}
        except FileNotFoundError:
            present = set()
        for m in members:
            if m.name in present:
                row = self.finished(m)
                if row is not None:
                    self.tables.add(row)

    def extend(self, spec):
        """Go on with ``spec``, which holds more members (a Q* search adds a
        point at a time): each must match what sweep.json recorded for it."""
        for m in spec.members():
            old = self._old.get(m.name)
            if old is not None and _canonical(old) != _canonical(m.record()):
                raise SceneError(f"--out {self.out}: holds another Q* search (member "
                                 f"{m.name} differs); give the same command to continue "
                                 "it, another --out, or --force to start again")
        new = [m for m in spec.members() if m.name not in {x.name for x in self.spec.members()}]
        self.spec = spec
        self.tables.set_spec(spec)
        self.record(spec.members())
        self._read_finished(new)

    def close(self):
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def _holds_a_study(self):
        """True if ``out`` holds the sweep.json of a study of this tool."""
        try:
            kind = json.loads((self.out / "sweep.json").read_text()).get("kind")
        except (OSError, ValueError, AttributeError):
            return False
        return kind in ("sweep", "ensemble", "qstar")

    def _check_record(self):
        path = self.out / "sweep.json"
        if not path.exists():
            if any(self.members_dir.iterdir()):
                raise SceneError(f"--out {self.out}: holds members/ but no sweep.json; "
                                 "use another directory or --force")
            return
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SceneError(f"{path}: unreadable ({exc}); use --force to start again") from None
        why = None
        if old.get("kind") != self.kind:
            why = f"it holds a {old.get('kind')}, this is a {self.kind}"
        elif _canonical(old.get("base_scene")) != _canonical(self.spec.base):
            why = "the base scene differs"
        else:
            self._old = {rec.get("name"): rec for rec in old.get("members", [])}
            mine = {m.name: m.record() for m in self.spec.members()}
            for rec in old.get("members", []):
                new = mine.get(rec.get("name"))
                if new is not None and _canonical(new) != _canonical(rec):
                    why = f"member {rec['name']} differs"
                    break
        if why:
            raise SceneError(f"--out {self.out}: holds another sweep ({why}); give the same "
                             "command to continue it, another --out, or --force to start again")
        if self.kind != "qstar":     # a Q* search adds its members as it goes
            mine = {m.name for m in self.spec.members()}
            dropped = [n for n in self._old if n not in mine
                       and read_marker(self.members_dir / n) is not None]
            if dropped:
                more = (f"--members {len(self._old)} or more" if self.kind == "ensemble"
                        else "a sweep file that has them")
                raise SceneError(f"--out {self.out}: holds {len(dropped)} finished member(s) that "
                                 f"this {self.kind} does not have ({', '.join(dropped[:3])}"
                                 f"{' ...' if len(dropped) > 3 else ''}); they stay on record: give "
                                 f"{more}, another --out, or --force to start again")

    def record(self, members):
        """sweep.json with ``members`` (a Q* search adds members as it goes;
        those recorded before and not yet added again are kept)."""
        names = {m.name for m in members}
        kept = [rec for n, rec in self._old.items() if n not in names]
        top = dict(kind=self.kind, title=self.spec.title, keys=list(self.spec.keys),
                   points=[dict(name=p.name, params=[[k, v] for k, v in p.params],
                                members=p.members) for p in self.spec.points],
                   base_scene=self.spec.base)
        atomic_write_text(self.out / "sweep.json",
                          _study_json(top, [m.record() for m in members] + kept))

    # ---- outputs
    def add_row(self, row, ran=True):
        self.tables.add(row)
        if ran:
            self.ran.add(row["name"])

    def counts(self):
        names = [m.name for m in self.spec.members()]
        out = {s: 0 for s in ("done", "failed", "stopped")}
        for n in names:
            if n in self.rows:
                out[self.rows[n]["status"]] = out.get(self.rows[n]["status"], 0) + 1
        out["pending"] = len(names) - sum(out.values())
        out["members"] = len(names)
        return out

    def write(self, state="running", figures=False, tables=True):
        """The tables and status.json (figures too when asked); returns the
        status dict. ``tables=False``: status.json only (a study's start: the
        tables an earlier call wrote at its end still hold). members.parquet
        is written at the end of a call (``state`` not ``running``) and
        removed at a write while one runs: it is made from a DataFrame of
        every row, which costs seconds at 100,000 members."""
        frame = None
        if tables:
            self.tables.write(self.out)
            if state == "running":
                # members.csv is the table while a call runs: no parquet of
                # an earlier call beside it (a killed call leaves none)
                (self.out / "members.parquet").unlink(missing_ok=True)
            else:
                frame = self.tables.frame()
                write_parquet(self.out / "members.parquet", frame)
        c = self.counts()
        wall = time.monotonic() - self.started
        times = [self.rows[n].get("member_wall_s") or 0.0 for n in self.ran]
        status = dict(state=state, final=c["pending"] == 0, kind=self.kind,
                      title=self.spec.title, **c, mode=self.mode, slots=self.slots,
                      wall_s=wall, members_wall_s=sum(times), members_run=len(times),
                      busy_fraction=(sum(times) / (wall * self.slots)) if wall > 0 and times else None,
                      **self.extra_status)
        atomic_write_json(self.out / "status.json", status)
        if figures and not self.figures:
            self._remove_old_figures()
            status["figures"] = []
            atomic_write_json(self.out / "status.json", status)
        elif figures:
            if self._figures_current(state, c):
                status["figures"] = self._previous["figures"]
            else:
                from .figures import write_figures
                status["figures"] = write_figures(
                    self.out, self.spec, self.tables.frame() if frame is None else frame,
                    self.tables.points_frame(),
                    note=None if c["pending"] == 0 else
                    f"NOT FINAL ({c['members'] - c['pending']} of {c['members']} members)")
            atomic_write_json(self.out / "status.json", status)    # with the figures it drew
        return status

    def _remove_old_figures(self):
        """The figures an earlier call drew (status.json names them), which
        these tables no longer match."""
        names = self._previous.get("figures")
        for name in names if isinstance(names, list) else []:
            if isinstance(name, str) and "/" not in name and name.startswith("fig_"):
                (self.out / name).unlink(missing_ok=True)    # a link itself, never its target

    def _figures_current(self, state, counts):
        """True if the figures drawn by an earlier call show these tables
        already: this call ran no member, and that call ended complete with
        the same counts and drew figures that are all still there."""
        prev = self._previous
        names = prev.get("figures")
        return (not self.ran and state == "complete" and prev.get("state") == "complete"
                and all(prev.get(k) == counts[k] for k in ("done", "failed", "stopped", "pending"))
                and isinstance(names, list) and bool(names)
                and all(isinstance(n, str) and "/" not in n and (self.out / n).is_file() for n in names))
