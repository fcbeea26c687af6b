"""Readers for the files of a run directory, and atomic writers.

Every reader fails with :class:`RunFileError` (a :class:`ValueError`) naming
the file and the problem when the file is truncated or malformed, whatever
its content (bytes that are not UTF-8, numbers too large, ``nan``/``inf``
where a finite value is needed, negative or non-integer ids, counts that
disagree, an empty file), and with :class:`FileNotFoundError` naming the file
when it is missing; nothing else escapes (``tests/test_analysis_fuzz.py``).

Files read (all text, SI units):

``dump.atoms``
    LAMMPS ``dump custom`` with ``id type mass x y z vx vy vz`` (several
    snapshots, shrink-wrapped box), read in double precision one snapshot
    at a time; see :func:`read_atom_dump` (and :func:`analysis.universe.run_universe`
    for an MDAnalysis ``Universe`` of a run).
``dump.bonds``
    LAMMPS ``dump local`` of the surviving bonds (atom id 1, atom id 2, bond
    type), one snapshot per atom snapshot; see :func:`read_bond_dump`.
``breaks.txt``
    The break record, one line ``step time id1 id2 x y z length`` per broken
    bond; see :func:`read_breaks`.
``thermo.txt``
    ``fix print`` history ``step time_s ke_J pe_J etotal_J bonds_left
    bonds_broken``; see :func:`read_thermo`. :func:`read_log_thermo` reads the
    thermo table of ``log.lammps`` instead.
``system.data``
    LAMMPS data file, ``atom_style bond``; see :func:`read_data_file`.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

# pandas is imported where a table is made: a run's start-up, which reads
# no table, then takes 0.6 s less
if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "RunFileError",
    "RunNotFinal",
    "AtomTrajectory",
    "BondSnapshots",
    "DataFile",
    "read_atom_dump",
    "read_bond_dump",
    "read_breaks",
    "read_thermo",
    "read_thermo_ends",
    "read_log_thermo",
    "read_log",
    "LammpsLog",
    "RunBlock",
    "read_data_file",
    "read_json",
    "read_outcome",
]


class RunFileError(ValueError):
    """A file of a run directory is truncated or malformed.

    The message starts with the file's path.
    """

    def __init__(self, path, problem):
        self.path = Path(path)
        super().__init__(f"{path}: {problem}")


class RunNotFinal(RunFileError):
    """The run directory holds a run that is not final (its ``run.json``
    state is not ``complete`` or ``settled``, or there is no ``run.json``):
    its catalog would not be final. ``state`` is the state read (None
    without ``run.json``), ``info`` the content of ``run.json``."""

    def __init__(self, run_dir, problem, state=None, info=None):
        super().__init__(run_dir, problem)
        self.state = state
        self.info = info or {}


#: Largest atom id, step or type accepted: integers above 2**53 do not
#: survive a float64 column, and LAMMPS's own are 64-bit at most.
MAX_INT = 2 ** 53


def _one_line(text, limit=60):
    """``text`` stripped and shortened for a message, as a repr."""
    return repr(text.strip()[:limit])


def _not_utf8(path, exc):
    return RunFileError(path, f"not a text file: it holds bytes that are not UTF-8 "
                              f"({exc.reason}; a corrupted or binary file?)")


def _check_numbers(path, values, what, integer=False, lo=None, hi=None):
    """Raise RunFileError unless every value of ``values`` is finite (and an
    integer in ``[lo, hi]`` when asked); ``what`` names the column."""
    values = np.asarray(values, dtype=np.float64)
    if not values.size:
        return
    bad = ~np.isfinite(values)
    if bad.any():
        raise RunFileError(path, f"{what}: non-finite value {values[bad][0]!r} (nan or inf; the run blew up?)")
    if integer:
        bad = values != np.round(values)
        if bad.any():
            raise RunFileError(path, f"{what}: {values[bad][0]!r} is not an integer")
    if lo is not None and (values < lo).any():
        raise RunFileError(path, f"{what}: {values[values < lo][0]:.17g} is below {lo}")
    hi = MAX_INT if (hi is None and integer) else hi
    if hi is not None and (values > hi).any():
        raise RunFileError(path, f"{what}: {values[values > hi][0]:.17g} is above {hi}")


def _require(path) -> Path:
    """``path`` if it is a regular file to read: a directory, a missing file
    or a symbolic link that leads out of the file's directory (a run
    directory is untrusted input: it may point at any file of the reader's)
    is refused."""
    path = Path(path)
    if path.is_symlink():
        home = path.parent.resolve()
        target = path.resolve()
        if not target.is_relative_to(home):
            raise RunFileError(path, f"a symbolic link out of its directory (to {target}): not read")
    if path.is_dir():
        raise RunFileError(path, "is a directory, not a file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file is missing")
    return path


# --------------------------------------------------------------------------
# LAMMPS dump files (custom and local): a validating block scanner


@dataclass(frozen=True)
class _DumpBlock:
    """Header of one snapshot of a LAMMPS text dump, and where its rows are."""

    step: int
    n_rows: int
    box: np.ndarray  # (3, 2) lo, hi
    columns: tuple
    start: int       # byte offset of the first data row
    end: int         # byte offset just past the last data row


_CHUNK = 1 << 22
_MIN_CHUNK = 1 << 16
_ROW_BYTES = 160


def _scan_dump(path: Path, count_item: str, rows_item: str):
    """Walk a LAMMPS text dump snapshot by snapshot, checking its structure,
    without parsing the data rows (they are counted and located).

    Parameters
    ----------
    path : Path
        The dump file.
    count_item : str
        ``"NUMBER OF ATOMS"`` (dump custom) or ``"NUMBER OF ENTRIES"``
        (dump local).
    rows_item : str
        ``"ATOMS"`` or ``"ENTRIES"``.

    Returns
    -------
    list of _DumpBlock

    Raises
    ------
    RunFileError
        On a missing item line, a bad number, a snapshot with fewer data
        lines than announced, a last data line with the wrong number of
        fields (a file cut in the middle of a line), bytes that are not
        UTF-8 in a header.
    """
    blocks = []
    with open(path, "rb") as fh:
        scanner = _DumpScanner(path, fh)
        while True:
            block = scanner.snapshot(count_item, rows_item)
            if block is None:
                break
            blocks.append(block)
    if not blocks:
        raise RunFileError(path, "empty: no snapshot found")
    return blocks


class _DumpScanner:
    """One pass of :func:`_scan_dump` over an open dump: the file, and the
    number of the line last read (for the messages). Its methods are called
    per snapshot, never per data row: the rows are skipped a chunk at a
    time."""

    def __init__(self, path, fh):
        self.path = path
        self.fh = fh
        self.lineno = 0

    def text(self, raw):
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _not_utf8(self.path, exc) from None

    def next_line(self, what):
        line = self.fh.readline()
        self.lineno += 1
        if not line:
            raise RunFileError(self.path, f"truncated: file ends where {what} was expected "
                                          f"(line {self.lineno})")
        return self.text(line)

    def expect_item(self, name):
        line = self.next_line(f"'ITEM: {name}'")
        if not line.startswith(f"ITEM: {name}"):
            raise RunFileError(self.path, f"line {self.lineno}: expected 'ITEM: {name}', "
                                          f"found {_one_line(line)}")
        return line

    def read_count(self, what):
        # one non-negative integer alone on its line, as LAMMPS writes it
        line = self.next_line(what)
        try:
            value = int(line)
        except ValueError:
            raise RunFileError(self.path, f"line {self.lineno}: expected {what}, "
                                          f"found {_one_line(line)}") from None
        if not 0 <= value <= MAX_INT:
            raise RunFileError(self.path, f"line {self.lineno}: {what} {value} is out of range 0..{MAX_INT}")
        return value

    def snapshot(self, count_item, rows_item):
        """The next snapshot's :class:`_DumpBlock`, the file left just past
        its rows; None at the end of the file."""
        first = self.fh.readline()
        self.lineno += 1
        if not first:
            return None
        if not first.strip():
            # LAMMPS writes no blank line; one at the very end is harmless
            for line in self.fh:
                if line.strip():
                    raise RunFileError(self.path, f"line {self.lineno}: blank line between snapshots")
            return None
        first = self.text(first)
        if not first.startswith("ITEM: TIMESTEP"):
            raise RunFileError(self.path, f"line {self.lineno}: expected 'ITEM: TIMESTEP', "
                                          f"found {_one_line(first)}")
        step = self.read_count("a time step number")
        self.expect_item(count_item)
        n_rows = self.read_count("a row count")
        box = self.read_box()
        columns = self.read_columns(rows_item)
        start, end = self.skip_rows(n_rows, step)
        if n_rows:
            self.check_last_row(start, end, step, columns)
        return _DumpBlock(step, n_rows, box, columns, start, end)

    def read_box(self):
        """The ``BOX BOUNDS`` item of an orthogonal box, as (3, 2) lo, hi."""
        header = self.expect_item("BOX BOUNDS")
        if len(header.split()) not in (3, 6):
            raise RunFileError(self.path, f"line {self.lineno}: only orthogonal boxes are read "
                                          f"('ITEM: BOX BOUNDS' and three boundary flags), "
                                          f"found {_one_line(header)}")
        box = np.zeros((3, 2))
        for d in range(3):
            line = self.next_line("a box bounds line")
            try:
                lo_hi = [float(v) for v in line.split()]
            except ValueError:
                lo_hi = []
            if len(lo_hi) != 2 or not np.all(np.isfinite(lo_hi)):
                raise RunFileError(self.path, f"line {self.lineno}: bad box bounds {_one_line(line)} "
                                              "(two finite numbers expected)")
            box[d] = lo_hi
        return box

    def read_columns(self, rows_item):
        """The column names of the ``ITEM: ATOMS``/``ENTRIES`` line."""
        header = self.expect_item(rows_item)
        columns = tuple(header.split()[2:])
        if not columns:
            raise RunFileError(self.path, f"line {self.lineno}: no column names after 'ITEM: {rows_item}'")
        if len(set(columns)) != len(columns):
            raise RunFileError(self.path, f"line {self.lineno}: a column name is repeated in "
                                          f"{_one_line(header)}")
        return columns

    def skip_rows(self, n_rows, step):
        """Advance past ``n_rows`` lines; the offsets of their start and end."""
        fh = self.fh
        start = fh.tell()
        found, tail = 0, b"\n"
        while found < n_rows:
            # about the rows still wanted (a row is rarely over 160 bytes): a
            # whole chunk per snapshot made small snapshots cost 4 MiB each
            chunk = fh.read(min(_CHUNK, max(_MIN_CHUNK, _ROW_BYTES * (n_rows - found))))
            if not chunk:
                raise RunFileError(self.path, f"truncated: snapshot at step {step} announces {n_rows} rows "
                                              f"but has only {found} (line {self.lineno + found + 1})")
            k = chunk.count(b"\n")
            take = chunk if found + k < n_rows else None
            if take is None:     # the last row ends in this chunk
                idx = -1
                for _ in range(n_rows - found):
                    idx = chunk.index(b"\n", idx + 1)
                take = chunk[:idx + 1]
                fh.seek(fh.tell() - len(chunk) + idx + 1)
            # a row that starts a new item: fewer rows than announced
            # (tail: the end of the previous chunk, for a split "ITEM:")
            hit = (tail + take).find(b"\nITEM:")
            if hit >= 0:
                j = hit - len(tail) + 1
                before = found + (take[:j].count(b"\n") if j > 0 else 0)
                raise RunFileError(self.path, f"truncated: snapshot at step {step} announces {n_rows} rows "
                                              f"but has only {before} (line {self.lineno + before + 1})")
            found += take.count(b"\n")
            tail = (tail + take)[-5:]
        self.lineno += n_rows
        return start, fh.tell()

    def check_last_row(self, start, end, step, columns):
        """A last row with as many fields as columns: a file cut in the
        middle of a line is caught here (the rows are not parsed)."""
        fh = self.fh
        fh.seek(max(start, end - 4096))
        last = fh.read(end - fh.tell()).rsplit(b"\n", 2)[-2]
        fh.seek(end)
        if len(last.split()) != len(columns):
            raise RunFileError(
                self.path,
                f"truncated: last row of the snapshot at step {step} (line {self.lineno}) "
                f"has {len(last.split())} fields, {len(columns)} expected",
            )


def _rows_to_array(path, block):
    """The data rows of ``block`` as a float64 array (n_rows, columns)."""
    import pandas as pd
    width = len(block.columns)
    if block.n_rows == 0:
        return np.zeros((0, width))
    with open(path, "rb") as fh:
        fh.seek(block.start)
        raw = fh.read(block.end - block.start)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # '\s+' is pandas's C parser for whitespace; no names: a surplus
            # field would otherwise become the index
            df = pd.read_csv(io.BytesIO(raw), sep=r"\s+", header=None, dtype=np.float64,
                             quoting=3, comment=None, na_filter=False, encoding="utf-8")
        arr = df.to_numpy()
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    except (ValueError, OverflowError, pd.errors.ParserError, pd.errors.EmptyDataError):
        arr = None
    if arr is None or arr.shape != (block.n_rows, width):
        # the slow way: which row is wrong, or values pandas refuses (nan)
        rows = []
        for k, line in enumerate(raw.decode("utf-8", errors="replace").splitlines()):
            words = line.split()
            if len(words) != width:
                raise RunFileError(path, f"snapshot at step {block.step}: row {k + 1} has {len(words)} "
                                         f"fields, {width} expected ({' '.join(block.columns)})")
            for w in words:
                try:
                    float(w)
                except ValueError:
                    raise RunFileError(path, f"snapshot at step {block.step}: row {k + 1}: "
                                             f"{_one_line(w, 30)} is not a number") from None
            rows.append([float(w) for w in words])
        arr = np.array(rows, dtype=np.float64).reshape(-1, width)
        if arr.shape != (block.n_rows, width):
            raise RunFileError(path, f"snapshot at step {block.step}: rows do not match the columns "
                                     f"{block.columns}")
    return arr


class AtomTrajectory:
    """Snapshots of a ``dump custom`` file of elements, read in double
    precision, one snapshot at a time (the file is scanned once for where
    the snapshots are; :meth:`frame` reads one).

    Positions are in the simulation's own frame (the box's lower corner is
    not subtracted, unlike MDAnalysis's LAMMPSDUMP reader; see
    :func:`run_universe`). Masses come from the dump's ``mass`` column, or
    from the data file's ``Masses`` by type when the dump has none.

    Attributes
    ----------
    path : Path
    ids : ndarray, shape (N,)
        Atom ids, ascending (every frame is returned in this order).
    types : ndarray, shape (N,)
    masses : ndarray, shape (N,)
        kg.
    steps : ndarray, shape (F,)
        Time step number of each snapshot.
    box_lo : ndarray, shape (F, 3)
        Lower corner of each snapshot's (shrink-wrapped) box, m.
    """

    def __init__(self, path, blocks, ids, types, masses):
        self.path = Path(path)
        self._blocks = blocks
        self.ids = ids
        self.types = types
        self.masses = masses
        self.steps = np.array([b.step for b in blocks], dtype=np.int64)
        self.box_lo = np.array([b.box[:, 0] for b in blocks]).reshape(-1, 3)
        cols = blocks[0].columns
        self._cols = [cols.index(c) for c in ("id", "x", "y", "z", "vx", "vy", "vz")]

    @property
    def n_atoms(self) -> int:
        return len(self.ids)

    @property
    def n_frames(self) -> int:
        return len(self.steps)

    def frame(self, index):
        """Positions and velocities of snapshot ``index``, in id order.

        Returns
        -------
        positions : ndarray, shape (N, 3), float64
            m, in the frame of the simulation box (not yet centre-of-mass).
        velocities : ndarray, shape (N, 3), float64
            m/s.
        """
        block = self._blocks[index]
        where = f"snapshot at step {block.step}"
        table = _rows_to_array(self.path, block)
        i_id = self._cols[0]
        _check_numbers(self.path, table[:, i_id], f"{where}: atom ids", integer=True, lo=1)
        ids = table[:, i_id].astype(np.int64)
        order = np.argsort(ids, kind="stable")
        if not np.array_equal(ids[order], self.ids):
            raise RunFileError(self.path, f"{where}: its atom ids are not those of the first snapshot")
        positions = table[order][:, self._cols[1:4]]
        velocities = table[order][:, self._cols[4:7]]
        _check_numbers(self.path, positions, f"{where}: positions")
        _check_numbers(self.path, velocities, f"{where}: velocities")
        return positions, velocities


def read_atom_dump(path, type_masses=None) -> AtomTrajectory:
    """Read a LAMMPS ``dump custom`` file of elements.

    Parameters
    ----------
    path : str or Path
        ``dump.atoms``: columns ``id type mass x y z vx vy vz`` (``mass``
        optional when ``type_masses`` is given), constant number of atoms.
    type_masses : dict, optional
        ``{type: mass_kg}``, used when the dump has no ``mass`` column.

    Returns
    -------
    AtomTrajectory

    Raises
    ------
    FileNotFoundError
        The file is missing.
    RunFileError
        The file is truncated or malformed, lacks ``id``/``type``/``vx vy vz``,
        or the number of atoms changes between snapshots.
    """
    path = _require(path)
    blocks = _scan_dump(path, "NUMBER OF ATOMS", "ATOMS")
    first = blocks[0]
    for b in blocks[1:]:
        if b.n_rows != first.n_rows:
            raise RunFileError(path, f"number of atoms changes from {first.n_rows} to {b.n_rows} at step {b.step}")
        if b.columns != first.columns:
            raise RunFileError(path, f"the columns change at step {b.step}: 'ITEM: ATOMS {' '.join(b.columns)}' "
                                     f"after 'ITEM: ATOMS {' '.join(first.columns)}'")
    cols = first.columns
    for needed in ("id", "type", "x", "y", "z", "vx", "vy", "vz"):
        if needed not in cols:
            raise RunFileError(path, f"column {needed!r} missing from 'ITEM: ATOMS {' '.join(cols)}'")
    if first.n_rows == 0:
        raise RunFileError(path, f"the snapshot at step {first.step} has no atoms")
    table = _rows_to_array(path, first)
    where = f"snapshot at step {first.step}"
    _check_numbers(path, table[:, cols.index("id")], f"{where}: atom ids", integer=True, lo=1)
    _check_numbers(path, table[:, cols.index("type")], f"{where}: atom types", integer=True, lo=1, hi=2 ** 31 - 1)
    for c in ("x", "y", "z", "vx", "vy", "vz"):
        _check_numbers(path, table[:, cols.index(c)], f"{where}: column {c}")
    ids = table[:, cols.index("id")].astype(np.int64)
    order = np.argsort(ids, kind="stable")
    ids = ids[order]
    if np.any(np.diff(ids) == 0):
        raise RunFileError(path, "duplicate atom ids in the first snapshot")
    types = table[order, cols.index("type")].astype(np.int64)
    if "mass" in cols:
        masses = table[order, cols.index("mass")].astype(np.float64)
        _check_numbers(path, masses, f"{where}: masses")
        if np.any(masses <= 0):
            raise RunFileError(path, f"{where}: a mass is not positive ({masses[masses <= 0][0]!r})")
    elif type_masses is not None:
        try:
            masses = np.array([type_masses[int(t)] for t in types], dtype=np.float64)
        except KeyError as exc:
            raise RunFileError(path, f"no mass column and no mass for type {exc}") from None
        if not np.all(np.isfinite(masses)) or np.any(masses <= 0):
            raise RunFileError(path, "no mass column, and the masses by type are not all positive")
    else:
        raise RunFileError(path, "no 'mass' column, and no masses by type were given")
    return AtomTrajectory(path, blocks, ids, types, masses)


class BondSnapshots:
    """Surviving bonds read from a ``dump local`` file.

    Attributes
    ----------
    path : Path
    steps : ndarray, shape (F,)
        Time step of each snapshot, in file order.
    loaded : set
        Steps whose bonds were loaded (all of them unless the reader was
        asked for some).
    table : pandas.DataFrame
        One row per bond per loaded snapshot, columns ``step, atom1, atom2, btype``
        (``atom1 < atom2``; a bond listed twice in a snapshot is kept once;
        rows with ``btype <= 0``, the LAMMPS marker of a broken bond, are
        dropped).
    """

    def __init__(self, path, steps, table, loaded=None):
        self.path = Path(path)
        self.steps = steps
        self.table = table
        self.loaded = set(steps.tolist()) if loaded is None else set(loaded)

    def at(self, step) -> np.ndarray:
        """Bonds surviving at ``step``, shape (M, 2), atom ids.

        Raises
        ------
        KeyError
            No snapshot at that step, or it was not loaded.
        """
        if step not in set(self.steps.tolist()):
            raise KeyError(f"{self.path}: no bond snapshot at step {step} (steps: {self.steps.tolist()})")
        if step not in self.loaded:
            raise KeyError(f"{self.path}: the bonds of step {step} were not loaded (read_bond_dump(steps=...))")
        sub = self.table[self.table["step"] == step]
        return sub[["atom1", "atom2"]].to_numpy(dtype=np.int64)


def read_bond_dump(path, steps=None) -> BondSnapshots:
    """Read a LAMMPS ``dump local`` file of bonds.

    Parameters
    ----------
    path : str or Path
        ``dump.bonds``; entries ``atom-id-1 atom-id-2 [bond-type ...]`` (the
        column names, e.g. ``c_bonds[1] c_bonds[2] c_bonds[3]``, are not
        used: the first two columns are the atom ids, the third, if any, the
        bond type).
    steps : iterable of int, optional
        Load the bonds of these steps only (every snapshot is still checked
        for truncation); default all.

    Returns
    -------
    BondSnapshots

    Raises
    ------
    FileNotFoundError, RunFileError
    """
    import pandas as pd
    path = _require(path)
    wanted = None if steps is None else {int(s) for s in steps}
    blocks = _scan_dump(path, "NUMBER OF ENTRIES", "ENTRIES")
    frames = []
    for b in blocks:
        if wanted is not None and b.step not in wanted:
            continue
        if len(b.columns) < 2:
            raise RunFileError(path, f"snapshot at step {b.step}: need two atom-id columns, found {b.columns}")
        arr = _rows_to_array(path, b)
        _check_numbers(path, arr[:, :2], f"snapshot at step {b.step}: atom ids", integer=True, lo=1)
        if arr.shape[1] > 2:
            _check_numbers(path, arr[:, 2], f"snapshot at step {b.step}: bond types", integer=True,
                           lo=-(2 ** 31), hi=2 ** 31 - 1)
        pair = np.sort(arr[:, :2].astype(np.int64), axis=1)
        btype = arr[:, 2].astype(np.int64) if arr.shape[1] > 2 else np.ones(len(arr), dtype=np.int64)
        keep = btype > 0
        df = pd.DataFrame({"step": b.step, "atom1": pair[keep, 0], "atom2": pair[keep, 1], "btype": btype[keep]})
        frames.append(df.drop_duplicates(subset=["atom1", "atom2"]))
    empty = pd.DataFrame({c: pd.Series(dtype=np.int64) for c in ("step", "atom1", "atom2", "btype")})
    table = pd.concat([empty] + frames, ignore_index=True)
    table = table.astype({"step": np.int64, "atom1": np.int64, "atom2": np.int64, "btype": np.int64})
    loaded = [b.step for b in blocks if wanted is None or b.step in wanted]
    return BondSnapshots(path, np.array([b.step for b in blocks], dtype=np.int64), table, loaded)


# --------------------------------------------------------------------------
# column files: break record and thermo history

from .files import BREAK_COLUMNS as _BREAK_COLUMNS  # noqa: E402
from .files import THERMO_COLUMNS  # noqa: E402

BREAK_COLUMNS = list(_BREAK_COLUMNS)


def _bad_cell(path, names, comment, text=None):
    """The first value of a table that is not a finite number, as a
    message (None if the problem is elsewhere: a ragged row, say)."""
    try:
        with (open(path, encoding="utf-8") if text is None else io.StringIO(text)) as fh:
            data_rows = 0
            for line in fh:
                words = line.split(comment, 1)[0].split()
                if not words:
                    continue
                data_rows += 1
                for j, w in enumerate(words):
                    try:
                        ok = np.isfinite(float(w))
                    except ValueError:
                        ok = False
                    if not ok:
                        col = f"column {names[j]}" if j < len(names) else f"field {j + 1}"
                        return f"data row {data_rows}, {col}: {_one_line(w, 30)} is not a finite number"
    except (OSError, UnicodeDecodeError):
        return None
    return None


def _read_columns(path, names, comment="#", text=None):
    """Whitespace-separated table with fixed column names; every row full
    and every value finite. ``text``: the file's complete lines, already
    read (a file still being written), instead of reading ``path``."""
    import pandas as pd
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # no names: pandas would take a surplus first field as the index
            df = pd.read_csv(path if text is None else io.StringIO(text), sep=r"\s+", comment=comment, header=None, dtype=float,
                             encoding="utf-8", quoting=3)    # csv.QUOTE_NONE
    except pd.errors.EmptyDataError:
        return pd.DataFrame({n: pd.Series(dtype=float) for n in names})
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    except (ValueError, OverflowError, pd.errors.ParserError) as exc:
        problem = _bad_cell(path, names, comment, text) or f"malformed table ({' '.join(str(exc).split())[:200]})"
        raise RunFileError(path, problem) from None
    if df.shape[1] != len(names):
        raise RunFileError(path, f"rows have {df.shape[1]} fields, {len(names)} expected ({' '.join(names)})")
    df.columns = names
    bad = ~np.isfinite(df.to_numpy()).all(axis=1)    # a short row, or nan / inf
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        cell = _bad_cell(path, names, comment, text)
        if cell:
            raise RunFileError(path, cell)
        where = "last row" if first == len(df) - 1 else f"data row {first + 1}"
        raise RunFileError(path, f"truncated or short {where}: {len(names)} columns expected ({' '.join(names)})")
    if text is not None:
        return df
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        if fh.tell() > 0:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                raise RunFileError(path, "truncated: the last line has no end of line")
    return df


def read_breaks(path) -> pd.DataFrame:
    """Read the break record.

    Parameters
    ----------
    path : str or Path
        ``breaks.txt``: two ``#`` comment lines, then one line per broken
        bond, ``step time id1 id2 x y z length`` (``id1 < id2``; ``x y z``
        where it broke, ``length`` its length when it broke, SI).

    Returns
    -------
    pandas.DataFrame
        Columns ``step, time, id1, id2, x, y, z, length``; ``step``, ``id1``,
        ``id2`` are integers. Empty (with these columns) when nothing broke.

    Raises
    ------
    FileNotFoundError, RunFileError
    """
    path = _require(path)
    df = _read_columns(path, BREAK_COLUMNS)
    _check_numbers(path, df["step"], "column step", integer=True, lo=0)
    _check_numbers(path, df[["id1", "id2"]], "columns id1 id2 (atom ids)", integer=True, lo=1)
    return df.astype({"step": np.int64, "id1": np.int64, "id2": np.int64})


THERMO_REQUIRED = ["step", "time_s", "ke_J", "pe_J"]


def read_thermo(path, growing=False) -> pd.DataFrame:
    """Read the thermo history written by ``fix print``.

    Parameters
    ----------
    path : str or Path
        ``thermo.txt``: a header line ``# step time_s ke_J pe_J etotal_J
        bonds_left bonds_broken`` (the names are taken from it), then one
        row per output step, step 0 included.
    growing : bool
        The file is being written by a run that goes on (progress, a
        resume after a kill): a missing file or header gives no rows, and
        a last line without its end of line is left out.

    Returns
    -------
    pandas.DataFrame
        One column per header name; at least ``step, time_s, ke_J, pe_J``.

    Raises
    ------
    FileNotFoundError, RunFileError
        Missing file, no header, a missing required column, a short or
        non-numeric row, or no rows (except where ``growing`` allows).
    """
    import pandas as pd
    if growing:
        try:
            with open(path, "rb") as fh:
                raw = fh.read()
        except FileNotFoundError:
            raw = b""
        raw = raw[:raw.rfind(b"\n") + 1]
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _not_utf8(Path(path), exc) from None
        if not text.startswith("#"):
            return pd.DataFrame({c: pd.Series(dtype=float) for c in THERMO_COLUMNS})
        header = text.split("\n", 1)[0]
    else:
        path = _require(path)
        text = None
        try:
            with open(path, encoding="utf-8") as fh:
                header = fh.readline()
        except UnicodeDecodeError as exc:
            raise _not_utf8(path, exc) from None
    path = Path(path)
    if not header.startswith("#"):
        raise RunFileError(path, "first line must be the '# step time_s ...' header")
    names = header.lstrip("#").split()
    missing = [c for c in THERMO_REQUIRED if c not in names]
    if missing:
        raise RunFileError(path, f"header lacks column(s) {missing}: {header.strip()[:200]}")
    if len(set(names)) != len(names):
        raise RunFileError(path, f"a column name is repeated in the header: {header.strip()[:200]}")
    df = _read_columns(path, names, text=text)
    if df.empty and not growing:
        raise RunFileError(path, "no data rows")
    _check_numbers(path, df["step"], "column step", integer=True, lo=0)
    return df.astype({"step": np.int64})



def read_thermo_ends(path, tail_bytes=65536):
    """The first and last complete rows of a thermo.txt a run may still be
    writing, as ``{name: value}`` (``step`` an int), without reading the rows
    between: a progress line, a run's last step, at a cost that does not
    grow with the run (and without pandas). ``(None, None)`` before the
    header and the first row are written.

    Raises
    ------
    RunFileError
        A header without the required columns, or one of the two rows short
        or not finite numbers (as :func:`read_thermo`).
    """
    path = Path(path)

    def last_row(fh, size):
        """The last complete data line, from windows growing back from the
        end (a long unterminated tail, say NUL padding after a crash, does
        not hide the rows before it)."""
        window = tail_bytes
        while True:
            fh.seek(max(0, size - window))
            chunk = fh.read()
            lines = chunk[:chunk.rfind(b"\n") + 1].splitlines()
            if size > window:
                lines = lines[1:]        # the window may start mid-line
            last = next((ln for ln in reversed(lines) if ln.strip() and not ln.startswith(b"#")), None)
            if last is not None or window >= size:
                return last
            window *= 4

    try:
        with open(path, "rb") as fh:
            head = fh.read(tail_bytes)
            fh.seek(0, os.SEEK_END)
            last = last_row(fh, fh.tell())
    except FileNotFoundError:
        return None, None
    lines = head[:head.rfind(b"\n") + 1].splitlines()
    if not lines or not lines[0].startswith(b"#"):
        return None, None
    try:
        names = lines[0].decode("utf-8").lstrip("#").split()
        data = [ln for ln in lines[1:] if ln.strip() and not ln.startswith(b"#")]
        rows = [data[0].decode("utf-8"), last.decode("utf-8")] if data and last else []
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    missing = [c for c in THERMO_REQUIRED if c not in names]
    if missing:
        raise RunFileError(path, f"header lacks column(s) {missing}")
    if not rows:
        return None, None
    ends = []
    for where, line in zip(("first", "last"), rows):
        words = line.split()
        try:
            values = [float(w) for w in words]
        except ValueError:
            values = []
        if len(values) != len(names) or not all(math.isfinite(v) for v in values):
            raise RunFileError(path, f"{where} row {_one_line(line)}: {len(names)} finite "
                                     f"numbers expected ({' '.join(names)})")
        row = dict(zip(names, values))
        if row["step"] != int(row["step"]) or row["step"] < 0:
            raise RunFileError(path, f"{where} row: step {words[names.index('step')]} is not a step count")
        row["step"] = int(row["step"])
        ends.append(row)
    return ends[0], ends[1]


@dataclass
class RunBlock:
    """One ``run`` command of a LAMMPS log: its thermo table and timings."""
    thermo_header: list = field(default_factory=list)
    thermo_rows: list = field(default_factory=list)
    header_line: int = 0            # line number of the thermo header
    loop_time: float | None = None  # None: the run did not finish
    nprocs: int | None = None
    nsteps: int | None = None
    natoms: int | None = None
    sections: dict = field(default_factory=dict)   # Pair, Bond, ... -> average time (s)
    memory_mb: float | None = None                 # max per rank
    neighbor_builds: int | None = None
    cpu_percent: float | None = None               # CPU time / loop time, per rank
    atoms_per_rank: tuple | None = None            # (ave, max, min) at the end of the run

    @property
    def cpu_time(self):
        """CPU time of the loop per rank (s): the loop time less the time the
        rank was descheduled (MPI ranks that wait spin, and count)."""
        if self.cpu_percent is None or self.loop_time is None:
            return None
        return self.loop_time * self.cpu_percent / 100

    def thermo(self, row=-1):
        """A thermo row as a dict keyed by the header."""
        return dict(zip(self.thermo_header, self.thermo_rows[row]))


@dataclass
class LammpsLog:
    """What a LAMMPS log says: its version, its run blocks in order (the
    last one unfinished if ``runs[-1].loop_time`` is None) and its
    ``ERROR`` lines."""
    version: str | None
    runs: list
    errors: list

    @property
    def finished_runs(self):
        return [r for r in self.runs if r.loop_time is not None]


_LOG_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps(?: with (\d+) atoms)?")
_LOG_SECTION = re.compile(r"^(Pair|Bond|Kspace|Neigh|Comm|Output|Modify|Other)\s*\|(.*)$")
_LOG_MEMORY = re.compile(r"^Per MPI rank memory allocation \(min/avg/max\) = "
                         r"(\S+) \| (\S+) \| (\S+) Mbytes")
_LOG_VERSION = re.compile(r"^LAMMPS \((.*)\)")
_LOG_BUILDS = re.compile(r"^Neighbor list builds = (\d+)")
_LOG_CPU = re.compile(r"^(\S+)% CPU use with")
_LOG_NLOCAL = re.compile(r"^Nlocal:\s+(\S+) ave\s+(\S+) max\s+(\S+) min")


def read_log(path) -> LammpsLog:
    """Read a LAMMPS log file: the one parser of ``log.lammps``.

    A run block starts at its thermo header (``Step ...``) and ends at
    ``Loop time of``; the timing table after it (sections, CPU use,
    neighbour list builds) belongs to it. Thermo rows that are not numbers
    (warnings interleaved) are skipped. A log cut short (a run still going,
    or killed) gives a last block with ``loop_time = None``.

    Raises
    ------
    FileNotFoundError, RunFileError
        Missing file, bytes that are not UTF-8, a repeated thermo column.
    """
    path = _require(path)
    version, runs, errors = None, [], []
    memory, block, timing = None, None, None
    try:
        with open(path, encoding="utf-8") as fh:
            for lineno, line in enumerate(fh, 1):
                if line.startswith("ERROR"):
                    errors.append(line.strip())
                if block is not None:          # inside a thermo table (most lines: kept inline)
                    if line.startswith("Loop time of"):
                        _close_block(block, line)
                        block, timing = None, block
                        continue
                    words = line.split()
                    if len(words) == len(block.thermo_header):
                        try:
                            block.thermo_rows.append([float(w) for w in words])
                        except ValueError:
                            pass    # a warning interleaved with thermo output
                    continue
                words = line.split()
                if words[:1] == ["Step"]:
                    if len(set(words)) != len(words):
                        raise RunFileError(path, f"line {lineno}: a column name is repeated in "
                                                 f"the thermo header {_one_line(line)}")
                    block = RunBlock(thermo_header=words, header_line=lineno, memory_mb=memory)
                    runs.append(block)
                    memory, timing = None, None
                    continue
                m = _LOG_VERSION.match(line)
                if m and version is None:
                    version = m.group(1)
                    continue
                m = _LOG_MEMORY.match(line)
                if m:
                    memory = float(m.group(3))
                    continue
                if timing is not None and _read_timing_line(timing, line):
                    timing = None
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    return LammpsLog(version, runs, errors)


def _close_block(block, line):
    """Close ``block`` at its ``Loop time of`` line (a line that does not
    match gives a loop time of nan)."""
    m = _LOG_LOOP.match(line)
    try:
        block.loop_time = float(m.group(1)) if m else float("nan")
    except ValueError:
        block.loop_time = float("nan")
    if m:
        block.nprocs, block.nsteps = int(m.group(2)), int(m.group(3))
        block.natoms = int(m.group(4)) if m.group(4) else None


def _read_timing_line(timing, line):
    """Take what ``line`` of the timing table after a run says into
    ``timing`` (its :class:`RunBlock`); True at the table's last line
    (neighbour list builds)."""
    m = _LOG_CPU.match(line)
    if m:
        timing.cpu_percent = float(m.group(1))
        return False
    m = _LOG_SECTION.match(line)
    if m:
        cols = [c.strip() for c in m.group(2).split("|")]
        try:
            timing.sections[m.group(1)] = float(cols[1])
        except (IndexError, ValueError):
            pass
        return False
    m = _LOG_NLOCAL.match(line)
    if m:
        try:
            timing.atoms_per_rank = tuple(float(g) for g in m.groups())
        except ValueError:
            pass
        return False
    m = _LOG_BUILDS.match(line)
    if m:
        timing.neighbor_builds = int(m.group(1))
        return True
    return False


_LOG_NAMES = {"Step": "step", "Time": "time_s", "KinEng": "ke_J", "PotEng": "pe_J", "TotEng": "etotal_J"}


def read_log_thermo(path) -> pd.DataFrame:
    """Read the thermo table(s) of a LAMMPS log file (:func:`read_log`).

    Parameters
    ----------
    path : str or Path
        ``log.lammps``; thermo output must include ``Step``, ``Time``,
        ``KinEng`` and ``PotEng`` (``thermo_style custom``).

    Returns
    -------
    pandas.DataFrame
        Rows of all run blocks, columns renamed ``Step -> step``,
        ``Time -> time_s``, ``KinEng -> ke_J``, ``PotEng -> pe_J``,
        ``TotEng -> etotal_J``; a row repeated at the start of a following
        run is kept once.

    Raises
    ------
    FileNotFoundError, RunFileError
        Missing file, no thermo block, a block not closed by ``Loop time``
        (the run did not finish), or a required column missing.
    """
    import pandas as pd
    log = read_log(path)
    path = Path(path)
    if log.runs and log.runs[-1].loop_time is None:
        raise RunFileError(path, "truncated: a thermo block is not closed by 'Loop time of' (run did not finish)")
    if not log.runs:
        raise RunFileError(path, "no thermo block ('Step ...' header) found")
    tables = [pd.DataFrame(r.thermo_rows, columns=r.thermo_header) for r in log.runs]
    tables = [t for t in tables if len(t)] or tables[:1]
    df = pd.concat(tables, ignore_index=True).rename(columns=_LOG_NAMES)
    missing = [c for c in THERMO_REQUIRED if c not in df.columns]
    if missing:
        raise RunFileError(path, f"thermo output lacks {missing} (needs Step Time KinEng PotEng)")
    if df.empty:
        raise RunFileError(path, "no thermo rows: the thermo blocks are empty")
    for c in THERMO_REQUIRED:
        _check_numbers(path, df[c], f"thermo column {c}", integer=(c == "step"), lo=0 if c == "step" else None)
    df = df.drop_duplicates(subset="step", keep="first").reset_index(drop=True)
    return df.astype({"step": np.int64})


# --------------------------------------------------------------------------
# LAMMPS data file (atom_style bond)


@dataclass
class DataFile:
    """What the analysis needs from a LAMMPS data file.

    Attributes
    ----------
    n_atoms, n_bonds : int
        Header counts.
    type_masses : dict
        ``{type: mass_kg}`` from the ``Masses`` section.
    bonds : ndarray, shape (n_bonds, 2)
        Atom ids of each bond (``Bonds`` section: ``id type atom1 atom2``),
        smaller id first.
    bond_types : ndarray, shape (n_bonds,)
    atom_ids, atom_types : ndarray, shape (n_atoms,)
        From the ``Atoms`` section (``atom_style bond``: ``id mol type x y
        z``), ascending id.
    velocities : ndarray, shape (n_atoms, 3) or None
        From the ``Velocities`` section (``id vx vy vz``), same order; None
        when the file has none.
    """

    n_atoms: int
    n_bonds: int
    type_masses: dict
    bonds: np.ndarray
    bond_types: np.ndarray
    atom_ids: np.ndarray
    atom_types: np.ndarray
    velocities: np.ndarray | None

    @property
    def masses(self) -> np.ndarray:
        """Mass of each atom from its type, shape (n_atoms,), kg."""
        return np.array([self.type_masses[int(t)] for t in self.atom_types], dtype=np.float64)


_DATA_SECTIONS = {
    "Atoms", "Velocities", "Masses", "Bonds", "Angles", "Dihedrals", "Impropers",
    "Pair Coeffs", "PairIJ Coeffs", "Bond Coeffs", "Angle Coeffs", "Dihedral Coeffs", "Improper Coeffs",
}


def read_data_file(path) -> DataFile:
    """Read the header counts, masses and bonds of a LAMMPS data file.

    Parameters
    ----------
    path : str or Path
        ``system.data`` (``atom_style bond``).

    Returns
    -------
    DataFile

    Raises
    ------
    FileNotFoundError, RunFileError
        Missing file, missing ``atoms``/``bonds`` header counts, or a
        ``Bonds`` section with fewer lines than the header announces.
    """
    path = _require(path)
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    counts, sections = _data_sections(path, lines)
    if "atoms" not in counts:
        raise RunFileError(path, "header lacks the 'N atoms' line")
    n_bonds = counts.get("bonds", 0)
    bonds = _data_bonds(path, sections, n_bonds)
    type_masses = _data_masses(path, sections)
    atom_ids, atom_types = _data_atoms(path, sections, counts["atoms"], type_masses)
    velocities = _data_velocities(path, sections, counts["atoms"], atom_ids)
    return DataFile(counts["atoms"], n_bonds, type_masses, np.sort(bonds[:, 2:4], axis=1), bonds[:, 1],
                    atom_ids, atom_types, velocities)


def _data_sections(path, lines):
    """The header counts (``{'atoms': N, 'bonds': M}``) and the sections
    (``{name: [(line number, words), ...]}``) of a data file's lines."""
    counts = {}
    sections = {}
    current = None
    for lineno, line in enumerate(lines[1:], 2):  # first line is a title
        text = line.split("#")[0].strip()
        if not text:
            continue
        if text in _DATA_SECTIONS:
            current = text
            if current in sections:
                raise RunFileError(path, f"line {lineno}: a second {current} section")
            sections[current] = []
            continue
        if current is None:
            words = text.split()
            if len(words) == 2 and words[1] in ("atoms", "bonds"):
                try:
                    n = int(words[0])
                except ValueError:
                    n = -1
                if not 0 <= n <= MAX_INT:
                    raise RunFileError(path, f"line {lineno}: bad count {_one_line(text)}")
                counts[words[1]] = n
        else:
            sections[current].append((lineno, text.split()))
    return counts, sections


