"""Sweeps and ensembles: the sweep file and its members, the member table
and its aggregate against hand-computed numbers, and real sweeps of tiny
scenes: under mpirun -np 2 through mpi4py, killed (SIGKILL to the process
group) and resumed, with a failing and a stopped member."""
import io
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from rundir.records import Derived
from workflow.errors import SceneError
from workflow.sweep import ensemble_spec, parse_sweep
from workflow.sweep.spec import DEFAULT_PERTURBATION
from workflow.sweep.table import aggregate, member_row, member_table, speed_mass_fit

import commands
from scenes import load

REPO = Path(__file__).resolve().parent.parent
SMALL = REPO / "inputs" / "small_test.toml"
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMP_NUM_THREADS="1")


def _sweep(**top):
    return dict(top, scene=load(SMALL))


# ---------------------------------------------------------------- the sweep file
def test_grid_zip_points_and_member_names():
    grid = parse_sweep(_sweep(members=2, axes={"impact": {"speed": [2000.0, 3000.0]},
                                               "numerics.seed": [5, 9]}))
    assert grid.keys == ("impact.speed", "numerics.seed")
    assert [p.name for p in grid.points] == ["p000", "p001", "p002", "p003"]
    assert [dict(p.params) for p in grid.points][1] == {"impact.speed": 2000.0, "numerics.seed": 9}
    names = [m.name for m in grid.members()]
    assert names[:3] == ["p000_m000", "p000_m001", "p001_m000"] and len(names) == 8
    # member j: seed of the point + j, the sweep's perturbation (the scene has none)
    m = grid.members()
    assert [x.seed for x in m[2:4]] == [9, 10] and m[0].perturbation == DEFAULT_PERTURBATION
    assert dict(m[3].overrides)[("numerics", "seed")] == 10

    z = parse_sweep(_sweep(mode="zip", axes={"impact.speed": [1e3, 2e3, 3e3],
                                              "impact.azimuth_deg": [0.0, 10.0, 20.0]}))
    assert [dict(p.params)["impact.azimuth_deg"] for p in z.points] == [0.0, 10.0, 20.0]
    # a point of one member is the scene itself: no seed change, no perturbation
    assert z.members()[1].seed == 7 and z.members()[1].perturbation == 0.0
    assert dict(z.members()[1].overrides) == {("impact", "speed"): 2e3,
                                              ("impact", "azimuth_deg"): 10.0}

    pts = parse_sweep(_sweep(points=[{"name": "slow", "impact.speed": 1e3, "members": 3},
                                     {"impact": {"speed": 2e3}}]))
    assert [m.name for m in pts.members()] == ["slow_m000", "slow_m001", "slow_m002", "p001_m000"]
    assert pts.keys == ("impact.speed", "members")
    counts = parse_sweep(_sweep(axes={"members": [1, 2], "impact.speed": [1e3]}))
    assert [p.members for p in counts.points] == [1, 2] and len(counts.members()) == 3
    ens = ensemble_spec(load(SMALL), SMALL.read_text(), 3)
    assert [m.name for m in ens.members()] == ["ensemble_m000", "ensemble_m001", "ensemble_m002"]


@pytest.mark.parametrize("data, words", [
    (_sweep(axes={"impact.speed": [1e3, -1.0]}), "sweep point p001 (impact.speed = -1.0): impact.speed = -1.0: must be in (0, 1e+06]"),
    (_sweep(axes={"impact.sped": [1e3]}), "impact: unknown key(s) sped"),
    (_sweep(mode="zip", axes={"impact.speed": [1e3, 2e3], "numerics.seed": [1]}), "equal length"),
    (_sweep(mode="spiral", axes={"impact.speed": [1e3]}), "mode = 'spiral'"),
    (_sweep(axes={"impact.speed": []}), "non-empty list"),
    (_sweep(axes={"impact.speed": [1e3]}, points=[{}]), "not both"),
    (_sweep(members=0), "members = 0: must be an integer in [1, 10000]"),
    (_sweep(points=[{"name": "../x", "impact.speed": 1.0}]), "points[0].name = '../x'"),
    (_sweep(points=[{"name": "a"}, {"name": "a"}]), "given twice"),
    (_sweep(axes={"../etc": [1]}), "not a dotted scene key"),
    (_sweep(colour="red"), "unknown key(s) 'colour'"),
    (_sweep(perturbation=0.5), "perturbation = 0.5: must be in (0, 0.01]"),
    ({"axes": {"impact.speed": [1.0]}}, "no base scene"),
    (_sweep(members=2, axes={"numerics.seed": [2147483647]}), "sweep member p000_m001"),
])
def test_sweep_file_errors(data, words):
    with pytest.raises(SceneError) as err:
        parse_sweep(data)
    assert words in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------- tables
