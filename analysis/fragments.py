"""Fragments: connected components of the graph of surviving bonds.

The Python clustering here is the reference for fragments. LAMMPS's own
``compute fragment/atom`` (in the Debian LAMMPS this project builds on)
follows the special-bond lists, not the bond types, so it does not see bonds
broken by a bond style (``bond_style harmonic/break`` marks a broken bond by
its type, the special lists keep it); it would report the unbroken bodies.
It is therefore not used.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from MDAnalysis.analysis.base import Results

from rundir import files

__all__ = ["find_fragments", "FragmentAnalysis", "CATALOG_COLUMNS", "fragments_after_breaks",
           "principal_axes", "spins", "material_column", "body_column", "size_distribution",
           "mass_above_speed", "weighted_median", "shape_medians"]

#: Columns of ``fragments.csv``, in order (:data:`rundir.files.CATALOG_COLUMNS`);
#: then the masses by material and by body (:func:`material_column`,
#: :func:`body_column`).
CATALOG_COLUMNS = list(files.CATALOG_COLUMNS)


def material_column(name):
    """The catalog column of the mass of material ``name`` in each fragment."""
    return f"mass_{name}_kg"


def body_column(name):
    """The catalog column of the mass that came from body ``name``."""
    return f"mass_from_{name}_kg"


def _per_fragment(labels, nf, weights):
    """Sums over each fragment: ``weights`` (N, ...) -> (nf, ...)."""
    w = np.asarray(weights, dtype=np.float64)
    flat = w.reshape(len(w), -1)
    out = np.stack([np.bincount(labels, weights=flat[:, k], minlength=nf) for k in range(flat.shape[1])], axis=1)
    return out.reshape((nf,) + w.shape[1:])


def principal_axes(labels, nf, masses, rel, extent):
    """Edges ``a >= b >= c`` (nf, 3) of the uniform box with each fragment's
    mass distribution's principal second moments, ``edge = sqrt(12
    lambda)`` with ``lambda`` the eigenvalues of ``sum m r r^T / M`` about
    the fragment's centre of mass plus each element's own extent, a cube of
    edge ``extent`` (its second moment ``extent^2/12``): a rod of ``n``
    cubic elements of edge ``l0`` has ``a = n l0, b = c = l0``
    (docs/decisions.md 5.2.31). ``rel``: positions relative to the fragment's
    centre of mass (N, 3)."""
    m = np.asarray(masses, dtype=np.float64)
    outer = m[:, None, None] * rel[:, :, None] * rel[:, None, :]
    outer += (m * np.asarray(extent, dtype=np.float64) ** 2 / 12.0)[:, None, None] * np.eye(3)
    mf = np.bincount(labels, weights=m, minlength=nf)
    second = _per_fragment(labels, nf, outer) / mf[:, None, None]
    lam = np.linalg.eigvalsh(second)[:, ::-1]
    return np.sqrt(12.0 * np.clip(lam, 0.0, None))


def spins(labels, nf, masses, rel, vrel):
    """Angular velocity (nf, 3) of each fragment: ``omega = I^+ L`` with
    ``L = sum m r x v`` and ``I = sum m (|r|^2 1 - r r^T)`` of the point
    masses about the fragment's centre of mass (``I^+`` the pseudo-inverse:
    a single element has no spin, a straight rod none about its axis). A
    fragment turning as a rigid body, ``v = V + omega x r``, gives its
    ``omega`` exactly (docs/decisions.md 5.2.31)."""
    m = np.asarray(masses, dtype=np.float64)
    ang = _per_fragment(labels, nf, m[:, None] * np.cross(rel, vrel))
    r2 = np.einsum("ij,ij->i", rel, rel)
    inertia = m[:, None, None] * (r2[:, None, None] * np.eye(3) - rel[:, :, None] * rel[:, None, :])
    inertia = _per_fragment(labels, nf, inertia)
    pinv = np.linalg.pinv(inertia, rcond=1e-10, hermitian=True)
    return np.einsum("fij,fj->fi", pinv, ang)


def find_fragments(n_atoms, pairs, masses=None):
    """Label each element with its fragment.

    A fragment is a connected component of the undirected graph whose nodes
    are the elements and whose edges are the surviving bonds; an element
    with no surviving bond is a fragment of one.

    Parameters
    ----------
    n_atoms : int
        Number of elements N.
    pairs : array_like, shape (M, 2)
        Bonds as 0-based element indices (duplicates allowed).
    masses : array_like, shape (N,), optional
        Used to order fragments of equal size (heavier first).

    Returns
    -------
    labels : ndarray, shape (N,), int
        Fragment index of each element, ``0 .. n_fragments-1``; fragments
        are numbered by decreasing number of elements, then decreasing mass,
        then increasing index of their first element, so the numbering does
        not depend on the order of the bonds.
    sizes : ndarray, shape (n_fragments,), int
        Number of elements in each fragment.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n_atoms):
        raise ValueError(f"bond index out of range 0..{n_atoms - 1}")
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n_atoms, n_atoms)
    ).tocsr()
    n_frag, raw = connected_components(graph, directed=False)
    sizes = np.bincount(raw, minlength=n_frag)
    first = np.full(n_frag, n_atoms, dtype=np.int64)
    np.minimum.at(first, raw, np.arange(n_atoms))
    frag_mass = np.bincount(raw, weights=masses, minlength=n_frag) if masses is not None else sizes.astype(float)
    order = np.lexsort((first, -frag_mass, -sizes))  # last key is primary
    rank = np.empty(n_frag, dtype=np.int64)
    rank[order] = np.arange(n_frag)
    return rank[raw], sizes[order]