def _data_table(path, sections, name, width, kinds, what):
    """Section ``name`` as an array of its first ``width`` fields
    (``kinds``: ``int`` or ``float`` for each; ``what``: their names, for
    the messages)."""
    out = np.zeros((len(sections.get(name, [])), width))
    for k, (lineno, words) in enumerate(sections.get(name, [])):
        for j, kind in enumerate(kinds):
            try:
                value = int(words[j]) if kind is int else float(words[j])
            except ValueError:
                raise RunFileError(path, f"line {lineno}: {name}: {what[j]} {_one_line(words[j])} is not "
                                         f"{'an integer' if kind is int else 'a number'}") from None
            if kind is int and not -MAX_INT <= value <= MAX_INT:
                raise RunFileError(path, f"line {lineno}: {name}: {what[j]} {value} is out of range")
            if kind is float and not np.isfinite(value):
                raise RunFileError(path, f"line {lineno}: {name}: {what[j]} {_one_line(words[j])} "
                                         "is not finite")
            out[k, j] = value
    return out


def _data_bonds(path, sections, n_bonds):
    """The ``Bonds`` section, ``id type atom1 atom2`` per row (int64)."""
    rows = sections.get("Bonds", [])
    if len(rows) != n_bonds or any(len(r) < 4 for _, r in rows):
        raise RunFileError(path, f"Bonds section has {len(rows)} complete lines, header announces {n_bonds} (truncated?)")
    arr = _data_table(path, sections, "Bonds", 4, (int, int, int, int),
                      ("bond id", "bond type", "atom id", "atom id")).astype(np.int64)
    if len(arr) and (arr[:, 2:4] < 1).any():
        raise RunFileError(path, "Bonds: an atom id is below 1")
    return arr


