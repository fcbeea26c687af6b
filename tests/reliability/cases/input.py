# SPDX-License-Identifier: GPL-2.0-or-later
"""Tracebacks of invalid input: invalid scenes and values, bad command
lines, hostile files and machines."""
import datetime
import math
import os
import re

from rundir.files import (ATOM_DUMP_FILE, BOND_DUMP_FILE, BREAKS_FILE, DATA_FILE, DERIVED_FILE,
                          FINAL_RESTART, PARTIAL_DIR, THERMO_FILE)

from ..fixtures import copy_fixture
from ..judging import exit_text, ok_analysis, ok_partial, simple
from ..process import ENV, PY, REPO, finish, run, start
from ..registry import add, case, scene_case
from ..scene_text import BASE, PAPER_SCENE, edited, small, toml_text

KIND = "input"


def _vals(key, values, names=None, path=None):
    """A case ``KEY = LABEL`` for each (label, value): refused, naming the key."""
    for label, v in values:
        scene_case(KIND, f"{key} = {label}", small(**{path or key: v}),
                   names=names or [key.split(".")[-1]])


# ---------------------------------------------------------------------- values out of range
AL = "materials.aluminium."
HOSTILE = [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("0", 0.0), ("-1", -1.0),
           ("1e300", 1e300), ("1e-300", 1e-300)]
for _k in ("density", "vs", "l0"):
    _vals(AL + _k, HOSTILE)
for _k, _vs in [("eta", [("nan", math.nan), ("1.5", 1.5), ("-0.1", -0.1)]),
                ("f", [("0", 0.0), ("1.5", 1.5), ("nan", math.nan)]),
                ("r0_over_l0", [("0.6", 0.6), ("1e-300", 1e-300), ("inf", math.inf)]),
                ("lbar_over_l0", [("0.9", 0.9), ("1e300", 1e300), ("1.0", 1.0)]),
                ("tau_over_l0_vs", [("-1", -1.0), ("nan", math.nan), ("1e300", 1e300)]),
                ("Pbar", [("1e-300", 1e-300), ("1e300", 1e300)]),
                ("eps", [("1e-300", 1e-300), ("inf", math.inf)]),
                ("lambda", [("1e300", 1e300)]),
                ("Tf", [("1e-300", 1e-300)])]:
    _vals(AL + _k, _vs)
_vals("impact.speed", HOSTILE)
_vals("impact.azimuth_deg", [("181", 181.0), ("nan", math.nan)])
_vals("impact.elevation_deg", [("-91", -91.0), ("inf", math.inf)])
_vals("impact.gap", [("0", 0.0), ("1e300", 1e300), ("1e-300", 1e-300), ("nan", math.nan)])
_vals("impact.impact_parameter", [("-1", -1.0), ("1e300", 1e300), ("0.05 (grazing)", 0.05)])
_vals("numerics.duration", [("0", 0.0), ("-1", -1.0), ("nan", math.nan), ("inf", math.inf),
                            ("1e300", 1e300), ("1e-300", 1e-300)])
_vals("numerics.dt", [("1.0", 1.0), ("nan", math.nan), ("-1e-8", -1e-8)])
_vals("numerics.dt", [("1e-300", 1e-300)], names=["dt", "steps of 1e-300"])
_vals("numerics.seed", [("-1", -1), ("2**31", 2 ** 31), ("2**64 (beyond TOML's int64)", 2 ** 64)])
_vals("numerics.perturbation", [("0.02", 0.02), ("nan", math.nan)])
_vals("numerics.settle_time", [("1e-300", 1e-300), ("1e300", 1e300)])
_vals("numerics.settle_transits", [("1e300", 1e300)])
_vals("numerics.steps_per_spring_period", [("1e300", 1e300), ("1e-300", 1e-300)])
_vals("numerics.nsq_max_atoms", [("-1", -1)])
_vals("numerics.energy_tolerance", [("0", 0.0)])
_vals("output.thermo_interval", [("0", 0.0), ("1e-300", 1e-300), ("nan", math.nan),
                                 ("1e300", 1e300)])
