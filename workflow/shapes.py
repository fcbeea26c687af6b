"""Shapes of bodies, layers and cavities: membership, volume, extent.

A shape is given in metres in its own frame, centred on its geometric
centre: a ``block`` of edges ``size``, a ``sphere`` of ``radius``, an
``ellipsoid`` of ``semi_axes``, a ``cylinder`` of ``radius`` and
``height`` along its z axis, or a ``mask``: a boolean 3-D array of cubic
voxels of edge ``voxel`` (voxel ``(i, j, k)`` centred at ``((i - (nx-1)/2)
voxel, ...)``), so that any shape can be given. A layer or a cavity is a
shape placed inside its body by a ``center`` and an ``orientation`` (the
body's frame, before the body's own rotation).

Membership (docs/decisions.md 5.2.25): a lattice site belongs to a shape when
it lies inside it or on its surface, to a relative tolerance of
:data:`ON_SURFACE` of the shape's size, so that sites exactly on a
surface (a sphere of radius 2 l0 through six sites) are not decided by
round-off.

A mask file is untrusted input: it is read by :func:`load_mask` only from
a path relative to the scene file's directory that stays inside it, only
as a ``.npy`` file holding a boolean 3-D array (``numpy.load`` with
``allow_pickle=False``), and only after its header says it is no larger
than the limit.
"""
from dataclasses import dataclass, field
import hashlib
import math
import os
from pathlib import Path
import stat

import numpy as np

from . import reproducible as exact
from .errors import bad

__all__ = ["SHAPES", "ON_SURFACE", "Shape", "load_mask", "MASK_VOXELS_PER_ELEMENT"]

SHAPES = ("block", "sphere", "ellipsoid", "cylinder", "mask")
#: Relative tolerance of "inside or on the surface".
ON_SURFACE = 1e-9
#: A mask may hold at most this many voxels per element allowed by
#: ``Limits.max_elements`` (``--max-elements`` raises both).
MASK_VOXELS_PER_ELEMENT = 64


@dataclass(frozen=True)
class Shape:
    """A validated shape (SI). ``kind`` is one of :data:`SHAPES`.

    ``size`` (block edges, m) may be None for a body's block given by
    ``elements`` (resolved with the lattice by :meth:`resolved`);
    ``center`` and ``orientation`` place a layer or cavity in its body's
    frame (zero for a body's own shape). ``mask`` is the boolean array,
    ``mask_info`` its file name, shape and SHA-256, ``mask_bytes`` the file
    as read (copied into the run directory, which then holds all it needs).
    """
    kind: str
    size: tuple | None = None
    radius: float | None = None
    height: float | None = None
    semi_axes: tuple | None = None
    mask: np.ndarray | None = field(default=None, compare=False, repr=False)
    voxel: float | None = None
    mask_info: dict | None = field(default=None, compare=False)
    mask_bytes: bytes | None = field(default=None, compare=False, repr=False)
    center: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0)

    # ------------------------------------------------------------ geometry
    def half_extent(self):
        """Half-widths (3,) of the bounding box in the shape's own frame."""
        if self.kind == "block":
            return 0.5 * np.asarray(self.size, dtype=float)
        if self.kind == "sphere":
            return np.full(3, self.radius)
        if self.kind == "ellipsoid":
            return np.asarray(self.semi_axes, dtype=float)
        if self.kind == "cylinder":
            return np.array([self.radius, self.radius, 0.5 * self.height])
        return 0.5 * self.voxel * np.asarray(self.mask.shape, dtype=float)

    def volume(self):
        """The analytic volume (m^3); a mask's is its true voxels times voxel^3."""
        if self.kind == "block":
            return float(np.prod(self.size))
        if self.kind == "sphere":
            return 4.0 / 3.0 * math.pi * exact.cube(self.radius)
        if self.kind == "ellipsoid":
            a, b, c = self.semi_axes
            return 4.0 / 3.0 * math.pi * a * b * c
        if self.kind == "cylinder":
            return math.pi * exact.square(self.radius) * self.height
        return float(np.count_nonzero(self.mask)) * exact.cube(self.voxel)

    def contains(self, points, pad=0.0):
        """True for each point (N, 3) of the shape's own frame inside the
        shape grown by ``pad`` (m; negative shrinks it) or on its surface.
        A mask ignores ``pad`` (its voxels are its surface)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        scale = float(self.half_extent().max())
        tol = ON_SURFACE * scale
        if self.kind == "block":
            half = 0.5 * np.asarray(self.size) + pad + tol
            return np.all(np.abs(p) <= half, axis=1)
        if self.kind == "sphere":
            r = self.radius + pad
            if r <= 0:
                return np.zeros(len(p), dtype=bool)
            return exact.squared_norms(p) <= exact.square(r + tol)
        if self.kind == "ellipsoid":
            ax = np.asarray(self.semi_axes) + pad
            if np.any(ax <= 0):
                return np.zeros(len(p), dtype=bool)
            return exact.squared_norms(p / (ax + tol)) <= 1.0
        if self.kind == "cylinder":
            r, h = self.radius + pad, 0.5 * self.height + pad
            if r <= 0 or h <= 0:
                return np.zeros(len(p), dtype=bool)
            return ((p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1] <= exact.square(r + tol))
                    & (np.abs(p[:, 2]) <= h + tol))
        n = np.asarray(self.mask.shape)
        # voxel i spans [(i - n/2) v, (i + 1 - n/2) v); a point on a face
        # between two voxels belongs to the upper one
        idx = np.floor(p / self.voxel + 0.5 * n).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < n), axis=1)
        out = np.zeros(len(p), dtype=bool)
        out[ok] = self.mask[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
        return out

    def describe(self):
        """One line: kind and sizes (m)."""
        if self.kind == "block":
            return "block " + " x ".join(f"{s:.6g}" for s in self.size) + " m"
        if self.kind == "sphere":
            return f"sphere of radius {self.radius:.6g} m"
        if self.kind == "ellipsoid":
            return "ellipsoid of semi-axes " + ", ".join(f"{s:.6g}" for s in self.semi_axes) + " m"
        if self.kind == "cylinder":
            return f"cylinder of radius {self.radius:.6g} m, height {self.height:.6g} m (along z)"
        info = self.mask_info or {}
        return (f"mask {info.get('file', '?')} ({' x '.join(map(str, self.mask.shape))} voxels of "
                f"{self.voxel:.6g} m, {int(np.count_nonzero(self.mask))} true, sha256 "
                f"{info.get('sha256', '?')[:16]}...)")

    def as_dict(self):
        """The shape's parameters for ``derived.json``."""
        out = dict(shape=self.kind)
        for key in ("size", "radius", "height", "semi_axes", "voxel"):
            v = getattr(self, key)
            if v is not None:
                out[key] = list(v) if isinstance(v, tuple) else v
        if self.mask_info is not None:
            out["mask"] = dict(self.mask_info)
        if any(self.center) or any(self.orientation):
            out.update(center=list(self.center), orientation=list(self.orientation))
        out["volume_m3"] = self.volume()
        return out


