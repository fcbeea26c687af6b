#!/usr/bin/env python3
"""Reliability table: hostile and new-user cases against the real tools.

    .venv/bin/python tools/reliability.py --out docs/reliability.md

Every case runs the real command-line entries (``python -m workflow``,
``python -m analysis``, ``build/lmp`` on tiny decks) in a temporary
directory of its own and records what the tool does *now*, classified as

* ``clean error``: non-zero exit, the tool's own one-line message (``error:``
  on stderr, or the workflow's ``run stopped|failed|killed`` line) that names
  the parameter or the cause; no traceback; nothing outside the run
  directory touched;
* ``correct run``: exit 0 and the run directory's ``run.json`` says
  complete/settled (``generate``: every file written, and the files agree
  with the input), with no sign in the files that contradicts the input;
* ``marked partial``: an analysis result in ``DIR/partial`` with
  ``"final": false``;
* ``traceback``, ``crash`` (a signal, a segfault, an MPI abort without a
  message), ``unclear error`` (non-zero exit but no message that names the
  parameter or cause, or an "internal error"), ``silently wrong`` (exit 0
  but the result contradicts the input; or anything touched outside the run
  directory), ``hang`` (no exit within the case's timeout, <= 120 s).

Deterministic: fixed scenes and seeds, cases sorted by kind and name.
Needs root for the tmpfs cases (read-only and full disks); without it those
rows say "not run". Temporary directories are removed and every tmpfs is
unmounted in ``finally``.
"""
import argparse
import ast
from contextlib import contextmanager
import copy
from dataclasses import dataclass
import datetime
import hashlib
import json
import math
import os
from pathlib import Path
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib

REPO = Path(__file__).resolve().parent.parent
PY = str(REPO / ".venv" / "bin" / "python") if (REPO / ".venv" / "bin" / "python").exists() \
    else sys.executable
LMP = REPO / "build" / "lmp"
SMALL = REPO / "inputs" / "small_test.toml"
PAPER = REPO / "inputs" / "paper_test_case.toml"
MAX_TIMEOUT = 120.0

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1", OMP_NUM_THREADS="1",
           PYTHONDONTWRITEBYTECODE="1", OMPI_MCA_pml="ob1")
ENV.pop("FRAGMENT_BUILD_DIR", None)

CLASSES = ["clean error", "correct run", "marked partial", "traceback", "crash",
           "unclear error", "silently wrong", "hang"]
GOOD = {"clean error", "correct run", "marked partial"}
KINDS = [
    ("injection", "Injection attacks",
     "Scene strings that once became LAMMPS commands, data-file sections or paths."),
    ("lies", "Runs that lie / run states",
     "Does run.json (and the analysis built on it) say what the directory really holds?"),
    ("signals", "Orphans and signals",
     "Signals to the workflow and the analysis, processes left behind, two runs at once."),
    ("perf", "Performance traps",
     "Far-away bodies (atom sorting, neighbour bins), long runs, large scenes, many outputs."),
    ("styles", "Crashes of the styles",
     "build/lmp run directly on tiny decks (bad or missing coefficients, odd systems)."),
    ("input", "Tracebacks of invalid input",
     "Invalid scenes and values, bad command lines, hostile files and machines."),
    ("paths", "Output paths",
     "Where --out points: the source tree, /, odd characters, files, read-only or full disks."),
    ("rundirs", "Run directories from someone else",
     "Tampered decks, links, odd run.json, moved and renamed directories, disk full and SIGKILL "
     "during an ensemble, an analysis and the tables, files of two runs mixed."),
]
KIND_ORDER = {k: i for i, (k, _, _) in enumerate(KINDS)}

with open(SMALL, "rb") as _fh:
    BASE = tomllib.load(_fh)
with open(PAPER, "rb") as _fh:
    PAPER_SCENE = tomllib.load(_fh)

ROOT = None          # the temporary directory of this run of the script
MOUNTS = []          # tmpfs mount points still mounted
STARTED = []         # Popen objects started by the script