def test_table_cells_are_the_text_pandas_writes():
    """members.csv and points.csv are formatted a cell at a time by the
    value's type; for columns of one type with None for missing, as the
    tables hold, that is the text of pandas' to_csv(float_format="%.10g")."""
    from workflow.sweep.table import _csv_lines, cell_text
    columns = {
        "name": ["p000_m000", "a,b", 'say "hi"', "two\nlines", None],
        "x": [1.0, 0.1 + 0.2, float("nan"), float("inf"), -1e-300],
        "maybe": [2.5, None, 1e22, None, 3.0],
        "n": [0, 1, -5, 2**40, 7],
        "ok": [True, False, True, True, False],
        "ok_or_none": [True, None, False, None, True],
        "listed": ["[1, 2]", '{"a": 1}', "", "x", None]}
    df = pd.DataFrame(columns)
    rows = [list(columns)] + [[cell_text(columns[c][i]) for c in columns] for i in range(5)]
    assert "".join(_csv_lines(rows)) == df.to_csv(index=False, float_format="%.10g",
                                                  lineterminator="\n")
    # where pandas differs: a float in a column of text (repr there, %.10g here)
    assert cell_text(0.1 + 0.2) == "0.3" and cell_text(np.float64(2.0)) == "2"
    assert cell_text(np.bool_(True)) == "True" and cell_text(float("nan")) == ""


def _random_rows(spec, rng):
    """Rows of finished members of ``spec`` as members send them: done
    ones with summaries (one with a key the others lack, one whose
    statistic is text), failed and stopped ones without."""
    derived = Derived.from_document(
        {"impact": {"projectile": "p", "target": "t", "speed": 2000.0,
                    "projectile_ke_per_target_mass": 5e5, "reduced_ke": 1.6e6},
         "bodies": {"p": {"mass": 1.0}, "t": {"mass": 4.0}}, "system": {"mass": 5.0}})
    rows = []
    for i, m in enumerate(spec.members()):
        status = "done" if i in (3, 11) else ["done", "done", "failed", "stopped"][rng.integers(4)]
        summary = None
        if status == "done":
            summary = {"largest_fraction": float(rng.random()), "n_fragments": int(rng.integers(1, 99)),
                       "validation": {"ok": bool(rng.integers(2))}}
            if i % 7 == 3:
                summary["late_key"] = float(rng.random())
            if i == 11:
                summary["n_fragments"] = "many"     # a column of numbers no more
        rows.append(member_row(m, spec.keys, status, derived=derived, summary=summary,
                               wall_s=float(rng.random()), error="boom" if status == "failed" else None,
                               limit="max_wall_time" if status == "stopped" else None))
    return rows


