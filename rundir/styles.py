"""What the project's LAMMPS styles and its deck promise about any run
they made: the limits they enforce and the words they stop with.

The generator keeps a run inside these limits (workflow.numerics); the
analysis relies on them when it checks a run (analysis.validation).
"""

#: ``pair_style hardcore/inelastic`` stops with an error when a contact's
#: ``omega0 dt`` exceeds this (lammps_plugin/src/pair_hardcore_inelastic.cpp).
W0_DT_MAX = 0.5
#: The one stop the deck cannot report: the pair style ends LAMMPS with an
#: ERROR on a too deep overlap (inside the force computation); its message
#: starts with this (lammps_plugin/src/pair_hardcore_inelastic.cpp).
OVERLAP_ERROR = "pair hardcore/inelastic: overlap of atoms"
#: The deck stops a run whose total energy rises by more than this fraction
#: of its initial one (``[numerics] energy_tolerance``, its default).
ENERGY_TOLERANCE = 0.02