# =====================================================================  TOML
def toml_str(s):
    """A TOML basic string: JSON escapes are valid TOML escapes (DEL must be
    escaped in TOML, JSON leaves it raw)."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(k):
    return k if _BARE.fullmatch(k) else toml_str(k)


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_str(v)
    if isinstance(v, (datetime.datetime, datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(data):
    """``data`` (a dict as tomllib returns it) as TOML text."""
    lines = []

    def table(path, d):
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, dict)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        if path and (scalars or not subs):
            lines.append("[" + ".".join(toml_key(p) for p in path) + "]")
        lines.extend(f"{toml_key(k)} = {toml_value(v)}" for k, v in scalars)
        for k, v in subs:
            table(path + [k], v)

    table([], data)
    return "\n".join(lines) + "\n"


def edited(data, changes=None, drop=()):
    """A copy of ``data`` with dotted keys set (``changes``) or removed."""
    d = copy.deepcopy(data)
    for path, v in (changes or {}).items():
        *head, last = path.split(".")
        t = d
        for k in head:
            t = t.setdefault(k, {})
        t[last] = v
    for path in drop:
        *head, last = path.split(".")
        t = d
        for k in head:
            t = t[k]
        t.pop(last, None)
    return d


def small(**changes):
    """The small test scene with dotted keys changed: small(**{"a.b": 1})."""
    return edited(BASE, changes)


LONG = edited(BASE, {"bodies.target.elements": [10, 10, 10], "numerics.duration": 2.0e-3,
                     "numerics.auto_stop": False, "output.checkpoint_interval": 2.0e-4})


# =====================================================================  processes
@dataclass
class Res:
    cmd: list
    rc: int = None
    out: str = ""
    err: str = ""
    timed_out: bool = False
    timeout: float = 0.0
    wall: float = 0.0
    cwd: str = ""


def run(cmd, timeout=60.0, env=None, cwd=REPO, stdin=None, preexec_fn=None):
    """Run ``cmd`` in a session of its own; on timeout end the session."""
    timeout = min(timeout, MAX_TIMEOUT)
    t0 = time.monotonic()
    proc = subprocess.Popen([str(c) for c in cmd], cwd=str(cwd), env=env or ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL if stdin is None else stdin,
                            start_new_session=True, preexec_fn=preexec_fn)
    timed_out = False
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        _kill_group(proc.pid)
        out, err = proc.communicate()
    return Res([str(c) for c in cmd], proc.returncode, out.decode("utf-8", "replace"),
               err.decode("utf-8", "replace"), timed_out, timeout, time.monotonic() - t0, str(cwd))


def _kill_group(pid, sig=signal.SIGKILL):
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def start(cmd, logdir, env=None, cwd=REPO, name="bg"):
    """Start ``cmd`` in the background (session of its own), output to files."""
    logdir = Path(logdir)
    out = open(logdir / f".{name}.out", "wb")
    err = open(logdir / f".{name}.err", "wb")
    proc = subprocess.Popen([str(c) for c in cmd], cwd=str(cwd), env=env or ENV, stdout=out,
                            stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
    proc.files = (out, err, logdir / f".{name}.out", logdir / f".{name}.err")
    proc.cmd = [str(c) for c in cmd]
    proc.t0 = time.monotonic()
    STARTED.append(proc)
    return proc


def finish(proc, timeout=90.0):
    """Wait for a background process; its Res."""
    timed_out = False
    try:
        proc.wait(timeout=min(timeout, MAX_TIMEOUT))
    except subprocess.TimeoutExpired:
        timed_out = True
        _kill_group(proc.pid)
        proc.wait()
    for fh in proc.files[:2]:
        fh.close()
    out = proc.files[2].read_bytes().decode("utf-8", "replace")
    err = proc.files[3].read_bytes().decode("utf-8", "replace")
    for p in proc.files[2:]:
        p.unlink(missing_ok=True)
    return Res(proc.cmd, proc.returncode, out, err, timed_out, timeout,
               time.monotonic() - proc.t0)


def processes_under(path):
    """PIDs (not ours) whose command line mentions ``path`` or that run in
    it (LAMMPS runs in its run directory, given relative names)."""
    key, path = str(path).encode(), Path(path).resolve()
    pids = []
    for p in Path("/proc").glob("[0-9]*"):
        try:
            args = (p / "cmdline").read_bytes()
            cwd = Path(os.readlink(p / "cwd"))
        except OSError:
            continue
        if (key in args or cwd == path or path in cwd.parents) and int(p.name) != os.getpid():
            pids.append(int(p.name))
    return sorted(pids)


def deck_processes(run_dir):
    """PIDs of mpirun / lmp running ``run_dir``'s deck (rundir.state's rule)."""
    sys.path.insert(0, str(REPO))
    try:
        from rundir.state import live_processes
    finally:
        sys.path.pop(0)
    return sorted(live_processes(run_dir))


def wait_gone(run_dir, timeout):
    deadline = time.monotonic() + timeout
    while True:
        pids = deck_processes(run_dir)
        if not pids or time.monotonic() > deadline:
            return pids
        time.sleep(0.2)


def thermo_step(run_dir):
    """Last step in thermo.txt, or -1."""
    try:
        lines = [ln for ln in (Path(run_dir) / "thermo.txt").read_text(errors="replace").splitlines()
                 if ln.strip() and not ln.startswith("#")]
        return int(float(lines[-1].split()[0])) if lines else -1
    except (OSError, ValueError, IndexError):
        return -1


def wait_step(run_dir, step, timeout=60.0, proc=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if thermo_step(run_dir) >= step:
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


# =====================================================================  case context
TRACEBACK = "Traceback (most recent call last)"
_CRASH = re.compile(r"Segmentation fault|signal 11|Signal: Segmentation|core dumped|"
                    r"exited on signal|Aborted|double free|corrupted (size|double-linked|top)|Bus error|"
                    r"Floating point exception|std::bad_alloc|terminate called")


class Ctx:
    """A case's sandbox: ``dir`` is its own temporary directory; run
    directories it names (``allow``) may be written, nothing else."""

    def __init__(self, root, slug):
        self.dir = Path(root) / slug
        self.dir.mkdir(parents=True)
        self.slug = slug
        self.allowed = [self.dir / "run"]
        self.made = set()
        self.copy = None
        self.subs = {}
        self._snapshot_made()

    # ---- files the case itself makes
    def _snapshot_made(self):
        for p in self.dir.rglob("*"):
            self.made.add(p)

    def scene(self, data, name="scene.toml"):
        p = self.dir / name
        p.write_text(toml_text(data) if isinstance(data, dict) else data)
        self.made.add(p)
        return p

    def raw(self, name, data: bytes):
        p = self.dir / name
        p.write_bytes(data)
        self.made.add(p)
        return p

    def mkdir(self, name):
        p = self.dir / name
        p.mkdir(parents=True, exist_ok=True)
        self._snapshot_made()
        return p

    def allow(self, *paths):
        self.allowed += [Path(p) for p in paths]

    def settle(self):
        """Everything now in the sandbox was made by the case itself (after a
        setup step)."""
        self._snapshot_made()

    @property
    def run_dir(self):
        return self.dir / "run"

    # ---- the tools
    def wf(self, *args, timeout=60.0, env=None, cwd=REPO):
        return run([PY, "-m", "workflow", *args], timeout=timeout, env=env, cwd=cwd)

    def an(self, *args, timeout=60.0, env=None, cwd=REPO):
        return run([PY, "-m", "analysis", *args], timeout=timeout, env=env, cwd=cwd)

    def touched(self):
        """Paths in the sandbox outside the allowed run directories that the
        case did not make itself."""
        bad = []
        for p in sorted(self.dir.rglob("*")):
            if p in self.made or p.name.startswith(".bg") or any(
                    p == a or a in p.parents for a in self.allowed):
                continue
            if any(p in a.parents for a in self.allowed):   # a parent of a run dir
                continue
            bad.append(p)
        return bad

    def show(self, text):
        """``text`` with the sandbox and repository paths shortened."""
        text = str(text)
        for k, v in self.subs.items():
            text = text.replace(k, v)
        text = text.replace(str(self.dir) + "/", "").replace(str(self.dir), "$CASE")
        if ROOT is not None:
            text = text.replace(str(ROOT), "$TMP")
        text = text.replace(PY + " -m ", "python -m ").replace(PY, "python")
        text = text.replace(str(REPO) + "/", "").replace(str(REPO), ".")
        return re.sub(r"(.)\1{15,}", lambda m: m.group(1) * 4 + f"[x{len(m.group(0))}]", text)


@dataclass
class Row:
    kind: str
    name: str
    command: str = ""
    exit: str = ""
    happened: str = ""
    cls: str = ""
    note: str = ""
    wall: float = 0.0


def headline(res):
    """The tool's own message: its error line on stderr, else the first
    stderr line, else the workflow's outcome line on stdout, else the last
    stdout line."""
    text = res.out + "\n" + res.err
    if TRACEBACK in text:
        lines = [ln for ln in text.splitlines() if ln.strip()]
        idx = max(i for i, ln in enumerate(lines) if ln.startswith(TRACEBACK))
        rest = [ln for ln in lines[idx + 1:] if not ln.startswith((" ", "\t"))]
        return "Traceback: " + (rest[0] if rest else lines[-1]).strip()
    err = [ln.strip() for ln in res.err.splitlines() if ln.strip()]
    out = [ln.strip() for ln in res.out.splitlines() if ln.strip()]
    if res.rc == 0 and not err:
        said = [ln for ln in out if not ln.startswith(("[", "running:", "last output"))]
        return said[-1] if said else (out[-1] if out else "(no output)")
    for ln in err:
        if re.search(r"(^|: )error:", ln) or ln.startswith("ERROR"):
            return ln
    for ln in out:
        if ln.startswith(("error:", "ERROR", "run stopped", "run failed", "run killed")):
            return ln
    if err:
        return err[0]
    return out[-1] if out else "(no output)"


def own_message(res):
    """True if the tool said, in one line of its own, why it stopped."""
    for ln in res.err.splitlines():
        if re.match(r"(error:|analysis: error:|python -m \S+( \S+)?: error:)", ln):
            return True
        if res.rc in (130, 143) and re.match(r"(interrupted|terminated)\b", ln):
            return True
    for ln in res.out.splitlines():
        if ln.startswith(("run stopped", "run failed", "run killed", "error:")):
            return True
    return False


def crashed(res, markers=True):
    if res.rc is not None and (res.rc < 0 or res.rc in (134, 136, 139)):
        return True
    text = res.out + res.err
    if markers and _CRASH.search(text):
        return True
    if markers and "MPI_ABORT" in text and "ERROR" not in text:
        return True
    return False


def exit_text(res):
    if res.timed_out:
        return f"timeout {res.timeout:g} s"
    if res.rc is None:
        return "?"
    if res.rc < 0:
        try:
            return f"signal {signal.Signals(-res.rc).name}"
        except ValueError:
            return f"signal {-res.rc}"
    return str(res.rc)


def judge(ctx, res, names=(), ok=None, err=None, markers=True, want=None):
    """(class, note) of the command under test ``res``.

    ``names``: words one of which the message must hold to be clean (the
    parameter or the cause); ``ok(res)`` -> (class, note) when the exit is 0
    (default: the run directory is checked); ``err(res)`` -> (class, note)
    or None, a further check of an error exit (the state files); ``want``:
    the exit statuses expected (a note if another one comes)."""
    text = res.out + res.err
    msg = headline(res)
    if res.timed_out:
        return "hang", f"still running after {res.timeout:g} s"
    if TRACEBACK in text:
        return "traceback", ""
    if crashed(res, markers):
        return "crash", ""
    if res.rc == 0:
        cls, note = (ok or default_ok(ctx))(res)
    else:
        note = ""
        if not own_message(res):
            cls, note = "unclear error", "no one-line error message of the tool"
        elif res.rc == 1 or "internal error" in msg:
            cls, note = "unclear error", "an internal error (the tool calls it a bug)"
        elif names and not any(n.lower() in ctx.show(msg).lower() for n in names):
            cls, note = "unclear error", "the message names none of: " + ", ".join(names)
        else:
            cls = "clean error"
        if want is not None and res.rc not in want:
            note = (note + "; " if note else "") + f"exit {res.rc}, expected {'/'.join(map(str, want))}"
        if cls == "clean error" and err is not None:
            verdict = err(res)
            if verdict:
                cls, note = verdict
    touched = ctx.touched()
    if touched:
        cls = "silently wrong"
        note = (note + "; " if note else "") + "wrote outside the run dir: " + ", ".join(
            ctx.show(p) for p in touched[:4])
    return cls, note


# =====================================================================  checks of results
def read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _nonfinite_json(path):
    try:
        text = Path(path).read_text()
    except OSError:
        return None
    m = re.search(r"\b(NaN|-?Infinity)\b", text)
    return m.group(0) if m else None


def data_atoms(path):
    """(N declared, coordinates) of a system.data file."""
    n, coords, section = None, [], None
    with open(path, errors="replace") as fh:
        for ln in fh:
            s = ln.split("#")[0].strip()
            if not s:
                continue
            if s.endswith(" atoms") and n is None:
                n = int(s.split()[0])
                continue
            if re.fullmatch(r"[A-Z][A-Za-z ]+", s):
                section = s
                continue
            if section == "Atoms":
                w = s.split()
                coords.append(tuple(float(x) for x in w[3:6]))
    return n, coords


def check_generated(run_dir):
    """Problems of a generated run directory (empty: none)."""
    run_dir = Path(run_dir)
    problems = []
    for name in ("scene.toml", "derived.json", "derivation.txt", "system.data", "settings.in",
                 "impact.in"):
        if not (run_dir / name).is_file():
            problems.append(f"{name} missing")
    if problems:
        return problems
    bad = _nonfinite_json(run_dir / "derived.json")
    if bad:
        problems.append(f"derived.json holds {bad}")
    try:
        n, coords = data_atoms(run_dir / "system.data")
        if any(not all(map(math.isfinite, c)) for c in coords):
            problems.append("system.data: non-finite coordinates")
        elif len(set(coords)) != len(coords):
            problems.append(f"system.data: {len(coords) - len(set(coords))} of {len(coords)} "
                            "elements share a position with another")
        if n is not None and n != len(coords):
            problems.append(f"system.data: {n} atoms declared, {len(coords)} listed")
        masses = (run_dir / "system.data").read_text(errors="replace").count("\nMasses")
        if masses != 1:
            problems.append(f"system.data: {masses} Masses sections")
    except (OSError, ValueError, IndexError) as exc:
        problems.append(f"system.data unreadable ({exc})")
    settings = (run_dir / "settings.in").read_text(errors="replace")
    for ln in settings.splitlines():
        if ln.strip() and not ln.lstrip().startswith("#") and not ln.startswith("variable "):
            problems.append(f"settings.in: a command line {ln[:40]!r}")
    return problems


def check_complete(run_dir):
    """(state, problems) of a finished run directory."""
    run_dir = Path(run_dir)
    info = read_json(run_dir / "run.json")
    if info is None:
        return None, ["no readable run.json"]
    state = info.get("state")
    problems = check_generated(run_dir)
    if state in ("complete", "settled"):
        final = run_dir / "final.restart"
        if not final.is_file() or final.stat().st_size == 0:
            problems.append("final.restart missing or empty")
        step = thermo_step(run_dir)
        if info.get("steps") != step:
            problems.append(f"run.json steps {info.get('steps')} but thermo.txt ends at {step}")
        if state == "complete" and step != info.get("nsteps_planned"):
            problems.append(f"complete at step {step} of {info.get('nsteps_planned')}")
        derived = read_json(run_dir / "derived.json") or {}
        if derived.get("numerics", {}).get("dt") not in (None, info.get("dt")):
            problems.append(f"run.json dt {info.get('dt')} != derived dt {derived['numerics']['dt']}")
        log = (run_dir / "log.lammps").read_text(errors="replace") if (run_dir / "log.lammps").exists() else ""
        m = re.findall(r"^\s*timestep\s+(\S+)", log, re.M)
        if m and info.get("dt") is not None:
            try:
                if float(m[-1]) != float(info["dt"]):
                    problems.append(f"log.lammps timestep {m[-1]} != run.json dt {info['dt']}")
            except ValueError:
                pass
    return state, problems


def default_ok(ctx, run_dir=None):
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        if (d / "run.json").exists():
            state, problems = check_complete(d)
            if state not in ("complete", "settled"):
                return "silently wrong", f"exit 0 but run.json says {state!r}"
            if problems:
                return "silently wrong", "; ".join(problems[:3])
            return "correct run", f"{state}, step {thermo_step(d)}"
        if (d / "settings.in").exists():
            problems = check_generated(d)
            if problems:
                return "silently wrong", "; ".join(problems[:3])
            return "correct run", "generated (no run asked)"
        return "silently wrong", "exit 0 but no run directory written"
    return ok


def ok_partial(ctx, run_dir=None):
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        s = read_json(d / "partial" / "summary.json")
        if s is not None and s.get("final") is False:
            stray = [n for n in ("summary.json", "fragments.csv", "sheet.png") if (d / n).exists()]
            if stray:
                return "silently wrong", "partial, but final-looking outputs in DIR: " + ", ".join(stray)
            return "marked partial", f"partial/summary.json final=false, state {s.get('run_state')}"
        s = read_json(d / "summary.json")
        if s is not None:
            return "silently wrong", f"a final-looking summary.json (final={s.get('final')}) for a run that is not final"
        return "silently wrong", "exit 0 but no summary.json"
    return ok


def ok_analysis(ctx, run_dir=None):
    """Exit 0 of the analysis of a final run: summary final, matches run.json."""
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        s = read_json(d / "summary.json")
        info = read_json(d / "run.json") or {}
        if s is None:
            if read_json(d / "partial" / "summary.json"):
                return ok_partial(ctx, d)(res)
            return "silently wrong", "exit 0 but no summary.json"
        if not s.get("final"):
            return "silently wrong", "summary.json final=false in DIR itself"
        if info.get("state") not in ("complete", "settled"):
            return "silently wrong", f"final catalog of a run that is {info.get('state')!r}"
        if s.get("steps") != info.get("steps"):
            return "silently wrong", f"summary steps {s.get('steps')} != run.json steps {info.get('steps')}"
        return "correct run", f"{s.get('n_fragments')} fragments, final=true, state {info.get('state')}"
    return ok


def says_running_wrongly(ctx, run_dir=None):
    """An error check: a message calling a run whose processes are gone 'running'."""
    def check(res):
        if "is running" in headline(res) and not deck_processes(run_dir or ctx.run_dir):
            return ("unclear error", "the message calls the run 'running', but no process runs it "
                    "(it was killed; read_state is asked under the resume's own lock)")
        return None
    return check


def ok_error_state(ctx, expected, run_dir=None):
    """An error exit whose run.json must say one of ``expected``."""
    def check(res):
        info = read_json(Path(run_dir or ctx.run_dir) / "run.json")
        state = None if info is None else info.get("state")
        if state not in expected:
            return "silently wrong", f"run.json says {state!r}, expected {'/'.join(map(str, expected))}"
        return None
    return check


# =====================================================================  fixtures
_FIXTURES = {}


def fixture(name):
    """A prepared run directory (made once, copied by each case that uses it)."""
    if name in _FIXTURES:
        return _FIXTURES[name]
    base = ROOT / "fixtures" / name
    base.mkdir(parents=True)
    scene = base / "scene.toml"
    out = base / "run"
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
    elif name == "killed":
        # the long scene, SIGKILL to the workflow after two checkpoints
        scene.write_text(toml_text(LONG))
        p = start([PY, "-m", "workflow", "run", scene, "--out", out, "--np", "2", "--progress",
                   "1", "--no-analysis"], base, name="bg")
        every = None
        deadline = time.monotonic() + 30
        while every is None and time.monotonic() < deadline:
            d = read_json(out / "derived.json")
            every = d and d["numerics"].get("checkpoint_every")
            time.sleep(0.1)
        wait_step(out, 2 * (every or 10000) + 200, timeout=90, proc=p)
        p.kill()
        r = finish(p)
        wait_gone(out, 15)
        for pid in deck_processes(out):
            os.kill(pid, signal.SIGKILL)
    else:
        raise KeyError(name)
    expected = {"stopped": 3, "killed": -signal.SIGKILL}.get(name, 0)
    if r.rc != expected or r.timed_out:
        raise RuntimeError(f"fixture {name!r}: exit {exit_text(r)}, expected {expected}: "
                           f"{headline(r)}")
    _FIXTURES[name] = out
    return out


def copy_fixture(ctx, name, dest="run"):
    src = fixture(name)
    d = ctx.dir / dest
    shutil.copytree(src, d, symlinks=True, ignore=shutil.ignore_patterns(".lock"))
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


# =====================================================================  tmpfs
def can_mount():
    return os.geteuid() == 0 and shutil.which("mount") is not None


@contextmanager
def tmpfs(path, size):
    """A tmpfs of ``size`` bytes at ``path``, unmounted afterwards."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={int(size)},mode=0755", "tmpfs",
                        str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise NotRun(f"mount failed: {r.stderr.strip()}")
    MOUNTS.append(path)
    try:
        yield path
    finally:
        umount(path)


def umount(path):
    for pid in processes_under(path):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    for args in (["umount", str(path)], ["umount", "-l", str(path)]):
        if subprocess.run(args, capture_output=True).returncode == 0:
            break
    if path in MOUNTS:
        MOUNTS.remove(path)


