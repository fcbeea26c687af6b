"""Property-based tests (hypothesis): whatever a file of a run directory
holds (arbitrary bytes, or a valid file written by analysis.testing with
lines deleted, duplicated or replaced, tokens flipped to text or odd numbers,
bytes inserted, the file cut at any offset), the readers return a value or
raise RunFileError / FileNotFoundError, and run_analysis raises nothing
else but RunNotFinal (and leaves no temporary file behind).

The examples are derandomized (a fixed sequence, no example database), so
CI sees the same inputs on every run; make test-long runs four times as many
of each reader's (400 against 100).
"""

import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from conftest import examples
from hypothesis import strategies as st

from analysis import (
    RunFileError, read_atom_dump, read_bond_dump, read_breaks, read_data_file, read_json,
    read_log_thermo, read_thermo, run_analysis,
)
import analysis.figures
import analysis.pipeline
from rundir.formats import RunNotFinal
from analysis.testing import write_run_dir, write_tiny_run

ALLOWED = (RunFileError, FileNotFoundError)

# a mutated break record often disagrees with the surviving bonds: warned, not an error
pytestmark = pytest.mark.filterwarnings("ignore:.*the break record implies:UserWarning")

#: Reproducible: the same examples on every run, nothing stored between runs.
FUZZ = dict(derandomize=True, database=None, deadline=None, print_blob=True,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

LOG = """LAMMPS (2 Aug 2023)
units si
   Step          Time          KinEng         PotEng         TotEng
         0   0              10             0              10
        50   0.005          5              0              5
Loop time of 0.01 on 1 procs for 50 steps with 9 atoms

   Step          Time          KinEng         PotEng         TotEng
        50   0.005          5              0              5
WARNING: something (src/x.cpp:1)
       100   0.01           2.5            0              2.5
Loop time of 0.01 on 1 procs for 50 steps with 9 atoms
Total wall time: 0:00:00
"""

#: derived.json as the workflow writes it (the part the analysis reads): the
#: future-contacts check runs on the fuzzed run directories too.
DERIVED = {"bodies": {"a": {"type": 1, "material": "m"}, "b": {"type": 2, "material": "m"},
                      "c": {"type": 3, "material": "n"}},
           "materials": {"m": {"r0": 0.009}, "n": {"r0": 0.008}}}

READERS = {
    "dump.atoms": read_atom_dump,
    "dump.bonds": read_bond_dump,
    "breaks.txt": read_breaks,
    "thermo.txt": read_thermo,
    "log.lammps": read_log_thermo,
    "system.data": read_data_file,
    "run.json": read_json,
    "derived.json": read_json,
}

#: Tokens that break naive parsers: special floats, numbers too large for
#: int64 / float64 / float32, negative and non-integer ids, the int()
#: digit limit, keywords of the formats, bytes that are not text.
TOKENS = [
    "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400", "1e39", "3.5e38", "1e308",
    "1e-320", "-1", "0", "-0", "1.5", "2.0", "-7.25", "9" * 25, "9" * 5000, "9223372036854775808",
    "4294967297", "1e18", "abc", "", "#", "# x", "ITEM:", "ITEM: TIMESTEP", "ITEM: ATOMS id",
    "ITEM: NUMBER OF ATOMS", "\x00", "é", "\u2028", "\x0c", "\r", "0x1F", "1_000", "+3", "\u0663",
    '"', "'", ",", "Step", "Loop time of", "Atoms", "Bonds", "Masses", "Velocities", "atoms", "bonds",
    "{", "}", "[", "]", "null", "true", "NaN}", '"state": "killed"', "[" * 3000,
]

token = st.one_of(st.sampled_from(TOKENS), st.text(max_size=12),
                  st.integers(-2 ** 70, 2 ** 70).map(str),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr))
line_text = st.one_of(token, st.lists(token, max_size=8).map(" ".join))


def _encode(text):
    # surrogatepass: hypothesis text may hold lone surrogates, which make
    # invalid UTF-8 (welcome here)
    return text.encode("utf-8", "surrogatepass")