def _ids_to_index(ids, pairs):
    """Map atom ids in ``pairs`` (M, 2) to indices into sorted ``ids``."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    idx = np.searchsorted(ids, pairs)
    idx_c = np.minimum(idx, len(ids) - 1)
    bad = ids[idx_c] != pairs
    if bad.any():
        raise ValueError(f"bond refers to atom id {int(pairs[bad][0])}, which is not in the snapshot")
    return idx


def fragments_after_breaks(ids, initial_bonds, breaks):
    """Number of fragments the break record implies.

    Parameters
    ----------
    ids : array_like, shape (N,)
        Sorted atom ids.
    initial_bonds : array_like, shape (M, 2)
        Bonds at the start (atom ids), e.g. from the data file.
    breaks : array_like, shape (B, 2)
        Atom id pairs of the broken bonds (``breaks.txt`` ``id1 id2``).

    Returns
    -------
    int
        Number of connected components of the initial bond graph with the
        broken bonds removed.
    """
    ids = np.asarray(ids, dtype=np.int64)
    n = len(ids)
    # work with indices 0..n-1: a key i * n + j cannot overflow, whatever the ids
    bonds = np.sort(_ids_to_index(ids, initial_bonds), axis=1)
    broken = np.asarray(breaks, dtype=np.int64).reshape(-1, 2)
    broken = broken[np.isin(broken, ids).all(axis=1)]    # a break of unknown atoms removes no bond
    broken = np.sort(_ids_to_index(ids, broken), axis=1)
    key = bonds[:, 0] * n + bonds[:, 1]
    kb = broken[:, 0] * n + broken[:, 1]
    labels, sizes = find_fragments(n, bonds[~np.isin(key, kb)])
    return len(sizes)


class FragmentAnalysis:
    """Fragment catalog of one snapshot.

    Parameters
    ----------
    ids : array_like, shape (N,)
        Atom ids (any order, unique).
    masses : array_like, shape (N,)
        kg.
    positions : array_like, shape (N, 3)
        m.
    velocities : array_like, shape (N, 3)
        m/s.
    bonds : array_like, shape (M, 2)
        Atom ids of each surviving bond.
    volumes : array_like, shape (N,), optional
        Volume of each element (m^3: its lattice site's, ``l0^3`` on the
        simple-cubic lattice); without it the elements are points and
        ``diameter_m`` is NaN.
    materials, bodies : (codes, names), optional
        Per element an index into ``names``; each name gets a column of the
        mass it holds in every fragment (:func:`material_column`,
        :func:`body_column`), in the order of ``names``.

    Notes
    -----
    Positions and velocities are first taken to the centre-of-mass frame of
    the whole system, :math:`\\mathbf r_i \\to \\mathbf r_i - \\sum_j m_j
    \\mathbf r_j / M` and the same for :math:`\\mathbf v_i`, whatever frame
    they were given in. For a fragment :math:`F`:

    .. math::

        M_F = \\sum_{i \\in F} m_i, \\quad
        \\mathbf R_F = \\frac{1}{M_F} \\sum_{i \\in F} m_i \\mathbf r_i, \\quad
        \\mathbf V_F = \\frac{1}{M_F} \\sum_{i \\in F} m_i \\mathbf v_i,

    speed :math:`|\\mathbf V_F|`, azimuth :math:`\\operatorname{atan2}(V_y,
    V_x)` in (-180, 180] degrees (in the xy plane, from +x towards +y) and
    elevation :math:`\\operatorname{atan2}(V_z, \\sqrt{V_x^2 + V_y^2})` in
    [-90, 90] degrees (from the xy plane). The direction is that of the
    fragment's velocity; a fragment at rest has azimuth and elevation 0.
    ``first_atom_id`` is the smallest atom id in the fragment (a handle to
    find it in the dumps). ``diameter_m`` is the equivalent diameter
    ``(6 V/pi)^(1/3)`` of the fragment's volume ``V`` (the sum of its
    elements'); ``a_m >= b_m >= c_m`` its principal axes
    (:func:`principal_axes`); ``spin_*_rad_s`` its angular velocity
    (:func:`spins`) and ``spin_period_s = 2 pi / |omega|`` (inf when it
    does not turn).

    Examples
    --------
    >>> fa = FragmentAnalysis(ids, masses, x, v, bonds).run()
    >>> fa.results.catalog.head()
    """

    def __init__(self, ids, masses, positions, velocities, bonds, volumes=None, materials=None,
                 bodies=None):
        ids = np.asarray(ids, dtype=np.int64)
        n = len(ids)
        order = np.argsort(ids)
        self.ids = ids[order]
        if n == 0:
            raise ValueError("no elements")
        if np.any(np.diff(self.ids) == 0):
            raise ValueError("atom ids must be unique")
        self.masses = self._check(masses, (n,), "masses")[order]
        self.positions = self._check(positions, (n, 3), "positions")[order]
        self.velocities = self._check(velocities, (n, 3), "velocities")[order]
        if np.any(self.masses <= 0):
            raise ValueError("masses must be positive")
        self.bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
        self.volumes = None if volumes is None else self._check(volumes, (n,), "volumes")[order]
        if self.volumes is not None and np.any(self.volumes < 0):
            raise ValueError("volumes must not be negative")
        self.groups = []
        for kind, given in (("materials", materials), ("bodies", bodies)):
            if given is None:
                continue
            codes, names = given
            codes = np.asarray(codes)
            if codes.shape != (n,) or not np.issubdtype(codes.dtype, np.integer) or \
                    (n and (codes.min() < 0 or codes.max() >= len(names))):
                raise ValueError(f"{kind}: codes must be integers 0..{len(names) - 1}, one per element")
            column = material_column if kind == "materials" else body_column
            self.groups.append((codes[order], [column(x) for x in names]))
        self._results = None

    @staticmethod
    def _check(arr, shape, name):
        arr = np.asarray(arr, dtype=np.float64)
        if arr.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contain non-finite values")
        return arr

    @property
    def results(self) -> Results:
        """Results of :meth:`run`.

        Attributes
        ----------
        labels : ndarray, shape (N,)
            ``fragment_id`` of each element (elements in ascending id order,
            see ``ids``).
        ids : ndarray, shape (N,)
        catalog : pandas.DataFrame
            One row per fragment, columns :data:`CATALOG_COLUMNS`, sorted by
            ``fragment_id`` (1 = the most elements).
        n_fragments : int
        total_mass : float
            kg.
        com_position, com_velocity : ndarray, shape (3,)
            Centre of mass of the whole system in the input frame.
        momentum : ndarray, shape (3,)
            Total momentum of the catalog in the centre-of-mass frame
            (zero up to round-off), kg m/s.

        Raises
        ------
        RuntimeError
            :meth:`run` has not been called.
        """
        if self._results is None:
            raise RuntimeError("FragmentAnalysis: no results yet, call run() first")
        return self._results

    def run(self) -> "FragmentAnalysis":
        """Find the fragments and build the catalog. Returns ``self``."""
        m = self.masses
        total = m.sum()
        com_r = m @ self.positions / total
        com_v = m @ self.velocities / total
        r = self.positions - com_r
        v = self.velocities - com_v
        labels, sizes = find_fragments(len(m), _ids_to_index(self.ids, self.bonds), m)
        nf = len(sizes)
        mf = np.bincount(labels, weights=m, minlength=nf)
        R = np.stack([np.bincount(labels, weights=m * r[:, k], minlength=nf) for k in range(3)], axis=1) / mf[:, None]
        V = np.stack([np.bincount(labels, weights=m * v[:, k], minlength=nf) for k in range(3)], axis=1) / mf[:, None]
        speed = np.linalg.norm(V, axis=1)
        azimuth = np.degrees(np.arctan2(V[:, 1], V[:, 0]))
        azimuth[azimuth == -180.0] = 180.0
        elevation = np.degrees(np.arctan2(V[:, 2], np.hypot(V[:, 0], V[:, 1])))
        first = np.full(nf, np.iinfo(np.int64).max)
        np.minimum.at(first, labels, self.ids)
        rel = r - R[labels]
        if self.volumes is not None:
            extent = np.cbrt(self.volumes)
            diameter = np.cbrt(6.0 * np.bincount(labels, weights=self.volumes, minlength=nf) / np.pi)
        else:
            extent, diameter = np.zeros(len(m)), np.full(nf, np.nan)
        axes = principal_axes(labels, nf, m, rel, extent)
        omega = spins(labels, nf, m, rel, v - V[labels])
        rate = np.linalg.norm(omega, axis=1)
        with np.errstate(divide="ignore"):
            period = np.where(rate > 0, 2 * np.pi / np.where(rate > 0, rate, 1.0), np.inf)
        extra = {}
        for codes, columns in self.groups:
            for k, column in enumerate(columns):
                extra[column] = np.bincount(labels, weights=np.where(codes == k, m, 0.0), minlength=nf)
        catalog = pd.DataFrame(
            {
                "fragment_id": np.arange(1, nf + 1),
                "n_elements": sizes,
                "mass_kg": mf,
                "x_m": R[:, 0], "y_m": R[:, 1], "z_m": R[:, 2],
                "vx_m_s": V[:, 0], "vy_m_s": V[:, 1], "vz_m_s": V[:, 2],
                "speed_m_s": speed,
                "azimuth_deg": azimuth,
                "elevation_deg": elevation,
                "first_atom_id": first,
                "diameter_m": diameter,
                "a_m": axes[:, 0], "b_m": axes[:, 1], "c_m": axes[:, 2],
                "spin_x_rad_s": omega[:, 0], "spin_y_rad_s": omega[:, 1], "spin_z_rad_s": omega[:, 2],
                "spin_period_s": period,
                **extra,
            },
            columns=CATALOG_COLUMNS + list(extra),
        )
        res = Results()
        res.ids = self.ids
        res.labels = labels + 1
        res.catalog = catalog
        res.n_fragments = nf
        res.total_mass = float(total)
        res.com_position = com_r
        res.com_velocity = com_v
        res.momentum = mf @ V
        self._results = res
        return self


def size_distribution(catalog):
    """The cumulative size distribution ``N(>= D)``: one row per distinct
    equivalent diameter, largest first (columns ``diameter_m``,
    ``n_fragments_ge``); empty when the diameters are unknown."""
    d = catalog["diameter_m"].to_numpy(dtype=np.float64)
    d = np.sort(d[np.isfinite(d)])
    values = np.unique(d)[::-1]
    return pd.DataFrame({"diameter_m": values,
                         "n_fragments_ge": len(d) - np.searchsorted(d, values, side="left")})


def mass_above_speed(catalog):
    """The cumulative mass against speed ``M(>= v)``: one row per distinct
    fragment speed, slowest first (columns ``speed_m_s``, ``mass_ge_kg``,
    ``mass_fraction_ge``)."""
    v = catalog["speed_m_s"].to_numpy(dtype=np.float64)
    m = catalog["mass_kg"].to_numpy(dtype=np.float64)
    order = np.argsort(v, kind="stable")
    v, m = v[order], m[order]
    values, first = np.unique(v, return_index=True)
    above = np.cumsum(m[::-1])[::-1]      # mass at speeds >= v[i]
    total = float(m.sum())
    return pd.DataFrame({"speed_m_s": values, "mass_ge_kg": above[first],
                         "mass_fraction_ge": above[first] / total if total > 0 else above[first]})


def weighted_median(values, weights):
    """The smallest value at which the cumulative weight (values ascending)
    reaches half the total: half of the mass moves at most this fast."""
    values = np.asarray(values, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1], side="left")])


def shape_medians(catalog, min_elements=10):
    """Medians of ``b/a`` and ``c/a`` over fragments of at least
    ``min_elements`` elements (and a non-zero extent), ``(None, None)``
    when there is none."""
    big = catalog[(catalog["n_elements"] >= min_elements) & (catalog["a_m"] > 0)]
    if not len(big):
        return None, None
    a = big["a_m"].to_numpy(dtype=np.float64)
    return (float(np.median(big["b_m"].to_numpy(dtype=np.float64) / a)),
            float(np.median(big["c_m"].to_numpy(dtype=np.float64) / a)))