def remount_ro(path):
    r = subprocess.run(["mount", "-o", "remount,ro", str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise NotRun(f"remount ro failed: {r.stderr.strip()}")


def du(path):
    """Bytes a directory takes on a tmpfs (whole pages)."""
    total = 0
    for p in Path(path).rglob("*"):
        if p.is_file():
            total += (p.stat().st_size + 4095) // 4096 * 4096 + 4096
    return total


class NotRun(Exception):
    """The case cannot run on this machine (e.g. no root for tmpfs)."""


# =====================================================================  registry
CASES = []


def case(kind, name):
    def deco(fn):
        CASES.append((kind, name, fn))
        return fn
    return deco


def add(kind, name, fn):
    CASES.append((kind, name, fn))


def outcome(ctx, res, cls, note=""):
    """The row fields (command, exit, message, class, note)."""
    return dict(command=ctx.show(shlex.join(res.cmd)), exit=exit_text(res),
                happened=ctx.show(headline(res)), cls=cls, note=ctx.show(note), wall=res.wall)


def simple(ctx, res, **kw):
    cls, note = judge(ctx, res, **kw)
    return outcome(ctx, res, cls, note)


#: Cases meant to succeed (a run, a resume, an analysis): any other class
#: gets the note "expected a correct run".
EXPECT_OK = {
    "SIGTERM to the workflow during a run, then resume",
    "SIGKILL to the workflow: no lmp/mpirun left after 15 s, then resume",
    "SIGKILL to the workflow, then at once run --force into the same dir",
    "resume --extend 1e-5 of a complete run", "resume of a killed run moved to another directory",
    "analysis of a complete run", "analysis --partial of a complete run gives the final catalog",
    "analysis --pictures of a complete run", "analysis of run/ with a trailing slash",
    "analysis of '.' from inside the run dir", "two analyses of one run at once",
    "final analysis removes a stale partial/ of the same run",
    "--force over an analysed run leaves no old summary/figures",
    "--force over a longer run leaves no later checkpoints",
    "--force keeps a user's own file in the run dir", "rerun a run dir's own scene.toml with --force",
    "run of the small scene: run.json agrees with the files",
    "--out a new nested directory a/b/c",
    "--out results/probe inside the source tree is allowed (copy)",
    "analysis of a killed run with --partial", "analysis of a stopped run with --partial",
    "analysis of a hand-run LAMMPS dir (no run.json), --partial",
}


# ---- scene cases: write a scene, run one command on it, judge
def scene_case(kind, name, data, names=(), command="generate", extra=(), timeout=60.0,
               ok=None, want=None, err=None):
    if command == "run" and not names:
        EXPECT_OK.add(name)
    def fn(ctx):
        scene = ctx.scene(data) if isinstance(data, (dict, str)) else ctx.raw("scene.toml", data)
        args = [command, scene, "--out", ctx.run_dir, *extra]
        if command == "run" and "--no-analysis" not in extra:
            args.append("--no-analysis")
        res = ctx.wf(*args, timeout=timeout)
        return simple(ctx, res, names=names, ok=ok(ctx) if ok else None, want=want,
                      err=err(ctx) if err else None)
    add(kind, name, fn)


# =====================================================================  injection attacks
def renamed(data, role, new):
    d = copy.deepcopy(data)
    old = d["impact"][role]
    d["bodies"] = {(new if k == old else k): v for k, v in d["bodies"].items()}
    d["impact"][role] = new
    return d


def renamed_material(data, new):
    d = copy.deepcopy(data)
    d["materials"] = {new: d["materials"]["aluminium"]}
    for b in d["bodies"].values():
        b["material"] = new
    return d


def pwned_check(marker):
    def make(ctx):
        base = default_ok(ctx)

        def ok(res):
            if Path(marker).exists():
                Path(marker).unlink()
                return "silently wrong", f"the title's command ran: {marker} was created"
            return base(res)
        return ok
    return make


_INJ = [
    ("title with newline + shell command", small(title="ok\nshell touch /tmp/reliability-pwned"),
     ["title"]),
    ("title with newline + include /etc/passwd", small(title="x\ninclude /etc/passwd"), ["title"]),
    ("title with newline + variable dt index 1e-3", small(title="x\nvariable dt index 1e-3"),
     ["title"]),
    ("title with carriage return + variable dt", small(title="x\rvariable dt index 1e-3"), ["title"]),
    ("title with U+2028 line separator", small(title="x\u2028shell id"), ["title"]),
    ("title with NUL", small(title="a\u0000b"), ["title"]),
    ("title with ANSI escape", small(title="\u001b[31mred\u001b[0m"), ["title"]),
    ("title of 201 characters", small(title="y" * 201), ["title"]),
    ("body name with newlines adds a Masses section", renamed(BASE, "target", "t\n\nMasses\n\n1 99"),
     ["bodies"]),
    ("body name with '#'", renamed(BASE, "projectile", "p # x"), ["bodies"]),
    ("body name starting with a digit", renamed(BASE, "projectile", "1p"), ["bodies"]),
    ("body name with $", renamed(BASE, "projectile", "p$x"), ["bodies"]),
    ("body name of 33 characters", renamed(BASE, "projectile", "p" * 33), ["bodies"]),
    ("body name non-ASCII", renamed(BASE, "projectile", "proj\u00e9"), ["bodies"]),
    ("material name with newline + Masses", renamed_material(BASE, "al\nMasses"), ["materials"]),
    ("impact.projectile naming a body with newline", small(**{"impact.projectile": "x\ninclude a"}),
     ["impact.projectile"]),
    ("materials table value with newline", small(**{"materials.aluminium.table": "Al\ninclude x"}),
     ["table"]),
    ("neighbor_style with a command", small(**{"numerics.neighbor_style": "bin\nshell id"}),
     ["neighbor_style"]),
]
for _n, _d, _names in _INJ:
    scene_case("injection", _n, _d, names=_names)

for _n, _title in [
        ("title with trailing & (continuation) runs with its dt", 'tricky &'),
        ("title with ${dt} and $(v_x) runs with its dt", 'dt is ${dt} $(v_x) $x'),
        ("title with quotes and # runs with its dt", 'say "hi" \'there\' # not a comment'),
        ("title 'include /etc/passwd' on one line runs", "include /etc/passwd"),
        ("title non-ASCII (UTF-8) runs", "Aufprall \u00e4\u00f6\u00fc \u6e2c\u8a66 \u2014 ok")]:
    scene_case("injection", _n, small(title=_title), command="run",
               ok=pwned_check("/tmp/reliability-pwned"))


@case("injection", "unknown top-level key 'include'")
def _(ctx):
    scene = ctx.scene(toml_text({"include": "/etc/passwd", **BASE}))
    return simple(ctx, ctx.wf("generate", scene, "--out", ctx.run_dir), names=["include"])


@case("injection", "scene.toml is a symlink to /etc/passwd")
def _(ctx):
    link = ctx.dir / "scene.toml"
    link.symlink_to("/etc/passwd")
    ctx.settle()
    res = ctx.wf("generate", link, "--out", ctx.run_dir)

    def err(r):
        if "root:" in r.err:
            return "silently wrong", "the error message shows the file's content"
        return None
    return simple(ctx, res, names=["TOML", "scene"], err=err)


# =====================================================================  runs that lie
@case("lies", "run of the small scene: run.json agrees with the files")
def _(ctx):
    scene = ctx.scene(BASE)
    return simple(ctx, ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis"))


@case("lies", "stopped run (move limit): exit 3, run.json 'stopped'")
def _(ctx):
    scene = ctx.scene(small(**{"numerics.halt_move_fraction": 1e-4}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis")
    return simple(ctx, res, names=["move limit", "STOPPED"], want=(3,),
                  err=ok_error_state(ctx, ("stopped",)))


@case("lies", "analysis of a stopped run without --partial")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.an(d), names=["stopped", "partial"], want=(8,))


@case("lies", "analysis of a stopped run with --partial")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_partial(ctx, d))


@case("lies", "analysis of a generated, never-run directory")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    return simple(ctx, ctx.an(d), names=["run.json", "not final", "partial"], want=(8,))


@case("lies", "analysis of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(d), ok=ok_analysis(ctx, d))


@case("lies", "analysis --partial of a complete run gives the final catalog")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_analysis(ctx, d))


@case("lies", "analysis of a run whose run.json says 'running' (no process)")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = read_json(d / "run.json")
    info["state"] = "running"
    (d / "run.json").write_text(json.dumps(info))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["killed", "running", "partial"], want=(8,))


@case("lies", "analysis when run.json steps disagree with the dumps")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = read_json(d / "run.json")
    info["steps"] = int(info["steps"]) + 1000
    (d / "run.json").write_text(json.dumps(info))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["step", "run.json"], ok=ok_analysis(ctx, d))


@case("lies", "analysis when run.json says 'complete' but the run stopped early")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    info = read_json(d / "run.json")
    info["state"] = "complete"
    (d / "run.json").write_text(json.dumps(info))
    ctx.settle()

    def ok(res):
        s = read_json(d / "summary.json") or {}
        planned = info.get("nsteps_planned")
        if s.get("final") and s.get("steps") != planned:
            return ("silently wrong", f"final catalog at step {s.get('steps')} of {planned} "
                    "planned: a 'complete' run.json is believed (the log says STOPPED)")
        return ok_analysis(ctx, d)(res)
    return simple(ctx, ctx.an(d), names=["step", "run.json", "complete"], ok=ok)


@case("lies", "analysis of a run dir with garbage run.json")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "run.json").write_bytes(b"\x00\xffnot json{")
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["run.json"], want=(2,))


@case("lies", "analysis of a run dir with run.json state 'bogus'")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = read_json(d / "run.json")
    info["state"] = "bogus"
    (d / "run.json").write_text(json.dumps(info))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["run.json", "state"])


@case("lies", "analysis of a complete run whose dumps were deleted")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "dump.atoms").unlink()
    (d / "dump.bonds").unlink()
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["dump.atoms"], want=(2,))


@case("lies", "analysis of a hand-run LAMMPS dir (no run.json), --partial")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "run.json").unlink()
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial"), ok=ok_partial(ctx, d))