def test_tables_kept_up_to_date_are_the_tables_made_at_once():
    """Rows added one at a time in any order, written between additions,
    some replaced: members.csv and points.csv are the text made from the
    final rows at once, and that of pandas from the whole table."""
    from workflow.sweep.table import Tables
    spec = parse_sweep(_sweep(members=6, axes={"impact.speed": [2000.0, 3000.0, 4000.0, 5000.0]}))
    rng = np.random.default_rng(5)
    rows = _random_rows(spec, rng)
    live = Tables(spec)
    writes = 0
    for k in rng.permutation(len(rows)):
        live.add(rows[k])
        if rng.random() < 0.4:
            once = Tables(spec, dict(live.rows))      # the rows in the order they came
            assert live.members_csv() == once.members_csv()
            assert live.points_csv() == once.points_csv()
            writes += 1
    live.add(dict(rows[0]))      # the same row again
    assert writes > 3 and len(live.rows) == len(rows)
    # a done row replaced by a failed one: its summary keys go where no other row has them
    late = next(r for r in rows if "late_key" in r and r["status"] == "done")
    alone = dict(late, only_here=1.5)
    live.add(alone)
    assert "only_here" in live.members_csv().splitlines()[0]
    live.add(dict(member_row(next(m for m in spec.members() if m.name == late["name"]),
                             spec.keys, "failed", error="boom"), member_wall_s=0.5))
    assert "only_here" not in live.members_csv().splitlines()[0]
    assert live.members_csv() == Tables(spec, dict(live.rows)).members_csv()
    live.add(late)
    table = member_table(spec, live.rows)
    assert live.members_csv() == table.to_csv(index=False, float_format="%.10g", lineterminator="\n")
    points = pd.read_csv(io.StringIO(live.points_csv()))
    assert "n_fragments.mean" not in points    # a text value made it no statistic
    assert "late_key.mean" in points and "largest_fraction.mean" in points
    for p, group in table.groupby("point"):
        done = group[group["status"] == "done"]
        got = points.set_index("point").loc[p]
        assert got["n_done"] == len(done) and got["n_pending"] == 0
        if len(done) > 1:
            assert got["largest_fraction.std"] == pytest.approx(done["largest_fraction"].std(), rel=1e-9)
        if len(done):
            assert got["largest_fraction.mean"] == pytest.approx(done["largest_fraction"].mean(), rel=1e-9)


def test_parquet_only_beside_the_tables_of_an_ended_call(tmp_path):
    """members.parquet is the table at the end of a call; a write while a
    call runs removes the one of an earlier call (a call killed then leaves
    none, never one older than members.csv)."""
    from workflow.sweep import Study
    spec = parse_sweep(_sweep(members=2, axes={"impact.speed": [2000.0, 3000.0]}))
    rows = _random_rows(spec, np.random.default_rng(2))
    study = Study(tmp_path / "s", spec, "sweep").open()
    try:
        study.add_row(rows[0])
        study.write("complete")
        assert len(pd.read_parquet(study.out / "members.parquet")) == 4
        study.add_row(rows[1])
        study.write("running")
        assert not (study.out / "members.parquet").exists()
        assert (pd.read_csv(study.out / "members.csv")["status"] != "pending").sum() == 2
        study.write("incomplete")
        parquet = pd.read_parquet(study.out / "members.parquet")
        assert list(parquet["status"] != "pending") == [True, True, False, False]
    finally:
        study.close()


def test_tables_follow_a_spec_that_grows():
    """A Q* search adds points as it goes: the tables then hold the new
    members as pending, and their rows once they come."""
    from workflow.sweep.table import Tables
    small = parse_sweep(_sweep(members=2, axes={"impact.speed": [2000.0]}))
    big = parse_sweep(_sweep(members=2, axes={"impact.speed": [2000.0, 3000.0]}))
    rows = _random_rows(big, np.random.default_rng(1))
    live = Tables(small)
    live.add(rows[0])
    assert live.members_csv().count("\n") == 3
    live.set_spec(big)
    assert live.members_csv().count("pending") == 3
    for r in rows[1:]:
        live.add(r)
    assert live.members_csv() == Tables(big, {r["name"]: r for r in rows}).members_csv()
    assert len(pd.read_csv(io.StringIO(live.points_csv()))) == 2


