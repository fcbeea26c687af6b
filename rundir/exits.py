"""The exit status of each kind of outcome of the project's commands.

Every command-line entry (``python -m workflow``, ``python -m analysis``)
turns an error into one line on stderr and one of :class:`ExitStatus`;
``--debug`` keeps the Python traceback.
"""
from enum import IntEnum

__all__ = ["ExitStatus"]


class ExitStatus(IntEnum):
    """Exit status of the command-line entries, one per kind of outcome."""
    OK = 0
    INTERNAL = 1        # a bug: please report it (rerun with --debug)
    INVALID_INPUT = 2   # scene, command line or a run-directory file
    STOPPED = 3         # a stability check crossed its limit (as the deck's quit 3)
    LAMMPS_FAILED = 4   # LAMMPS reported an error or a rank died
    FILESYSTEM = 5      # disk full, read-only or not writable
    ENVIRONMENT = 6     # the driver or mpirun is missing or cannot start
    BUSY = 7            # another process holds the run directory
    NOT_FINAL = 8       # analysis refused a run that is not complete or settled
    INTERRUPTED = 130   # stopped by SIGINT / SIGTERM (128 + signal), checkpoint kept