def _data_masses(path, sections):
    """The ``Masses`` section as ``{type: mass}``."""
    masses_rows = sections.get("Masses", [])
    if any(len(r) < 2 for _, r in masses_rows):
        raise RunFileError(path, "Masses section has a line without a mass")
    m = _data_table(path, sections, "Masses", 2, (int, float), ("atom type", "mass"))
    if (m[:, 1] <= 0).any():
        raise RunFileError(path, f"Masses: mass {m[m[:, 1] <= 0, 1][0]!r} is not positive")
    return {int(t): float(mass) for t, mass in m}


def _data_atoms(path, sections, n_atoms, type_masses):
    """The ids and types of the ``Atoms`` section, ascending id; every type
    must have a mass."""
    atoms = sections.get("Atoms", [])
    if len(atoms) != n_atoms or any(len(r) < 6 for _, r in atoms):
        raise RunFileError(path, f"Atoms section has {len(atoms)} complete lines, header announces "
                                 f"{n_atoms} (truncated?)")
    a = _data_table(path, sections, "Atoms", 3, (int, int, int),
                    ("atom id", "molecule id", "atom type")).astype(np.int64)
    if len(a) and (a[:, 0] < 1).any():
        raise RunFileError(path, "Atoms: an atom id is below 1")
    order = np.argsort(a[:, 0])
    atom_ids, atom_types = a[order, 0], a[order, 2]
    if np.any(np.diff(atom_ids) == 0):
        raise RunFileError(path, f"Atoms: atom id {int(atom_ids[np.flatnonzero(np.diff(atom_ids) == 0)[0]])} "
                                 "is repeated")
    missing = sorted(set(atom_types.tolist()) - set(type_masses))
    if missing:
        raise RunFileError(path, f"Masses section lacks atom type(s) {missing[:10]}")
    return atom_ids, atom_types


