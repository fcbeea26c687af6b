# SPDX-License-Identifier: GPL-2.0-or-later
"""Run directories from someone else: tampered decks, links, odd run.json,
moved and renamed directories, disk full and SIGKILL during an ensemble,
an analysis and the tables, files of two runs mixed."""
import csv
import json
import os
import re
import shutil
import time

from rundir.files import (ATOM_DUMP_FILE, BREAKS_FILE, DATA_FILE, DECK_FILE, FINAL_RESTART,
                          LOCK, LOG_FILE, RUN_JSON, SETTINGS_FILE, SUMMARY_FILE, THERMO_FILE)

from ..context import NotRun
from ..fixtures import copy_fixture, tree_digest
from ..judging import default_ok, judge, ok_analysis, outcome, simple
from ..process import PY, finish, kill_group, start
from ..reading import checkpoints, derived, read_json, run_json
from ..registry import case
from ..scene_text import BASE
from ..tmpfs import can_mount, tmpfs

KIND = "rundirs"


def _killed_copy(ctx, dest="run"):
    """The complete small run claimed killed at its last checkpoint (its
    final.restart removed): what `resume` continues."""
    d = copy_fixture(ctx, "complete", dest=dest)
    info = run_json(d)
    (d / RUN_JSON).write_text(json.dumps(dict(info, state="killed", signal="SIGTERM")))
    (d / FINAL_RESTART).unlink()
    ctx.settle()
    return d


def _unchanged(ctx, d, before):
    """An error check: the directory as it was (no byte, no file more but
    the lock the command took)."""
    def check(res):
        (d / LOCK).unlink(missing_ok=True)
        now = tree_digest(d)
        return None if now == before else ("silently wrong", "the refused resume changed the directory")
    return check


def _last_checkpoint(d):
    return checkpoints(d)[-1][1]


# (what was done, the file, the line appended: None for an edit)
TAMPERED = [
    ("a shell command appended to impact.in", DECK_FILE, "shell touch {victim}\n"),
    ("a shell command appended to settings.in", SETTINGS_FILE, "shell touch {victim}\n"),
    ("settings.in's dt made 1000x larger", SETTINGS_FILE, None),
    ("a line of system.data edited", DATA_FILE, None),
]
for _label, _name, _line in TAMPERED:
    @case(KIND, f"resume of a run with {_label}")
    def _(ctx, _name=_name, _line=_line):
        d = _killed_copy(ctx)
        victim = ctx.dir / "pwned"
        path = d / _name
        text = path.read_text()
        if _line:
            text += _line.format(victim=victim)
        elif _name == SETTINGS_FILE:
            text = re.sub(r"(variable\s+dt\s+index\s+)(\S+)",
                          lambda m: m.group(1) + repr(float(m.group(2)) * 1000), text)
        else:
            lines = text.splitlines(keepends=True)
            i = next(i for i, ln in enumerate(lines) if ln.startswith("Atoms")) + 2
            lines[i] = lines[i].replace(" ", "  ", 1)
            text = "".join(lines)
        path.write_text(text)
        ctx.settle()
        before = tree_digest(d)
        res = ctx.wf("resume", d, "--no-analysis")

        def err(r):
            if victim.exists():
                return "silently wrong", "the directory's shell command ran"
            return _unchanged(ctx, d, before)(r)
        return simple(ctx, res, names=[_name, "not what"], want=(2,), err=err)


for _name in (THERMO_FILE, ATOM_DUMP_FILE, BREAKS_FILE, LOG_FILE, "checkpoint"):
    @case(KIND, f"resume of a run whose {_name} is a link to a file outside")
    def _(ctx, _name=_name):
        d = _killed_copy(ctx)
        victim = ctx.raw("victim.txt", b"someone else's file\n")
        if _name == "checkpoint":
            path = _last_checkpoint(d)
            shutil.move(path, ctx.dir / "moved.restart")
            ctx.made.add(ctx.dir / "moved.restart")
            victim = ctx.dir / "moved.restart"
        else:
            path = d / _name
            path.unlink()
        kept = victim.read_bytes()
        path.symlink_to(victim)
        ctx.settle()
        res = ctx.wf("resume", d, "--no-analysis")

        def err(r):
            return None if victim.read_bytes() == kept else ("silently wrong", "the linked file was written")
        return simple(ctx, res, names=["symbolic link", "link"], want=(2,), err=err)


# (what run.json says, the fields changed)
ODD_RUN_JSON = [
    ("segments a string", dict(segments="x")), ("state a list", dict(state=["killed"])),
    ("steps negative", dict(steps=-4)), ("dt 0", dict(dt=0)), ("dt 1e-3", dict(dt=1e-3)),
    ("np a string", dict(np="two")), ("checkpoints a number", dict(checkpoints=3)),
]
for _label, _change in ODD_RUN_JSON:
    @case(KIND, f"resume with run.json's {_label}")
    def _(ctx, _change=_change):
        d = _killed_copy(ctx)
        info = run_json(d)
        (d / RUN_JSON).write_text(json.dumps(dict(info, **_change)))
        ctx.settle()
        res = ctx.wf("resume", d, "--no-analysis")

        def ok(r):      # what resume does not read may be anything: dt comes from settings.in
            cls, note = default_ok(ctx, d)(r)
            info = run_json(d) or {}
            dv = derived(d) or {}
            if cls == "correct run" and info.get("dt") != dv.get("numerics", {}).get("dt"):
                return "silently wrong", f"run.json dt {info.get('dt')} is not the run's"
            return cls, note
        return simple(ctx, res, names=[RUN_JSON] + list(_change), ok=ok, want=(2,))


