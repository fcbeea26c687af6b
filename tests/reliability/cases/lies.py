# SPDX-License-Identifier: GPL-2.0-or-later
"""Runs that lie / run states: does run.json (and the analysis built on it)
say what the directory really holds?"""
import json

from rundir.files import (ATOM_DUMP_FILE, BOND_DUMP_FILE, CATALOG_FILE, CHECKPOINT_GLOB,
                          CHECKS_FILE, FINAL_RESTART, LOCK, PARTIAL_DIR, RUN_JSON, SCENE_FILE,
                          SETTINGS_FILE, SUMMARY_FILE)

from ..fixtures import copy_fixture
from ..judging import (check_complete, default_ok, headline, ok_analysis, ok_error_state,
                       ok_partial, says_running_wrongly, simple)
from ..reading import breaks, checkpoint_step, read_json, run_json, thermo_step
from ..registry import case, scene_case
from ..scene_text import BASE, small

KIND = "lies"


def _set_run_json(ctx, d, **fields):
    """Change fields of ``d``'s run.json (a setup step)."""
    info = run_json(d)
    (d / RUN_JSON).write_text(json.dumps(dict(info, **fields)))
    ctx.settle()
    return info


@case(KIND, "run of the small scene: run.json agrees with the files")
def _(ctx):
    scene = ctx.scene(BASE)
    return simple(ctx, ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis"))


@case(KIND, "stopped run (move limit): exit 3, run.json 'stopped'")
def _(ctx):
    scene = ctx.scene(small(**{"numerics.halt_move_fraction": 1e-4}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis")
    return simple(ctx, res, names=["move limit", "STOPPED"], want=(3,),
                  err=ok_error_state(ctx, ("stopped",)))


@case(KIND, "analysis of a stopped run without --partial")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.an(d), names=["stopped", "partial"], want=(8,))


@case(KIND, "analysis of a stopped run with --partial")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_partial(ctx, d))


@case(KIND, "analysis of a generated, never-run directory")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    return simple(ctx, ctx.an(d), names=[RUN_JSON, "not final", "partial"], want=(8,))


@case(KIND, "analysis of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(d), ok=ok_analysis(ctx, d))


@case(KIND, "analysis --partial of a complete run gives the final catalog")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_analysis(ctx, d))


@case(KIND, "analysis of a run whose run.json says 'running' (no process)")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    _set_run_json(ctx, d, state="running")
    return simple(ctx, ctx.an(d), names=["killed", "running", "partial"], want=(8,))


@case(KIND, "analysis when run.json steps disagree with the dumps")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = run_json(d)
    _set_run_json(ctx, d, steps=int(info["steps"]) + 1000)
    return simple(ctx, ctx.an(d), names=["step", RUN_JSON], ok=ok_analysis(ctx, d))


@case(KIND, "analysis when run.json says 'complete' but the run stopped early")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    info = _set_run_json(ctx, d, state="complete")

    def ok(res):
        s = read_json(d / SUMMARY_FILE) or {}
        planned = info.get("nsteps_planned")
        if s.get("final") and s.get("steps") != planned:
            return ("silently wrong", f"final catalog at step {s.get('steps')} of {planned} "
                    "planned: a 'complete' run.json is believed (the log says STOPPED)")
        return ok_analysis(ctx, d)(res)
    return simple(ctx, ctx.an(d), names=["step", RUN_JSON, "complete"], ok=ok)


@case(KIND, "analysis of a run dir with garbage run.json")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / RUN_JSON).write_bytes(b"\x00\xffnot json{")
    ctx.settle()
    return simple(ctx, ctx.an(d), names=[RUN_JSON], want=(2,))


@case(KIND, "analysis of a run dir with run.json state 'bogus'")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    _set_run_json(ctx, d, state="bogus")
    return simple(ctx, ctx.an(d), names=[RUN_JSON, "state"])


@case(KIND, "analysis of a complete run whose dumps were deleted")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / ATOM_DUMP_FILE).unlink()
    (d / BOND_DUMP_FILE).unlink()
    ctx.settle()
    return simple(ctx, ctx.an(d), names=[ATOM_DUMP_FILE], want=(2,))


@case(KIND, "analysis of a hand-run LAMMPS dir (no run.json), --partial")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / RUN_JSON).unlink()
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_partial(ctx, d))