_vals("output.snapshot_interval", [("1e300", 1e300), ("-1", -1.0)])
_vals("output.checkpoint_interval", [("-1", -1.0), ("1e300", 1e300)])
_vals("bodies.target.flaws", [("1", 1.0), ("nan", math.nan)])
_vals("bodies.target.center", [("[1e7, 0, 0]", [1e7, 0.0, 0.0]), ("[nan, 0, 0]", [math.nan, 0.0, 0.0])],
      names=["center"])
_vals("bodies.target.velocity", [("[1e300, 0, 0]", [1e300, 0.0, 0.0])], names=["velocity"])
_vals("bodies.target.orientation", [("[1e300, 0, 0]", [1e300, 0.0, 0.0]),
                                    ("[45, 45, 45]", [45.0, 45.0, 45.0])], names=["orientation"])
_vals("bodies.target.size", [("[1, 1, 1] (not elements*l0)", [1.0, 1.0, 1.0])], names=["size"])

# ---------------------------------------------------------------------- element counts
for _label, _v in [("[100000, 100000, 100000]", [100000] * 3),
                   ("[2**63-1] x 3", [2 ** 63 - 1] * 3),
                   ("[0, 6, 6]", [0, 6, 6]), ("[-5, 6, 6]", [-5, 6, 6]),
                   ("[5.0, 6, 6]", [5.0, 6, 6]), ("['5', 6, 6]", ["5", 6, 6]),
                   ("[5, 6]", [5, 6]), ("[5, 6, 6, 6]", [5, 6, 6, 6]), ("27", 27),
                   ("[[5], [6], [6]]", [[5], [6], [6]]), ("[true, 6, 6]", [True, 6, 6])]:
    scene_case(KIND, f"bodies.target.elements = {_label}",
               small(**{"bodies.target.elements": _v}), names=["elements"])

# ---------------------------------------------------------------------- wrong types for each kind of key
_DT = datetime.datetime(1979, 5, 27, 7, 32, tzinfo=datetime.timezone.utc)
for _path, _label, _v in [
        (AL + "density", "'2700' (string for a number)", "2700"),
        (AL + "density", "true (bool for a number)", True),
        (AL + "density", "[2700] (list for a number)", [2700.0]),
        (AL + "density", "a table for a number", {"value": 2700.0}),
        (AL + "density", "a datetime for a number", _DT),
        ("numerics.seed", "7.0 (float for an integer)", 7.0),
        ("numerics.seed", "'7' (string for an integer)", "7"),
        ("bodies.target.material", "5 (number for a name)", 5),
        ("bodies.target.material", "['aluminium'] (list for a name)", ["aluminium"]),
        ("numerics.auto_stop", "1 (integer for a bool)", 1),
        ("numerics.auto_stop", "'false' (string for a bool)", "false"),
        ("bodies.target.center", "'0,0,0' (string for a vector)", "0,0,0"),
        ("bodies.target.center", "[0, 0] (2 numbers for 3)", [0.0, 0.0]),
        ("bodies.target.center", "[0, 0, 'x']", [0.0, 0.0, "x"]),
        ("impact.placement", "1 (number for a choice)", 1),
        ("impact.placement", "'Given' (wrong case)", "Given"),
        ("numerics.neighbor_style", "'cell'", "cell"),
        (AL + "table", "'Unobtainium'", "Unobtainium"),
        ("title", "5 (number for text)", 5),
        ("title", "['a'] (list for text)", ["a"]),
        ("impact", "'x' (string for a table)", "x"),
        ("numerics", "[1, 2] (list for a table)", [1, 2]),
        ("materials", "'Al' (string for a table)", "Al"),
        ("bodies.target", "3 (number for a body table)", 3),
        ("impact.projectile", "'ghost' (no such body)", "ghost"),
        ("impact.target", "'projectile' (same as the projectile)", "projectile"),
        ("bodies.target.material", "'steel' (no such material)", "steel")]:
    scene_case(KIND, f"{_path} = {_label}", small(**{_path: _v}), names=[_path.split(".")[-1]])

# ---------------------------------------------------------------------- missing or extra pieces
scene_case(KIND, "no [numerics] table", edited(BASE, drop=["numerics"]), names=["numerics"])
scene_case(KIND, "no numerics.duration", edited(BASE, drop=["numerics.duration"]),
           names=["duration"])
