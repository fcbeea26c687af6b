"""How many MPI ranks a run gets (``--np auto``) and whether they balance.

A second rank pays only above :data:`MIN_ELEMENTS_PER_RANK` elements per
rank, since every step exchanges ghosts: measured by ``make
bench-scaling`` (docs/benchmarks.md, "Cost and scaling") on blocks with 1
and 2 ranks, the 2-rank efficiency T1 / (2 T2) is 46 % at 1,000 elements (2
ranks slower than 1) and 75 % at 10,648, so the break-even (50 %) lies near
1,400 elements, 700 per rank; the reference case (527 elements) runs
faster on 1 rank than on 2 (``make bench-balance``). The fragments of a
shattering target fly apart unevenly: on a 20x20x20 target hit at 5 km/s,
LAMMPS's fixed decomposition leaves 7,866 elements on one rank and 161 on
the other at the end, so with more than one rank the elements are
rebalanced by recursive coordinate bisection every :data:`BALANCE_EVERY`
steps (docs/benchmarks.md, "Ranks and load balance").
"""
import os

__all__ = ["MIN_ELEMENTS_PER_RANK", "BALANCE_EVERY", "auto_ranks", "balance_every",
           "parse_ranks"]

#: Elements per rank below which an extra rank costs more than it saves.
MIN_ELEMENTS_PER_RANK = 1000
#: Steps between rebalancing with more than one rank (0: never).
BALANCE_EVERY = 1000


def cores():
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def auto_ranks(n_elements, available=None):
    """Ranks for a scene of ``n_elements``: as many as keep at least
    :data:`MIN_ELEMENTS_PER_RANK` elements each, at most the cores."""
    available = cores() if available is None else available
    return max(1, min(available, int(n_elements) // MIN_ELEMENTS_PER_RANK))


def balance_every(np_):
    """The deck's ``balance_every`` for a run on ``np_`` ranks."""
    return BALANCE_EVERY if np_ > 1 else 0


def parse_ranks(text):
    """``--np``: ``auto`` or a whole number of ranks in [1, 4096]."""
    if text == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"--np = {text!r}: expected 'auto' or a number of ranks in [1, 4096]") from None
    if not 1 <= value <= 4096:
        raise ValueError(f"--np = {value}: must be in [1, 4096] or 'auto'")
    return value
