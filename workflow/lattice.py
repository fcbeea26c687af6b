"""Lattices: element sites filling a shape, nearest-neighbour bonds, flaws.

Two lattices (docs/model.md sections 1.1 and 5.2.26), both with the bond
rest length ``l0`` as the nearest-neighbour distance:

* ``sc``, simple cubic: sites at ``g l0`` for integer ``g``, 6 neighbours
  along the axes, a site's volume ``l0^3``;
* ``fcc``, face-centred cubic: sites at ``g l0/sqrt(2)`` for integer ``g``
  with an even (or, :func:`fill` ``parity``, odd) coordinate sum, the
  conventional cubic cell of edge ``a = sqrt(2) l0`` holding 4 sites, 12
  neighbours at the offsets ``(+-1, +-1, 0)`` and permutations, a site's
  volume ``a^3/4 = l0^3/sqrt(2)``.

:func:`fill` puts the lattice over the bounding box of a shape and keeps
the sites inside it; the grid of integer coordinates gives the bonds
without a neighbour search (vectorised, linear in the number of sites).
"""
import math

import numpy as np

from . import reproducible as exact

LATTICES = ("sc", "fcc")
#: Nearest neighbours of a site (one of each pair of opposite offsets), in
#: units of the grid step :func:`site_step`.
HALF_NEIGHBOURS = {
    "sc": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "fcc": ((1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1)),
}
COORDINATION = {name: 2 * len(v) for name, v in HALF_NEIGHBOURS.items()}


def site_step(lattice, l0):
    """The grid step: ``l0`` (sc), ``l0/sqrt(2)`` (fcc, half the cubic cell)."""
    return l0 if lattice == "sc" else l0 / math.sqrt(2.0)


def cell_edge(lattice, l0):
    """The edge of the conventional cubic cell: ``l0`` (sc), ``sqrt(2) l0`` (fcc)."""
    return l0 if lattice == "sc" else math.sqrt(2.0) * l0


def sites_per_cell(lattice):
    return 1 if lattice == "sc" else 4


def site_volume(lattice, l0):
    """Volume per site: ``l0^3`` (sc), ``(sqrt(2) l0)^3 / 4 = l0^3/sqrt(2)`` (fcc)."""
    return exact.cube(cell_edge(lattice, l0)) / sites_per_cell(lattice)


def block_offsets(lattice, cells):
    """Grid offset (fraction of a step, per axis) and fcc parity that put a
    block of ``cells`` cubic cells symmetrically about its centre with every
    site strictly inside: sc sites at ``(i - (N-1)/2) l0`` (offset 1/2 for
    an even N); fcc sites at ``(j + 1/2) a/2`` from ``-N a/2`` (offset 1/2,
    parity of N), ``4 Nx Ny Nz`` of them."""
    if lattice == "sc":
        return np.array([0.0 if c % 2 else 0.5 for c in cells]), 0
    return np.full(3, 0.5), int(sum(cells)) % 2