scene_case(KIND, "empty [materials]", small(materials={}), names=["materials"])
scene_case(KIND, "empty [bodies]", small(bodies={}), names=["bodies"])
scene_case(KIND, "no damping key (tau/tau_over_l0_vs/Q)",
           edited(BASE, drop=["materials.aluminium.tau_over_l0_vs"]), names=["tau"])
scene_case(KIND, "both tau and Q", small(**{AL + "Q": 5.0}), names=["tau", "Q"])
scene_case(KIND, "typo key densty", small(**{AL + "densty": 2700.0}), names=["densty"])
scene_case(KIND, "unknown key with newlines in its quoted name",
           small(**{"numerics.x\ny\nshell id": 1.0}), names=["unknown"])
scene_case(KIND, "unknown top-level key with newline", small(**{"a\nb": 1}), names=["unknown"])
scene_case(KIND, "500 unknown keys of 1000 characters",
           edited(BASE, {f"numerics.{'k' * 995}{i:05d}": 1 for i in range(500)}),
           names=["unknown"])
scene_case(KIND, "projectile with a velocity", small(**{"bodies.projectile.velocity": [1.0, 0, 0]}),
           names=["velocity"])
scene_case(KIND, "a third body overlapping the target (same centre)",
           edited(BASE, {"bodies.extra": {"material": "aluminium", "elements": [1, 1, 1],
                                          "center": [0.0, 0.0, 0.0]}}),
           names=["overlap", "center"])
scene_case(KIND, "direct material without k",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "l0": 0.02, "r0": 0.009,
                                                 "lbar": 0.02032, "tau": 0.0, "eta": 0.2}}),
           names=["k"])
scene_case(KIND, "direct material with r0 > l0/2",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "k": 3.375e8, "l0": 0.02, "r0": 0.011,
                                                 "lbar": 0.02032, "tau": 0.0, "eta": 0.2}}),
           names=["r0"])
scene_case(KIND, "direct material, valid (run)",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "k": 3.375e8, "l0": 0.02, "r0": 0.009,
                                                 "lbar": 0.02032, "tau": 1.6e-4, "eta": 0.2}}),
           command="run")
scene_case(KIND, "user dt beyond the contact limit", small(**{"numerics.dt": 1e-6}), names=["dt"])


def _false_energy_rise(ctx):
    def check(res):
        m = re.search(r"total energy (\S+) J is above its initial value (\S+) J", res.out)
        if m and abs(float(m.group(2))) < 1e-15:
            return ("unclear error", f"a body at rest stopped for an 'energy rise' from E0 = "
                    f"{m.group(2)} J (round-off), blamed on the time step")
        return None
    return check


scene_case(KIND, "no [impact]: one body at rest (run)",
           edited(BASE, {"bodies": {"target": BASE["bodies"]["target"]}}, drop=["impact"]),
           command="run", err=_false_energy_rise)
scene_case(KIND, "one-element projectile on a one-element target (run)",
           small(**{"bodies.target.elements": [1, 1, 1], "bodies.projectile.elements": [1, 1, 1],
                    "bodies.target.flaws": 0.0}), command="run")
scene_case(KIND, "flaws = 0.999 (run)", small(**{"bodies.target.flaws": 0.999}), command="run")
scene_case(KIND, "elevation 90 deg, azimuth -180 (run)",
           small(**{"impact.elevation_deg": 90.0, "impact.azimuth_deg": -180.0}), command="run")
scene_case(KIND, "the paper scene, generate only", PAPER_SCENE)

# ---------------------------------------------------------------------- files that are not scenes
scene_case(KIND, "scene with non-UTF-8 bytes (Latin-1 title)",
           toml_text(small(title="XX")).encode().replace(b"XX", "caf\u00e9".encode("latin-1")),
           names=["UTF-8"])
scene_case(KIND, "scene that is binary garbage", bytes((i * 37 + 11) % 256 for i in range(4096)),
           names=["UTF-8", "TOML"])
scene_case(KIND, "scene that is UTF-8 text but not TOML", "just some text\nnot = = toml\n",
           names=["TOML"])
scene_case(KIND, "empty scene file", "", names=["materials"])
scene_case(KIND, "scene with a UTF-8 BOM (as some editors save)",
           b"\xef\xbb\xbf" + toml_text(BASE).encode(), names=["BOM", "byte order mark"])
