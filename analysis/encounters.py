"""Contacts still to come: can the fragment catalog still change?

Fragments fly freely (the model has no gravity and no medium), so a
fragment's centre of mass moves on a straight line and every element stays
within a fixed distance of it, its *bounding radius*
``R_F = max_{i in F} (|r_i - R_F| + r0_i)``, however the fragment spins. Two
fragments can touch in the future only if their bounding spheres meet:

.. math::

    \\mathbf p = \\mathbf R_B - \\mathbf R_A, \\quad
    \\mathbf w = \\mathbf V_B - \\mathbf V_A, \\quad
    t^* = -\\frac{\\mathbf p \\cdot \\mathbf w}{|\\mathbf w|^2}, \\quad
    d_{min}^2 = |\\mathbf p|^2 - \\frac{(\\mathbf p \\cdot \\mathbf w)^2}{|\\mathbf w|^2},

and the pair is a *future contact* when its spheres overlap now, or when
it approaches (:math:`\\mathbf p \\cdot \\mathbf w < 0`) and
:math:`d_{min} < R_A + R_B`. This is an upper bound on the contacts to come
(the spheres are larger than the fragments); zero means that no two
fragments can touch again (a fragment's own stored elastic energy could
still break a bond). Auto-stop (``inputs/impact.in``) only sees pairs within contact
range; this check covers every pair of fragments, from the last snapshot.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bounding_radii", "future_contacts", "MAX_PAIRS"]

#: Pairs examined at most (a debris cloud of 1e5 fragments has 5e9): beyond
#: it the count covers every pair of the most massive fragments only, and
#: says so (deterministic, unlike a time limit).
MAX_PAIRS = 500_000_000


def bounding_radii(labels, positions, core_radii, com_positions):
    """Bounding radius of every fragment (see the module notes).

    Parameters
    ----------
    labels : ndarray, shape (N,)
        Fragment index ``0 .. F-1`` of each element.
    positions : ndarray, shape (N, 3)
    core_radii : ndarray, shape (N,)
        Hard-core radius ``r0`` of each element.
    com_positions : ndarray, shape (F, 3)

    Returns
    -------
    ndarray, shape (F,)
    """
    labels = np.asarray(labels)
    reach = np.linalg.norm(positions - com_positions[labels], axis=1) + core_radii
    radii = np.zeros(len(com_positions))
    np.maximum.at(radii, labels, reach)
    return radii


def future_contacts(com_positions, com_velocities, radii, masses=None, block=None,
                    max_pairs=MAX_PAIRS):
    """Pairs of fragments whose bounding spheres will still meet.

    Each pair is first tested along x alone, which is necessary and costs
    a few comparisons: two spheres can meet only if their x-bands overlap
    now (``|x_B - x_A| <= R_A + R_B``) or close (``(x_B - x_A)(vx_B -
    vx_A) < 0``). The full test of the module notes runs on the pairs
    left, which in a cloud flying apart are few. The fragments are taken
    in order of decreasing mass, each with every lighter one; once
    ``max_pairs`` pairs have been examined the count stops after a whole
    fragment, so that it covers every pair involving the ``checked``
    heaviest fragments.

    Parameters
    ----------
    com_positions, com_velocities : ndarray, shape (F, 3)
    radii : ndarray, shape (F,)
        Bounding radii.
    masses : ndarray, shape (F,), optional
        The order in which fragments are taken (heaviest first; default:
        as given).
    block : int, optional
        Rows per vectorised block (memory ``~ 2 block F`` doubles); by
        default about 4e6 pairs per block.
    max_pairs : int
        Pairs examined at most (:data:`MAX_PAIRS`).

    Returns
    -------
    dict
        ``pairs`` (count), ``earliest_s`` (the earliest time at which two
        spheres meet, 0 if some already overlap while approaching; None
        without pairs), ``max_approach_speed_m_s`` (the largest relative
        speed |V_B - V_A| among them; None without pairs), ``complete``
        (every pair examined) and ``checked`` (fragments all of whose
        pairs were examined: the heaviest ones).
    """
    X = np.asarray(com_positions, dtype=np.float64)
    V = np.asarray(com_velocities, dtype=np.float64)
    R = np.asarray(radii, dtype=np.float64)
    n = len(X)
    if masses is not None:
        order = np.argsort(-np.asarray(masses, dtype=np.float64), kind="stable")
        X, V, R = X[order], V[order], R[order]
    block = block or max(1, int(4e6 // max(n, 1)))
    count, earliest, fastest, examined, done = 0, np.inf, 0.0, 0, 0
    start = 0
    while start < n:
        if examined >= max_pairs:
            break
        # whole rows only, as many as the budget and the block allow
        room = max(1, min(block, int((max_pairs - examined) // (n - start))))
        stop = min(start + room, n)
        a, b = _x_band_pairs(X, V, R, start, stop)
        examined += (stop - start) * (n - start)
        done = start = stop
        hits, first, speed = _sphere_contacts(X, V, R, a, b)
        if hits:
            count += hits
            earliest = min(earliest, first)
            fastest = max(fastest, speed)
    complete = done >= n - 1 or n <= 1
    return dict(pairs=count, earliest_s=earliest if count else None,
                max_approach_speed_m_s=fastest if count else None,
                complete=bool(complete), checked=int(n if complete else done))


def _x_band_pairs(X, V, R, start, stop):
    """The pairs ``(a, b)`` (index arrays, ``a`` in rows ``start:stop``,
    ``b > a``) that pass the test along x alone: x-bands overlapping now,
    or closing."""
    n = len(X)
    # each pair once: the columns after the row
    a_x = X[None, start:, 0] - X[start:stop, None, 0]
    reach = R[start:stop, None] + R[None, start:]
    maybe = (np.abs(a_x) <= reach) | (a_x * (V[None, start:, 0] - V[start:stop, None, 0]) < 0.0)
    maybe &= np.arange(start, n)[None, :] > np.arange(start, stop)[:, None]
    a, b = np.nonzero(maybe)
    a += start
    b += start
    return a, b


def _sphere_contacts(X, V, R, a, b):
    """The full test of the module notes on the pairs ``(a, b)``: the number
    of future contacts among them, the earliest time two spheres meet and
    the largest approach speed of those pairs (``(0, inf, 0.0)`` without
    one)."""
    p, w = X[b] - X[a], V[b] - V[a]
    pw = np.einsum("ij,ij->i", p, w)
    ww = np.einsum("ij,ij->i", w, w)
    pp = np.einsum("ij,ij->i", p, p)
    reach2 = (R[a] + R[b]) ** 2
    closing = (pw < 0.0) & (ww > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        dmin2 = np.where(closing, pp - pw * pw / np.where(ww > 0, ww, 1.0), np.inf)
    hit = (pp <= reach2) | (closing & (dmin2 < reach2))
    if not hit.any():
        return 0, np.inf, 0.0
    # first time the spheres meet: |p + w t| = reach, the smaller root
    qa, qb, qc = ww[hit], pw[hit], pp[hit] - reach2[hit]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(qc <= 0.0, 0.0, (-qb - np.sqrt(np.maximum(qb * qb - qa * qc, 0.0))) / qa)
    return int(hit.sum()), float(t.min()), float(np.sqrt(qa.max()))
