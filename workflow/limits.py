"""Size limits checked before anything is allocated or written.

A scene is untrusted input: a typo such as ``elements = [10000, 10000,
10000]`` or ``duration = 1e3`` must give an error naming the key, not an
attempt to allocate terabytes or a run of centuries. The defaults fit this
project's machines (24 GiB: about 1 kB per element while generating, 0.5 kB
per element and rank in LAMMPS); the command line raises them
(``--max-elements``, ``--max-steps``).
"""
from dataclasses import dataclass

__all__ = ["Limits", "DEFAULT_LIMITS"]


@dataclass(frozen=True)
class Limits:
    max_elements: int = 5_000_000        # --max-elements
    max_steps: int = 100_000_000         # --max-steps
    max_snapshots: int = 10_000          # output.snapshot_interval
    max_thermo_lines: int = 10_000_000   # output.thermo_interval
    max_scene_bytes: int = 1_000_000     # the scene file itself
    max_flag_value: int = 10 ** 12       # any other integer on the command line


DEFAULT_LIMITS = Limits()