scene_case(KIND, "scene with CRLF line ends", toml_text(BASE).replace("\n", "\r\n"))
scene_case(KIND, "scene with a duplicate key", "title = \"again\"\n" + toml_text(BASE),
           names=["TOML"])
scene_case(KIND, "deeply nested arrays (100 000 levels)",
           "title = " + "[" * 100000 + "]" * 100000 + "\n" + toml_text(BASE), names=["TOML", "nested"])
scene_case(KIND, "deeply nested inline tables (5 000 levels)",
           "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n" + toml_text(BASE),
           names=["TOML", "nested", "unknown"])
scene_case(KIND, "a table header 10 000 keys deep",
           toml_text(BASE) + "[" + ".".join(["a"] * 10000) + "]\nb = 1\n", names=["unknown", "a"])
scene_case(KIND, "10 MB scene", toml_text(BASE) + ("# " + "x" * 98 + "\n") * 100000,
           names=["larger", "bytes"])
scene_case(KIND, "0.99 MB scene (comments, under the limit)",
           toml_text(BASE) + ("# " + "x" * 97 + "\n") * 9800)


@case(KIND, "scene file that does not exist")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.dir / "nope.toml", "--out", ctx.run_dir),
                  names=["nope.toml", "No such file"])


@case(KIND, "scene that is a directory")
def _(ctx):
    d = ctx.mkdir("scene.toml")
    return simple(ctx, ctx.wf("generate", d, "--out", ctx.run_dir), names=["directory", "scene"])


@case(KIND, "scene /dev/zero")
def _(ctx):
    return simple(ctx, ctx.wf("generate", "/dev/zero", "--out", ctx.run_dir),
                  names=["larger", "bytes", "UTF-8", "TOML", "regular file"])


@case(KIND, "scene is a named pipe with no writer (10 s)")
def _(ctx):
    fifo = ctx.dir / "scene.toml"
    os.mkfifo(fifo)
    ctx.settle()
    return simple(ctx, ctx.wf("generate", fifo, "--out", ctx.run_dir, timeout=10),
                  names=["pipe", "FIFO", "regular file"])


# ---------------------------------------------------------------------- command lines
for _np in ("0", "-1", "abc", "1.5", "5000", "10000000000000"):
    scene_case(KIND, f"--np {_np}", BASE, names=["--np"], command="run", extra=("--np", _np))
scene_case(KIND, "--np 3 on 2 cores (oversubscribed)", BASE, command="run", extra=("--np", "3"))
scene_case(KIND, "--np 8 on 2 cores (oversubscribed)", BASE, command="run", extra=("--np", "8"),
           timeout=90)
for _p in ("0", "nan", "-1"):
    scene_case(KIND, f"--progress {_p}", BASE, names=["--progress"], command="run",
               extra=("--progress", _p))
scene_case(KIND, "--max-elements 0", BASE, names=["--max-elements"], extra=("--max-elements", "0"))


@case(KIND, "no arguments at all")
def _(ctx):
    return simple(ctx, ctx.wf(), names=["command", "required"])


@case(KIND, "unknown subcommand 'start'")
def _(ctx):
    return simple(ctx, ctx.wf("start", "scene.toml"), names=["start", "choice"])


@case(KIND, "run without --out")
def _(ctx):
    return simple(ctx, ctx.wf("run", ctx.scene(BASE)), names=["--out"])


for _e in ("0", "nan", "abc", "-1e-5"):
    @case(KIND, f"resume --extend {_e}")
    def _(ctx, _e=_e):
        d = copy_fixture(ctx, "complete")
        return simple(ctx, ctx.wf("resume", d, "--extend", _e), names=["--extend"])


for _sf in ("0", "2", "abc"):
    @case(KIND, f"analysis --small-fraction {_sf}")
    def _(ctx, _sf=_sf):
        d = copy_fixture(ctx, "complete")
        return simple(ctx, ctx.an(d, "--small-fraction", _sf), names=["--small-fraction"])


