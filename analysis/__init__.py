"""Analysis of fragmentation runs: fragment catalog, distributions, figures, pictures.

Entry points:

* :func:`run_analysis` (``python -m analysis DIR [--pictures] [--partial]``):
  rebuild all outputs of one run directory (a final run; ``--partial``
  analyses one that is not, into ``DIR/partial/``).
* :class:`FragmentAnalysis`: fragment catalog of one snapshot.
* :func:`fit_power_law`: maximum-likelihood power-law fit of fragment sizes.
* readers in :mod:`analysis.io`.
"""

from .fragments import CATALOG_COLUMNS, FragmentAnalysis, find_fragments, fragments_after_breaks
from .io import (
    RunFileError, RunNotFinal, read_atom_dump, read_bond_dump, read_breaks, read_data_file, read_json,
    read_log_thermo, read_thermo,
)
from .pipeline import SUMMARY_KEYS, run_analysis
from .powerlaw import PowerLawFit, fit_power_law

__all__ = [
    "run_analysis", "SUMMARY_KEYS", "CATALOG_COLUMNS",
    "FragmentAnalysis", "find_fragments", "fragments_after_breaks",
    "fit_power_law", "PowerLawFit",
    "RunFileError", "RunNotFinal", "read_atom_dump", "read_bond_dump", "read_breaks", "read_data_file",
    "read_json", "read_log_thermo", "read_thermo",
]
