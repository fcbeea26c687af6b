"""Analysis of fragmentation runs: fragment catalog, distributions, figures, pictures.

Entry points:

* :func:`run_analysis` (``python -m analysis DIR [--pictures] [--partial]``):
  rebuild all outputs of one run directory (a final run; ``--partial``
  analyses one that is not, into ``DIR/partial/``); :class:`RunAnalysis`,
  the same in stages (load, catalog, summarise, write, figures, pictures).
* :class:`FragmentAnalysis`: fragment catalog of one snapshot.
* :func:`fit_power_law`: maximum-likelihood power-law fit of fragment sizes.
* :func:`validate_run`: mass, momentum, bond accounting and energy of a run.
* the run directory's readers (:mod:`rundir.formats`), handed on here;
  :func:`run_universe` (:mod:`analysis.universe`): MDAnalysis over a run.
"""

import importlib

# Names load on first use (PEP 562), so that `python -m analysis` starts
# without numpy, pandas and matplotlib and can answer Ctrl-C in one line.
_WHERE = {
    "CATALOG_COLUMNS": ".fragments", "FragmentAnalysis": ".fragments",
    "find_fragments": ".fragments", "fragments_after_breaks": ".fragments",
    "RunFileError": "rundir.formats", "RunNotFinal": "rundir.formats",
    "read_atom_dump": "rundir.formats", "read_bond_dump": "rundir.formats",
    "read_breaks": "rundir.formats", "read_data_file": "rundir.formats",
    "read_json": "rundir.formats", "read_log_thermo": "rundir.formats",
    "read_thermo": "rundir.formats", "read_log": "rundir.formats", "LammpsLog": "rundir.formats",
    "run_universe": ".universe",
    "SUMMARY_KEYS": ".pipeline", "run_analysis": ".pipeline", "RunAnalysis": ".pipeline",
    "PowerLawFit": ".powerlaw", "fit_power_law": ".powerlaw",
    "validate_run": ".validation",
}


def __getattr__(name):
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "run_analysis", "RunAnalysis", "SUMMARY_KEYS", "CATALOG_COLUMNS",
    "FragmentAnalysis", "find_fragments", "fragments_after_breaks",
    "fit_power_law", "PowerLawFit",
    "RunFileError", "RunNotFinal", "read_atom_dump", "read_bond_dump", "read_breaks", "read_data_file",
    "read_json", "read_log_thermo", "read_thermo", "read_log", "LammpsLog", "run_universe",
    "validate_run",
]
