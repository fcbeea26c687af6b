"""The analysis and the run state of run.json: only final runs are analysed
unless partial=True (outputs in DIR/partial, marked not final); the command
line's exit statuses and one-line errors."""

import errno
import json
import os
from pathlib import Path

import pytest

import commands
import analysis.pipeline as pipeline
from analysis import RunFileError, SUMMARY_KEYS, run_analysis
from analysis.__main__ import main
from rundir.formats import RunNotFinal
from analysis.pipeline import FIGURES, PICTURES
from analysis.testing import write_tiny_run
from rundir.exits import ExitStatus
from rundir.state import RunLock

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ["fragments.csv", "summary.json", "checks.json"] + FIGURES


def _set_run_json(d, **fields):
    info = json.loads((d / "run.json").read_text())
    info.update(fields)
    (d / "run.json").write_text(json.dumps(info) + "\n")


def _cli(*args):
    return commands.analysis(*args)


@pytest.fixture
def killed(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, state="killed", signal="SIGTERM", run_steps=140, nsteps_planned=1000)
    return d


def test_a_killed_run_is_refused_with_what_it_holds(killed):
    d = killed
    with pytest.raises(RunNotFinal) as info:
        run_analysis(d, figures=False)
    assert str(info.value) == (
        f"{d}: the run is killed (signal SIGTERM) at step 140 of 1000 (last snapshot at step 100); "
        f"its catalog would not be final. Analyse it anyway with --partial (outputs go to {d}/partial/, "
        f"marked not final), or resume it: python -m workflow resume {d}")
    assert info.value.state == "killed" and isinstance(info.value, RunFileError)
    for name in OUTPUTS:
        assert not (d / name).exists()
    assert not (d / "partial").exists()


def test_partial_analysis_goes_to_partial_marked_not_final(killed, monkeypatch):
    d = killed
    notes = []
    from analysis import figures as drawn
    real_figures, real_sheet = drawn.write_figures, drawn.write_sheet

    def figures(*args, note=None, **kwargs):
        notes.append(("figures", note))
        return real_figures(*args, note=note, **kwargs)

    def sheet(path, title, *args, note=None):
        notes.append(("sheet", note))
        return real_sheet(path, title, *args, note=note)

    monkeypatch.setattr(drawn, "write_figures", figures)
    monkeypatch.setattr(drawn, "write_sheet", sheet)
    summary = run_analysis(d, partial=True, pictures=True)
    assert list(summary) == SUMMARY_KEYS and SUMMARY_KEYS[-2:] == ["run_state", "final"]
    assert summary["final"] is False and summary["run_state"] == "killed"
    assert summary["steps"] == 140 and summary["n_fragments"] == 3
    for name in OUTPUTS + PICTURES:
        assert (d / "partial" / name).exists(), name
        assert not (d / name).exists(), name    # the run directory keeps no output that looks final
    assert json.loads((d / "partial" / "summary.json").read_text()) == summary
    checks = json.loads((d / "partial" / "checks.json").read_text())
    assert checks["final"] is False and checks["run_state"] == "killed"
    assert notes == [("figures", "NOT FINAL (killed at step 140)"), ("sheet", "NOT FINAL (killed at step 140)")]
    assert not [p for p in (d / "partial").iterdir() if p.name.startswith(".")]


def test_a_later_final_analysis_removes_partial(killed):
    d = killed
    run_analysis(d, partial=True, figures=False)
    assert (d / "partial" / "summary.json").exists()
    _set_run_json(d, state="complete", steps=100)    # resumed to the end (here: same snapshots)
    summary = run_analysis(d, figures=False)
    assert summary["final"] is True and summary["run_state"] == "complete"
    assert not (d / "partial").exists()
    assert json.loads((d / "summary.json").read_text())["final"] is True
    # partial=True on a final run: an ordinary final analysis
    assert run_analysis(d, partial=True, figures=False)["final"] is True and not (d / "partial").exists()


def test_running_with_the_lock_free_reads_as_killed(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, state="running")
    with pytest.raises(RunNotFinal, match=r"the run is killed \(the workflow process died while the run was "
                                          r"going \(run.json still said 'running'\)\) at step 100"):
        run_analysis(d, figures=False)
    assert run_analysis(d, partial=True, figures=False)["run_state"] == "killed"


def test_running_with_the_lock_held_says_so(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, state="running")
    with RunLock(d):
        with pytest.raises(RunNotFinal, match=r"the run is running at step 100 .*; it is still going \(its lock is "
                                              r"held\).* Wait for it to end, or analyse it now with --partial"):
            run_analysis(d, figures=False)


def test_stopped_run_names_its_limit(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, state="stopped", limit="move", detail="an element moved 2.1 r0 in one step")
    with pytest.raises(RunNotFinal, match=r": the run is stopped \(limit move; an element moved 2.1 r0 in one "
                                          r"step\) at step 100 of 100 \(last snapshot at step 100\)"):
        run_analysis(d, figures=False)


def test_no_run_json_is_not_final(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d)
    (d / "run.json").unlink()
    with pytest.raises(RunNotFinal, match=r"run: no run.json: .*\(last snapshot at step 100\); its catalog would "
                                          r"not be final. Analyse it anyway with --partial"):
        run_analysis(d, figures=False)
    s = run_analysis(d, partial=True, figures=False)
    assert s["run_state"] is None and s["final"] is False and s["wall_time_s"] is None


