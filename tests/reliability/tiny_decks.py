# SPDX-License-Identifier: GPL-2.0-or-later
"""Pieces of the tiny decks that run build/lmp directly (the styles' error
tests and the reliability table's crashes of the styles): two aluminium
elements of the reference material, the styles' commands and coefficients,
and a data file of the two, bonded."""

MASS = 0.0216
BOND = "bond_style harmonic/break\n"
BOND_COEFF = "bond_coeff 1 3.375e8 0.02 0.02032 0 1\n"
PAIR = "pair_style hardcore/inelastic vmax 1000 overlap 0.1\n"
PAIR_COEFF = "pair_coeff * * 0.018 0.2\n"
RUN10 = "neighbor 0.005 nsq\nfix 1 all nve\ntimestep 1e-7\nrun 10\n"

_DATA = f"""two bonded elements

2 atoms
1 bonds
2 atom types
1 bond types

-1 1 xlo xhi
-1 1 ylo yhi
-1 1 zlo zhi

Masses

1 {MASS}
2 {MASS}
{{coeffs}}
Atoms # bond

1 1 1 {{x1}} 0 0
2 1 2 0.02 0 0

Bonds

1 1 1 2
"""


def two_bonded(coeffs="", x1=0):
    """The data file of elements 1 and 2 (types 1 and 2) bonded, the first
    at ``x1`` and the second at the rest length 0.02 m on x; ``coeffs``: a
    coefficients section between Masses and Atoms."""
    return _DATA.format(coeffs=coeffs, x1=x1)
