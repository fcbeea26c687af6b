"""The project's command lines (``python -m workflow``, ``python -m
analysis``) for tests: in a new interpreter, as a user runs them, or inside
the test's own process.

A new interpreter spends about a second importing numpy, scipy and pandas
before the command starts, more than most commands the tests give take
(a refused resume, a generate, a run of 200 elements). Where a test is not
about the process itself (signals, kills, exit through ``__main__``, a
changed environment that must reach the interpreter's start), it runs the
command's ``main(argv)`` in its own process instead: the same parser, the
same code and the same exit status, with stdout and stderr captured as
text and the signal handlers, working directory and environment put back
afterwards.
"""
import contextlib
import importlib
import io
import os
from pathlib import Path
import signal
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent
MPI_ROOT = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
_MAINS = {"workflow": "workflow.cli", "analysis": "analysis.__main__"}


def in_new_process(package, *args, env=None, cwd=REPO, timeout=300):
    """``python -m package args`` in a new interpreter."""
    return subprocess.run([sys.executable, "-m", package, *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ, **MPI_ROOT, **(env or {})))


@contextlib.contextmanager
def _restored(env, cwd):
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    saved_env, saved_cwd = dict(os.environ), os.getcwd()
    os.environ.update({**MPI_ROOT, **(env or {})})
    os.chdir(cwd)
    try:
        yield
    finally:
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def in_this_process(package, *args, env=None, cwd=REPO):
    """``main([*args])`` of ``package``'s command line, here."""
    argv = [str(a) for a in args]
    main = importlib.import_module(_MAINS[package]).main
    out, err = io.StringIO(), io.StringIO()
    with _restored(env, cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:     # argparse's usage errors
            status = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess([package, *argv], status, out.getvalue(), err.getvalue())


def workflow(*args, **kw):
    """``python -m workflow args``, in this process."""
    return in_this_process("workflow", *args, **kw)


def analysis(*args, **kw):
    """``python -m analysis args``, in this process."""
    return in_this_process("analysis", *args, **kw)