# ---------------------------------------------------------------- mask files
def _npy_header(fh, key):
    """(shape, fortran_order, dtype) from an open .npy file, without reading
    the data (numpy's own header reader: no pickle, no code)."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            return np.lib.format.read_array_header_1_0(fh)
        if version in ((2, 0), (3, 0)):
            return np.lib.format.read_array_header_2_0(fh)
    except (ValueError, OSError, SyntaxError, TypeError) as exc:
        raise bad(key, str(fh.name), f"not a .npy file ({str(exc)[:80]})") from None
    raise bad(key, str(fh.name), f"unsupported .npy format version {version}")


def load_mask(key, value, base_dir, max_voxels):
    """The boolean 3-D array of the mask file ``value`` (a path relative to
    ``base_dir``, the scene file's directory) and its description.

    Refused with a SceneError naming ``key``: no scene directory (a scene
    given as a dict), an absolute path or one that leaves ``base_dir``
    (after following links), anything but a regular ``.npy`` file, a
    header that is not a 3-D boolean array of at most ``max_voxels``
    voxels, a file whose size does not match its header, or an array with
    no true voxel. The data are read with ``allow_pickle=False``.
    """
    if not isinstance(value, str) or not value or "\x00" in value or len(value) > 4096:
        raise bad(key, value, "must be the name of a .npy file relative to the scene file's directory")
    if base_dir is None:
        raise bad(key, value, "a mask needs a scene file: its path is relative to the scene "
                  "file's directory (a scene given as a table has none)")
    rel = Path(value)
    if rel.is_absolute() or rel.drive:
        raise bad(key, value, "must be a path relative to the scene file's directory, not absolute")
    if rel.suffix != ".npy":
        raise bad(key, value, "must be a .npy file (numpy.save of a boolean 3-D array)")
    base = Path(base_dir).resolve()
    path = (base / rel).resolve()
    if path != base and base not in path.parents:
        raise bad(key, value, f"must stay inside the scene file's directory {base}")
    try:
        st = os.stat(path)
    except OSError as exc:
        raise bad(key, value, f"cannot be read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise bad(key, value, "must be a regular file")
    try:
        with open(path, "rb") as fh:
            shape, fortran, dtype = _npy_header(fh, key)
            if dtype != np.dtype(bool):
                raise bad(key, value, f"must hold a boolean array (numpy dtype bool), holds {dtype}")
            if len(shape) != 3 or min(shape, default=0) < 1:
                raise bad(key, value, f"must hold a 3-D array with every dimension >= 1, holds shape {shape}")
            voxels = math.prod(shape)
            if voxels > max_voxels:
                raise bad(key, value, f"{voxels:,} voxels; at most {max_voxels:,} "
                          f"({MASK_VOXELS_PER_ELEMENT} per allowed element, raise with --max-elements)")
            if st.st_size != fh.tell() + voxels:
                raise bad(key, value, f"file size {st.st_size} does not match its header "
                          f"({voxels} voxels after {fh.tell()} header bytes)")
            fh.seek(0)
            raw = fh.read()
    except OSError as exc:
        raise bad(key, value, f"cannot be read ({exc.strerror or exc})") from None
    import io
    try:
        arr = np.load(io.BytesIO(raw), allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise bad(key, value, f"not a readable .npy file ({str(exc)[:80]})") from None
    arr = np.ascontiguousarray(arr, dtype=bool)
    if not arr.any():
        raise bad(key, value, "has no true voxel: the body would be empty")
    info = dict(file=value, shape=list(arr.shape), true_voxels=int(np.count_nonzero(arr)),
                sha256=hashlib.sha256(raw).hexdigest())
    return arr, info, raw
