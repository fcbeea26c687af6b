"""A run directory as one object: a typed reader for each of its files.

>>> run = RunDir("results/paper")
>>> run.state()["state"], run.thermo()["ke_J"].iloc[-1], len(run.catalog())
>>> run.derived().numerics.dt, run.summary().n_fragments

Every reader fails as the readers of :mod:`rundir.formats` do: a missing
file with :class:`FileNotFoundError`, a malformed one with
:class:`~rundir.formats.RunFileError`, each naming the file.
"""
from pathlib import Path

from . import files
from .formats import (RunFileError, read_atom_dump, read_bond_dump, read_breaks, read_data_file,
                      read_json, read_log, read_outcome, read_thermo)
from .records import Derived, Summary
from .state import read_state

__all__ = ["RunDir"]


class RunDir:
    """The run directory at ``path`` (nothing is read until asked)."""

    def __init__(self, path):
        self.path = Path(path)

    def __repr__(self):
        return f"RunDir({str(self.path)!r})"

    def __fspath__(self):
        return str(self.path)

    # ---- where the files are
    @property
    def data_path(self):
        return self.path / files.DATA_FILE

    @property
    def log_path(self):
        return self.path / files.LOG_FILE

    @property
    def thermo_path(self):
        return self.path / files.THERMO_FILE

    # ---- state
    def state(self):
        """``run.json`` with a trustworthy ``state`` (:func:`rundir.state.read_state`)."""
        return read_state(self.path)

    # ---- what generate wrote
    def derived(self):
        """``derived.json``: what the scene became (:class:`rundir.records.Derived`)."""
        path = self.path / files.DERIVED_FILE
        return Derived.from_document(read_json(path), path)

    def data_file(self):
        """``system.data`` (:class:`rundir.formats.DataFile`)."""
        return read_data_file(self.data_path)

    # ---- what the run wrote
    def thermo(self, growing=False):
        """``thermo.txt`` as a DataFrame of :data:`rundir.files.THERMO_COLUMNS`
        (``growing``: of a run still writing it, its last line may be cut)."""
        return read_thermo(self.thermo_path, growing=growing)

    def breaks(self):
        """``breaks.txt`` as a DataFrame of :data:`rundir.files.BREAK_COLUMNS`."""
        return read_breaks(self.path / files.BREAKS_FILE)

    def atom_dump(self, type_masses=None):
        """``dump.atoms`` (:class:`rundir.formats.AtomTrajectory`)."""
        return read_atom_dump(self.path / files.ATOM_DUMP_FILE, type_masses=type_masses)

    def bond_dump(self, steps=None):
        """``dump.bonds`` (:class:`rundir.formats.BondSnapshots`)."""
        return read_bond_dump(self.path / files.BOND_DUMP_FILE, steps=steps)

    def log(self):
        """``log.lammps`` (:class:`rundir.formats.LammpsLog`)."""
        return read_log(self.log_path)

    def outcome(self):
        """``outcome.txt``: ``{'end', 'limit', 'step'}`` of how the deck ended."""
        return read_outcome(self.path / files.OUTCOME_FILE)

    def checkpoints(self):
        """The checkpoints kept, ``[(step, path)]`` in step order."""
        head, tail = files.CHECKPOINT_NAME.split("{step}")
        found = []
        for p in self.path.glob(files.CHECKPOINT_NAME.format(step="*")):
            step = p.name[len(head):len(p.name) - len(tail)]
            if step.isdigit():
                found.append((int(step), p))
        return sorted(found)

    # ---- what the analysis wrote
    def summary(self):
        """``summary.json``: the run's summary numbers (:class:`rundir.records.Summary`)."""
        path = self.path / files.SUMMARY_FILE
        return Summary.from_document(read_json(path), path)

    def catalog(self):
        """``fragments.csv``: one row per fragment (pandas DataFrame), the
        columns of :data:`rundir.files.CATALOG_COLUMNS` and the masses by
        material and body; integers as int64, the rest float64."""
        import pandas as pd
        path = self.path / files.CATALOG_FILE
        if not path.is_file():
            raise FileNotFoundError(2, "file is missing", str(path))
        try:
            table = pd.read_csv(path, dtype={c: "int64" for c in files.CATALOG_INTEGERS})
            return table.astype({c: "float64" for c in table.columns
                                 if c not in files.CATALOG_INTEGERS})
        except (ValueError, pd.errors.ParserError) as exc:    # not numbers where they must be
            raise RunFileError(path, " ".join(str(exc).split())[:200]) from None