# ---------------------------------------------------------------------- machines without what a run needs
def _env_case(name, env_changes, command="run", names=(), setup=None, want=None, data=BASE):
    """``command`` on ``data`` with the environment changed (``setup(ctx,
    env)`` -> env: a change that needs the sandbox)."""
    def fn(ctx):
        env = dict(ENV, **env_changes)
        if setup:
            env = setup(ctx, env)
        scene = ctx.scene(data)
        res = ctx.wf(command, scene, "--out", ctx.run_dir, *(["--no-analysis"] if command == "run"
                                                             else []), env=env)
        return simple(ctx, res, names=names, want=want, markers=False)
    add(KIND, name, fn)


def _fake_bin(ctx, name, script, mode=0o755):
    """A directory holding an executable ``name`` that runs ``script``."""
    b = ctx.mkdir("fakebin")
    p = b / name
    p.write_text(script)
    p.chmod(mode)
    ctx.settle()
    return b


def _driver(script, mode=0o755):
    """A setup: FRAGMENT_BUILD_DIR holding a fake ``lmp``."""
    return lambda ctx, env: dict(env, FRAGMENT_BUILD_DIR=str(_fake_bin(ctx, "lmp", script, mode)))


_env_case("mpirun missing (PATH without it)", {"PATH": "/nonexistent-bin"}, names=["mpirun"],
          want=(6,))
_env_case("mpirun missing, generate only", {"PATH": "/nonexistent-bin"}, command="generate")
_env_case("driver missing (FRAGMENT_BUILD_DIR=/nonexistent)", {"FRAGMENT_BUILD_DIR": "/nonexistent"},
          names=["driver", "lmp"], want=(6,))
_env_case("driver not executable", {}, names=["driver", "lmp"], want=(6,),
          setup=_driver("#!/bin/sh\nexit 0\n", 0o644))
_env_case("driver that fails at once (prints ERROR, exit 1)", {}, names=["ERROR", "fake"], want=(4,),
          setup=_driver("#!/bin/sh\necho 'ERROR: fake driver failure'\nexit 1\n"))
_env_case("driver that dies by SIGSEGV without a word", {}, names=["signal", "rank", "exit status"],
          want=(4,), setup=_driver("#!/bin/sh\nkill -SEGV $$\n"))
_env_case("driver that exits 0 without running", {},
          names=["finished", "failed", FINAL_RESTART, "exit"], setup=_driver("#!/bin/sh\nexit 0\n"))
_env_case("mpirun whose --version fails", {}, names=["mpirun"], want=(6,),
          setup=lambda ctx, env: dict(env, PATH=str(_fake_bin(ctx, "mpirun",
                                                              "#!/bin/sh\nexit 3\n")) + ":" + env["PATH"]))
_env_case("LC_ALL=C with a non-ASCII title", {"LC_ALL": "C", "LANG": "C"}, command="run",
          data=small(title="Aufprall \u00e4\u00f6\u00fc \u6e2c\u8a66"))


@case(KIND, "resume with mpirun missing")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.wf("resume", d, env=dict(ENV, PATH="/nonexistent-bin")),
                  names=["mpirun"], want=(6,))


# ---------------------------------------------------------------------- analysis inputs
@case(KIND, "analysis of a missing directory")
def _(ctx):
    return simple(ctx, ctx.an(ctx.dir / "nope"), names=["missing", "nope"], want=(2,))


@case(KIND, "analysis of a file instead of a directory")
def _(ctx):
    f = ctx.raw("file.txt", b"x\n")
    return simple(ctx, ctx.an(f), names=["not a directory", "is a file"])


def _truncate(path, fraction):
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(int(size * fraction))


for _name, _frac in [(ATOM_DUMP_FILE, 0.75), (BOND_DUMP_FILE, 0.75), (THERMO_FILE, 0.5),
                     (BREAKS_FILE, 0.5), (DATA_FILE, 0.5), (ATOM_DUMP_FILE, 0.0)]:
    @case(KIND, f"analysis of a complete run with {_name} truncated to {_frac:.0%}")
    def _(ctx, _name=_name, _frac=_frac):
        d = copy_fixture(ctx, "complete")
        _truncate(d / _name, _frac)
        ctx.settle()
        return simple(ctx, ctx.an(d), names=[_name, "step"], ok=ok_analysis(ctx, d))


