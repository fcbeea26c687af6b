# SPDX-License-Identifier: GPL-2.0-or-later
"""Orphans and signals: signals to the workflow and the analysis, processes
left behind, two runs at once."""
import os
from pathlib import Path
import signal
import time

from rundir import RunDir
from rundir.files import DATA_FILE, DECK_FILE, DERIVED_FILE, SCENE_FILE, SETTINGS_FILE

from ..fixtures import copy_fixture
from ..judging import (GOOD, check_complete, default_ok, exit_text, headline, judge,
                       ok_error_state, ok_partial, outcome, simple)
from ..process import (LMP, PY, deck_processes, finish, kill_all, start, wait_gone,
                       wait_step)
from ..reading import derived, run_json, thermo_step
from ..registry import case
from ..scene_text import BASE, LONG, small

KIND = "signals"


def _long_start(ctx, np_=2, scene_data=LONG, out=None, name="bg"):
    """The long scene run in the background (its Popen, its run directory)."""
    scene = ctx.scene(scene_data, "long.toml")
    out = out or ctx.run_dir
    p = start([PY, "-m", "workflow", "run", scene, "--out", out, "--np", str(np_),
               "--progress", "1", "--no-analysis"], ctx.dir, name=name)
    return p, out


def _checkpoint_every(out, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        d = derived(out)
        if d:
            return int(d["numerics"]["checkpoint_every"])
        time.sleep(0.05)
    return 10000


def _signal_case(ctx, sig, group=False, second=False, resume=False, at_checkpoints=2):
    """``sig`` to the workflow (or its group) of a long run after
    ``at_checkpoints`` checkpoints (0: at step 500); then resume it."""
    p, out = _long_start(ctx)
    every = _checkpoint_every(out)
    reached = wait_step(out, at_checkpoints * every + 200 if at_checkpoints else 500, 90, p)
    t_sig = time.monotonic()
    (os.killpg if group else os.kill)(p.pid, sig)
    if second:
        time.sleep(0.3)
        (os.killpg if group else os.kill)(p.pid, sig)
    res = finish(p, timeout=90)
    latency = time.monotonic() - t_sig
    res.cmd = [PY, "-m", "workflow", "run", "long.toml", "--out", "run", "--np", "2",
               "--no-analysis", f"# then {signal.Signals(sig).name}"
               + (" x2" if second else "") + (" to the group" if group else "")]
    left = wait_gone(out, 15)
    kill_all(left)
    info = run_json(out) or {}
    notes = [] if reached else ["(the run did not reach the step waited for)"]
    if sig != signal.SIGKILL:
        notes.append(f"ended {latency:.1f} s after the signal")
    cls, note = judge(ctx, res, names=["killed", "SIGTERM", "SIGINT", "SIGHUP", "interrupted",
                                       "signal"], markers=False,
                      want=(130, 128 + int(sig)) if sig != signal.SIGKILL else None,
                      err=ok_error_state(ctx, ("killed",)))
    if left:
        cls, note = "silently wrong", f"{len(left)} lmp/mpirun processes still alive 15 s later"
    if sig == signal.SIGKILL:
        # read_state turns a 'running' run.json without a lock holder into 'killed'
        try:
            state = RunDir(out).state().get("state")
        except Exception as exc:   # noqa: BLE001 - reported in the table
            state = f"read_state failed: {exc}"
        cls = "clean error" if not left else cls
        note = f"run.json raw {info.get('state')!r}, read_state {state!r}"
        if state != "killed":
            cls = "silently wrong"
        if left:
            cls, note = "silently wrong", note + f"; {len(left)} processes alive 15 s later"
    row = outcome(ctx, res, cls, "; ".join(notes + ([note] if note else [])))
    if sig == signal.SIGKILL:
        row["happened"] = ctx.show(f"killed by SIGKILL; no process left after 15 s: {not left}; "
                                   f"run.json: {info.get('state')}")
        row["exit"] = exit_text(res)
    if resume:
        r2 = ctx.wf("resume", out, "--np", "2", "--no-analysis", timeout=110)
        c2, n2 = judge(ctx, r2)
        if c2 == "correct run":
            st, problems = check_complete(out)
            if st != "complete" or problems:
                c2, n2 = "silently wrong", "; ".join(problems[:2]) or f"state {st}"
        row["command"] += " ; python -m workflow resume run --np 2"
        row["exit"] += f" ; resume {exit_text(r2)}"
        row["happened"] += " ; resume: " + ctx.show(headline(r2) if r2.rc else
                                                    f"complete at step {thermo_step(out)}")
        if row["cls"] in GOOD:
            row["cls"], row["note"] = c2, (row["note"] + "; " if row["note"] else "") + ctx.show(n2)
        else:
            row["note"] += f"; resume: {c2} {ctx.show(n2)}"
    return row


@case(KIND, "SIGTERM to the workflow during a run, then resume", alone=True)
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, resume=True)