def test_aggregate_against_hand_computed():
    spec = parse_sweep(_sweep(members=3, axes={"impact.speed": [2000.0, 3000.0]}))
    m = spec.members()
    derived = Derived.from_document(
        {"impact": {"projectile": "p", "target": "t", "speed": 2000.0,
                    "projectile_ke_per_target_mass": 0.5 * 1.0 * 2000.0 ** 2 / 4.0,
                    "reduced_ke": 0.5 * 0.8 * 2000.0 ** 2},
         "bodies": {"p": {"mass": 1.0}, "t": {"mass": 4.0}}, "system": {"mass": 5.0}})
    rows = {}
    for member, lf, nf, status in [(m[0], 0.2, 10, "done"), (m[1], 0.4, 20, "done"),
                                   (m[2], 0.9, 60, "done"), (m[3], 0.5, 7, "done"),
                                   (m[4], 0.1, 1, "failed")]:
        summary = {"largest_fraction": lf, "n_fragments": nf, "validation": {"ok": True}}
        rows[member.name] = member_row(member, spec.keys, status, derived=derived,
                                       summary=summary, wall_s=1.0)
    table = member_table(spec, rows)
    assert list(table["status"]) == ["done"] * 4 + ["failed", "pending"]
    # Q = 0.5 m_p v^2 / M_t = 0.5 * 1 * 4e6 / 4; Q_R = 0.5 mu v^2 / M_tot, mu = 4/5
    assert table["Q_J_kg"][0] == 5e5 and table["Q_R_J_kg"][0] == pytest.approx(0.5 * 0.8 * 4e6 / 5)
    assert table["largest_over_target"][0] == pytest.approx(0.2 * 5 / 4)
    pts = aggregate(spec, rows)
    a, b = pts.iloc[0], pts.iloc[1]
    assert a["largest_fraction.mean"] == pytest.approx(0.5)
    # std = sqrt((0.09 + 0.01 + 0.16) / 2) = sqrt(0.13); se = std / sqrt(3)
    assert a["largest_fraction.std"] == pytest.approx(math.sqrt(0.13))
    assert a["largest_fraction.se"] == pytest.approx(math.sqrt(0.13 / 3))
    assert (a["n_fragments.mean"], a["n_fragments.min"], a["n_fragments.max"]) == (30, 10, 60)
    assert a["n_fragments.se"] == pytest.approx(math.sqrt(700 / 3))    # var = (400+100+900)/2
    assert a["complete"] and (a["n_done"], a["n_failed"], a["n_pending"]) == (3, 0, 0)
    # the failed and the pending member are not in the statistics
    assert b["largest_fraction.mean"] == 0.5 and math.isnan(b["largest_fraction.se"])
    assert (b["n_done"], b["n_failed"], b["n_pending"], b["complete"]) == (1, 1, 1, False)
    assert b["validation.ok.mean"] == 1.0


def test_speed_mass_fit_exact():
    m = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 1000.0])
    v = 100.0 * m ** -0.5
    k, err, n = speed_mass_fit(m, v)       # the 1000 kg remnant is out of the range
    assert n == 6 and k == pytest.approx(0.5, abs=1e-12) and err == pytest.approx(0, abs=1e-9)
    assert math.isnan(speed_mass_fit(m[:2], v[:2])[0])


# ---------------------------------------------------------------- real sweeps
def _driver_or_skip():
    from workflow.errors import EnvironmentProblem
    from workflow.runner import find_driver
    try:
        find_driver()
    except EnvironmentProblem as exc:
        pytest.skip(str(exc))


def _write_sweep(path, body):
    text = SMALL.read_text()
    scene = []
    for line in text.splitlines():
        if line.startswith("["):
            line = "[scene." + line[1:]
        scene.append(line)
    path.write_text(body + "\n[scene]\n" + "\n".join(scene) + "\n")
    return path


def _cli(*args, mpirun=None, **kw):
    cmd = [sys.executable, "-m", "workflow", *map(str, args)]
    if mpirun:
        cmd = ["mpirun", "-np", str(mpirun), "--oversubscribe"] + cmd
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, env=ENV,
                          timeout=kw.get("timeout", 240))


