"""Power-law fit of the fragment mass distribution.

Fragments are made of whole elements, so the mass variable is the number of
elements ``n`` (exactly proportional to mass when all elements have one
mass). The fit is the maximum-likelihood estimate for a *discrete* power law
truncated to the fitted range ``n_min <= n <= n_max`` (Clauset, Shalizi &
Newman 2009, SIAM Review 51, 661, section 3 and appendix B, with the sum
truncated at ``n_max``):

.. math::

    p(n) = \\frac{n^{-\\alpha}}{Z(\\alpha)}, \\qquad
    Z(\\alpha) = \\sum_{k=n_{min}}^{n_{max}} k^{-\\alpha},

    \\ln L(\\alpha) = -\\alpha \\sum_i \\ln n_i - N \\ln Z(\\alpha).

The maximum solves :math:`\\langle \\ln k \\rangle_\\alpha = \\overline{\\ln
n}` (the model mean of :math:`\\ln k` equals the sample mean), which has one
root because the left side decreases monotonically with :math:`\\alpha`. The
standard error is the inverse square root of the Fisher information,
:math:`\\sigma_\\alpha = 1 / \\sqrt{N \\operatorname{Var}_\\alpha(\\ln k)}`.

The differential distribution :math:`dN/dn \\propto n^{-\\alpha}` gives the
cumulative :math:`N(\\ge n) \\propto n^{-b}` with :math:`b = \\alpha - 1`; the
reported exponent is ``b`` (same uncertainty).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = ["PowerLawFit", "fit_power_law", "sample_discrete_power_law"]


@dataclass(frozen=True)
class PowerLawFit:
    """Result of :func:`fit_power_law`.

    Attributes
    ----------
    alpha, alpha_err : float
        Exponent of the differential distribution :math:`p(n) \\propto
        n^{-\\alpha}` and its standard error.
    exponent, exponent_err : float
        Exponent ``b = alpha - 1`` of the cumulative distribution
        :math:`N(\\ge n) \\propto n^{-b}` and its standard error.
    n_min, n_max : int
        Fitted range, in elements.
    n_fit : int
        Number of fragments in the range.
    """

    alpha: float
    alpha_err: float
    n_min: int
    n_max: int
    n_fit: int

    @property
    def exponent(self) -> float:
        return self.alpha - 1.0

    @property
    def exponent_err(self) -> float:
        return self.alpha_err

    def pmf(self, n):
        """Model probability of size ``n`` (0 outside the range)."""
        n = np.asarray(n, dtype=float)
        k = np.arange(self.n_min, self.n_max + 1, dtype=float)
        z = np.sum(k ** -self.alpha)
        inside = (n >= self.n_min) & (n <= self.n_max)
        return np.where(inside, np.where(inside, n, 1.0) ** -self.alpha / z, 0.0)

    def survival(self, n):
        """Model fraction of fitted fragments with size ``>= n``."""
        n = np.atleast_1d(np.asarray(n, dtype=float))
        k = np.arange(self.n_min, self.n_max + 1, dtype=float)
        tail = np.cumsum((k ** -self.alpha)[::-1])[::-1]
        tail /= tail[0]  # tail[j] = P(k >= k_j); tail[0] = 1 exactly
        idx = np.clip(np.ceil(n - self.n_min).astype(int), 0, len(k))
        return np.where(idx < len(k), tail[np.minimum(idx, len(k) - 1)], 0.0)


def _moments(alpha, k_log):
    w = -alpha * k_log
    w = np.exp(w - w.max())
    w /= w.sum()
    mean = np.sum(w * k_log)
    var = np.sum(w * (k_log - mean) ** 2)
    return mean, var


def fit_power_law(sizes, n_min=1, n_max=None, min_count=5):
    """Fit a discrete power law to fragment sizes (see the module notes).

    Parameters
    ----------
    sizes : array_like, shape (F,)
        Number of elements of each fragment (integers >= 1).
    n_min : int
        Smallest size fitted.
    n_max : int, optional
        Largest size fitted; default the largest size in ``sizes``.
    min_count : int
        Fewest fragments in the range for a fit.

    Returns
    -------
    PowerLawFit or None
        None when the range holds fewer than ``min_count`` fragments, or
        fewer than two distinct sizes, or when all of them sit at one end of
        the range (the estimate is then infinite).
    """
    sizes = np.asarray(sizes)
    if sizes.size and (np.any(sizes < 1) or np.any(sizes != np.round(sizes))):
        raise ValueError("sizes must be integers >= 1")
    if n_max is None:
        n_max = int(sizes.max()) if sizes.size else n_min
    n_min, n_max = int(n_min), int(n_max)
    x = sizes[(sizes >= n_min) & (sizes <= n_max)].astype(float)
    if len(x) < min_count or n_max <= n_min or len(np.unique(x)) < 2:
        return None
    k_log = np.log(np.arange(n_min, n_max + 1, dtype=float))
    target = np.mean(np.log(x))

    def score(a):
        return _moments(a, k_log)[0] - target

    lo, hi = -50.0, 50.0
    if not (score(lo) > 0 > score(hi)):
        return None
    alpha = brentq(score, lo, hi, xtol=1e-12)
    var = _moments(alpha, k_log)[1]
    return PowerLawFit(float(alpha), float(1.0 / np.sqrt(len(x) * var)), n_min, n_max, len(x))


def sample_discrete_power_law(alpha, n_min, n_max, size, rng):
    """Draw ``size`` integers from :math:`p(n) \\propto n^{-\\alpha}`,
    ``n_min <= n <= n_max`` (exact inverse-CDF sampling; for tests)."""
    k = np.arange(n_min, n_max + 1)
    p = k.astype(float) ** -alpha
    cdf = np.cumsum(p / p.sum())
    cdf[-1] = 1.0
    return k[np.searchsorted(cdf, rng.random(size), side="right")]