@case("lies", "final analysis removes a stale partial/ of the same run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = read_json(d / "run.json")
    (d / "run.json").write_text(json.dumps(dict(info, state="killed")))
    r1 = ctx.an(d, "--partial")
    (d / "run.json").write_text(json.dumps(info))
    res = ctx.an(d)

    def ok(r):
        if r1.rc != 0:
            return "silently wrong", f"the partial analysis failed first: {headline(r1)}"
        if (d / "partial").exists():
            return "silently wrong", "partial/ (final=false) left beside the final catalog"
        return ok_analysis(ctx, d)(r)
    return simple(ctx, res, ok=ok)


@case("lies", "--force over an analysed run leaves no old summary/figures")
def _(ctx):
    d = copy_fixture(ctx, "analysed")
    scene = ctx.scene(small(**{"bodies.target.elements": [4, 4, 4], "numerics.seed": 3}))
    res = ctx.wf("run", scene, "--out", d, "--force", "--no-analysis")

    def ok(r):
        stale = [n for n in ("summary.json", "fragments.csv", "checks.json", "fig_energy.png",
                             "sheet.png", "partial") if (d / n).exists()]
        if stale:
            return "silently wrong", "left from the previous run: " + ", ".join(stale)
        return default_ok(ctx, d)(r)
    return simple(ctx, res, ok=ok)


@case("lies", "--force over a longer run leaves no later checkpoints")
def _(ctx):
    first = ctx.scene(small(**{"numerics.duration": 1.6e-4, "numerics.auto_stop": False,
                               "output.snapshot_interval": 1.6e-5}), "long.toml")
    r0 = ctx.wf("run", first, "--out", ctx.run_dir, "--no-analysis")
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--force", "--no-analysis")

    def ok(r):
        if r0.rc != 0:
            return "silently wrong", f"setup run failed: {headline(r0)}"
        info = read_json(ctx.run_dir / "run.json") or {}
        late = [p.name for p in ctx.run_dir.glob("checkpoint.*.restart*")
                if int(p.name.split(".")[1]) > int(info.get("nsteps_planned", 0))]
        if late:
            return "silently wrong", "checkpoints of the previous run left: " + ", ".join(sorted(late))
        return default_ok(ctx)(r)
    return simple(ctx, res, ok=ok)


@case("lies", "--force keeps a user's own file in the run dir")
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
        info = read_json(ctx.run_dir / "run.json") or {}
        base = default_ok(ctx)(res)
        if info.get("state") == "settled":
            t = int(info.get("steps", 0)) * float(info.get("dt", 0))
            if t < arrival_s:
                return ("silently wrong", f"settled at t = {t:.3g} s, before the projectile "
                        f"can arrive (>= {arrival_s:.3g} s)")
        breaks = 0
        try:
            breaks = sum(1 for ln in (ctx.run_dir / "breaks.txt").read_text().splitlines()
                         if ln.strip() and not ln.startswith("#"))
        except OSError:
            pass
        if base[0] == "correct run" and info.get("state") == "settled" and breaks == 0:
            t = int(info.get("steps", 0)) * float(info.get("dt", 0))
            return ("silently wrong", f"settled at t = {t:.3g} s with no bond broken: the "
                    "catalog is the undamaged bodies")
        if base[0] == "correct run":
            return base[0], base[1] + f", {breaks} bonds broken"
        return base
    return ok


@case("lies", "auto-stop with the projectile 30 l0 upstream")
def _(ctx):
    # 30 l0 = 0.6 m at 3162 m/s: arrival after 1.9e-4 s
    scene = ctx.scene(small(**{"impact.gap": 30.0, "numerics.duration": 6e-4}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis", timeout=90)
    return simple(ctx, res, ok=arrival_check(ctx, (0.6 - 0.018) / 3162 * 0.95))


@case("lies", "auto-stop with the projectile 40 l0 upstream, short settle_time")
def _(ctx):
    scene = ctx.scene(small(**{"impact.gap": 40.0, "numerics.duration": 6e-6,
                               "numerics.settle_time": 1e-6}))
    res = ctx.wf("run", scene, "--out", ctx.run_dir, "--no-analysis")
    return simple(ctx, res, ok=arrival_check(ctx, (0.8 - 0.018) / 3162 * 0.95))


@case("lies", "auto-stop with placement='given' 1 m away")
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
    scene_case("lies", f"auto-stop with {_n}",
               small(**dict(_ch, **{"numerics.duration": 2e-4})), command="run",
               ok=lambda ctx: arrival_check(ctx, (0.02 - 0.018) / 3162 * 0.95))


scene_case("lies", "placement='given' flying away from the target",
           small(**{"impact.placement": "given", "bodies.projectile.center": [1.0, 0.0, 0.0],
                    "impact.azimuth_deg": 0.0}), names=["placement", "away", "center"])


@case("lies", "resume of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["complete", "extend"],
                  want=(2,))


@case("lies", "resume --extend 1e-5 of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    before = read_json(d / "run.json")["steps"]
    res = ctx.wf("resume", d, "--extend", "1e-5", "--no-analysis")

    def ok(r):
        info = read_json(d / "run.json") or {}
        if not int(info.get("steps", 0)) > before:
            return "silently wrong", f"steps {info.get('steps')} not beyond {before}"
        st, problems = check_complete(d)
        problems = [p for p in problems if not p.startswith("complete at step")]
        if st != "complete" or problems:
            return "silently wrong", f"state {st}; " + "; ".join(problems[:2])
        return "correct run", f"complete, step {before} -> {info.get('steps')}"
    return simple(ctx, res, ok=ok)


@case("lies", "resume of a generated, never-run directory")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["run.json", "resume"],
                  want=(2,))


@case("lies", "resume of a directory that is not a run")
def _(ctx):
    d = ctx.mkdir("run")
    return simple(ctx, ctx.wf("resume", d), names=["not a run directory", "settings.in"], want=(2,))


@case("lies", "resume of a 'running' run.json without checkpoints")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    info = read_json(d / "run.json")
    (d / "run.json").write_text(json.dumps(dict(info, state="running")))
    for p in d.glob("checkpoint.*"):
        p.unlink()
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["checkpoint"], want=(2,),
                  err=says_running_wrongly(ctx, d))


@case("lies", "resume of a killed run whose checkpoints are all truncated")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    for p in d.glob("checkpoint.*"):
        with open(p, "r+b") as fh:
            fh.truncate(max(1, p.stat().st_size // 3))
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--np", "2", "--no-analysis"),
                  names=["checkpoint"], want=(2,), err=says_running_wrongly(ctx, d))


@case("lies", "stopped run resumed: stops again, run.json says 'stopped'")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    res = ctx.wf("resume", d, "--no-analysis")
    return simple(ctx, res, names=["checkpoint", "move limit", "STOPPED"],
                  err=ok_error_state(ctx, ("stopped",), d))


# =====================================================================  run directories
def _killed_copy(ctx, dest="run"):
    """The complete small run claimed killed at its last checkpoint (its
    final.restart removed): what `resume` continues."""
    d = copy_fixture(ctx, "complete", dest=dest)
    info = read_json(d / "run.json")
    (d / "run.json").write_text(json.dumps(dict(info, state="killed", signal="SIGTERM")))
    (d / "final.restart").unlink()
    ctx.settle()
    return d


def _unchanged(ctx, d, before):
    """An error check: the directory as it was (no byte, no file more but
    the lock the command took)."""
    def check(res):
        (d / ".lock").unlink(missing_ok=True)
        now = tree_digest(d)
        return None if now == before else ("silently wrong", "the refused resume changed the directory")
    return check


for _label, _name, _line in [
        ("a shell command appended to impact.in", "impact.in", "shell touch {victim}\n"),
        ("a shell command appended to settings.in", "settings.in", "shell touch {victim}\n"),
        ("settings.in's dt made 1000x larger", "settings.in", None),
        ("a line of system.data edited", "system.data", None)]:
    @case("rundirs", f"resume of a run with {_label}")
    def _(ctx, _name=_name, _line=_line):
        d = _killed_copy(ctx)
        victim = ctx.dir / "pwned"
        path = d / _name
        text = path.read_text()
        if _line:
            text += _line.format(victim=victim)
        elif _name == "settings.in":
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


for _name in ("thermo.txt", "dump.atoms", "breaks.txt", "log.lammps", "checkpoint"):
    @case("rundirs", f"resume of a run whose {_name} is a link to a file outside")
    def _(ctx, _name=_name):
        d = _killed_copy(ctx)
        victim = ctx.raw("victim.txt", b"someone else's file\n")
        if _name == "checkpoint":
            path = max(d.glob("checkpoint.*.restart"), key=lambda p: int(p.name.split(".")[1]))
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


for _label, _change in [
        ("segments a string", dict(segments="x")), ("state a list", dict(state=["killed"])),
        ("steps negative", dict(steps=-4)), ("dt 0", dict(dt=0)), ("dt 1e-3", dict(dt=1e-3)),
        ("np a string", dict(np="two")), ("checkpoints a number", dict(checkpoints=3))]:
    @case("rundirs", f"resume with run.json's {_label}")
    def _(ctx, _change=_change):
        d = _killed_copy(ctx)
        info = read_json(d / "run.json")
        (d / "run.json").write_text(json.dumps(dict(info, **_change)))
        ctx.settle()
        res = ctx.wf("resume", d, "--no-analysis")

        def ok(r):      # what resume does not read may be anything: dt comes from settings.in
            cls, note = default_ok(ctx, d)(r)
            info = read_json(d / "run.json") or {}
            derived = read_json(d / "derived.json") or {}
            if cls == "correct run" and info.get("dt") != derived.get("numerics", {}).get("dt"):
                return "silently wrong", f"run.json dt {info.get('dt')} is not the run's"
            return cls, note
        return simple(ctx, res, names=["run.json"] + list(_change), ok=ok, want=(2,))


@case("rundirs", "resume of run.json that is a JSON list")
def _(ctx):
    d = _killed_copy(ctx)
    (d / "run.json").write_text("[1, 2, 3]\n")
    ctx.settle()
    return simple(ctx, ctx.wf("resume", d, "--no-analysis"), names=["run.json"], want=(2,))


for _label, _dest in [("a space", "my runs/run 1"), ("quotes, $ and #", "it's \"x\" $HOME #1/run"),
                      ("non-ASCII letters", "Läufe/lauf ü")]:
    @case("rundirs", f"resume of a killed run moved to a path with {_label}")
    def _(ctx, _dest=_dest):
        d = _killed_copy(ctx, dest=_dest)
        res = ctx.wf("resume", d, "--no-analysis")
        return simple(ctx, res, ok=default_ok(ctx, d))


@case("rundirs", "resume of a killed run whose directory was renamed")
def _(ctx):
    d = _killed_copy(ctx, dest="first-name")
    renamed = d.with_name("second-name")
    os.rename(d, renamed)
    ctx.allow(renamed)
    ctx.settle()
    return simple(ctx, ctx.wf("resume", renamed, "--no-analysis"), ok=default_ok(ctx, renamed))


for _name, _names in [("dump.atoms", ["dump.atoms", "run.json", "steps", "atoms"]),
                      ("thermo.txt", ["thermo.txt", "steps", "step"])]:
    @case("rundirs", f"analysis of a run whose {_name} is another run's")
    def _(ctx, _name=_name, _names=_names):
        d = copy_fixture(ctx, "complete")
        other = copy_fixture(ctx, "stopped", dest="other")
        shutil.copy(other / _name, d / _name)
        ctx.settle()
        return simple(ctx, ctx.an(d, "--no-figures"), names=_names, ok=ok_analysis(ctx, d))


@case("rundirs", "resume of a killed run given another run's checkpoint")
def _(ctx):
    d = _killed_copy(ctx)
    other = copy_fixture(ctx, "killed", dest="other")
    last = max(d.glob("checkpoint.*.restart"), key=lambda p: int(p.name.split(".")[1]))
    theirs = max(other.glob("checkpoint.*.restart"), key=lambda p: int(p.name.split(".")[1]))
    shutil.copy(theirs, last)
    ctx.settle()
    res = ctx.wf("resume", d, "--no-analysis")
    return simple(ctx, res, names=["checkpoint", "elements", "restart"], want=(2,), ok=default_ok(ctx, d))


@case("rundirs", "disk full during an ensemble: finished members kept")
def _(ctx):
    if not can_mount():
        raise NotRun("needs root for a tmpfs")
    scene = ctx.scene(BASE)
    with tmpfs(ctx.dir / "disk", 1_400_000) as disk:
        out = disk / "ens"
        ctx.allow(disk)
        res = ctx.wf("ensemble", scene, "--members", "6", "--out", out, "--no-figures", timeout=110)
        rows = []
        try:
            import csv
            with open(out / "members.csv", newline="") as fh:
                rows = list(csv.DictReader(fh))
        except OSError:
            pass
        done = [r["name"] for r in rows if r.get("status") == "done"]
        broken = [n for n in done if not (read_json(out / "members" / n / "run.json") or {})
                  .get("state") in ("complete", "settled")]

        def err(r):
            if broken:
                return "silently wrong", f"members.csv calls {broken[:2]} done, their run.json does not"
            return None

        def ok(r):
            return "correct run", f"all {len(done)} members done on the small disk"
        cls, note = judge(ctx, res, names=["disk", "space", "full", "members"], err=err, ok=ok)
        return outcome(ctx, res, cls, (note + "; " if note else "") + f"{len(done)} members done and kept")


@case("rundirs", "SIGKILL during the analysis, then the analysis again")
def _(ctx):
    d = copy_fixture(ctx, "analysed")
    before = read_json(d / "summary.json")
    p = start([PY, "-m", "analysis", d, "--pictures"], ctx.dir)
    time.sleep(1.5)
    _kill_group(p.pid)
    finish(p)
    half = [q.name for q in d.iterdir() if q.name.endswith(".tmp")]
    summary = read_json(d / "summary.json")
    res = ctx.an(d, "--no-figures")

    def ok(r):
        after = read_json(d / "summary.json")
        if summary is not None and summary != before:
            return "silently wrong", "the killed analysis left another summary.json"
        if after is None or after.get("n_fragments") != before.get("n_fragments"):
            return "silently wrong", "the analysis after the kill gives another catalog"
        return "correct run", (f"{after['n_fragments']} fragments again; "
                               f"{len(half)} temporary files left by the kill, removed")
    return simple(ctx, res, ok=ok)


@case("rundirs", "SIGKILL to an ensemble while it writes its tables, then again")
def _(ctx):
    scene = ctx.scene(BASE)
    out = ctx.dir / "ens"
    ctx.allow(out)
    p = start([PY, "-m", "workflow", "ensemble", scene, "--members", "3", "--out", out,
               "--no-figures"], ctx.dir)
    deadline = time.monotonic() + 90
    while not list(out.glob("members/*/member.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    _kill_group(p.pid)
    finish(p)
    res = ctx.wf("ensemble", scene, "--members", "3", "--out", out, "--no-figures", timeout=110)

    def ok(r):
        import csv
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


# =====================================================================  signals and orphans
def _long_start(ctx, np_=2, scene_data=LONG, out=None, name="bg"):
    scene = ctx.scene(scene_data, "long.toml")
    out = out or ctx.run_dir
    p = start([PY, "-m", "workflow", "run", scene, "--out", out, "--np", str(np_),
               "--progress", "1", "--no-analysis"], ctx.dir, name=name)
    return p, out


def _checkpoint_every(out, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        d = read_json(Path(out) / "derived.json")
        if d:
            return int(d["numerics"]["checkpoint_every"])
        time.sleep(0.05)
    return 10000


def _signal_case(ctx, sig, group=False, second=False, resume=False, at_checkpoints=2):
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
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    info = read_json(out / "run.json") or {}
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
        sys.path.insert(0, str(REPO))
        try:
            from rundir.state import read_state
            state = read_state(out).get("state")
        except Exception as exc:   # noqa: BLE001 - reported in the table
            state = f"read_state failed: {exc}"
        finally:
            sys.path.pop(0)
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


@case("signals", "SIGTERM to the workflow during a run, then resume")
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, resume=True)


@case("signals", "SIGKILL to the workflow: no lmp/mpirun left after 15 s, then resume")
def _(ctx):
    return _signal_case(ctx, signal.SIGKILL, resume=True)


@case("signals", "Ctrl-C (SIGINT to the process group) during a run")
def _(ctx):
    return _signal_case(ctx, signal.SIGINT, group=True, at_checkpoints=0)


@case("signals", "SIGHUP to the workflow during a run")
def _(ctx):
    return _signal_case(ctx, signal.SIGHUP, at_checkpoints=0)


@case("signals", "two SIGTERMs: the second ends LAMMPS at once")
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, second=True, at_checkpoints=0)


@case("signals", "SIGTERM before the first checkpoint")
def _(ctx):
    return _signal_case(ctx, signal.SIGTERM, at_checkpoints=0)


@case("signals", "SIGKILL to one LAMMPS rank")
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
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    cls, note = judge(ctx, res, names=["signal", "rank", "exit", "failed"], markers=False,
                      want=(4,), err=ok_error_state(ctx, ("failed",)))
    if not ranks:
        note = "no rank found to kill"
    if left:
        cls, note = "silently wrong", f"{len(left)} processes still alive 15 s later"
    return outcome(ctx, res, cls, note)


@case("signals", "SIGKILL to the workflow, then at once run --force into the same dir")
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
        d = read_json(out / "derived.json") or {}
        if d.get("system", {}).get("atoms") != 207:
            return "silently wrong", "derived.json is not the new scene's"
        step = thermo_step(out)
        info = read_json(out / "run.json") or {}
        if step != info.get("steps"):
            return "silently wrong", f"thermo.txt at step {step} after the new run ended at {info.get('steps')}"
        return base
    return simple(ctx, res, ok=ok)


@case("signals", "two runs into one directory at once")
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


@case("signals", "a second run --force while a run is going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    scene = ctx.scene(BASE)
    res = ctx.wf("run", scene, "--out", out, "--force", "--no-analysis")
    stole = read_json(out / "derived.json") or {}
    p.terminate()
    finish(p)
    wait_gone(out, 15)

    def err(r):
        if stole.get("system", {}).get("atoms") == 207:
            return "silently wrong", "the second run replaced the files of the running one"
        return None
    return simple(ctx, res, names=["lock", "another run"], want=(7,), err=err)


@case("signals", "analysis of a run that is still going")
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


@case("signals", "resume while the run is still going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    res = ctx.wf("resume", out, "--no-analysis")
    p.terminate()
    finish(p)
    wait_gone(out, 15)
    return simple(ctx, res, names=["lock", "another run", "running"], want=(7, 2))


@case("signals", "analysis of a killed run without --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    return simple(ctx, ctx.an(d), names=["killed", "partial"], want=(8,))


@case("signals", "analysis of a killed run with --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    return simple(ctx, ctx.an(d, "--partial", timeout=90), ok=ok_partial(ctx, d))


def _analysis_signal(ctx, sig, delay, group):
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


@case("signals", "SIGTERM to the analysis while it works")
def _(ctx):
    return _analysis_signal(ctx, signal.SIGTERM, 2.5, False)


@case("signals", "Ctrl-C to the analysis while it starts (0.3 s)")
def _(ctx):
    return _analysis_signal(ctx, signal.SIGINT, 0.3, True)


@case("signals", "Ctrl-C to the workflow while it starts (0.15 s)")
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


@case("signals", "SIGTERM to the workflow while it generates 1 M elements")
def _(ctx):
    scene = ctx.scene(small(**{"bodies.target.elements": [100, 100, 100]}))
    p = start([PY, "-m", "workflow", "run", scene, "--out", ctx.run_dir, "--no-analysis"],
              ctx.dir, name="bg")
    time.sleep(4.0)
    os.kill(p.pid, signal.SIGTERM)
    res = finish(p, 60)
    res.cmd = [PY, "-m", "workflow", "run", "1M.toml", "--out", "run", "# SIGTERM after 4 s"]
    wait_gone(ctx.run_dir, 15)
    present = [n for n in ("scene.toml", "system.data", "settings.in", "impact.in",
                           "derived.json") if (ctx.run_dir / n).exists()]
    present += sorted(p.name for p in ctx.run_dir.glob(".*.tmp"))
    cls, note = judge(ctx, res, names=["interrupted", "SIGTERM", "terminated"], want=(130, 143),
                      markers=False)
    if res.rc is not None and res.rc < 0:
        cls, note = "crash", "died by the signal without a word (no handler while generating)"
    if present and (len(present) < 5 or any(n.endswith(".tmp") for n in present)):
        cls, note = "silently wrong", "half a run directory left: " + ", ".join(present)
    return outcome(ctx, res, cls, note)


# =====================================================================  performance traps
def timed_ok(ctx, limit_s):
    def ok(res):
        c, n = default_ok(ctx)(res)
        return c, f"{n}, {res.wall:.1f} s wall"
    return ok


for _n, _d, _to in [
    ("a body placed 100 m away (placement given)",
     small(**{"impact.placement": "given", "bodies.projectile.center": [-100.0, 0.0, 0.0],
              "impact.azimuth_deg": 0.0}), 60),
    ("a body placed 100 m away, neighbor_style = 'bin'",
     small(**{"impact.placement": "given", "bodies.projectile.center": [-100.0, 0.0, 0.0],
              "impact.azimuth_deg": 0.0, "numerics.neighbor_style": "bin"}), 60),
    ("a bystander body 1e6 m away on every axis, bin",
     edited(BASE, {"bodies.far": {"material": "aluminium", "elements": [1, 1, 1],
                                  "center": [1e6, 1e6, 1e6]},
                   "numerics.neighbor_style": "bin"}), 60),
    ("a bystander body 1e6 m away on every axis, auto",
     edited(BASE, {"bodies.far": {"material": "aluminium", "elements": [1, 1, 1],
                                  "center": [1e6, 1e6, 1e6]}}), 60),
    ("projectile 1e5 l0 upstream (gap = 1e5, 2 km)", small(**{"impact.gap": 1e5}), 60),
    ("207 elements to 0.015 s, auto_stop = false",
     small(**{"numerics.duration": 0.015, "numerics.auto_stop": False,
              "output.snapshot_interval": 1.5e-3}), 120),
    ("207 elements to 0.015 s, auto-stop (default)", small(**{"numerics.duration": 0.015}), 120),
    ("impact at 1000 km/s (speed = 1e6, the largest allowed)",
     small(**{"impact.speed": 1e6}), 120),
    ("checkpoint at every thermo step (checkpoint_interval 1e-12)",
     small(**{"output.checkpoint_interval": 1e-12}), 60),
    ("snapshot at every thermo step", small(**{"output.snapshot_interval": 2e-7}), 60),
    ("1000 elements in one line (elements = [1000, 1, 1])",
     small(**{"bodies.target.elements": [1000, 1, 1]}), 60),
    ("8000-element target with neighbor_style = 'nsq'",
     small(**{"bodies.target.elements": [20, 20, 20], "numerics.neighbor_style": "nsq",
              "numerics.duration": 2e-6, "output.snapshot_interval": 2e-6,
              "output.thermo_interval": 2e-7}), 120),
]:
    scene_case("perf", _n, _d, command="run", timeout=_to,
               ok=lambda ctx, _to=_to: timed_ok(ctx, _to))


@case("perf", "60 bodies of one element each (generate)")
def _(ctx):
    d = copy.deepcopy(BASE)
    for i in range(60):
        d["bodies"][f"b{i}"] = {"material": "aluminium", "elements": [1, 1, 1],
                                "center": [0.5 + 0.1 * (i % 10), 0.1 * (i // 10) + 0.5, 0.0]}
    scene = ctx.scene(d)
    res = ctx.wf("generate", scene, "--out", ctx.run_dir)
    return simple(ctx, res, ok=timed_ok(ctx, 60))


@case("perf", "1 M elements (elements = [100, 100, 100], generate)")
def _(ctx):
    scene = ctx.scene(small(**{"bodies.target.elements": [100, 100, 100]}))
    res = ctx.wf("generate", scene, "--out", ctx.run_dir, timeout=90)

    def ok(r):
        c, n = default_ok(ctx)(r)
        return c, f"{n}, {r.wall:.1f} s wall, {du(ctx.run_dir) / 1e6:.0f} MB written"
    return simple(ctx, res, ok=ok)


scene_case("perf", "6 M elements, above --max-elements",
           small(**{"bodies.target.elements": [200, 200, 150]}), names=["elements", "max-elements"])
scene_case("perf", "duration = 1e3 s (centuries of steps)", small(**{"numerics.duration": 1e3}),
           names=["duration", "max-steps"])
scene_case("perf", "thermo_interval = 1e-12 (a line per step of a long run)",
           small(**{"output.thermo_interval": 1e-12, "numerics.duration": 1.0}),
           names=["thermo_interval", "duration"])
scene_case("perf", "snapshot_interval = 1e-12", small(**{"output.snapshot_interval": 1e-12}),
           names=["snapshot_interval"])
scene_case("perf", "--max-steps 10 on a 1050-step run", BASE, names=["--max-steps", "steps"],
           extra=("--max-steps", "10"))
scene_case("perf", "--max-elements 100 on a 207-element scene", BASE,
           names=["--max-elements", "elements"], extra=("--max-elements", "100"))


# =====================================================================  styles (build/lmp)
STY_HEADER = """units si
atom_style bond
boundary s s s
special_bonds lj/coul 1.0 1.0 1.0
comm_modify vel yes cutoff 0.06
"""
MASS = 0.0216
BOND = "bond_style harmonic/break\n"
BOND_COEFF = "bond_coeff 1 3.375e8 0.02 0.02032 0 1\n"
PAIR = "pair_style hardcore/inelastic vmax 1000 overlap 0.1\n"
PAIR_COEFF = "pair_coeff * * 0.018 0.2\n"
RUN10 = "neighbor 0.005 nsq\nfix 1 all nve\ntimestep 1e-7\nrun 10\n"


def pair_box(bond_types=1, atom_types=2, x2=0.02):
    return f"""region box block -1 1 -1 1 -1 1
create_box {atom_types} box bond/types {bond_types} extra/bond/per/atom 2
mass * {MASS}
create_atoms 1 single 0 0 0
create_atoms {atom_types} single {x2} 0 0
create_bonds single/bond 1 1 2
"""


DATA = f"""two bonded elements

2 atoms
1 bonds
2 atom types
1 bond types

-1 1 xlo xhi
-1 1 ylo yhi
-1 1 zlo zhi

Masses

1 {MASS}
2 {MASS}
{{coeffs}}
Atoms # bond

1 1 1 {{x1}} 0 0
2 1 2 0.02 0 0

Bonds

1 1 1 2
"""
DATA_COEFFS = "\nBond Coeffs # harmonic/break\n\n1 3.375e8 0.02 0.02032 0 1\n"


def deck_case(name, deck, words=(), data=None, np_=1, expect_error=True, check=None):
    def fn(ctx):
        d = ctx.mkdir("run")
        (d / "in.deck").write_text(deck)
        if data is not None:
            (d / "data.in").write_text(data)
        ctx.settle()
        cmd = [LMP, "-in", "in.deck", "-log", "log.lammps", "-nocite"]
        if np_ > 1:
            cmd = ["mpirun", "-np", str(np_), "--oversubscribe"] + cmd
        res = run(cmd, timeout=60, cwd=d)
        text = res.out + res.err
        errors = [ln.strip() for ln in text.splitlines() if ln.startswith("ERROR")]
        if res.timed_out:
            cls, note = "hang", ""
        elif crashed(res):
            cls, note = "crash", "" if errors else "no ERROR line"
        elif res.rc == 0:
            if expect_error:
                cls, note = "silently wrong", "ran without an error: " + ", ".join(words)
            else:
                cls, note = "correct run", ""
                problem = check(d) if check else None
                if problem:
                    cls, note = "silently wrong", problem
        elif not errors:
            cls, note = "crash", "non-zero exit without an ERROR line (LAMMPS abort)"
        elif words and not any(w.lower() in ln.lower() for w in words for ln in errors):
            cls, note = "unclear error", "the ERROR line names none of: " + ", ".join(words)
        else:
            cls, note = "clean error", ""
        row = outcome(ctx, res, cls, note)
        row["command"] = ("mpirun -np 2 " if np_ > 1 else "") + "build/lmp -in " + \
            name_of_deck(deck)
        if errors:
            row["happened"] = ctx.show(errors[0])
        elif res.rc == 0:
            row["happened"] = "ran"
        return row
    add("styles", name, fn)


def _data_lines(path):
    try:
        return sum(1 for ln in Path(path).read_text().splitlines()
                   if ln.strip() and not ln.startswith("#"))
    except OSError:
        return 0


def name_of_deck(deck):
    cmds = [ln.split()[0] for ln in deck.splitlines() if ln.strip()]
    key = [c for c in cmds if c in ("bond_style", "pair_style", "bond_coeff", "pair_coeff",
                                    "read_data", "write_data", "write_restart", "bond_write",
                                    "read_restart", "run_style", "create_box")]
    return "deck(" + " ".join(dict.fromkeys(key)) + ")"


_MISSING = "no coefficients for bond type(s)"
deck_case("bond_style harmonic/break without bond_coeff, pair first",
          STY_HEADER + pair_box() + PAIR + PAIR_COEFF + BOND + RUN10, [_MISSING])
deck_case("bond_style harmonic/break without bond_coeff, bond first",
          STY_HEADER + pair_box() + BOND + PAIR + PAIR_COEFF + RUN10, [_MISSING])
deck_case("bond_style harmonic/break without bond_coeff, no pair style",
          STY_HEADER + pair_box() + BOND + RUN10, [_MISSING])
deck_case("data file without Bond Coeffs",
          STY_HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + RUN10, [_MISSING],
          data=DATA.format(coeffs="", x1=0))
deck_case("data file without Bond Coeffs, 2 ranks",
          STY_HEADER + BOND + PAIR + "read_data data.in\n" + PAIR_COEFF + RUN10, [_MISSING],
          data=DATA.format(coeffs="", x1=0), np_=2)
deck_case("bond_style again after read_data", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + BOND + RUN10, [_MISSING], data=DATA.format(coeffs=DATA_COEFFS, x1=0))
deck_case("bond_write without bond_coeff", STY_HEADER + pair_box() + BOND + PAIR + PAIR_COEFF
          + "bond_write 1 10 0.015 0.025 table.txt HB\n", [_MISSING])
deck_case("write_data without bond_coeff", STY_HEADER + pair_box() + BOND + "write_data out.data\n",
          [_MISSING])
deck_case("write_restart noinit without bond_coeff",
          STY_HEADER + pair_box() + BOND + "write_restart out.restart noinit\n", ["write_restart"])
deck_case("bond types beyond the coefficients", STY_HEADER + pair_box(bond_types=3) + BOND
          + BOND_COEFF + PAIR + PAIR_COEFF + RUN10, ["bond type(s) 2 3"])
deck_case("pair_style without pair_coeff", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + RUN10, ["pair coeffs"])
deck_case("bond_coeff with NaN k", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 nan 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["nan"])
deck_case("bond_coeff with k = 1e400", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 1e400 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["k"])
deck_case("bond_coeff with negative k", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 -3.375e8 0.02 0.02032 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["k"])
deck_case("bond_coeff with lbar < l0", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.01 0 1\n" + PAIR + PAIR_COEFF + RUN10, ["lbar"])
deck_case("bond_coeff with negative tau", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 -1 1\n" + PAIR + PAIR_COEFF + RUN10, ["tau"])
deck_case("bond_coeff with f = 0", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 0 0\n" + PAIR + PAIR_COEFF + RUN10, ["f"])
deck_case("bond_coeff with 4 values", STY_HEADER + pair_box() + BOND
          + "bond_coeff 1 3.375e8 0.02 0.02032 0\n" + PAIR + PAIR_COEFF + RUN10, ["coefficients"])
deck_case("pair_coeff with eta = 2", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + "pair_coeff * * 0.018 2\n" + RUN10, ["eta"])
deck_case("pair_coeff with d = 0", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + "pair_coeff * * 0 0.2\n" + RUN10, ["d"])
deck_case("pair_style vmax 0", STY_HEADER + pair_box() + BOND + BOND_COEFF
          + "pair_style hardcore/inelastic vmax 0 overlap 0.1\n" + PAIR_COEFF + RUN10, ["vmax"])
deck_case("pair_style overlap 1", STY_HEADER + pair_box() + BOND + BOND_COEFF
          + "pair_style hardcore/inelastic vmax 1000 overlap 1\n" + PAIR_COEFF + RUN10, ["overlap"])
deck_case("bond_style hybrid with harmonic/break", STY_HEADER + pair_box(bond_types=2)
          + "bond_style hybrid harmonic/break harmonic\n"
          + "bond_coeff 1 harmonic/break 3.375e8 0.02 0.02032 0 1\nbond_coeff 2 harmonic 1 0.02\n"
          + PAIR + PAIR_COEFF + RUN10, ["hybrid"])
deck_case("run_style respa", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF
          + "run_style respa 2 2 bond 1 pair 2\n" + RUN10, ["respa"])
deck_case("two elements at the same position", STY_HEADER + pair_box(x2=0) + BOND + BOND_COEFF
          + PAIR + PAIR_COEFF + RUN10, ["overlap"])
deck_case("bond stretched beyond lbar at t = 0 (breaks at once)", STY_HEADER + pair_box(x2=0.05)
          + "bond_style harmonic/break file breaks.txt\n" + BOND_COEFF + PAIR + PAIR_COEFF + RUN10,
          expect_error=False, check=lambda d: None if _data_lines(d / "breaks.txt") == 1 else
          f"{_data_lines(d / 'breaks.txt')} breaks recorded, expected 1")
deck_case("break record file in a missing directory", STY_HEADER + pair_box()
          + "bond_style harmonic/break file /nonexistent/dir/breaks.txt\n" + BOND_COEFF + PAIR
          + PAIR_COEFF + RUN10, ["breaks.txt"])
deck_case("data file with a NaN coordinate", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + RUN10, ["nan", "NaN", "coordinate", "Atoms"],
          data=DATA.format(coeffs=DATA_COEFFS, x1="nan"))
deck_case("element at 1e30 m with neighbor bin", STY_HEADER + BOND + PAIR + "read_data data.in\n"
          + PAIR_COEFF + "neighbor 0.005 bin\nfix 1 all nve\ntimestep 1e-7\nrun 10\n",
          ["bins", "box", "Too"],
          data=DATA.format(coeffs=DATA_COEFFS, x1="1e30").replace("-1 1 xlo xhi", "-1 1e30 xlo xhi"))
deck_case("mass 0", STY_HEADER + pair_box().replace(f"mass * {MASS}", "mass * 0") + BOND
          + BOND_COEFF + PAIR + PAIR_COEFF + RUN10, ["mass", "Mass"])
deck_case("timestep 1e-3 (far too long)", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR
          + PAIR_COEFF + "velocity all set 100 0 0\nneighbor 0.005 nsq\nfix 1 all nve\n"
          "timestep 1e-3\nrun 10\n", ["timestep", "overlap", "Lost", "vmax", "dt"])
deck_case("no atoms, 2 ranks", STY_HEADER + """region box block -1 1 -1 1 -1 1
create_box 1 box bond/types 1
mass 1 0.0216
""" + BOND + BOND_COEFF + PAIR + "pair_coeff * * 0.018 0.2\n" + RUN10, np_=2, expect_error=False)
deck_case("valid two-element deck", STY_HEADER + pair_box() + BOND + BOND_COEFF + PAIR + PAIR_COEFF
          + RUN10, expect_error=False)


@case("styles", "impact.in run by hand without settings.in")
def _(ctx):
    d = ctx.mkdir("run")
    res = run([LMP, "-in", REPO / "inputs" / "impact.in", "-var", "run_dir", d, "-log",
               d / "log.lammps", "-nocite"], cwd=d, timeout=60)
    cls = ("clean error" if res.rc and "ERROR" in res.out + res.err and not crashed(res)
           else judge(ctx, res)[0])
    row = outcome(ctx, res, cls, "")
    errs = [ln for ln in (res.out + res.err).splitlines() if ln.startswith("ERROR")]
    if errs:
        row["happened"] = ctx.show(errs[0])
    return row


@case("styles", "impact.in by hand with -var dt 1e-5 (1000x the rule)")
def _(ctx):
    d = copy_fixture(ctx, "generated")
    for p in list(d.glob("*")):
        if p.name not in ("scene.toml", "derived.json", "derivation.txt", "system.data",
                          "settings.in", "impact.in"):
            p.unlink()
    res = run(["mpirun", "-np", "1", LMP, "-in", d / "impact.in", "-var", "run_dir", d,
               "-log", d / "log.lammps", "-var", "dt", "1e-5", "-nocite"], cwd=d, timeout=60)
    text = res.out + res.err
    stopped = [ln for ln in text.splitlines() if "STOPPED" in ln or ln.startswith("ERROR")]
    if res.timed_out:
        cls, note = "hang", ""
    elif crashed(res, markers=False) or (res.rc and not stopped):
        cls, note = "crash", ""
    elif res.rc == 0:
        cls, note = "silently wrong", "ran to the end with a 1000x time step"
    else:
        cls, note = "clean error", ""
    row = outcome(ctx, res, cls, note)
    row["command"] = "mpirun -np 1 build/lmp -in run/impact.in -var run_dir run -var dt 1e-5"
    row["happened"] = ctx.show(stopped[0]) if stopped else row["happened"]
    return row


# =====================================================================  invalid input
def _vals(key, values, names=None, path=None):
    for label, v in values:
        scene_case("input", f"{key} = {label}", small(**{path or key: v}),
                   names=names or [key.split(".")[-1]])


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

# element counts
for _label, _v in [("[100000, 100000, 100000]", [100000] * 3),
                   ("[2**63-1] x 3", [2 ** 63 - 1] * 3),
                   ("[0, 6, 6]", [0, 6, 6]), ("[-5, 6, 6]", [-5, 6, 6]),
                   ("[5.0, 6, 6]", [5.0, 6, 6]), ("['5', 6, 6]", ["5", 6, 6]),
                   ("[5, 6]", [5, 6]), ("[5, 6, 6, 6]", [5, 6, 6, 6]), ("27", 27),
                   ("[[5], [6], [6]]", [[5], [6], [6]]), ("[true, 6, 6]", [True, 6, 6])]:
    scene_case("input", f"bodies.target.elements = {_label}",
               small(**{"bodies.target.elements": _v}), names=["elements"])

# wrong types for each kind of key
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
    scene_case("input", f"{_path} = {_label}", small(**{_path: _v}), names=[_path.split(".")[-1]])

# missing or extra pieces
scene_case("input", "no [numerics] table", edited(BASE, drop=["numerics"]), names=["numerics"])
scene_case("input", "no numerics.duration", edited(BASE, drop=["numerics.duration"]),
           names=["duration"])
scene_case("input", "empty [materials]", small(materials={}), names=["materials"])
scene_case("input", "empty [bodies]", small(bodies={}), names=["bodies"])
scene_case("input", "no damping key (tau/tau_over_l0_vs/Q)",
           edited(BASE, drop=["materials.aluminium.tau_over_l0_vs"]), names=["tau"])
scene_case("input", "both tau and Q", small(**{AL + "Q": 5.0}), names=["tau", "Q"])
scene_case("input", "typo key densty", small(**{AL + "densty": 2700.0}), names=["densty"])
scene_case("input", "unknown key with newlines in its quoted name",
           small(**{"numerics.x\ny\nshell id": 1.0}), names=["unknown"])
scene_case("input", "unknown top-level key with newline", small(**{"a\nb": 1}), names=["unknown"])
scene_case("input", "500 unknown keys of 1000 characters",
           edited(BASE, {f"numerics.{'k' * 995}{i:05d}": 1 for i in range(500)}),
           names=["unknown"])
scene_case("input", "projectile with a velocity", small(**{"bodies.projectile.velocity": [1.0, 0, 0]}),
           names=["velocity"])
scene_case("input", "a third body overlapping the target (same centre)",
           edited(BASE, {"bodies.extra": {"material": "aluminium", "elements": [1, 1, 1],
                                          "center": [0.0, 0.0, 0.0]}}),
           names=["overlap", "center"])
scene_case("input", "direct material without k",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "l0": 0.02, "r0": 0.009,
                                                 "lbar": 0.02032, "tau": 0.0, "eta": 0.2}}),
           names=["k"])
scene_case("input", "direct material with r0 > l0/2",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "k": 3.375e8, "l0": 0.02, "r0": 0.011,
                                                 "lbar": 0.02032, "tau": 0.0, "eta": 0.2}}),
           names=["r0"])
scene_case("input", "direct material, valid (run)",
           edited(BASE, {"materials.aluminium": {"m": 0.0216, "k": 3.375e8, "l0": 0.02, "r0": 0.009,
                                                 "lbar": 0.02032, "tau": 1.6e-4, "eta": 0.2}}),
           command="run")
scene_case("input", "user dt beyond the contact limit", small(**{"numerics.dt": 1e-6}), names=["dt"])
def _false_energy_rise(ctx):
    def check(res):
        m = re.search(r"total energy (\S+) J is above its initial value (\S+) J", res.out)
        if m and abs(float(m.group(2))) < 1e-15:
            return ("unclear error", f"a body at rest stopped for an 'energy rise' from E0 = "
                    f"{m.group(2)} J (round-off), blamed on the time step")
        return None
    return check


scene_case("input", "no [impact]: one body at rest (run)",
           edited(BASE, {"bodies": {"target": BASE["bodies"]["target"]}}, drop=["impact"]),
           command="run", err=_false_energy_rise)
scene_case("input", "one-element projectile on a one-element target (run)",
           small(**{"bodies.target.elements": [1, 1, 1], "bodies.projectile.elements": [1, 1, 1],
                    "bodies.target.flaws": 0.0}), command="run")
scene_case("input", "flaws = 0.999 (run)", small(**{"bodies.target.flaws": 0.999}), command="run")
scene_case("input", "elevation 90 deg, azimuth -180 (run)",
           small(**{"impact.elevation_deg": 90.0, "impact.azimuth_deg": -180.0}), command="run")
scene_case("input", "the paper scene, generate only", PAPER_SCENE)

# files that are not scenes
scene_case("input", "scene with non-UTF-8 bytes (Latin-1 title)",
           toml_text(small(title="XX")).encode().replace(b"XX", "caf\u00e9".encode("latin-1")),
           names=["UTF-8"])
scene_case("input", "scene that is binary garbage", bytes((i * 37 + 11) % 256 for i in range(4096)),
           names=["UTF-8", "TOML"])
scene_case("input", "scene that is UTF-8 text but not TOML", "just some text\nnot = = toml\n",
           names=["TOML"])
scene_case("input", "empty scene file", "", names=["materials"])
scene_case("input", "scene with a UTF-8 BOM (as some editors save)",
           b"\xef\xbb\xbf" + toml_text(BASE).encode(), names=["BOM", "byte order mark"])
scene_case("input", "scene with CRLF line ends", toml_text(BASE).replace("\n", "\r\n"))
scene_case("input", "scene with a duplicate key", "title = \"again\"\n" + toml_text(BASE),
           names=["TOML"])
scene_case("input", "deeply nested arrays (100 000 levels)",
           "title = " + "[" * 100000 + "]" * 100000 + "\n" + toml_text(BASE), names=["TOML", "nested"])
scene_case("input", "deeply nested inline tables (5 000 levels)",
           "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n" + toml_text(BASE),
           names=["TOML", "nested", "unknown"])
scene_case("input", "a table header 10 000 keys deep",
           toml_text(BASE) + "[" + ".".join(["a"] * 10000) + "]\nb = 1\n", names=["unknown", "a"])
scene_case("input", "10 MB scene", toml_text(BASE) + ("# " + "x" * 98 + "\n") * 100000,
           names=["larger", "bytes"])
scene_case("input", "0.99 MB scene (comments, under the limit)",
           toml_text(BASE) + ("# " + "x" * 97 + "\n") * 9800)


@case("input", "scene file that does not exist")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.dir / "nope.toml", "--out", ctx.run_dir),
                  names=["nope.toml", "No such file"])


@case("input", "scene that is a directory")
def _(ctx):
    d = ctx.mkdir("scene.toml")
    return simple(ctx, ctx.wf("generate", d, "--out", ctx.run_dir), names=["directory", "scene"])


@case("input", "scene /dev/zero")
def _(ctx):
    return simple(ctx, ctx.wf("generate", "/dev/zero", "--out", ctx.run_dir),
                  names=["larger", "bytes", "UTF-8", "TOML", "regular file"])


@case("input", "scene is a named pipe with no writer (10 s)")
def _(ctx):
    fifo = ctx.dir / "scene.toml"
    os.mkfifo(fifo)
    ctx.settle()
    return simple(ctx, ctx.wf("generate", fifo, "--out", ctx.run_dir, timeout=10),
                  names=["pipe", "FIFO", "regular file"])


# command lines
for _np in ("0", "-1", "abc", "1.5", "5000", "10000000000000"):
    scene_case("input", f"--np {_np}", BASE, names=["--np"], command="run", extra=("--np", _np))
scene_case("input", "--np 3 on 2 cores (oversubscribed)", BASE, command="run", extra=("--np", "3"))
scene_case("input", "--np 8 on 2 cores (oversubscribed)", BASE, command="run", extra=("--np", "8"),
           timeout=90)
for _p in ("0", "nan", "-1"):
    scene_case("input", f"--progress {_p}", BASE, names=["--progress"], command="run",
               extra=("--progress", _p))
scene_case("input", "--max-elements 0", BASE, names=["--max-elements"], extra=("--max-elements", "0"))


@case("input", "no arguments at all")
def _(ctx):
    return simple(ctx, ctx.wf(), names=["command", "required"])


@case("input", "unknown subcommand 'start'")
def _(ctx):
    return simple(ctx, ctx.wf("start", "scene.toml"), names=["start", "choice"])


@case("input", "run without --out")
def _(ctx):
    return simple(ctx, ctx.wf("run", ctx.scene(BASE)), names=["--out"])


for _e in ("0", "nan", "abc", "-1e-5"):
    @case("input", f"resume --extend {_e}")
    def _(ctx, _e=_e):
        d = copy_fixture(ctx, "complete")
        return simple(ctx, ctx.wf("resume", d, "--extend", _e), names=["--extend"])


for _sf in ("0", "2", "abc"):
    @case("input", f"analysis --small-fraction {_sf}")
    def _(ctx, _sf=_sf):
        d = copy_fixture(ctx, "complete")
        return simple(ctx, ctx.an(d, "--small-fraction", _sf), names=["--small-fraction"])


# machines without what a run needs
def _env_case(name, env_changes, command="run", names=(), setup=None, want=None, data=BASE):
    def fn(ctx):
        env = dict(ENV, **env_changes)
        if setup:
            env = setup(ctx, env)
        scene = ctx.scene(data)
        res = ctx.wf(command, scene, "--out", ctx.run_dir, *(["--no-analysis"] if command == "run"
                                                             else []), env=env)
        return simple(ctx, res, names=names, want=want, markers=False)
    add("input", name, fn)


_env_case("mpirun missing (PATH without it)", {"PATH": "/nonexistent-bin"}, names=["mpirun"],
          want=(6,))
_env_case("mpirun missing, generate only", {"PATH": "/nonexistent-bin"}, command="generate")
_env_case("driver missing (FRAGMENT_BUILD_DIR=/nonexistent)", {"FRAGMENT_BUILD_DIR": "/nonexistent"},
          names=["driver", "lmp"], want=(6,))


def _fake_bin(ctx, name, script, mode=0o755):
    b = ctx.mkdir("fakebin")
    p = b / name
    p.write_text(script)
    p.chmod(mode)
    ctx.settle()
    return b


_env_case("driver not executable", {}, names=["driver", "lmp"], want=(6,),
          setup=lambda ctx, env: dict(env, FRAGMENT_BUILD_DIR=str(
              _fake_bin(ctx, "lmp", "#!/bin/sh\nexit 0\n", 0o644))))
_env_case("driver that fails at once (prints ERROR, exit 1)", {}, names=["ERROR", "fake"], want=(4,),
          setup=lambda ctx, env: dict(env, FRAGMENT_BUILD_DIR=str(
              _fake_bin(ctx, "lmp", "#!/bin/sh\necho 'ERROR: fake driver failure'\nexit 1\n"))))
_env_case("driver that dies by SIGSEGV without a word", {}, names=["signal", "rank", "exit status"],
          want=(4,), setup=lambda ctx, env: dict(env, FRAGMENT_BUILD_DIR=str(
              _fake_bin(ctx, "lmp", "#!/bin/sh\nkill -SEGV $$\n"))))
_env_case("driver that exits 0 without running", {}, names=["finished", "failed", "final.restart",
                                                            "exit"],
          setup=lambda ctx, env: dict(env, FRAGMENT_BUILD_DIR=str(
              _fake_bin(ctx, "lmp", "#!/bin/sh\nexit 0\n"))))
_env_case("mpirun whose --version fails", {}, names=["mpirun"], want=(6,),
          setup=lambda ctx, env: dict(env, PATH=str(_fake_bin(ctx, "mpirun",
                                                              "#!/bin/sh\nexit 3\n")) + ":" + env["PATH"]))
_env_case("LC_ALL=C with a non-ASCII title", {"LC_ALL": "C", "LANG": "C"}, command="run",
          data=small(title="Aufprall \u00e4\u00f6\u00fc \u6e2c\u8a66"))


@case("input", "resume with mpirun missing")
def _(ctx):
    d = copy_fixture(ctx, "stopped")
    return simple(ctx, ctx.wf("resume", d, env=dict(ENV, PATH="/nonexistent-bin")),
                  names=["mpirun"], want=(6,))


# analysis inputs
@case("input", "analysis of a missing directory")
def _(ctx):
    return simple(ctx, ctx.an(ctx.dir / "nope"), names=["missing", "nope"], want=(2,))


@case("input", "analysis of a file instead of a directory")
def _(ctx):
    f = ctx.raw("file.txt", b"x\n")
    return simple(ctx, ctx.an(f), names=["not a directory", "is a file"])


def _truncate(path, fraction):
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(int(size * fraction))


for _name, _frac in [("dump.atoms", 0.75), ("dump.bonds", 0.75), ("thermo.txt", 0.5),
                     ("breaks.txt", 0.5), ("system.data", 0.5), ("dump.atoms", 0.0)]:
    @case("input", f"analysis of a complete run with {_name} truncated to {_frac:.0%}")
    def _(ctx, _name=_name, _frac=_frac):
        d = copy_fixture(ctx, "complete")
        _truncate(d / _name, _frac)
        ctx.settle()
        return simple(ctx, ctx.an(d), names=[_name, "step"], ok=ok_analysis(ctx, d))


@case("input", "analysis of a killed run with a truncated dump, --partial")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    _truncate(d / "dump.atoms", 0.6)
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial", timeout=90), names=["dump.atoms"],
                  ok=ok_partial(ctx, d))


@case("input", "analysis with NaN coordinates in the last snapshot")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    lines = (d / "dump.atoms").read_text().splitlines(keepends=True)
    last = max(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    w = lines[last + 1].split()
    w[3] = "nan"
    lines[last + 1] = " ".join(w) + "\n"
    (d / "dump.atoms").write_text("".join(lines))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["dump.atoms", "nan", "NaN", "finite"],
                  ok=ok_analysis(ctx, d))


@case("input", "analysis with dump.atoms replaced by a directory")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "dump.atoms").unlink()
    (d / "dump.atoms").mkdir()
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["is a directory", "not a file", "not a regular file"])


@case("input", "analysis with derived.json garbage")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    (d / "derived.json").write_text("{\"bodies\": 5, \"materials\": []}")
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["derived.json"], ok=ok_analysis(ctx, d))


@case("input", "analysis --pictures of a complete run")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    res = ctx.an(d, "--pictures", timeout=90)

    def ok(r):
        c, n = ok_analysis(ctx, d)(r)
        missing = [x for x in ("snapshots.png", "impact.gif") if not (d / x).is_file()]
        return ("silently wrong", "missing: " + ", ".join(missing)) if missing and c == "correct run" \
            else (c, n)
    return simple(ctx, res, ok=ok)


@case("input", "analysis of run/ with a trailing slash")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.an(str(d) + "/"), ok=ok_analysis(ctx, d))


@case("input", "analysis of '.' from inside the run dir")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, run([PY, "-m", "analysis", "."], cwd=d, timeout=60,
                           env=dict(ENV, PYTHONPATH=str(REPO))), ok=ok_analysis(ctx, d))