def fill(lattice, l0, half, inside, offset=(0.0, 0.0, 0.0), parity=0):
    """Sites of ``lattice`` (spacing ``l0``) inside a region, and their bonds.

    The grid ``(g + offset) step`` (``g`` integer, :func:`site_step`) is
    laid over the box ``[-half, half]`` (m, per axis); fcc keeps the
    points whose coordinate sum has the given ``parity``; ``inside``
    (points (M, 3) -> bool (M,)) selects the sites. Sites are numbered in
    the grid's C order (x slowest), bonds listed offset by offset of
    :data:`HALF_NEIGHBOURS`, lower index first. For a simple-cubic block
    this is exactly :func:`block_positions` and :func:`block_bonds`.

    Returns ``(positions (N, 3), bonds (Nb, 2))``.
    """
    step = site_step(lattice, l0)
    half = np.asarray(half, dtype=float)
    offset = np.asarray(offset, dtype=float)
    lo = np.ceil(-half / step - offset - 1e-9).astype(np.int64)
    hi = np.floor(half / step - offset + 1e-9).astype(np.int64)
    axes = [np.arange(lo[k], hi[k] + 1) for k in range(3)]
    shape = tuple(len(a) for a in axes)
    coords = [(a + offset[k]) * step for k, a in enumerate(axes)]
    grid = np.meshgrid(*coords, indexing="ij")
    points = np.stack([g.ravel() for g in grid], axis=1)
    del grid
    keep = np.ones(len(points), dtype=bool)
    if lattice == "fcc":
        gi = np.meshgrid(*axes, indexing="ij")
        keep = ((gi[0] + gi[1] + gi[2]).ravel() % 2) == parity
        del gi
    keep[keep] = inside(points[keep])
    index = np.full(len(points), -1, dtype=np.int64)
    index[keep] = np.arange(int(keep.sum()))
    index = index.reshape(shape)
    pairs = []
    for off in HALF_NEIGHBOURS[lattice]:
        src = tuple(slice(0, n - o) if o > 0 else slice(-o, n) for o, n in zip(off, shape))
        dst = tuple(slice(o, n) if o >= 0 else slice(0, n + o) for o, n in zip(off, shape))
        a, b = index[src].ravel(), index[dst].ravel()
        ok = (a >= 0) & (b >= 0)
        pairs.append(np.stack([a[ok], b[ok]], axis=1))
    bonds = np.concatenate(pairs).astype(int)
    bonds = np.sort(bonds, axis=1)
    return points[keep], bonds


def rotation_matrix(angles_deg):
    """Rotation by ``angles_deg = (ax, ay, az)`` degrees about the fixed x,
    then y, then z axes: ``R = Rz Ry Rx`` (3 x 3)."""
    return exact.rotation_matrix_deg(angles_deg)


def block_positions(n, l0):
    """Positions (N, 3) of an ``n = (Nx, Ny, Nz)`` simple-cubic block of
    spacing ``l0``, centred on the origin, axes along x, y, z. Element
    ``(i, j, k)`` has index ``(i Ny + j) Nz + k``."""
    axes = [(np.arange(c) - 0.5 * (c - 1)) * l0 for c in n]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def block_bonds(n):
    """Nearest-neighbour bonds (Nb, 2) of an ``n`` block, each pair once,
    lower index first. Their number is
    ``(Nx-1)Ny Nz + Nx(Ny-1)Nz + Nx Ny(Nz-1)``."""
    idx = np.arange(int(np.prod(n))).reshape(n)
    pairs = [np.stack([idx[:-1].ravel(), idx[1:].ravel()], axis=1),
             np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1),
             np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()], axis=1)]
    return np.concatenate(pairs).astype(int)


def bond_count(n):
    nx, ny, nz = n
    return (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)


def flaw_mask(nbonds, fraction, seed, stream=0):
    """Boolean mask of bonds broken at t = 0: each bond independently with
    probability ``fraction``, from ``numpy.random.default_rng([seed, stream])``
    (reproducible by seed; ``stream`` separates bodies)."""
    if fraction <= 0:
        return np.zeros(nbonds, dtype=bool)
    rng = np.random.default_rng([seed, stream])
    return rng.random(nbonds) < fraction


def perturbation_displacements(npoints, fraction, l0, seed, stream=0):
    """Random displacements (N, 3) of an ensemble member: every coordinate
    an independent normal number of standard deviation ``fraction * l0``,
    from the uniform doubles of ``numpy.random.default_rng([seed, 1000 +
    stream])`` by Box-Muller (``reproducible.standard_normal``: the same
    bits on every machine; a stream separate from the flaws'). Zeros when
    ``fraction`` is 0."""
    if fraction <= 0:
        return np.zeros((npoints, 3))
    rng = np.random.default_rng([seed, 1000 + stream])
    return fraction * l0 * exact.standard_normal(rng, (npoints, 3))


def inside_block(points, n, l0, center, rotation, pad):
    """True for each point lying inside the block (``n``, ``l0``, centred at
    ``center``, rotated by ``rotation``) grown by ``pad`` on every side."""
    local = exact.points_times(np.asarray(points) - center, rotation)   # R^T (p - c)
    half = 0.5 * (np.asarray(n) - 1) * l0 + pad
    return np.all(np.abs(local) <= half, axis=1)
