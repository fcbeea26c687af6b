# SPDX-License-Identifier: GPL-2.0-or-later
"""The kinds of case, the register of cases, and the scene case (a scene,
one command on it, judged).

A case is ``(kind, name, fn)``: ``fn(ctx)`` runs the case in its sandbox
(:class:`~.context.Ctx`) and returns the row fields (:func:`~.judging.outcome`).
The modules of :mod:`.cases` register theirs when imported, with
``@case(kind, name)`` or :func:`add`.
"""
from .judging import simple

#: (kind, title, what the kind covers), in the order of the table.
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

CASES = []
#: (kind, name) of the cases that run alone, no other case of the session
#: beside them (``alone=True``), because their outcome depends on time:
#:
#: * they carry the 1000-element scene on two ranks to its end (up to
#:   105,420 steps) within their timeout, and two MPI ranks that wait on
#:   each other spin: a resume from the start went at 4,600 steps/s alone
#:   (23 s of its 60 s), at 525 steps/s beside the cases of two other
#:   pytest workers on the two cores (it timed out);
#: * they send a signal after a fixed delay, chosen for the phase of the
#:   tool it must land in (starting, working, generating) when the tool has
#:   the cores to itself; beside the cases of two other workers the tool
#:   is slower and the signal may land elsewhere (a SIGTERM 2.5 s into an
#:   analysis failed its case once in a parallel run; alone it lands while
#:   the analysis works).
ALONE = set()


def case(kind, name, alone=False):
    def deco(fn):
        add(kind, name, fn, alone)
        return fn
    return deco


def add(kind, name, fn, alone=False):
    CASES.append((kind, name, fn))
    if alone:
        ALONE.add((kind, name))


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


def scene_case(kind, name, data, names=(), command="generate", extra=(), timeout=60.0,
               ok=None, want=None, err=None):
    """A case that writes ``data`` (a dict, TOML text or bytes) as its scene
    and runs ``python -m workflow COMMAND scene --out run EXTRA`` on it;
    ``ok``, ``err``: factories ``f(ctx)`` of the checks of :func:`~.judging.judge`.
    A run without ``names`` is meant to succeed (:data:`EXPECT_OK`)."""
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