def test_settled_and_legacy_run_json_are_final(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, state="settled")
    assert run_analysis(d, figures=False)["run_state"] == "settled"
    info = json.loads((d / "run.json").read_text())
    del info["state"]
    info["end"] = "duration"    # written before run states existed
    (d / "run.json").write_text(json.dumps(info))
    assert run_analysis(d, figures=False)["run_state"] == "complete"


@pytest.mark.parametrize("content, problem", [
    ('{"state": "bogus"}', r"run.json: unknown state 'bogus'"),
    ('{"state": "complete", "steps": -4}', r"run.json: steps = -4: not a step count"),
    ('{"state": "complete", "steps": 100, "dt": "soon"}', r"run.json: dt = 'soon': not a positive number"),
    ('{"state": "compl', r"run.json: not valid JSON"),
    ('[1, 2]', r"run.json: not a JSON object"),
])
def test_malformed_run_json_is_named(tmp_path, content, problem):
    d = tmp_path / "run"
    write_tiny_run(d)
    (d / "run.json").write_text(content)
    with pytest.raises(RunFileError, match=problem) as info:
        run_analysis(d, figures=False)
    assert not isinstance(info.value, RunNotFinal)


def test_final_run_steps_must_match_the_last_snapshot_but_not_a_partial_one(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d, run_steps=200)
    with pytest.raises(RunFileError, match=r"last snapshot is at step 100 but run.json says the run has 200"):
        run_analysis(d, figures=False)
    _set_run_json(d, state="failed", error="ERROR: Lost atoms")
    assert run_analysis(d, partial=True, figures=False)["steps"] == 200


# --------------------------------------------------------------------------
# command line


def test_cli_not_final_and_partial(killed):
    out = _cli(killed)
    assert out.returncode == ExitStatus.NOT_FINAL == 8
    assert out.stderr.count("\n") == 1 and out.stderr.startswith(f"analysis: error: {killed}: the run is killed")
    assert "--partial" in out.stderr and out.stdout == ""
    out = _cli(killed, "--partial")
    assert out.returncode == 0, out.stderr
    assert "[NOT FINAL: killed, outputs in" in out.stdout and (killed / "partial" / "sheet.png").exists()


def test_cli_invalid_input(tmp_path):
    d = tmp_path / "run"
    write_tiny_run(d)
    text = (d / "thermo.txt").read_text()
    (d / "thermo.txt").write_text(text.replace("\n50 ", "\n50 nan ", 1))
    out = _cli(d)
    assert out.returncode == ExitStatus.INVALID_INPUT == 2
    assert out.stderr.count("\n") == 1 and out.stderr.startswith(f"analysis: error: {d / 'thermo.txt'}: ")
    out = _cli(tmp_path / "nowhere")
    assert out.returncode == ExitStatus.INVALID_INPUT and "nowhere: run directory is missing" in out.stderr
    assert _cli(d, "--small-fraction", "2").returncode == 2    # argparse: a bad option


def test_cli_filesystem_error_names_the_file(tmp_path, monkeypatch, capsys):
    d = tmp_path / "run"
    write_tiny_run(d)
    import rundir.atomic

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))    # as a failed write: no file name

    monkeypatch.setattr(rundir.atomic.os, "fsync", full)
    assert main([str(d)]) == ExitStatus.FILESYSTEM == 5
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"analysis: error: {d / 'fragments.csv'}: No space left on device (errno 28)")


def test_a_failed_write_leaves_the_old_file_whole(tmp_path, monkeypatch):
    d = tmp_path / "run"
    write_tiny_run(d)
    run_analysis(d, figures=False)
    old = (d / "summary.json").read_bytes()
    _set_run_json(d, wall_time_s=9.0)
    real_fsync = os.fsync
    calls = []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 2:    # fragments.csv written, summary.json not
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OSError, match=r"Read-only file system: .*summary.json"):
        run_analysis(d, figures=False)
    assert (d / "summary.json").read_bytes() == old
    assert not list(d.glob(".*.tmp"))


def test_cli_internal_error_and_debug(tmp_path, monkeypatch, capsys):
    d = tmp_path / "run"
    write_tiny_run(d)

    def bug(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(pipeline, "power_law_summary", bug)
    assert main([str(d)]) == ExitStatus.INTERNAL == 1
    err = capsys.readouterr().err.splitlines()
    assert err == ["analysis: error: internal error: ZeroDivisionError: division by zero",
                   "analysis: this is a bug; rerun with --debug for the traceback and please report it"]
    with pytest.raises(ZeroDivisionError):
        main([str(d), "--debug"])
    with pytest.raises(RunNotFinal):
        _set_run_json(d, state="failed")
        main([str(d), "--debug"])


def test_cli_interrupt(tmp_path, monkeypatch, capsys):
    d = tmp_path / "run"
    write_tiny_run(d)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "run_analysis", interrupted)
    assert main([str(d)]) == ExitStatus.INTERRUPTED == 130
    assert capsys.readouterr().err == "analysis: error: interrupted; every output written is whole\n"