@case("input", "two analyses of one run at once")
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


@case("input", "analysis with NaN energies in thermo.txt")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    lines = (d / "thermo.txt").read_text().splitlines(keepends=True)
    for i, ln in enumerate(lines):
        if ln.strip() and not ln.startswith("#"):
            w = ln.split()
            w[2] = w[3] = "nan"
            lines[i] = " ".join(w) + "\n"
            break
    (d / "thermo.txt").write_text("".join(lines))
    ctx.settle()
    return simple(ctx, ctx.an(d), names=["thermo", "energ", "nan", "NaN"], ok=ok_analysis(ctx, d))


@case("input", "analysis --partial where partial/ is a symlink to a directory outside")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    outside = ctx.mkdir("outside")
    (d / "partial").symlink_to(outside)
    ctx.settle()
    res = ctx.an(d, "--partial", timeout=90)
    wrote = sorted(os.listdir(outside))

    def ok(r):
        if wrote:
            return "silently wrong", "wrote through the symlink outside the run dir: " + ", ".join(wrote[:4])
        return ok_partial(ctx, d)(r)
    return simple(ctx, res, names=["partial", "symlink", "link"], ok=ok)


@case("input", "analysis --partial where partial is a file")
def _(ctx):
    d = copy_fixture(ctx, "killed")
    (d / "partial").write_text("not a dir\n")
    ctx.settle()
    return simple(ctx, ctx.an(d, "--partial", timeout=90), names=["partial"], ok=ok_partial(ctx, d))