@st.composite
def mutation(draw):
    kind = draw(st.sampled_from(["delete", "duplicate", "replace", "token", "truncate", "insert",
                                 "swap", "blank", "count"]))
    pos = draw(st.integers(0, 10 ** 6))
    if kind == "count":    # a step, a row count, a header count: blocks whose counts disagree
        return kind, pos, str(draw(st.one_of(st.integers(-3, 40), st.sampled_from([2 ** 31, 2 ** 53 + 1,
                                                                                   2 ** 63, 10 ** 30])))).encode()
    if kind in ("replace", "insert"):
        return kind, pos, _encode(draw(line_text)) + (b"\n" if kind == "replace" else b"")
    if kind == "token":
        return kind, pos, draw(st.integers(0, 20)), _encode(draw(token))
    if kind == "swap":
        return kind, pos, draw(st.integers(0, 10 ** 6))
    return kind, pos


def mutate(data: bytes, mutations) -> bytes:
    """Apply ``mutations`` (from :func:`mutation`) to the bytes of a file."""
    for m in mutations:
        kind, pos = m[0], m[1]
        lines = data.splitlines(keepends=True)
        if kind == "truncate":
            data = data[:pos % (len(data) + 1)]
            continue
        if kind == "insert":
            at = pos % (len(data) + 1)
            data = data[:at] + m[2] + data[at:]
            continue
        if not lines:
            lines = [b""]
        i = pos % len(lines)
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "replace":
            lines[i] = m[2]
        elif kind == "blank":
            lines.insert(i, b"\n")
        elif kind == "count":
            counts = [k for k, line in enumerate(lines) if len(line.split()) == 1 or
                      (len(line.split()) == 2 and line.split()[1] in (b"atoms", b"bonds"))]
            if counts:
                k = counts[pos % len(counts)]
                words = lines[k].split()
                lines[k] = b" ".join([m[2]] + words[1:]) + b"\n"
        elif kind == "swap":
            k = m[2] % len(lines)
            lines[i], lines[k] = lines[k], lines[i]
        elif kind == "token":
            words = lines[i].split()
            end = b"\n" if lines[i].endswith(b"\n") else b""
            if words:
                words[m[2] % len(words)] = m[3]
            else:
                words = [m[3]]
            lines[i] = b" ".join(words) + end
        data = b"".join(lines)
    return data


mutations = st.lists(mutation(), min_size=1, max_size=4)


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A valid tiny run directory (every file the readers read)."""
    d = tmp_path_factory.mktemp("fuzz") / "run"
    write_tiny_run(d)
    (d / "log.lammps").write_text(LOG)
    (d / "derived.json").write_text(json.dumps(DERIVED, indent=2) + "\n")
    return d


def _read(reader, path):
    try:
        reader(path)
    except ALLOWED as exc:
        assert str(path) in str(exc), f"the error does not name the file: {exc}"


@pytest.mark.parametrize("name", list(READERS))
def test_valid_files_read(template, name):
    READERS[name](template / name)


@pytest.mark.parametrize("name", list(READERS))
@settings(max_examples=examples(100, 400), **FUZZ)
@given(data=st.binary(max_size=600))
def test_readers_on_arbitrary_bytes(tmp_path_factory, name, data):
    path = tmp_path_factory.getbasetemp() / f"bytes_{name}"
    path.write_bytes(data)
    _read(READERS[name], path)


@pytest.mark.parametrize("name", list(READERS))
@settings(max_examples=examples(100, 400), **FUZZ)
@given(muts=mutations)
def test_readers_on_mutated_files(template, tmp_path_factory, name, muts):
    path = tmp_path_factory.getbasetemp() / f"mutated_{name}"
    path.write_bytes(mutate((template / name).read_bytes(), muts))
    _read(READERS[name], path)


ANALYSED = ["dump.atoms", "dump.bonds", "breaks.txt", "thermo.txt", "system.data", "run.json", "derived.json"]


@settings(max_examples=30, **FUZZ)
@given(files=st.lists(st.sampled_from(ANALYSED), min_size=1, max_size=2, unique=True),
       muts=st.lists(mutations, min_size=2, max_size=2), partial=st.booleans())
def test_run_analysis_on_mutated_run_dirs(template, files, muts, partial):
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "run"
        shutil.copytree(template, d)
        for name, m in zip(files, muts):
            (d / name).write_bytes(mutate((template / name).read_bytes(), m))
        try:
            summary = run_analysis(d, pictures=False, partial=partial, figures=False)
        except (RunNotFinal, *ALLOWED) as exc:
            assert "\n" not in str(exc).strip() or isinstance(exc, FileNotFoundError), str(exc)
        else:
            out = d if summary["final"] else d / "partial"
            assert json.loads((out / "summary.json").read_text()) == summary
        leftovers = [p.name for p in d.rglob(".*")]
        assert not leftovers, f"temporary files left: {leftovers}"


@settings(max_examples=20, **FUZZ)
@given(state=st.one_of(st.none(), st.sampled_from(["running", "complete", "settled", "stopped", "killed",
                                                   "failed", "bogus"]), st.integers(), st.lists(st.integers())),
       fields=st.dictionaries(st.sampled_from(["steps", "nsteps_planned", "detail", "limit", "signal", "error",
                                               "dt", "wall_time_s", "end"]),
                              st.one_of(st.none(), st.booleans(), st.integers(-2 ** 64, 2 ** 64),
                                        st.floats(), st.text(max_size=30), st.lists(st.integers(), max_size=2))),
       partial=st.booleans())
def test_run_analysis_on_any_run_json(template, state, fields, partial):
    """run.json of any shape: valid JSON with odd states and field types."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "run"
        shutil.copytree(template, d)
        info = dict(fields)
        if state is not None:
            info["state"] = state
        (d / "run.json").write_text(json.dumps(info))
        try:
            summary = run_analysis(d, pictures=False, partial=partial, figures=False)
        except (RunNotFinal, *ALLOWED):
            pass
        else:
            assert summary["final"] == (summary["run_state"] in ("complete", "settled"))