def _data_velocities(path, sections, n_atoms, atom_ids):
    """The ``Velocities`` section in the order of ``atom_ids``, shape
    (n_atoms, 3); None when the file has none."""
    vel = sections.get("Velocities")
    if vel is None:
        return None
    if len(vel) != n_atoms or any(len(r) < 4 for _, r in vel):
        raise RunFileError(path, f"Velocities section has {len(vel)} complete lines, "
                                 f"{n_atoms} expected (truncated?)")
    varr = _data_table(path, sections, "Velocities", 4, (int, float, float, float),
                       ("atom id", "vx", "vy", "vz"))
    vorder = np.argsort(varr[:, 0])
    if not np.array_equal(varr[vorder, 0].astype(np.int64), atom_ids):
        raise RunFileError(path, "Velocities ids do not match Atoms ids")
    return varr[vorder, 1:4]


def read_outcome(path) -> dict:
    """Read ``outcome.txt``, the deck's structured word on how the run
    ended: ``{'end': ..., 'limit': ... or None, 'step': int}``
    (:data:`rundir.files.OUTCOME_KEYS`).

    Raises
    ------
    FileNotFoundError, RunFileError
    """
    from .files import OUTCOME_ENDS, OUTCOME_KEYS, OUTCOME_LIMITS
    path = _require(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    words = text.split()
    if len(words) != 2 * len(OUTCOME_KEYS) or words[0::2] != list(OUTCOME_KEYS) \
            or not text.endswith("\n"):
        raise RunFileError(path, f"expected one line 'end E limit L step N', found {_one_line(text)}")
    out = dict(zip(words[0::2], words[1::2]))
    if out["end"] not in OUTCOME_ENDS:
        raise RunFileError(path, f"end {_one_line(out['end'], 20)} is not one of {', '.join(OUTCOME_ENDS)}")
    if out["limit"] not in OUTCOME_LIMITS:
        raise RunFileError(path, f"limit {_one_line(out['limit'], 20)} is not one of {', '.join(OUTCOME_LIMITS)}")
    if not out["step"].isdigit():
        raise RunFileError(path, f"step {_one_line(out['step'], 20)} is not a step number")
    out["step"] = int(out["step"])
    out["limit"] = None if out["limit"] == "none" else out["limit"]
    return out


def read_json(path) -> dict:
    """Read a JSON object (``run.json``, ``derived.json``), naming the file
    on error (not JSON, not UTF-8, nested too deep, not an object)."""
    path = _require(path)
    try:
        with open(path, encoding="utf-8") as fh:
            obj = json.load(fh)
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    except json.JSONDecodeError as exc:
        raise RunFileError(path, f"not valid JSON, truncated? ({exc})") from None
    except (ValueError, RecursionError) as exc:    # e.g. an integer of more than 4300 digits
        raise RunFileError(path, f"not readable JSON ({type(exc).__name__}: {str(exc)[:100]})") from None
    if not isinstance(obj, dict):
        raise RunFileError(path, f"not a JSON object (a {type(obj).__name__})")
    return obj