@case(KIND, "final analysis removes a stale partial/ of the same run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = run_json(d)
    (d / RUN_JSON).write_text(json.dumps(dict(info, state="killed")))
    r1 = ctx.an(d, "--partial")
    (d / RUN_JSON).write_text(json.dumps(info))
    res = ctx.an(d)

    def ok(r):
        if r1.rc != 0:
            return "silently wrong", f"the partial analysis failed first: {headline(r1)}"
        if (d / PARTIAL_DIR).exists():
            return "silently wrong", "partial/ (final=false) left beside the final catalog"
        return ok_analysis(ctx, d)(r)
    return simple(ctx, res, ok=ok)


@case(KIND, "--force over an analysed run leaves no old summary/figures")
def _(ctx):
    d = copy_fixture(ctx, "analysed")
    scene = ctx.scene(small(**{"bodies.target.elements": [4, 4, 4], "numerics.seed": 3}))
    res = ctx.wf("run", scene, "--out", d, "--force", "--no-analysis")

    def ok(r):
        stale = [n for n in (SUMMARY_FILE, CATALOG_FILE, CHECKS_FILE, "fig_energy.png",
                             "sheet.png", PARTIAL_DIR) if (d / n).exists()]
        if stale:
            return "silently wrong", "left from the previous run: " + ", ".join(stale)
        return default_ok(ctx, d)(r)
    return simple(ctx, res, ok=ok)


@case(KIND, "--force over a longer run leaves no later checkpoints")
def _(ctx):
    first = ctx.scene(small(**{"numerics.duration": 1.6e-4, "numerics.auto_stop": False,
                               "output.snapshot_interval": 1.6e-5}), "long.toml")
    r0 = ctx.wf("run", first, "--out", ctx.run_dir, "--no-analysis")
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--force", "--no-analysis")

    def ok(r):
        if r0.rc != 0:
            return "silently wrong", f"setup run failed: {headline(r0)}"
        info = run_json(ctx.run_dir) or {}
        late = [p.name for p in ctx.run_dir.glob(CHECKPOINT_GLOB)
                if checkpoint_step(p) > int(info.get("nsteps_planned", 0))]
        if late:
            return "silently wrong", "checkpoints of the previous run left: " + ", ".join(sorted(late))
        return default_ok(ctx)(r)
    return simple(ctx, res, ok=ok)


@case(KIND, "--force keeps a user's own file in the run dir")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "notes.txt").write_text("mine\n")
    ctx.settle()
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", d, "--force", "--no-analysis")

    def ok(r):
        if not (d / "notes.txt").exists():
            return "silently wrong", "--force deleted notes.txt, a file the run never wrote"
        return default_ok(ctx, d)(r)
    return simple(ctx, res, ok=ok)


def arrival_check(ctx, arrival_s):
    """A settled run must not settle before the projectile can arrive."""
    def ok(res):
        info = run_json(ctx.run_dir) or {}
        base = default_ok(ctx)(res)
        if info.get("state") == "settled":
            t = int(info.get("steps", 0)) * float(info.get("dt", 0))
            if t < arrival_s:
                return ("silently wrong", f"settled at t = {t:.3g} s, before the projectile "
                        f"can arrive (>= {arrival_s:.3g} s)")
        try:
            n_breaks = len(breaks(ctx.run_dir))
        except OSError:
            n_breaks = 0
        except ValueError as exc:         # rundir.formats.RunFileError
            return "silently wrong", str(exc)
        if base[0] == "correct run" and info.get("state") == "settled" and n_breaks == 0:
            t = int(info.get("steps", 0)) * float(info.get("dt", 0))
            return ("silently wrong", f"settled at t = {t:.3g} s with no bond broken: the "
                    "catalog is the undamaged bodies")
        if base[0] == "correct run":
            return base[0], base[1] + f", {n_breaks} bonds broken"
        return base
    return ok


