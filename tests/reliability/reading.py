# SPDX-License-Identifier: GPL-2.0-or-later
"""What the checks read of a run directory.

Through :mod:`rundir` where it has a reader (``run.json``, ``derived.json``
and ``summary.json``: :func:`rundir.formats.read_json`; ``thermo.txt``'s
last step: :func:`rundir.formats.read_thermo_ends`; ``breaks.txt``:
:meth:`rundir.RunDir.breaks`; the checkpoints: :meth:`rundir.RunDir.checkpoints`),
here where it has none: the positions of ``system.data`` and its count of
``Masses`` sections (:class:`rundir.formats.DataFile` holds no positions
and refuses a second section instead of counting it), and the
``timestep`` commands of ``log.lammps``.

A check reads what a tool left, which may be anything: a reader here
answers ``None`` (or -1, or nothing) for a file that is missing or
unreadable, and the check says what it expected instead.
"""
import math
from pathlib import Path
import re

from rundir import RunDir
from rundir.files import CHECKPOINT_NAME, DERIVED_FILE, RUN_JSON, THERMO_FILE
from rundir.formats import read_json as _read_json, read_thermo_ends


def read_json(path):
    """The JSON object in ``path``, or None if it is missing or unreadable."""
    try:
        return _read_json(path)
    except (OSError, ValueError):      # rundir.formats.RunFileError is a ValueError
        return None


def run_json(run_dir):
    """``run.json`` as written (not :func:`rundir.state.read_state`'s
    reading of it), or None."""
    return read_json(Path(run_dir) / RUN_JSON)


def derived(run_dir):
    """``derived.json`` of ``run_dir`` as written (its JSON document, not
    :class:`rundir.records.Derived`'s reading of it: the judges look for
    what that reading would refuse, a NaN among them), or None."""
    return read_json(Path(run_dir) / DERIVED_FILE)


def nonfinite(obj):
    """The first value in a parsed JSON document that is not finite, as
    JSON spells it (``NaN``, ``Infinity``, ``-Infinity``), or None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "NaN" if math.isnan(obj) else ("Infinity" if obj > 0 else "-Infinity")
    if isinstance(obj, dict):
        obj = list(obj.values())
    if isinstance(obj, list):
        for v in obj:
            bad = nonfinite(v)
            if bad:
                return bad
    return None


def thermo_step(run_dir):
    """Last step in thermo.txt (a complete line), or -1."""
    try:
        _, last = read_thermo_ends(Path(run_dir) / THERMO_FILE)
    except (OSError, ValueError):
        return -1
    return -1 if last is None else last["step"]


def breaks(run_dir):
    """``breaks.txt`` of ``run_dir`` (a DataFrame); FileNotFoundError when
    missing, RunFileError when malformed."""
    return RunDir(run_dir).breaks()


def checkpoints(run_dir):
    """``[(step, path)]`` of the checkpoints in ``run_dir``, in step order."""
    return RunDir(run_dir).checkpoints()


def checkpoint_step(path):
    """The step in a checkpoint's name (``checkpoint.{step}.restart...``)."""
    head = CHECKPOINT_NAME.split("{step}")[0]
    return int(Path(path).name[len(head):].split(".", 1)[0])


# ---------------------------------------------------------------------- no reader in rundir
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


def masses_sections(path):
    """How many ``Masses`` sections a data file has."""
    return Path(path).read_text(errors="replace").count("\nMasses")


def log_timesteps(path):
    """The values of the ``timestep`` commands echoed in a LAMMPS log, in
    order ([] when there is no log)."""
    path = Path(path)
    log = path.read_text(errors="replace") if path.exists() else ""
    return re.findall(r"^\s*timestep\s+(\S+)", log, re.M)