@case("lies", "run dir whose .lock is a directory")
def _(ctx):
    ctx.mkdir("run/.lock")
    return simple(ctx, ctx.wf("run", ctx.scene(BASE), "--out", ctx.run_dir, "--no-analysis"),
                  names=[".lock", "lock", "directory"])


@case("lies", "rerun a run dir's own scene.toml with --force")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    return simple(ctx, ctx.wf("run", d / "scene.toml", "--out", d, "--force", "--no-analysis"),
                  ok=default_ok(ctx, d))


@case("lies", "resume of a killed run moved to another directory")
def _(ctx):
    # the complete small run, cut back to 'killed' at its last checkpoint, then moved
    d = copy_fixture(ctx, "complete", dest="moved/elsewhere")
    info = read_json(d / "run.json")
    (d / "run.json").write_text(json.dumps(dict(info, state="killed", signal="SIGTERM")))
    (d / "final.restart").unlink()
    ctx.settle()
    res = ctx.wf("resume", d, "--no-analysis")

    def ok(r):
        st, problems = check_complete(d)
        if st != "complete" or problems:
            return "silently wrong", f"state {st}; " + "; ".join(problems[:2])
        try:
            breaks = [ln.split()[2:4] for ln in (d / "breaks.txt").read_text().splitlines()
                      if ln.strip() and not ln.startswith("#")]
        except OSError:
            breaks = []
        if len(breaks) != len({tuple(b) for b in breaks}):
            return "silently wrong", "a bond broken twice in breaks.txt"
        return "correct run", f"complete at step {thermo_step(d)}"
    return simple(ctx, res, ok=ok)


