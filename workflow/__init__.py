"""From a scene file to a finished LAMMPS run of a lattice-spring impact.

The pipeline (see ``inputs/README.md`` for the scene format):

    scene.toml --load_scene--> Scene --derive--> Derived (SI parameters)
               --build_system--> Snapshot --write_data--> system.data
               --write_settings--> settings.in;  inputs/impact.in runs them.

``python -m workflow run|generate`` is the command line (``workflow.cli``).
"""
from .errors import SceneError

__all__ = ["SceneError"]