@case(KIND, "resume of run.json that is a JSON list")
def _(ctx):
    d = _killed_copy(ctx)
    (d / RUN_JSON).write_text("[1, 2, 3]\n")
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=[RUN_JSON], want=(2,))


for _label, _dest in [("a space", "my runs/run 1"), ("quotes, $ and #", "it's \"x\" $HOME #1/run"),
                      ("non-ASCII letters", "Läufe/lauf ü")]:
    @case(KIND, f"resume of a killed run moved to a path with {_label}")
    def _(ctx, _dest=_dest):
        d = _killed_copy(ctx, dest=_dest)
        res = ctx.wf("resume", d, "--no-analysis")
        return simple(ctx, res, ok=default_ok(ctx, d))


@case(KIND, "resume of a killed run whose directory was renamed")
def _(ctx):
    d = _killed_copy(ctx, dest="first-name")
    renamed = d.with_name("second-name")
    os.rename(d, renamed)
    ctx.allow(renamed)
    ctx.settle()
    return simple(ctx, ctx.wf("resume", renamed, "--no-analysis"), ok=default_ok(ctx, renamed))


for _name, _names in [(ATOM_DUMP_FILE, [ATOM_DUMP_FILE, RUN_JSON, "steps", "atoms"]),
                      (THERMO_FILE, [THERMO_FILE, "steps", "step"])]:
    @case(KIND, f"analysis of a run whose {_name} is another run's")
    def _(ctx, _name=_name, _names=_names):
        d = copy_fixture(ctx, "complete")
        other = copy_fixture(ctx, "stopped", dest="other")
        shutil.copy(other / _name, d / _name)
        ctx.settle()
        return simple(ctx, ctx.an(d, "--no-figures"), names=_names, ok=ok_analysis(ctx, d))


@case(KIND, "resume of a killed run given another run's checkpoint")
def _(ctx):
    d = _killed_copy(ctx)
    other = copy_fixture(ctx, "killed", dest="other")
    shutil.copy(_last_checkpoint(other), _last_checkpoint(d))
    ctx.settle()
    res = ctx.wf("resume", d, "--no-analysis")
    return simple(ctx, res, names=["checkpoint", "elements", "restart"], want=(2,), ok=default_ok(ctx, d))


def _members(out):
    """The rows of an ensemble's members.csv ([] when there is none)."""
    try:
        with open(out / "members.csv", newline="") as fh:
            return list(csv.DictReader(fh))
    except OSError:
        return []


@case(KIND, "disk full during an ensemble: finished members kept")
def _(ctx):
    if not can_mount():
        raise NotRun("needs root for a tmpfs")
    scene = ctx.scene(BASE)
    with tmpfs(ctx.dir / "disk", 1_400_000) as disk:
        out = disk / "ens"
        ctx.allow(disk)
        res = ctx.wf("ensemble", scene, "--members", "6", "--out", out, "--no-figures", timeout=110)
        rows = _members(out)
        done = [r["name"] for r in rows if r.get("status") == "done"]
        broken = [n for n in done if not (run_json(out / "members" / n) or {})
                  .get("state") in ("complete", "settled")]

        def err(r):
            if broken:
                return "silently wrong", f"members.csv calls {broken[:2]} done, their run.json does not"
            return None

        def ok(r):
            return "correct run", f"all {len(done)} members done on the small disk"
        cls, note = judge(ctx, res, names=["disk", "space", "full", "members"], err=err, ok=ok)
        return outcome(ctx, res, cls, (note + "; " if note else "") + f"{len(done)} members done and kept")


@case(KIND, "SIGKILL during the analysis, then the analysis again")
def _(ctx):
    d = copy_fixture(ctx, "analysed")
    before = read_json(d / SUMMARY_FILE)
    p = start([PY, "-m", "analysis", d, "--pictures"], ctx.dir)
    time.sleep(1.5)
    kill_group(p.pid)
    finish(p)
    half = [q.name for q in d.iterdir() if q.name.endswith(".tmp")]
    summary = read_json(d / SUMMARY_FILE)
    res = ctx.an(d, "--no-figures")

    def ok(r):
        after = read_json(d / SUMMARY_FILE)
        if summary is not None and summary != before:
            return "silently wrong", "the killed analysis left another summary.json"
        if after is None or after.get("n_fragments") != before.get("n_fragments"):
            return "silently wrong", "the analysis after the kill gives another catalog"
        return "correct run", (f"{after['n_fragments']} fragments again; "
                               f"{len(half)} temporary files left by the kill, removed")
    return simple(ctx, res, ok=ok)


@case(KIND, "SIGKILL to an ensemble while it writes its tables, then again")
def _(ctx):
    scene = ctx.scene(BASE)
    out = ctx.dir / "ens"
    ctx.allow(out)
    p = start([PY, "-m", "workflow", "ensemble", scene, "--members", "3", "--out", out,
               "--no-figures"], ctx.dir)
    deadline = time.monotonic() + 90
    while not list(out.glob("members/*/member.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    kill_group(p.pid)
    finish(p)
    res = ctx.wf("ensemble", scene, "--members", "3", "--out", out, "--no-figures", timeout=110)

    def ok(r):
        try:
            with open(out / "members.csv", newline="") as fh:
                rows = list(csv.DictReader(fh))
        except OSError as exc:
            return "silently wrong", f"no members.csv: {exc}"
        stray = [q.name for q in out.rglob(".*.tmp")]
        if [r["status"] for r in rows] != ["done"] * 3 or stray:
            return "silently wrong", f"statuses {[r['status'] for r in rows]}; temporary files {stray[:2]}"
        return "correct run", "3 members done, the tables whole"
    return simple(ctx, res, ok=ok)