@case(KIND, "auto-stop with the projectile 30 l0 upstream")
def _(ctx):
    # 30 l0 = 0.6 m at 3162 m/s: arrival after 1.9e-4 s
    scene = ctx.scene(small(**{"impact.gap": 30.0, "numerics.duration": 6e-4}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis", timeout=90)
    return simple(ctx, res, ok=arrival_check(ctx, (0.6 - 0.018) / 3162 * 0.95))


@case(KIND, "auto-stop with the projectile 40 l0 upstream, short settle_time")
def _(ctx):
    scene = ctx.scene(small(**{"impact.gap": 40.0, "numerics.duration": 6e-6,
                               "numerics.settle_time": 1e-6}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis")
    return simple(ctx, res, ok=arrival_check(ctx, (0.8 - 0.018) / 3162 * 0.95))


@case(KIND, "auto-stop with placement='given' 1 m away")
def _(ctx):
    d = small(**{"impact.placement": "given", "bodies.projectile.center": [-1.0, 0.0, 0.0],
                 "impact.azimuth_deg": 0.0, "numerics.duration": 6e-4})
    scene = ctx.scene(d)
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis", timeout=90)
    return simple(ctx, res, ok=arrival_check(ctx, (0.94 - 0.018) / 3162 * 0.95))


for _n, _ch in [("settle_time = 1e-300", {"numerics.settle_time": 1e-300}),
                ("settle_transits = 1e-300", {"numerics.settle_transits": 1e-300}),
                ("settle_contact_energy = 1e300 (every contact 'inactive')",
                 {"numerics.settle_contact_energy": 1e300})]:
    # the projectile starts 1 l0 = 0.02 m upstream: the cores (d = 0.018 m) touch after 6e-7 s
    scene_case(KIND, f"auto-stop with {_n}",
               small(**dict(_ch, **{"numerics.duration": 2e-4})), command="run",
               ok=lambda ctx: arrival_check(ctx, (0.02 - 0.018) / 3162 * 0.95))


scene_case(KIND, "placement='given' flying away from the target",
           small(**{"impact.placement": "given", "bodies.projectile.center": [1.0, 0.0, 0.0],
                    "impact.azimuth_deg": 0.0}), names=["placement", "away", "center"])


@case(KIND, "resume of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["complete", "extend"],
                  want=(2,))


@case(KIND, "resume --extend 1e-5 of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    before = run_json(d)["steps"]
    res = ctx.wf("resume", d, "--extend", "1e-5", "--no-analysis")

    def ok(r):
        info = run_json(d) or {}
        if not int(info.get("steps", 0)) > before:
            return "silently wrong", f"steps {info.get('steps')} not beyond {before}"
        st, problems = check_complete(d)
        problems = [p for p in problems if not p.startswith("complete at step")]
        if st != "complete" or problems:
            return "silently wrong", f"state {st}; " + "; ".join(problems[:2])
        return "correct run", f"complete, step {before} -> {info.get('steps')}"
    return simple(ctx, res, ok=ok)


@case(KIND, "resume of a generated, never-run directory")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=[RUN_JSON, "resume"],
                  want=(2,))


@case(KIND, "resume of a directory that is not a run")
def _(ctx):
    d = ctx.mkdir("run")
    return simple(ctx, ctx.wf("resume", d), names=["not a run directory", SETTINGS_FILE],
                  want=(2,))


@case(KIND, "resume of a 'running' run.json without checkpoints")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = run_json(d)
    (d / RUN_JSON).write_text(json.dumps(dict(info, state="running")))
    for p in d.glob(CHECKPOINT_GLOB):
        p.unlink()
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["checkpoint"], want=(2,),
                  err=says_running_wrongly(ctx, d))


@case(KIND, "resume of a killed run whose checkpoints are all truncated", alone=True)
def _(ctx):
    d = copy_fixture(ctx, "killed")
    for p in d.glob(CHECKPOINT_GLOB):
        with open(p, "r+b") as fh:
            fh.truncate(max(1, p.stat().st_size // 3))
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--np", "2", "--no-analysis"),
                  names=["checkpoint"], want=(2,), err=says_running_wrongly(ctx, d))


@case(KIND, "stopped run resumed: stops again, run.json says 'stopped'")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    res = ctx.wf("resume", d, "--no-analysis")
    return simple(ctx, res, names=["checkpoint", "move limit", "STOPPED"],
                  err=ok_error_state(ctx, ("stopped",), d))


@case(KIND, "run dir whose .lock is a directory")
def _(ctx):
    ctx.mkdir(f"run/{LOCK}")
    return simple(ctx, ctx.wf("run", ctx.scene(BASE), "--out", ctx.run_dir, "--no-analysis"),
                  names=[LOCK, "lock", "directory"])


@case(KIND, "rerun a run dir's own scene.toml with --force")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.wf("run", d / SCENE_FILE, "--out", d, "--force", "--no-analysis"),
                  ok=default_ok(ctx, d))


@case(KIND, "resume of a killed run moved to another directory")
def _(ctx):
    # the complete small run, cut back to 'killed' at its last checkpoint, then moved
    d = copy_fixture(ctx, "complete", dest="moved/elsewhere")
    info = run_json(d)
    (d / RUN_JSON).write_text(json.dumps(dict(info, state="killed", signal="SIGTERM")))
    (d / FINAL_RESTART).unlink()
    ctx.settle()
    res = ctx.wf("resume", d, "--no-analysis")

    def ok(r):
        st, problems = check_complete(d)
        if st != "complete" or problems:
            return "silently wrong", f"state {st}; " + "; ".join(problems[:2])
        try:
            pairs = [tuple(p) for p in breaks(d)[["id1", "id2"]].itertuples(index=False)]
        except OSError:
            pairs = []
        except ValueError as exc:         # rundir.formats.RunFileError
            return "silently wrong", str(exc)
        if len(pairs) != len(set(pairs)):
            return "silently wrong", "a bond broken twice in breaks.txt"
        return "correct run", f"complete at step {thermo_step(d)}"
    return simple(ctx, res, ok=ok)
