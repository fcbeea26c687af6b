# SPDX-License-Identifier: GPL-2.0-or-later
"""Judging a command: its class (clean error, correct run, ...) and a note.

:func:`judge` classifies what a command did from its exit, its output and
the files it left; the ``ok_*`` and ``default_ok`` factories check the run
directory of a command that exited 0, the ``err`` checks (``ok_error_state``,
``says_running_wrongly``) the state an error exit left.
"""
import math
from pathlib import Path
import re
import shlex
import signal

from rundir.files import (CATALOG_FILE, DATA_FILE, DERIVED_FILE, FINAL_RESTART, GENERATED,
                          LOG_FILE, PARTIAL_DIR, RUN_JSON, SETTINGS_FILE, SUMMARY_FILE,
                          THERMO_FILE)

from .process import deck_processes
from .reading import (data_atoms, derived, log_timesteps, masses_sections, nonfinite,
                      read_json, run_json, thermo_step)

CLASSES = ["clean error", "correct run", "marked partial", "traceback", "crash",
           "unclear error", "silently wrong", "hang"]
GOOD = {"clean error", "correct run", "marked partial"}

TRACEBACK = "Traceback (most recent call last)"
_CRASH = re.compile(r"Segmentation fault|signal 11|Signal: Segmentation|core dumped|"
                    r"exited on signal|Aborted|double free|corrupted (size|double-linked|top)|Bus error|"
                    r"Floating point exception|std::bad_alloc|terminate called")


# ---------------------------------------------------------------------- what a command said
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


# ---------------------------------------------------------------------- the class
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


def outcome(ctx, res, cls, note=""):
    """The row fields (command, exit, message, class, note)."""
    return dict(command=ctx.show(shlex.join(res.cmd)), exit=exit_text(res),
                happened=ctx.show(headline(res)), cls=cls, note=ctx.show(note), wall=res.wall)


def simple(ctx, res, **kw):
    cls, note = judge(ctx, res, **kw)
    return outcome(ctx, res, cls, note)


# ---------------------------------------------------------------------- checks of run directories
def check_generated(run_dir):
    """Problems of a generated run directory (empty: none)."""
    run_dir = Path(run_dir)
    problems = []
    for name in GENERATED:
        if not (run_dir / name).is_file():
            problems.append(f"{name} missing")
    if problems:
        return problems
    bad = nonfinite(derived(run_dir))
    if bad:
        problems.append(f"{DERIVED_FILE} holds {bad}")
    data = run_dir / DATA_FILE
    try:
        n, coords = data_atoms(data)
        if any(not all(map(math.isfinite, c)) for c in coords):
            problems.append(f"{DATA_FILE}: non-finite coordinates")
        elif len(set(coords)) != len(coords):
            problems.append(f"{DATA_FILE}: {len(coords) - len(set(coords))} of {len(coords)} "
                            "elements share a position with another")
        if n is not None and n != len(coords):
            problems.append(f"{DATA_FILE}: {n} atoms declared, {len(coords)} listed")
        masses = masses_sections(data)
        if masses != 1:
            problems.append(f"{DATA_FILE}: {masses} Masses sections")
    except (OSError, ValueError, IndexError) as exc:
        problems.append(f"{DATA_FILE} unreadable ({exc})")
    settings = (run_dir / SETTINGS_FILE).read_text(errors="replace")
    for ln in settings.splitlines():
        if ln.strip() and not ln.lstrip().startswith("#") and not ln.startswith("variable "):
            problems.append(f"{SETTINGS_FILE}: a command line {ln[:40]!r}")
    return problems