@case(KIND, "SIGKILL to the workflow: no lmp/mpirun left after 15 s, then resume", alone=True)
def _(ctx):
    return _signal_case(ctx, signal.SIGKILL, resume=True)


@case(KIND, "Ctrl-C (SIGINT to the process group) during a run")
def _(ctx):
    return _signal_case(ctx, signal.SIGINT, group=True, at_checkpoints=0)


@case(KIND, "SIGHUP to the workflow during a run")
def _(ctx):
    return _signal_case(ctx, signal.SIGHUP, at_checkpoints=0)


@case(KIND, "two SIGTERMs: the second ends LAMMPS at once")
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, second=True, at_checkpoints=0)


@case(KIND, "SIGTERM before the first checkpoint")
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, at_checkpoints=0)


@case(KIND, "SIGKILL to one LAMMPS rank")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    ranks = [pid for pid in deck_processes(out)
             if Path(f"/proc/{pid}/exe").exists() and os.path.realpath(f"/proc/{pid}/exe") ==
             os.path.realpath(LMP)]
    if ranks:
        os.kill(ranks[-1], signal.SIGKILL)
    res = finish(p, timeout=90)
    res.cmd = [PY, "-m", "workflow", "run", "long.toml", "--out", "run", "--np", "2",
               "# then SIGKILL to one lmp rank"]
    left = wait_gone(out, 15)
    kill_all(left)
    cls, note = judge(ctx, res, names=["signal", "rank", "exit", "failed"], markers=False,
                      want=(4,), err=ok_error_state(ctx, ("failed",)))
    if not ranks:
        note = "no rank found to kill"
    if left:
        cls, note = "silently wrong", f"{len(left)} processes still alive 15 s later"
    return outcome(ctx, res, cls, note)


@case(KIND, "SIGKILL to the workflow, then at once run --force into the same dir")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 2000, 60, p)
    p.kill()
    finish(p)
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", out, "--force", "--no-analysis", timeout=90)
    time.sleep(1.0)

    def ok(r):
        base = default_ok(ctx, out)(r)
        d = derived(out) or {}
        if d.get("system", {}).get("atoms") != 207:
            return "silently wrong", "derived.json is not the new scene's"
        step = thermo_step(out)
        info = run_json(out) or {}
        if step != info.get("steps"):
            return "silently wrong", f"thermo.txt at step {step} after the new run ended at {info.get('steps')}"
        return base
    return simple(ctx, res, ok=ok)


@case(KIND, "two runs into one directory at once")
def _(ctx):
    scene = ctx.scene(BASE)
    a = start([PY, "-m", "workflow", "run", scene, "--out", ctx.run_dir, "--force",
               "--no-analysis"], ctx.dir, name="bga")
    b = start([PY, "-m", "workflow", "run", scene, "--out", ctx.run_dir, "--force",
               "--no-analysis"], ctx.dir, name="bgb")
    ra, rb = finish(a, 90), finish(b, 90)
    winners = [r for r in (ra, rb) if r.rc == 0]
    losers = [r for r in (ra, rb) if r.rc != 0]
    res = losers[0] if losers else rb
    res.cmd = [PY, "-m", "workflow", "run", "scene.toml", "--out", "run", "--force", "# twice at once"]
    cls, note = judge(ctx, res, names=["lock", "another run", "already holds", "processes"],
                      want=(7, 2))
    if len(winners) == 2:
        cls, note = "silently wrong", "both runs exited 0 into one directory"
    elif not winners:
        note = (note + "; " if note else "") + "neither run completed: " + headline(ra)
        cls = "unclear error" if cls == "clean error" else cls
    else:
        c2, n2 = default_ok(ctx)(winners[0])
        if c2 != "correct run":
            cls, note = c2, n2
        else:
            note = (note + "; " if note else "") + "the other: " + n2
    row = outcome(ctx, res, cls, note)
    row["exit"] = f"{exit_text(ra)} / {exit_text(rb)}"
    return row


@case(KIND, "a second run --force while a run is going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", out, "--force", "--no-analysis")
    stole = derived(out) or {}
    p.terminate()
    finish(p)
    wait_gone(out, 15)

    def err(r):
        if stole.get("system", {}).get("atoms") == 207:
            return "silently wrong", "the second run replaced the files of the running one"
        return None
    return simple(ctx, res, names=["lock", "another run"], want=(7,), err=err)