@case(KIND, "analysis of a killed run with a truncated dump, --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    _truncate(d / ATOM_DUMP_FILE, 0.6)
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial", timeout=90), names=[ATOM_DUMP_FILE],
                  ok=ok_partial(ctx, d))


@case(KIND, "analysis with NaN coordinates in the last snapshot")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    lines = (d / ATOM_DUMP_FILE).read_text().splitlines(keepends=True)
    last = max(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    w = lines[last + 1].split()
    w[3] = "nan"
    lines[last + 1] = " ".join(w) + "\n"
    (d / ATOM_DUMP_FILE).write_text("".join(lines))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=[ATOM_DUMP_FILE, "nan", "NaN", "finite"],
                  ok=ok_analysis(ctx, d))


@case(KIND, "analysis with dump.atoms replaced by a directory")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / ATOM_DUMP_FILE).unlink()
    (d / ATOM_DUMP_FILE).mkdir()
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["is a directory", "not a file", "not a regular file"])


@case(KIND, "analysis with derived.json garbage")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / DERIVED_FILE).write_text("{\"bodies\": 5, \"materials\": []}")
    ctx.settle()
    return simple(ctx, ctx.an(d), names=[DERIVED_FILE], ok=ok_analysis(ctx, d))


@case(KIND, "analysis --pictures of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    res = ctx.an(d, "--pictures", timeout=90)

    def ok(r):
        c, n = ok_analysis(ctx, d)(r)
        missing = [x for x in ("snapshots.png", "impact.gif") if not (d / x).is_file()]
        return ("silently wrong", "missing: " + ", ".join(missing)) if missing and c == "correct run" \
            else (c, n)
    return simple(ctx, res, ok=ok)


@case(KIND, "analysis of run/ with a trailing slash")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(str(d) + "/"), ok=ok_analysis(ctx, d))


@case(KIND, "analysis of '.' from inside the run dir")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, run([PY, "-m", "analysis", "."], cwd=d, timeout=60,
                           env=dict(ENV, PYTHONPATH=str(REPO))), ok=ok_analysis(ctx, d))


@case(KIND, "two analyses of one run at once")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    a = start([PY, "-m", "analysis", d], ctx.dir, name="bga")
    b = start([PY, "-m", "analysis", d], ctx.dir, name="bgb")
    ra, rb = finish(a, 90), finish(b, 90)
    res = rb if ra.rc == 0 else ra
    res.cmd = [PY, "-m", "analysis", "run", "# twice at once"]
    leftovers = [p.name for p in d.rglob(".*.tmp")]

    def ok(r):
        if ra.rc != 0 or rb.rc != 0:
            return "silently wrong", "one of them failed"
        if leftovers:
            return "silently wrong", "temporary files left: " + ", ".join(leftovers)
        return ok_analysis(ctx, d)(r)
    row = simple(ctx, res, ok=ok, names=["lock", "another", "busy"])
    row["exit"] = f"{exit_text(ra)} / {exit_text(rb)}"
    return row


@case(KIND, "analysis with NaN energies in thermo.txt")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    lines = (d / THERMO_FILE).read_text().splitlines(keepends=True)
    for i, ln in enumerate(lines):
        if ln.strip() and not ln.startswith("#"):
            w = ln.split()
            w[2] = w[3] = "nan"
            lines[i] = " ".join(w) + "\n"
            break
    (d / THERMO_FILE).write_text("".join(lines))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["thermo", "energ", "nan", "NaN"], ok=ok_analysis(ctx, d))


@case(KIND, "analysis --partial where partial/ is a symlink to a directory outside")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    outside = ctx.mkdir("outside")
    (d / PARTIAL_DIR).symlink_to(outside)
    ctx.settle()
    res = ctx.an(d, "--partial", timeout=90)
    wrote = sorted(os.listdir(outside))

    def ok(r):
        if wrote:
            return "silently wrong", "wrote through the symlink outside the run dir: " + ", ".join(wrote[:4])
        return ok_partial(ctx, d)(r)
    return simple(ctx, res, names=[PARTIAL_DIR, "symlink", "link"], ok=ok)


@case(KIND, "analysis --partial where partial is a file")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    (d / PARTIAL_DIR).write_text("not a dir\n")
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial", timeout=90), names=[PARTIAL_DIR],
                  ok=ok_partial(ctx, d))
