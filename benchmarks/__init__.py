"""Benchmarks of the project's LAMMPS styles and workflow.

Each benchmark is a module runnable as ``python -m benchmarks.NAME`` (called
by a ``make`` target) that writes its own marked section of
``docs/benchmarks.md``. Shared machinery is in :mod:`benchmarks.common`:
running ``build/lmp`` (under ``mpirun`` for more than one rank), parsing a
LAMMPS log (loop time, CPU share, per-section timings, memory, thermo), the
machine stamp, and the marked sections.

:mod:`benchmarks.styles` (``make bench-styles``, issue 2 item 6) compares the
new styles with ``bond_style harmonic`` + ``pair_style zero`` on a
simple-cubic block; its :class:`~benchmarks.styles.Scene` takes the block
size, so ``bench-scaling`` (issue 5 item 2) can sweep it with the same decks.
"""