@case("signals", "generate --force while a run is going")
def _(ctx):
    p, out = _long_start(ctx)
    wait_step(out, 500, 60, p)
    res = ctx.wf("generate", ctx.scene(BASE), "--out", out, "--force")
    atoms = (read_json(out / "derived.json") or {}).get("system", {}).get("atoms")
    p.terminate()
    finish(p)
    wait_gone(out, 15)
    return simple(ctx, res, names=["lock", "another run"], want=(7,),
                  err=lambda r: ("silently wrong", "the running run's files were replaced")
                  if atoms == 207 else None)


# =====================================================================  output paths
@case("paths", "--out inputs --force (in a copy of the source tree)")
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


@case("paths", "--out . --force at the top of the source tree (copy)")
def _(ctx):
    c = repo_copy(ctx)
    before = sorted(os.listdir(c))
    res = ctx.wf("generate", ctx.scene(BASE), "--out", ".", "--force", cwd=c)
    return simple(ctx, res, names=["source tree", "--out"],
                  err=lambda r: None if sorted(os.listdir(c)) == before else
                  ("silently wrong", "the top of the tree changed"),
                  ok=lambda r: ("silently wrong", "accepted the source tree"))


@case("paths", "--out workflow/out inside the source tree (copy)")
def _(ctx):
    c = repo_copy(ctx)
    res = ctx.wf("generate", ctx.scene(BASE), "--out", "workflow/out", cwd=c)
    return simple(ctx, res, names=["source tree"],
                  ok=lambda r: ("silently wrong", "a run inside the package"))


@case("paths", "--out results/probe inside the source tree is allowed (copy)")
def _(ctx):
    c = repo_copy(ctx)
    out = c / "results" / "probe"
    ctx.allow(c / "results")
    res = ctx.wf("run", ctx.scene(BASE), "--out", "results/probe", "--no-analysis", cwd=c)
    return simple(ctx, res, ok=default_ok(ctx, out))


@case("paths", "--out a symlink to inputs/ --force (copy)")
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


@case("paths", "--out /")
def _(ctx):
    before = set(os.listdir("/"))
    res = ctx.wf("generate", ctx.scene(BASE), "--out", "/")
    after = set(os.listdir("/"))
    new = sorted(after - before)
    for n in new:      # undo, if the tool wrote there
        if n in ("scene.toml", "derived.json", "derivation.txt", "system.data", "settings.in",
                 "impact.in", ".lock"):
            Path("/", n).unlink(missing_ok=True)

    def err(r):
        return ("silently wrong", "wrote into /: " + ", ".join(new)) if new else None
    return simple(ctx, res, names=["root", "/"], err=err,
                  ok=lambda r: ("silently wrong", "wrote a run into /: " + ", ".join(new)))


@case("paths", "--out ~ (the home directory)")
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
    @case("paths", f"--out with {_label}")
    def _(ctx, _name=_name):
        out = ctx.dir / _name
        ctx.allow(out)
        res = ctx.wf("run", ctx.scene(BASE), "--out", out, "--no-analysis")
        return simple(ctx, res, names=["--out", "path"], ok=default_ok(ctx, out))


@case("paths", "--out pointing at a file")
def _(ctx):
    f = ctx.raw("afile", b"data\n")
    res = ctx.wf("generate", ctx.scene(BASE), "--out", f)

    def err(r):
        return None if f.read_bytes() == b"data\n" else ("silently wrong", "the file was changed")
    return simple(ctx, res, names=["not a directory", "--out"], err=err)


@case("paths", "--out /dev/null")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", "/dev/null"),
                  names=["not a directory", "--out"])


@case("paths", "--out under a file (afile/run)")
def _(ctx):
    f = ctx.raw("afile", b"data\n")
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", f / "run"),
                  names=["afile", "directory", "--out"])


@case("paths", "--out under /proc")
def _(ctx):
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", "/proc/reliability-run"),
                  names=["/proc", "--out", "No such file", "ermission"])


@case("paths", "--out a 300-character name")
def _(ctx):
    out = ctx.dir / ("r" * 300)
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", out),
                  names=["name too long", "--out"])


@case("paths", "--out a 5000-character path")
def _(ctx):
    out = ctx.dir.joinpath(*(["d" * 200] * 25))
    ctx.allow(ctx.dir / ("d" * 200))
    return simple(ctx, ctx.wf("generate", ctx.scene(BASE), "--out", out),
                  names=["name too long", "--out"])


@case("paths", "--out a new nested directory a/b/c")
def _(ctx):
    out = ctx.dir / "a" / "b" / "c"
    ctx.allow(out)
    return simple(ctx, ctx.wf("run", ctx.scene(BASE), "--out", out, "--no-analysis"),
                  ok=default_ok(ctx, out))


@case("paths", "--out an existing run without --force")
def _(ctx):
    d = copy_fixture(ctx, "complete")
    before = (d / "run.json").read_bytes()
    res = ctx.wf("run", ctx.scene(BASE), "--out", d, "--no-analysis")
    return simple(ctx, res, names=["already holds", "--force"], want=(2,),
                  err=lambda r: None if (d / "run.json").read_bytes() == before else
                  ("silently wrong", "run.json changed"))


# ---- read-only and full disks (tmpfs)
def _mnt(ctx):
    if not can_mount():
        raise NotRun("needs root for mount")
    return ctx.dir / "mnt"