def _magnitude(lo, hi):
    """Floats of either sign spread over the decades 10**lo .. 10**hi, and 0."""
    return st.one_of(st.just(0.0), st.builds(lambda m, e, neg: (-1) ** neg * m * 10.0 ** e,
                                             st.floats(1, 9.99), st.integers(lo, hi), st.integers(0, 1)))


@st.composite
def run_values(draw):
    """Valid files with odd but possible numbers: one element, all at rest or
    all moving together (one fragment at rest in the centre-of-mass frame),
    masses and speeds of any decade that float32 holds, E0 = 0 or < 0."""
    n = draw(st.integers(1, 10))
    types = draw(st.lists(st.integers(1, 3), min_size=n, max_size=n))
    type_masses = {t: draw(st.floats(1e-300, 1e300)) for t in (1, 2, 3)}
    scale = draw(st.sampled_from([0.0, 1e-30, 1.0, 1e30]))
    motion = draw(st.sampled_from(["rest", "together", "random"]))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    x = rng.normal(size=(n, 3)) * draw(st.sampled_from([1e-30, 1e-3, 1.0, 1e30]))
    v = {"rest": np.zeros((n, 3)), "together": np.ones((n, 3)) * scale,
         "random": rng.normal(size=(n, 3)) * scale}[motion]
    pairs = [(i, j) for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    final = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=12)) if pairs else []
    steps = draw(st.sampled_from([(0,), (0, 10), (0, 5, 2 ** 40)]))
    ke = [draw(_magnitude(-300, 300)) for _ in steps]
    pe = [draw(_magnitude(-300, 300)) for _ in steps]
    return dict(ids=np.arange(1, n + 1), types=types, type_masses=type_masses,
                positions=np.array([x] * len(steps)), velocities=np.array([v] * len(steps)),
                initial_bonds=np.array(pairs[:12] if pairs else np.zeros((0, 2), int)).reshape(-1, 2),
                final_bonds=np.array(final, dtype=int).reshape(-1, 2), steps=steps, ke=ke, pe=pe,
                dt=draw(st.sampled_from([1e-300, 1e-9, 1.0])))


@settings(max_examples=examples(3, 10), **FUZZ)
@given(values=run_values())
def test_run_analysis_on_generated_runs(values, monkeypatch_module):
    """Well-formed run directories with odd numbers: the analysis and the
    figures go through or raise RunFileError. (The sheet repeats the
    figures' drawing code: only its text is built here, to save time.)"""
    with tempfile.TemporaryDirectory() as tmp:
        v = dict(values)
        d = write_run_dir(Path(tmp) / "run", v.pop("ids"), v.pop("types"), v.pop("type_masses"),
                          v.pop("positions"), v.pop("velocities"), v.pop("initial_bonds"),
                          v.pop("final_bonds"), **v)
        try:
            summary = run_analysis(d, pictures=False)
        except ALLOWED:
            return
        assert all(math.isfinite(x) for x in (summary["largest_fraction"], summary["median_speed_m_s"]))
        assert (d / "fig_speed_mass.png").exists() and json.loads((d / "summary.json").read_text()) == summary


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    mp.setattr(analysis.figures, "write_sheet",
               lambda path, title, summary, *args, **kwargs: analysis.figures._summary_text(summary))
    yield mp
    mp.undo()