def check_complete(run_dir):
    """(state, problems) of a finished run directory."""
    run_dir = Path(run_dir)
    info = run_json(run_dir)
    if info is None:
        return None, [f"no readable {RUN_JSON}"]
    state = info.get("state")
    problems = check_generated(run_dir)
    if state in ("complete", "settled"):
        final = run_dir / FINAL_RESTART
        if not final.is_file() or final.stat().st_size == 0:
            problems.append(f"{FINAL_RESTART} missing or empty")
        step = thermo_step(run_dir)
        if info.get("steps") != step:
            problems.append(f"{RUN_JSON} steps {info.get('steps')} but {THERMO_FILE} ends at {step}")
        if state == "complete" and step != info.get("nsteps_planned"):
            problems.append(f"complete at step {step} of {info.get('nsteps_planned')}")
        d = derived(run_dir) or {}
        if d.get("numerics", {}).get("dt") not in (None, info.get("dt")):
            problems.append(f"{RUN_JSON} dt {info.get('dt')} != derived dt {d['numerics']['dt']}")
        m = log_timesteps(run_dir / LOG_FILE)
        if m and info.get("dt") is not None:
            try:
                if float(m[-1]) != float(info["dt"]):
                    problems.append(f"{LOG_FILE} timestep {m[-1]} != {RUN_JSON} dt {info['dt']}")
            except ValueError:
                pass
    return state, problems


def default_ok(ctx, run_dir=None):
    """Exit 0 of generate, run or resume: the run directory agrees."""
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        if (d / RUN_JSON).exists():
            state, problems = check_complete(d)
            if state not in ("complete", "settled"):
                return "silently wrong", f"exit 0 but {RUN_JSON} says {state!r}"
            if problems:
                return "silently wrong", "; ".join(problems[:3])
            return "correct run", f"{state}, step {thermo_step(d)}"
        if (d / SETTINGS_FILE).exists():
            problems = check_generated(d)
            if problems:
                return "silently wrong", "; ".join(problems[:3])
            return "correct run", "generated (no run asked)"
        return "silently wrong", "exit 0 but no run directory written"
    return ok


def ok_partial(ctx, run_dir=None):
    """Exit 0 of an analysis --partial of a run that is not final."""
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        s = read_json(d / PARTIAL_DIR / SUMMARY_FILE)
        if s is not None and s.get("final") is False:
            stray = [n for n in (SUMMARY_FILE, CATALOG_FILE, "sheet.png") if (d / n).exists()]
            if stray:
                return "silently wrong", "partial, but final-looking outputs in DIR: " + ", ".join(stray)
            return "marked partial", f"{PARTIAL_DIR}/{SUMMARY_FILE} final=false, state {s.get('run_state')}"
        s = read_json(d / SUMMARY_FILE)
        if s is not None:
            return "silently wrong", f"a final-looking {SUMMARY_FILE} (final={s.get('final')}) for a run that is not final"
        return "silently wrong", f"exit 0 but no {SUMMARY_FILE}"
    return ok


def ok_analysis(ctx, run_dir=None):
    """Exit 0 of the analysis of a final run: summary final, matches run.json."""
    def ok(res):
        d = Path(run_dir or ctx.run_dir)
        s = read_json(d / SUMMARY_FILE)
        info = run_json(d) or {}
        if s is None:
            if read_json(d / PARTIAL_DIR / SUMMARY_FILE):
                return ok_partial(ctx, d)(res)
            return "silently wrong", f"exit 0 but no {SUMMARY_FILE}"
        if not s.get("final"):
            return "silently wrong", f"{SUMMARY_FILE} final=false in DIR itself"
        if info.get("state") not in ("complete", "settled"):
            return "silently wrong", f"final catalog of a run that is {info.get('state')!r}"
        if s.get("steps") != info.get("steps"):
            return "silently wrong", f"summary steps {s.get('steps')} != {RUN_JSON} steps {info.get('steps')}"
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
        info = run_json(run_dir or ctx.run_dir)
        state = None if info is None else info.get("state")
        if state not in expected:
            return "silently wrong", f"{RUN_JSON} says {state!r}, expected {'/'.join(map(str, expected))}"
        return None
    return check
