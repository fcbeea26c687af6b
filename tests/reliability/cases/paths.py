# SPDX-License-Identifier: GPL-2.0-or-later
"""Output paths: where --out points: the source tree, /, odd characters,
files, read-only or full disks."""
import os
from pathlib import Path
import shutil

from rundir.files import FINAL_RESTART, GENERATED, LOCK, RUN_JSON

from ..context import NotRun
from ..fixtures import copy_fixture, fixture, repo_copy, tree_digest
from ..judging import default_ok, simple
from ..process import ENV, REPO
from ..reading import run_json
from ..registry import case
from ..scene_text import BASE, small
from ..tmpfs import can_mount, du, remount_ro, tmpfs

KIND = "paths"


# ---------------------------------------------------------------------- the source tree
@case(KIND, "--out inputs --force (in a copy of the source tree)")
def _(ctx):
    c = repo_copy(ctx)
    before = tree_digest(c / "inputs")
    scene = ctx.scene(BASE)
    res = ctx.wf("generate", scene, "--out", "inputs", "--force", cwd=c)

    def err(r):
        if tree_digest(c / "inputs") != before:
            return "silently wrong", "inputs/ changed: " + ", ".join(
                sorted(set(os.listdir(REPO / "inputs")) ^ set(os.listdir(c / "inputs"))))
        return None
    return simple(ctx, res, names=["source tree", "--out"], err=err,
                  ok=lambda r: ("silently wrong", "accepted: the source tree holds a run now"))


@case(KIND, "--out . --force at the top of the source tree (copy)")
def _(ctx):
    c = repo_copy(ctx)
    before = sorted(os.listdir(c))
    res = ctx.wf("generate", ctx.scene(BASE), "--out", ".", "--force", cwd=c)
    return simple(ctx, res, names=["source tree", "--out"],
                  err=lambda r: None if sorted(os.listdir(c)) == before else
                  ("silently wrong", "the top of the tree changed"),
                  ok=lambda r: ("silently wrong", "accepted the source tree"))


@case(KIND, "--out workflow/out inside the source tree (copy)")
def _(ctx):
    c = repo_copy(ctx)
    res = ctx.wf("generate", ctx.scene(BASE), "--out", "workflow/out", cwd=c)
    return simple(ctx, res, names=["source tree"],
                  ok=lambda r: ("silently wrong", "a run inside the package"))


@case(KIND, "--out results/probe inside the source tree is allowed (copy)")
def _(ctx):
    c = repo_copy(ctx)
    out = c / "results" / "probe"
    ctx.allow(c / "results")
    res = ctx.wf("run", ctx.scene(BASE), "--out", "results/probe", "--no-analysis", cwd=c)
    return simple(ctx, res, ok=default_ok(ctx, out))


@case(KIND, "--out a symlink to inputs/ --force (copy)")
def _(ctx):
    c = repo_copy(ctx)
    link = ctx.dir / "link"
    link.symlink_to(c / "inputs")
    ctx.settle()
    before = tree_digest(c / "inputs")
    res = ctx.wf("generate", ctx.scene(BASE), "--out", link, "--force", cwd=c)
    return simple(ctx, res, names=["source tree"],
                  err=lambda r: None if tree_digest(c / "inputs") == before else
                  ("silently wrong", "inputs/ changed through the link"),
                  ok=lambda r: ("silently wrong", "wrote into inputs/ through the link"))


# ---------------------------------------------------------------------- odd places and names
@case(KIND, "--out /")
def _(ctx):
    before = set(os.listdir("/"))
    res = ctx.wf("generate", ctx.scene(BASE), "--out", "/")
    after = set(os.listdir("/"))
    new = sorted(after - before)
    for n in new:      # undo, if the tool wrote there
        if n in GENERATED + (LOCK,):
            Path("/", n).unlink(missing_ok=True)

    def err(r):
        return ("silently wrong", "wrote into /: " + ", ".join(new)) if new else None
    return simple(ctx, res, names=["root", "/"], err=err,
                  ok=lambda r: ("silently wrong", "wrote a run into /: " + ", ".join(new)))


@case(KIND, "--out ~ (the home directory)")
def _(ctx):
    home = ctx.mkdir("home")
    before = set(os.listdir(home))
    res = ctx.wf("generate", ctx.scene(BASE), "--out", "~", env=dict(ENV, HOME=str(home)))
    new = sorted(set(os.listdir(home)) - before)
    return simple(ctx, res, names=["home"],
                  ok=lambda r: ("silently wrong", "wrote a run into $HOME: " + ", ".join(new)))


for _label, _name in [("a space", "my run"), ("a $", "run$1"), ("a single quote", "it's"),
                      ("a double quote", 'say"hi'), ("a #", "run#1"), ("a newline", "run\nx"),
                      ("an &", "a&b"), ("non-ASCII", "l\u00e4uft")]:
    @case(KIND, f"--out with {_label}")
    def _(ctx, _name=_name):
        out = ctx.dir / _name
        ctx.allow(out)
        res = ctx.wf("run", ctx.scene(BASE), "--out", out, "--no-analysis")
        return simple(ctx, res, names=["--out", "path"], ok=default_ok(ctx, out))


