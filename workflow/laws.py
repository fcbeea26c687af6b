"""Laws of impact physics that the project compares its runs with.

Each law is a function of dimensionless or SI quantities, with its source.
Commands (Q* search, sweeps) and their figures use them; the laws import
nothing of the project.
"""
import numpy as np

__all__ = ["universal_law"]


def universal_law(q_over_qstar):
    """Stewart & Leinhardt (2009): ``M_lr / M_tot = -0.5 (Q_R/Q*_RD - 1) + 0.5``
    (clipped to [0, 1])."""
    return np.clip(-0.5 * (np.asarray(q_over_qstar, float) - 1.0) + 0.5, 0.0, 1.0)