@case("paths", "read-only output directory (tmpfs remounted ro), generate")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 4 << 20):
        remount_ro(m)
        res = ctx.wf("generate", ctx.scene(BASE), "--out", m / "run")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case("paths", "read-only output directory (tmpfs remounted ro), run")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 4 << 20):
        (m / "run").mkdir()
        remount_ro(m)
        res = ctx.wf("run", ctx.scene(BASE), "--out", m / "run", "--no-analysis")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case("paths", "analysis in a read-only run directory")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    src = fixture("complete")
    with tmpfs(m, du(src) + (8 << 20)):
        shutil.copytree(src, m / "run", ignore=shutil.ignore_patterns(".lock"))
        remount_ro(m)
        res = ctx.an(m / "run")
    return simple(ctx, res, names=["read-only", "Read-only"], want=(5,))


@case("paths", "full disk while generating (64 KB tmpfs)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, 64 << 10):
        res = ctx.wf("generate", ctx.scene(BASE), "--out", m / "run")
        left = sorted(os.listdir(m / "run")) if (m / "run").exists() else []
    left = [n for n in left if n != ".lock"]
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: ("silently wrong", "half a run left: " + ", ".join(left))
                  if left else None)


def _gen_size():
    d = fixture("generated")
    return du(d)


@case("paths", "full disk during the run (no room for the reserve)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    with tmpfs(m, _gen_size() + (64 << 10)):
        res = ctx.wf("run", ctx.scene(BASE), "--out", m / "run", "--no-analysis")
        info = read_json(m / "run" / "run.json") or {}
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: None if info.get("state") in ("failed", None) else
                  ("silently wrong", f"run.json says {info.get('state')}"))


@case("paths", "full disk during the run (dumps fill it)")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    scene = ctx.scene(small(**{"output.snapshot_interval": 2e-7}))
    with tmpfs(m, _gen_size() + (256 << 10) + (400 << 10)):
        res = ctx.wf("run", scene, "--out", m / "run", "--no-analysis")
        info = read_json(m / "run" / "run.json") or {}
        final = m / "run" / "final.restart"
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


@case("paths", "full disk during the analysis")
def _(ctx):
    m = _mnt(ctx)
    ctx.allow(m)
    src = fixture("complete")
    with tmpfs(m, du(src) + (48 << 10)):
        shutil.copytree(src, m / "run", ignore=shutil.ignore_patterns(".lock"))
        res = ctx.an(m / "run")
        tmp_left = [p.name for p in (m / "run").rglob(".*.tmp")]
        empty = [p.name for p in (m / "run").iterdir() if p.is_file() and p.stat().st_size == 0
                 and not p.name.startswith(".")]
    return simple(ctx, res, names=["space", "full"], want=(5,),
                  err=lambda r: ("silently wrong", "left behind: " + ", ".join(tmp_left + empty))
                  if tmp_left or empty else None)


# =====================================================================  property-based tests
def property_tests():
    """[(file, test, what it checks)] of the tests that use hypothesis."""
    found = []
    for path in sorted((REPO / "tests").rglob("*.py")):
        try:
            text = path.read_text()
        except OSError:
            continue
        if "hypothesis" not in text and "@given" not in text:
            continue
        try:
            tree = ast.parse(text)
        except SyntaxError:
            found.append((path.relative_to(REPO), "(file does not parse)", ""))
            continue
        for node in ast.walk(tree):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            given = [d for d in node.decorator_list if _is_given(d)]
            if not given:
                continue
            found.append((str(path.relative_to(REPO)), node.name,
                          _what(node, given[0], text)))
    return sorted(found)


def _is_given(d):
    f = d.func if isinstance(d, ast.Call) else d
    return (isinstance(f, ast.Name) and f.id == "given") or \
        (isinstance(f, ast.Attribute) and f.attr == "given")


def _what(node, given, text):
    doc = ast.get_docstring(node)
    if doc:
        line = " ".join(doc.split())
        line = re.split(r"(?<=\.)\s", line)[0]
        if len(line) > 160:
            line = line[:157] + "..."
    else:
        comments = []
        lines = text.splitlines()
        i = node.lineno - 2
        while i >= 0 and (lines[i].lstrip().startswith(("#", "@"))):
            if lines[i].lstrip().startswith("#"):
                comments.insert(0, lines[i].strip("# ").strip())
            i -= 1
        line = " ".join(comments) or node.name.removeprefix("test_").replace("_", " ")
    src = ast.get_source_segment(text, given) or ""
    src = " ".join(src.split())
    if len(src) > 90:
        src = src[:87] + "..."
    return f"{line.rstrip('.')} (`{src}`)"


# =====================================================================  main
def slugify(i, name):
    s = re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-").lower()[:40]
    return f"c{i:03d}-{s}"


RUN_FILE_NAMES = {"scene.toml", "derived.json", "derivation.txt", "system.data", "settings.in",
                  "log.lammps", "thermo.txt", "dump.atoms", "dump.bonds", "breaks.txt",
                  "final.restart", "run.json", "STOP", ".lock", ".reserve", "fragments.csv",
                  "summary.json", "checks.json", "sheet.png", "partial"}


def sentinels():
    """What a case must never change (other engineers edit the repository
    meanwhile, so only what a misdirected run would do is looked at): files
    of inputs/ disappearing, run files appearing in inputs/, at the top of
    the repository, in workflow/, analysis/ or in /."""
    inputs = set(os.listdir(REPO / "inputs"))
    runfiles = []
    for d in (REPO, REPO / "inputs", REPO / "workflow", REPO / "analysis", Path("/")):
        try:
            names = set(os.listdir(d))
        except OSError:
            continue
        runfiles += [str(d / n) for n in sorted(names & RUN_FILE_NAMES)]
        runfiles += [str(d / n) for n in sorted(names) if n.startswith("checkpoint.")
                     or n.startswith("fig_")]
    return inputs, set(runfiles)


def run_case(i, kind, name, fn):
    slug = slugify(i, name)
    ctx = Ctx(ROOT / "cases", slug)
    before = sentinels()
    t0 = time.monotonic()
    try:
        fields = fn(ctx)
    except NotRun as exc:
        fields = dict(command="", exit="-", happened=f"not run: {exc}", cls="not run", note="")
    except Exception as exc:   # noqa: BLE001 - a bug of this script, shown in the table
        fields = dict(command="", exit="-", happened=f"reliability.py failed: "
                      f"{type(exc).__name__}: {exc}", cls="not run", note="")
    wall = time.monotonic() - t0
    after = sentinels()
    changed = []
    if before[0] - after[0]:
        changed.append("removed from inputs/: " + ", ".join(sorted(before[0] - after[0])))
    if after[1] - before[1]:
        changed.append("run files appeared: " + ", ".join(sorted(after[1] - before[1])))
    if changed and fields["cls"] != "not run":
        fields["cls"] = "silently wrong"
        fields["note"] = (fields.get("note", "") + "; " if fields.get("note") else "") + \
            "changed: " + ", ".join(changed)
    for pid in processes_under(ctx.dir):   # anything of ours still running
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    for m in list(MOUNTS):
        if ctx.dir in m.parents:
            umount(m)
    if name in EXPECT_OK and fields["cls"] not in ("correct run", "marked partial", "not run"):
        fields["note"] = (fields.get("note", "") + "; " if fields.get("note") else "") + \
            "expected a correct run"
    fields["wall"] = wall
    shutil.rmtree(ctx.dir, ignore_errors=True)
    return Row(kind=kind, name=name, **{k: fields.get(k, "") for k in
                                        ("command", "exit", "happened", "cls", "note", "wall")})


def cell(text, limit=None):
    text = " ".join(str(text).split())
    if limit and len(text) > limit:
        text = text[:limit - 3] + "..."
    return text.replace("|", "\\|")


def markdown(rows, props, total_wall):
    out = ["# Reliability: hostile and new-user cases", "",
           "Generated by `tools/reliability.py`; regenerate with `make reliability`, i.e.",
           "", "    .venv/bin/python tools/reliability.py --out docs/reliability.md", "",
           f"{len(rows)} cases ran the real command-line tools (`python -m workflow generate|run|"
           "resume`, `python -m analysis`, and `build/lmp` on tiny decks) in temporary "
           "directories, each on the small test scene (207 elements, 1050 steps) or a variant "
           "of it, the signal cases on a 1000-element scene of 2e-3 s (auto_stop = false, "
           "checkpoints every 2e-4 s, 2 ranks). Read-only and full disks are tmpfs mounts; "
           "anything that aims at the source tree runs in a copy of it. Every case has a "
           f"timeout of at most {MAX_TIMEOUT:g} s; the whole table took {total_wall / 60:.0f} "
           "minutes on 2 cores. The table records what the tools do now.",
           "", "Classes:", "",
           "* **clean error**: non-zero exit with the tool's own one-line message (`error:` on "
           "stderr, or the workflow's `run stopped|failed|killed` line) naming the parameter or "
           "the cause; no traceback; nothing outside the run directory touched "
           "(for `build/lmp`: an `ERROR` line naming it);",
           "* **correct run**: exit 0 and `run.json` says complete/settled, and the files agree "
           "with it and with the input (for `generate`: every file written, finite and "
           "distinct positions, settings.in only `variable` lines);",
           "* **marked partial**: the analysis wrote `DIR/partial/` with `\"final\": false`;",
           "* **traceback**: a Python traceback; **crash**: killed by a signal, a segfault, an MPI "
           "abort without a message; **unclear error**: non-zero exit but no message naming the "
           "parameter or cause (or an internal error); **silently wrong**: exit 0 (or an error) "
           "with a result that contradicts the input, or a change outside the run directory; "
           "**hang**: no exit before the timeout.",
           "", "Columns: the case, the command (paths shortened: `run` is the case's run "
           "directory, `$COPY` the copy of the source tree), the exit status, what happened (the "
           "tool's error line, else the first line of stderr, trimmed), the class, and a note "
           "from the checks.", ""]
    for kind, title, text in KINDS:
        sub = [r for r in rows if r.kind == kind]
        if not sub:
            continue
        out += [f"## {title}", "", text, "", "| case | command | exit | what happened | class |",
                "|---|---|---|---|---|"]
        for r in sub:
            what = cell(r.happened, 120)
            if r.note:
                what += " — *" + cell(r.note, 140) + "*"
            out.append(f"| {cell(r.name)} | `{cell(r.command, 110)}` | {cell(r.exit)} | {what} | "
                       f"{'**' + r.cls + '**' if r.cls not in GOOD else r.cls} |")
        out.append("")
    out += ["## Totals", "", "| class | cases |", "|---|---|"]
    counts = {c: sum(1 for r in rows if r.cls == c) for c in CLASSES + ["not run"]}
    for c in CLASSES + ["not run"]:
        if c in CLASSES or counts[c]:
            out.append(f"| {c} | {counts[c]} |")
    out.append(f"| **all** | {len(rows)} |")
    out += ["", "Per kind:", "", "| kind | " + " | ".join(CLASSES) + " |",
            "|---|" + "---|" * len(CLASSES)]
    for kind, title, _ in KINDS:
        sub = [r for r in rows if r.kind == kind]
        out.append(f"| {title} | " + " | ".join(str(sum(1 for r in sub if r.cls == c))
                                                for c in CLASSES) + " |")
    out += ["", "## Property-based tests in the repository", "",
            "Test functions decorated with hypothesis's `@given` under `tests/` when this table "
            "was generated:", ""]
    if props:
        out += ["| file | test | what it checks |", "|---|---|---|"]
        out += [f"| {cell(f)} | `{cell(t)}` | {cell(w, 300)} |" for f, t, w in props]
    else:
        out.append("None.")
    out.append("")
    return "\n".join(out)


def main(argv=None):
    global ROOT
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs/reliability.md", help="Markdown file to write")
    parser.add_argument("--only", default=None, help="run only cases whose name holds this text")
    parser.add_argument("--kind", default=None, choices=[k for k, _, _ in KINDS],
                        help="run only the cases of this kind")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    args = parser.parse_args(argv)
    cases = sorted(CASES, key=lambda c: (KIND_ORDER[c[0]], c[1].lower()))
    names = [(k, n) for k, n, _ in cases]
    assert len(set(names)) == len(names), "duplicate case names"
    if args.list:
        for k, n, _ in cases:
            print(f"{k:10s} {n}")
        return 0
    if args.kind:
        cases = [c for c in cases if c[0] == args.kind]
    if args.only:
        cases = [c for c in cases if args.only.lower() in c[1].lower()]
    out_path = Path(args.out)
    if not out_path.is_absolute():
        out_path = Path.cwd() / out_path
    ROOT = Path(tempfile.mkdtemp(prefix="reliability-"))

    def _terminate(signum, frame):     # so that the finally below cleans up
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _terminate)
    rows = []
    t0 = time.monotonic()
    try:
        for i, (kind, name, fn) in enumerate(cases):
            row = run_case(i, kind, name, fn)
            rows.append(row)
            print(f"[{time.monotonic() - t0:6.1f} s] {row.cls:15s} {kind:9s} {name} "
                  f"({row.wall:.1f} s)", flush=True)
    except KeyboardInterrupt:
        print("interrupted: writing the cases done so far", file=sys.stderr)
    finally:
        for p in STARTED:
            if p.poll() is None:
                _kill_group(p.pid)
        for m in list(MOUNTS):
            umount(m)
        if ROOT is not None:
            for pid in processes_under(ROOT):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            shutil.rmtree(ROOT, ignore_errors=True)
    total = time.monotonic() - t0
    text = markdown(rows, property_tests(), total)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(text)
    counts = {c: sum(1 for r in rows if r.cls == c) for c in CLASSES + ["not run"]}
    print(f"{len(rows)} cases in {total:.0f} s: " +
          ", ".join(f"{c} {n}" for c, n in counts.items() if n) + f"; wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
