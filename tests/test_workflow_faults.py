"""Faults end cleanly: a one-line message naming what failed, an exit status
per kind, nothing written earlier damaged, every write checked."""
import contextlib
import os
import shutil
import subprocess

import pytest

from commands import analysis, workflow
import commands
import scenes
from rundir.exits import ExitStatus
from rundir.state import read_state

SMALL = scenes.SMALL


def workflow_process(*args, env):
    """In a new interpreter: ``env`` must reach the start of the process."""
    return commands.in_new_process("workflow", *args, env=env)


def one_line_error(res):
    lines = res.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("error: "), res.stderr
    assert "Traceback" not in res.stderr + res.stdout
    return lines[-1]


@contextlib.contextmanager
def tmpfs(path, size):
    """A small filesystem of its own at ``path`` (root only)."""
    path.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_missing_driver_is_found_before_writing(tmp_path):
    out = tmp_path / "run"
    res = workflow_process("run", SMALL, "--out", out, env={"FRAGMENT_BUILD_DIR": "/nonexistent"})
    assert res.returncode == ExitStatus.ENVIRONMENT
    assert "LAMMPS driver" in one_line_error(res)
    assert not out.exists()


def test_missing_mpirun_is_found_before_writing(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "git").symlink_to(shutil.which("git") or "/usr/bin/git")
    out = tmp_path / "run"
    res = workflow_process("run", SMALL, "--out", out, env={"PATH": str(bin_dir)})
    assert res.returncode == ExitStatus.ENVIRONMENT
    assert "mpirun not found" in one_line_error(res)
    assert not out.exists()


def test_an_mpirun_that_cannot_start_is_found_before_writing(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    broken = bin_dir / "mpirun"
    broken.write_text("#!/bin/sh\necho 'mpirun: cannot reach the daemon' >&2\nexit 213\n")
    broken.chmod(0o755)
    out = tmp_path / "run"
    res = workflow_process("run", SMALL, "--out", out, env={"PATH": f"{bin_dir}:{os.environ['PATH']}"})
    assert res.returncode == ExitStatus.ENVIRONMENT
    assert "cannot reach the daemon" in one_line_error(res)
    assert not out.exists()


@pytest.mark.lammps
def test_a_full_disk_while_generating_leaves_no_half_run(tmp_path):
    with tmpfs(tmp_path / "disk", "40k") as disk:
        res = workflow("generate", SMALL, "--out", disk / "run")
        assert res.returncode == ExitStatus.FILESYSTEM
        assert "No space left on device" in one_line_error(res)
        assert sorted(p.name for p in (disk / "run").iterdir()) == [".lock"]


@pytest.mark.lammps
def test_a_disk_that_fills_during_the_run_is_recorded(tmp_path):
    with tmpfs(tmp_path / "disk", "420k") as disk:
        out = disk / "run"
        res = workflow("run", SMALL, "--out", out)
        assert res.returncode == ExitStatus.FILESYSTEM, res.stdout[-2000:] + res.stderr
        info = read_state(out)
        assert info["state"] == "failed" and "disk is full" in info["error"]
        assert not (out / "final.restart").exists() or (out / "final.restart").stat().st_size > 0
        for name in os.listdir(out):
            if name.endswith(".restart"):
                assert (out / name).stat().st_size > 0, name
        # the analysis refuses it
        res = analysis(out)
        assert res.returncode == ExitStatus.NOT_FINAL and "failed" in res.stderr


@pytest.mark.lammps
def test_a_read_only_directory_is_an_error_that_damages_nothing(tmp_path):
    with tmpfs(tmp_path / "disk", "8m") as disk:
        out = disk / "run"
        assert workflow("generate", SMALL, "--out", out).returncode == 0
        before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        res = workflow("run", SMALL, "--out", out, "--force")
        assert res.returncode == ExitStatus.FILESYSTEM
        assert "Read-only file system" in one_line_error(res)
        assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_command_line_values_are_checked(tmp_path):
    for args, words in ((["--np", "0"], "must be in [1, 4096]"), (["--np", "x"], "expected 'auto' or a number of ranks"),
                        (["--progress", "nan"], "finite number"),
                        (["--max-elements", "-5"], "must be in [1,")):
        res = workflow("run", SMALL, "--out", tmp_path / "run", *args)
        assert res.returncode == ExitStatus.INVALID_INPUT and words in res.stderr, res.stderr
        assert "Traceback" not in res.stderr
    assert not (tmp_path / "run").exists()


def test_an_output_path_that_is_a_file(tmp_path):
    target = tmp_path / "file"
    target.write_text("keep")
    res = workflow("generate", SMALL, "--out", target)
    assert res.returncode == ExitStatus.INVALID_INPUT
    assert "is not a directory" in one_line_error(res)
    assert target.read_text() == "keep"


@pytest.mark.parametrize("changes, words", [
    ({"bodies.target.elements": [100000, 100000, 100000]}, "at most 5,000,000"),
    ({"materials.aluminium.vs": 1e300}, "must be in (0, 100000]"),
    ({"materials.aluminium.vs": 1e150}, "must be in (0, 100000]"),
    ({"materials.aluminium.l0": 1e-300}, "l0 = 1e-300: must be in [1e-12, 10000]"),
    ({"materials.aluminium.density": 1e-300}, "derived m = 8.000000000000001e-306 is out of range"),
    ({"numerics.duration": 1e3}, "--max-steps"),
    ({"impact.speed": 1e300}, "must be in (0, 1e+06]"),
    ({"bodies.target.center": [1e300, 0.0, 0.0]}, "must be in [-1e+06, 1e+06] m"),
])
def test_values_that_once_gave_tracebacks(tmp_path, changes, words):
    scene = scenes.write(tmp_path / "s.toml", scenes.edited(scenes.load(), **changes))
    res = workflow("generate", scene, "--out", tmp_path / "run")
    assert res.returncode == ExitStatus.INVALID_INPUT, res.stderr
    assert words in one_line_error(res)


def test_non_utf8_scene(tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(b"title = '\xff\xfe'\n")
    res = workflow("generate", path, "--out", tmp_path / "run")
    assert res.returncode == ExitStatus.INVALID_INPUT
    assert "not UTF-8" in one_line_error(res)


def test_debug_keeps_the_traceback(tmp_path):
    res = commands.in_new_process("workflow", "--debug", "generate", tmp_path / "missing.toml",
                                  "--out", tmp_path / "run")
    assert res.returncode != 0 and "Traceback" in res.stderr