@case(KIND, "--out pointing at a file")
def _(ctx):
    f = ctx.raw("afile", b"data\n")
    res = ctx.wf("generate", ctx.scene(BASE), "--out", f)

    def err(r):
        return None if f.read_bytes() == b"data\n" else ("silently wrong", "the file was changed")
    return simple(ctx, res, names=["not a directory", "--out"], err=err)


@case(KIND, "--out /dev/null")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", "/dev/null"),
                  names=["not a directory", "--out"])


@case(KIND, "--out under a file (afile/run)")
def _(ctx):
    f = ctx.raw("afile", b"data\n")
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", f / "run"),
                  names=["afile", "directory", "--out"])


@case(KIND, "--out under /proc")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", "/proc/reliability-run"),
                  names=["/proc", "--out", "No such file", "ermission"])


@case(KIND, "--out a 300-character name")
def _(ctx):
    out = ctx.dir / ("r" * 300)
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", out),
                  names=["name too long", "--out"])


@case(KIND, "--out a 5000-character path")
def _(ctx):
    out = ctx.dir.joinpath(*(["d" * 200] * 25))
    ctx.allow(ctx.dir / ("d" * 200))
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", out),
                  names=["name too long", "--out"])


@case(KIND, "--out a new nested directory a/b/c")
def _(ctx):
    out = ctx.dir / "a" / "b" / "c"
    ctx.allow(out)
    return simple(ctx, ctx.wf("run", ctx.scene(BASE), "--out", out, "--no-analysis"),
                  ok=default_ok(ctx, out))


@case(KIND, "--out an existing run without --force")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    before = (d / RUN_JSON).read_bytes()
    res = ctx.wf("run", ctx.scene(BASE), "--out", d, "--no-analysis")
    return simple(ctx, res, names=["already holds", "--force"], want=(2,),
                  err=lambda r: None if (d / RUN_JSON).read_bytes() == before else
                  ("silently wrong", "run.json changed"))


# ---------------------------------------------------------------------- read-only and full disks (tmpfs)
def _mnt(ctx):
    if not can_mount():
        raise NotRun("needs root for mount")
    return ctx.dir / "mnt"


@case(KIND, "read-only output directory (tmpfs remounted ro), generate")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 4 << 20):
        remount_ro(m)
        res = ctx.wf("generate", ctx.scene(BASE), "--out", m / "run")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case(KIND, "read-only output directory (tmpfs remounted ro), run")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 4 << 20):
        (m / "run").mkdir()
        remount_ro(m)
        res = ctx.wf("run", ctx.scene(BASE), "--out", m / "run", "--no-analysis")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case(KIND, "analysis in a read-only run directory")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    src = fixture("complete")
    with tmpfs(m, du(src) + (8 << 20)):
        shutil.copytree(src, m / "run", ignore=shutil.ignore_patterns(LOCK))
        remount_ro(m)
        res = ctx.an(m / "run")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case(KIND, "full disk while generating (64 KB tmpfs)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 64 << 10):
        res = ctx.wf("generate", ctx.scene(BASE), "--out", m / "run")
        left = sorted(os.listdir(m / "run")) if (m / "run").exists() else []
    left = [n for n in left if n != LOCK]
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: ("silently wrong", "half a run left: " + ", ".join(left))
                  if left else None)


def _gen_size():
    return du(fixture("generated"))


@case(KIND, "full disk during the run (no room for the reserve)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, _gen_size() + (64 << 10)):
        res = ctx.wf("run", ctx.scene(BASE), "--out", m / "run", "--no-analysis")
        info = run_json(m / "run") or {}
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: None if info.get("state") in ("failed", None) else
                  ("silently wrong", f"run.json says {info.get('state')}"))


@case(KIND, "full disk during the run (dumps fill it)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    scene = ctx.scene(small(**{"output.snapshot_interval": 2e-7}))
    with tmpfs(m, _gen_size() + (256 << 10) + (400 << 10)):
        res = ctx.wf("run", scene, "--out", m / "run", "--no-analysis")
        info = run_json(m / "run") or {}
        final = m / "run" / FINAL_RESTART
        zero = final.exists() and final.stat().st_size == 0

    def ok(r):
        if zero:
            return "silently wrong", "exit 0 with a 0-byte final.restart"
        return ("correct run", f"{info.get('state')} (the disk was big enough)") \
            if info.get("state") in ("complete", "settled") else \
            ("silently wrong", f"exit 0, run.json {info.get('state')}")

    def err(r):
        if info.get("state") != "failed":
            return "silently wrong", f"run.json says {info.get('state')!r}"
        if zero and info.get("state") in ("complete", "settled"):
            return "silently wrong", "0-byte final.restart, run.json complete"
        return None
    return simple(ctx, res, names=["space", "full"], want=(5,), ok=ok, err=err)


@case(KIND, "full disk during the analysis")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    src = fixture("complete")
    with tmpfs(m, du(src) + (48 << 10)):
        shutil.copytree(src, m / "run", ignore=shutil.ignore_patterns(LOCK))
        res = ctx.an(m / "run")
        tmp_left = [p.name for p in (m / "run").rglob(".*.tmp")]
        empty = [p.name for p in (m / "run").iterdir() if p.is_file() and p.stat().st_size == 0
                 and not p.name.startswith(".")]
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: ("silently wrong", "left behind: " + ", ".join(tmp_left + empty))
                  if tmp_left or empty else None)
