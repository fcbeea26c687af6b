"""Benchmarks of the project's LAMMPS styles and workflow, as consumers of
the workflow's API: ``python -m benchmarks SUBCOMMAND`` (:mod:`benchmarks.__main__`).

Each measurement module (:mod:`~benchmarks.styles`, :mod:`~benchmarks.scaling`,
:mod:`~benchmarks.accuracy`, :mod:`~benchmarks.sorting`,
:mod:`~benchmarks.stress`) plans and runs its scenes through the workflow
(``workflow.rundir.plan``/``generate`` on scene dicts,
``workflow.runner.run_lammps``, ``run.json`` for the outcome,
:func:`analysis.validation.validate_run` for the checks) or, for the decks
that compare with stock LAMMPS styles, through :mod:`workflow.launch`, and
writes one JSON record (``docs/bench/NAME.json``). :mod:`benchmarks.render`
turns the records into the marked sections of ``docs/benchmarks.md`` and the
README's generated block. Shared machinery: :mod:`benchmarks.common`.
"""