@pytest.mark.lammps
@pytest.mark.mpi
@pytest.mark.parametrize("engine", ["library", "mpirun"])
def test_sweep_under_mpirun(tmp_path, engine):
    """mpirun -np 2 python -m workflow sweep: two groups of one rank."""
    _driver_or_skip()
    sweep = _write_sweep(tmp_path / "s.toml", 'title = "mpi"\n[axes]\n"impact.speed" = [2500.0, 3162.0]')
    out = tmp_path / "a sweep 'ü' $x #1" / "out"     # any path: LAMMPS sees names relative to a member
    # the study's figures of one engine (a second of each call)
    figures = [] if engine == "mpirun" else ["--no-figures"]
    res = _cli("sweep", sweep, "--out", out, "--engine", engine, *figures, mpirun=2)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    status = json.loads((out / "status.json").read_text())
    assert status["mode"] == "mpi" and status["slots"] == 2 and status["final"]
    table = pd.read_csv(out / "members.csv")
    assert list(table["status"]) == ["done", "done"] and list(table["engine"]) == [engine] * 2
    parquet = pd.read_parquet(out / "members.parquet")
    assert list(parquet.columns) == list(table.columns)
    assert list(parquet["n_fragments"]) == list(table["n_fragments"])
    for name in table["name"]:
        info = json.loads((out / "members" / name / "run.json").read_text())
        assert info["state"] == "complete" and info["np"] == 1
        assert info["command"][0] == ("lammps.lammps(comm)" if engine == "library"
                                      else "/usr/bin/mpirun")
    # a member is the scene itself: the same catalog as `workflow run` of it
    # (the speed of the second point is the scene's own)
    single = tmp_path / "single"
    res = commands.workflow("run", SMALL, "--out", single, "--no-analysis")
    assert res.returncode == 0, res.stderr
    a = (single / "dump.atoms").read_text()
    assert (out / "members" / "p001_m000" / "dump.atoms").read_text() == a
    pts = pd.read_csv(out / "points.csv")
    assert list(pts["impact.speed"]) == [2500.0, 3162.0] and pts["complete"].all()
    assert (out / "fig_sweep_impact_speed.png").exists() == (engine == "mpirun")
    assert len(status["figures"]) == (2 if engine == "mpirun" else 0)


def _snapshot(d):
    return {p.relative_to(d): (p.stat().st_mtime_ns, p.stat().st_ino, p.read_bytes())
            for p in sorted(d.rglob("*")) if p.is_file() and p.name != ".lock"}


@pytest.mark.lammps
def test_killed_and_resumed(tmp_path):
    """SIGKILL to the whole process group midway; the same command again
    reruns no finished member and finishes the table."""
    _driver_or_skip()
    sweep = _write_sweep(tmp_path / "s.toml", 'members = 2\n[axes]\n"impact.speed" = [2500.0, 3162.0]')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "workflow", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    try:
        while not list(out.glob("members/*/member.json")):
            assert proc.poll() is None and time.monotonic() < deadline, "no member finished"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finished = {p.parent.name for p in out.glob("members/*/member.json")}
    assert 1 <= len(finished) < 4
    before = {n: _snapshot(out / "members" / n) for n in finished}
    res = _cli("sweep", sweep, "--out", out)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert f"4 members, {len(finished)} finished before" in res.stdout
    for n in finished:     # not rerun: every file as it was
        assert _snapshot(out / "members" / n) == before[n]
    table = pd.read_csv(out / "members.csv")
    assert list(table["name"]) == ["p000_m000", "p000_m001", "p001_m000", "p001_m001"]
    assert (table["status"] == "done").all() and table["n_fragments"].notna().all()
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "complete" and status["final"] and status["members_run"] == 4 - len(finished)
    # a third start has nothing left to do: not even the figures are drawn again
    drawn = {p.name: p.stat().st_mtime_ns for p in out.glob("fig_*.png")}
    assert drawn and sorted(drawn) == sorted(status["figures"])
    res = commands.workflow("sweep", sweep, "--out", out, env=ENV)
    assert res.returncode == 0 and "4 finished before" in res.stdout
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("fig_*.png")} == drawn
    # tables only: the figures drawn before are removed, not left stale
    res = commands.workflow("sweep", sweep, "--out", out, "--no-figures")
    assert res.returncode == 0 and not list(out.glob("fig_*.png"))
    assert json.loads((out / "status.json").read_text())["figures"] == []
    # another sweep into the same directory is refused
    other = _write_sweep(tmp_path / "o.toml", '[axes]\n"impact.speed" = [1000.0]')
    res = commands.workflow("sweep", other, "--out", out, env=ENV)
    assert res.returncode == 2 and "holds another sweep" in res.stderr


