"""Simple-cubic blocks: element positions, nearest-neighbour bonds, flaws."""
import numpy as np


def rotation_matrix(angles_deg):
    """Rotation by ``angles_deg = (ax, ay, az)`` degrees about the fixed x,
    then y, then z axes: ``R = Rz Ry Rx`` (3 x 3)."""
    ax, ay, az = np.radians(angles_deg)
    cx, sx, cy, sy, cz, sz = (np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay),
                              np.cos(az), np.sin(az))
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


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
    from ``numpy.random.default_rng([seed, 1000 + stream])`` (a stream
    separate from the flaws'). Zeros when ``fraction`` is 0."""
    if fraction <= 0:
        return np.zeros((npoints, 3))
    rng = np.random.default_rng([seed, 1000 + stream])
    return fraction * l0 * rng.standard_normal((npoints, 3))


def inside_block(points, n, l0, center, rotation, pad):
    """True for each point lying inside the block (``n``, ``l0``, centred at
    ``center``, rotated by ``rotation``) grown by ``pad`` on every side."""
    local = (np.asarray(points) - center) @ rotation   # R^T (p - c)
    half = 0.5 * (np.asarray(n) - 1) * l0 + pad
    return np.all(np.abs(local) <= half, axis=1)
