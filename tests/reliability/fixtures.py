# SPDX-License-Identifier: GPL-2.0-or-later
"""Prepared run directories (made once, copied by each case that uses
them), a copy of the source tree, a digest of a tree.

A fixture is built at most once in its directory: the workers of a
parallel pytest share it, under a lock of their own (``NAME.lock``, an
``flock``), and the first that takes the lock builds it while the others
wait; ``NAME.done`` says it is whole.
"""
import fcntl
import hashlib
from pathlib import Path
import shutil
import signal
import time

from rundir.files import LOCK

from .context import SESSION
from .judging import exit_text, headline
from .process import (PY, REPO, deck_processes, finish, kill_all, run, start, wait_gone,
                      wait_step)
from .reading import derived
from .scene_text import BASE, LONG, small, toml_text

#: What each fixture's command exits with.
FIXTURES = {"complete": 0, "analysed": 0, "generated": 0, "stopped": 3,
            "killed": -signal.SIGKILL}
_BUILT = {}       # name -> run directory, in this process
_FAILED = {}      # name -> why its build failed, in this process


def fixture(name):
    """The run directory of fixture ``name`` (built on first use); a case
    copies it (:func:`copy_fixture`) and never changes it."""
    if name not in FIXTURES:
        raise KeyError(name)
    if name in _BUILT:
        return _BUILT[name]
    if name in _FAILED:
        raise RuntimeError(_FAILED[name])
    root = SESSION.fixtures
    root.mkdir(parents=True, exist_ok=True)
    base = root / name
    out = base / "run"
    with open(root / f"{name}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / f"{name}.done").exists():
            shutil.rmtree(base, ignore_errors=True)
            base.mkdir(parents=True)
            try:
                _build(name, base, out)
            except RuntimeError as exc:
                _FAILED[name] = str(exc)
                raise
            (root / f"{name}.done").write_text("")
    _BUILT[name] = out
    return out


def _build(name, base, out):
    scene = base / "scene.toml"
    if name == "complete":
        scene.write_text(toml_text(BASE))
        r = run([PY, "-m", "workflow", "run", scene, "--out", out, "--no-analysis"], timeout=60)
    elif name == "analysed":
        scene.write_text(toml_text(BASE))
        r = run([PY, "-m", "workflow", "run", scene, "--out", out], timeout=90)
    elif name == "generated":
        scene.write_text(toml_text(BASE))
        r = run([PY, "-m", "workflow", "generate", scene, "--out", out], timeout=60)
    elif name == "stopped":
        scene.write_text(toml_text(small(**{"numerics.halt_move_fraction": 1e-4})))
        r = run([PY, "-m", "workflow", "run", scene, "--out", out, "--no-analysis"], timeout=60)
    else:   # killed: the long scene, SIGKILL to the workflow after two checkpoints
        scene.write_text(toml_text(LONG))
        p = start([PY, "-m", "workflow", "run", scene, "--out", out, "--np", "2", "--progress",
                   "1", "--no-analysis"], base, name="bg")
        every = None
        deadline = time.monotonic() + 30
        while every is None and time.monotonic() < deadline:
            d = derived(out)
            every = d and d["numerics"].get("checkpoint_every")
            time.sleep(0.1)
        wait_step(out, 2 * (every or 10000) + 200, timeout=90, proc=p)
        p.kill()
        r = finish(p)
        wait_gone(out, 15)
        kill_all(deck_processes(out))
    expected = FIXTURES[name]
    if r.rc != expected or r.timed_out:
        raise RuntimeError(f"fixture {name!r}: exit {exit_text(r)}, expected {expected}: "
                           f"{headline(r)}")


def copy_fixture(ctx, name, dest="run"):
    """A copy of fixture ``name`` at ``ctx.dir / dest``, which the case may write."""
    src = fixture(name)
    d = ctx.dir / dest
    shutil.copytree(src, d, symlinks=True, ignore=shutil.ignore_patterns(LOCK))
    ctx.allow(d)
    ctx.settle()
    return d


def repo_copy(ctx):
    """A copy of the source tree (workflow, analysis, inputs; build linked)
    for the cases that aim at the source tree itself."""
    c = ctx.dir / "repo"
    c.mkdir()
    for name in ("workflow", "analysis", "inputs"):
        shutil.copytree(REPO / name, c / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("Makefile", "README.md", "requirements.txt"):
        if (REPO / name).exists():
            shutil.copy2(REPO / name, c / name)
    (c / "build").symlink_to(REPO / "build")
    (c / ".venv").symlink_to(REPO / ".venv")
    ctx.copy = c
    ctx.subs[str(c)] = "$COPY"
    ctx.settle()
    return c


def tree_digest(path):
    h = hashlib.sha256()
    for p in sorted(Path(path).rglob("*")):
        if "__pycache__" in p.parts:
            continue
        h.update(str(p.relative_to(path)).encode())
        if p.is_file() and not p.is_symlink():
            h.update(p.read_bytes())
    return h.hexdigest()