@pytest.mark.lammps
@pytest.mark.parametrize("engine", [None, pytest.param("library", marks=pytest.mark.mpi)])
def test_failing_and_stopped_members_recorded(tmp_path, engine):
    """A local pool; and under mpirun the library engine, where the deck's
    stop must not end the MPI job (it jumps to the deck's end, not quit)."""
    _driver_or_skip()
    sweep = _write_sweep(tmp_path / "s.toml", "\n".join([
        '[[points]]', 'name = "overlap"', '"impact.placement" = "given"',
        '"bodies.projectile.center" = [-0.04, 0.0, 0.0]',
        '[[points]]', 'name = "halted"', '"numerics.halt_move_fraction" = 1e-4',
        '[[points]]', 'name = "fine"']))
    out = tmp_path / "out"
    if engine:
        res = _cli("sweep", sweep, "--out", out, "--engine", engine, "--no-figures", mpirun=2)
    else:
        res = _cli("sweep", sweep, "--out", out, "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    table = pd.read_csv(out / "members.csv").set_index("name")
    # valid as a scene, refused when the bodies are placed: recorded, no run
    assert table.loc["overlap_m000", "status"] == "failed"
    assert "overlap at start" in table.loc["overlap_m000", "error"]
    assert not (out / "members" / "overlap_m000" / "run.json").exists()
    assert table.loc["halted_m000", "status"] == "stopped"
    assert table.loc["halted_m000", "limit"] == "move"
    assert table.loc["fine_m000", "status"] == "done" and table.loc["fine_m000", "n_fragments"] > 1
    pts = pd.read_csv(out / "points.csv").set_index("point")
    assert pts.loc["overlap", "n_failed"] == 1 and pts.loc["halted", "n_stopped"] == 1
    assert pts.loc["fine", "n_done"] == 1 and pts["complete"].all()
    assert "1 done, 1 failed, 1 stopped" in res.stdout
    if engine:
        assert table.loc["halted_m000", "engine"] == table.loc["fine_m000", "engine"] == engine


def test_cli_sweep_errors_one_line(tmp_path):
    bad = _write_sweep(tmp_path / "bad.toml", '[axes]\n"impact.speed" = [1000.0, 0.0]')
    res = commands.workflow("sweep", bad, "--out", tmp_path / "out")
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "impact.speed = 0.0: must be in (0, 1e+06]" in res.stderr
    res = commands.workflow("ensemble", SMALL, "--members", "2", "--out", tmp_path / "out",
                            "--set", "numerics.seed=2147483647")
    assert res.returncode == 2 and "sweep member ensemble_m001" in res.stderr
    assert "numerics.seed" in res.stderr and not (tmp_path / "out").exists()


def test_refuses_a_run_directory_and_cleans_killed_writes(tmp_path):
    from workflow.sweep import Study
    spec = ensemble_spec(load(SMALL), SMALL.read_text(), 2)
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}")
    with pytest.raises(SceneError, match="holds a run"):
        Study(run, spec, "ensemble").open()
    out = tmp_path / "sweep"
    out.mkdir()
    (out / ".members.csv.abc123.tmp").write_text("half")
    study = Study(out, spec, "ensemble").open()
    try:
        assert not (out / ".members.csv.abc123.tmp").exists()
        assert json.loads((out / "sweep.json").read_text())["kind"] == "ensemble"
    finally:
        study.close()