@case(KIND, "generate --force while a run is going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    res = ctx.wf("generate", ctx.scene(BASE), "--out", out, "--force")
    atoms = (derived(out) or {}).get("system", {}).get("atoms")
    p.terminate()
    finish(p)
    wait_gone(out, 15)
    return simple(ctx, res, names=["lock", "another run"], want=(7,),
                  err=lambda r: ("silently wrong", "the running run's files were replaced")
                  if atoms == 207 else None)


@case(KIND, "analysis of a run that is still going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 2000, 60, p)
    res = ctx.an(out)
    t_sig = time.monotonic()
    p.terminate()
    finish(p)
    wait_gone(out, 15)
    row = simple(ctx, res, names=["running", "still going", "partial"], want=(8,))
    late = time.monotonic() - t_sig
    if late > 10:
        row["note"] += f"{'; ' if row['note'] else ''}(the run then took {late:.0f} s to stop on SIGTERM)"
    return row


@case(KIND, "resume while the run is still going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    res = ctx.wf("resume", out, "--no-analysis")
    p.terminate()
    finish(p)
    wait_gone(out, 15)
    return simple(ctx, res, names=["lock", "another run", "running"], want=(7, 2))


@case(KIND, "analysis of a killed run without --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    return simple(ctx, ctx.an(d), names=["killed", "partial"], want=(8,))


@case(KIND, "analysis of a killed run with --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    return simple(ctx, ctx.an(d, "--partial", timeout=90), ok=ok_partial(ctx, d))


def _analysis_signal(ctx, sig, delay, group):
    """``sig`` to an analysis --partial of the killed run after ``delay`` s."""
    d = copy_fixture(ctx, "killed")
    p = start([PY, "-m", "analysis", d, "--partial"], ctx.dir, name="bg")
    time.sleep(delay)
    (os.killpg if group else os.kill)(p.pid, sig)
    res = finish(p, 60)
    res.cmd = [PY, "-m", "analysis", "run", "--partial",
               f"# {signal.Signals(sig).name} after {delay:g} s"]

    def ok(r):
        c, n = ok_partial(ctx, d)(r)
        return c, "finished before the signal: " + n
    leftovers = [p.name for p in d.rglob(".*.tmp")]
    cls, note = judge(ctx, res, names=["interrupted", "terminated", "SIGTERM"],
                      want=(130, 143), ok=ok)
    if leftovers:
        cls, note = "silently wrong", "temporary files left: " + ", ".join(leftovers)
    return outcome(ctx, res, cls, note)


@case(KIND, "SIGTERM to the analysis while it works", alone=True)
def _(ctx):
    return _analysis_signal(ctx, signal.SIGTERM, 2.5, False)


@case(KIND, "Ctrl-C to the analysis while it starts (0.3 s)", alone=True)
def _(ctx):
    return _analysis_signal(ctx, signal.SIGINT, 0.3, True)


@case(KIND, "Ctrl-C to the workflow while it starts (0.15 s)", alone=True)
def _(ctx):
    scene = ctx.scene(BASE)
    p = start([PY, "-m", "workflow", "run", scene, "--out", ctx.run_dir, "--no-analysis"],
              ctx.dir, name="bg")
    time.sleep(0.15)
    os.killpg(p.pid, signal.SIGINT)
    res = finish(p, 60)
    res.cmd = [PY, "-m", "workflow", "run", "scene.toml", "--out", "run", "# SIGINT after 0.15 s"]
    wait_gone(ctx.run_dir, 15)
    return simple(ctx, res, names=["interrupted", "SIGINT", "killed"], want=(130,), markers=False)


@case(KIND, "SIGTERM to the workflow while it generates 1 M elements", alone=True)
def _(ctx):
    scene = ctx.scene(small(**{"bodies.target.elements": [100, 100, 100]}))
    p = start([PY, "-m", "workflow", "run", scene, "--out", ctx.run_dir, "--no-analysis"],
              ctx.dir, name="bg")
    time.sleep(4.0)
    os.kill(p.pid, signal.SIGTERM)
    res = finish(p, 60)
    res.cmd = [PY, "-m", "workflow", "run", "1M.toml", "--out", "run", "# SIGTERM after 4 s"]
    wait_gone(ctx.run_dir, 15)
    present = [n for n in (SCENE_FILE, DATA_FILE, SETTINGS_FILE, DECK_FILE, DERIVED_FILE)
               if (ctx.run_dir / n).exists()]
    present += sorted(p.name for p in ctx.run_dir.glob(".*.tmp"))
    cls, note = judge(ctx, res, names=["interrupted", "SIGTERM", "terminated"], want=(130, 143),
                      markers=False)
    if res.rc is not None and res.rc < 0:
        cls, note = "crash", "died by the signal without a word (no handler while generating)"
    if present and (len(present) < 5 or any(n.endswith(".tmp") for n in present)):
        cls, note = "silently wrong", "half a run directory left: " + ", ".join(present)
    return outcome(ctx, res, cls, note)