@pytest.mark.lammps
def test_interrupted_and_resumed(tmp_path):
    """SIGINT (Ctrl-C) stops the running members with a checkpoint and starts
    no other; the tables say the sweep is not final; the same command
    finishes it."""
    _driver_or_skip()
    # members of about 2 s: long enough for the signal to land inside one
    # on a loaded machine
    sweep = _write_sweep(tmp_path / "s.toml", 'members = 2\n[axes]\n"numerics.duration" = [1e-4]')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "workflow", "sweep", str(sweep), "--out", str(out), "--jobs", "1",
           "--no-figures"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while not list(out.glob("members/*/thermo.txt")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    assert "stopping: members p000_m000 end at their next check" in stdout
    info = json.loads((out / "members" / "p000_m000" / "run.json").read_text())
    assert info["state"] == "killed" and info["checkpoints"]
    assert not (out / "members" / "p000_m001").exists()       # never started
    status = json.loads((out / "status.json").read_text())
    assert status["state"] == "incomplete" and not status["final"] and status["pending"] == 2
    assert set(pd.read_csv(out / "members.csv")["status"]) == {"pending"}
    res = _cli("sweep", sweep, "--out", out, "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    table = pd.read_csv(out / "members.csv")
    assert (table["status"] == "done").all() and json.loads((out / "status.json").read_text())["final"]


def test_a_stop_reaches_only_members_whose_lammps_runs(tmp_path):
    """STOP goes only into a member directory whose run has started: one
    still being generated would refuse a directory that holds it."""
    from types import SimpleNamespace
    from rundir.state import RunLock, write_state
    from workflow.sweep.schedule import _touch_stop
    study = SimpleNamespace(members_dir=tmp_path)
    for name, state in [("starting", None), ("running", "running"), ("done", "complete")]:
        (tmp_path / name).mkdir()
        if state:
            write_state(tmp_path / name, {}, state)
    with RunLock(tmp_path / "starting"), RunLock(tmp_path / "running"):   # as the members hold them
        _touch_stop(study, ["starting", "running", "done", "missing"])
    assert sorted(p.parent.name for p in tmp_path.glob("*/STOP")) == ["running"]


def test_a_member_asked_to_stop_before_lammps_starts_does_not_start(tmp_path):
    import threading
    from workflow.sweep.member import MemberContext, MemberInterrupted, run_member
    from workflow.sweep.spec import Member
    spec = ensemble_spec(load(), SMALL.read_text(), 1)
    member = spec.members()[0]
    assert isinstance(member, Member)
    from workflow.limits import Limits
    ctx = MemberContext(tmp_path, load(), SMALL.read_text(), spec.keys, Limits())

    class NeverRun:
        name, ranks = "never", 1

        def run(self, *args):
            raise AssertionError("LAMMPS started after the stop")

    stop = threading.Event()
    stop.set()
    with pytest.raises(MemberInterrupted, match="stopped before it started"):
        run_member(ctx, member, NeverRun(), stop=stop)
    assert not (tmp_path / member.name / "member.json").exists()


@pytest.mark.lammps
def test_ensemble_compared_with_a_single_run(tmp_path):
    """--compare sets the ensemble beside one analysed run (make paper's
    comparison): one row per statistic with the single run's value, and the
    side-by-side sheet."""
    _driver_or_skip()
    from analysis.pipeline import run_analysis
    from analysis.testing import write_tiny_run
    single = tmp_path / "single"
    write_tiny_run(single)
    run_analysis(single, figures=False)
    out = tmp_path / "ens"
    res = _cli("ensemble", SMALL, "--members", "2", "--out", out, "--compare", single,
               "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    table = pd.read_csv(out / "comparison.csv")
    row = table.set_index("statistic").loc["n_fragments"]
    assert row["single"] == 3      # the tiny run's three fragments
    assert (out / "sheet_ensemble.png").stat().st_size > 1000


def test_force_removes_nothing_of_a_directory_that_never_held_a_study(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("fig_mine.png", "status.json", "qstar.json"):
        (out / name).write_text("the user's\n")
    (out / "members").mkdir()
    (out / "members" / "notes.txt").write_text("the user's\n")
    res = commands.workflow("ensemble", SMALL, "--members", "2", "--out", out, "--force")
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.count("\n") == 1 and "but no sweep.json" in res.stderr
    for name in ("fig_mine.png", "status.json", "qstar.json", "members/notes.txt"):
        assert (out / name).read_text() == "the user's\n", name


@pytest.mark.lammps
def test_fewer_members_keep_the_finished_ones_on_record(tmp_path):
    _driver_or_skip()
    out = tmp_path / "ens"
    res = _cli("ensemble", SMALL, "--members", "3", "--out", out, "--no-figures")
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    table = (out / "members.csv").read_bytes()
    res = commands.workflow("ensemble", SMALL, "--members", "2", "--out", out)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "holds 1 finished member(s) that this ensemble does not have (ensemble_m002)" in res.stderr
    assert "--members 3 or more" in res.stderr
    assert (out / "members.csv").read_bytes() == table
