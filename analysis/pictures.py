"""Pictures of the impact: cuts through the impact plane, snapshots and an
animated GIF (matplotlib).

The cuts (``slices.png``, :func:`write_slices`) scale to 1e6 elements: each
panel draws only the elements within one lattice spacing of the impact
plane (about ``N^(2/3)`` of them), in that plane's own axes, coloured by
final fragment (top row) and by material (bottom row), the projectile's
elements outlined in black. The 3-D snapshots and the movie draw at most
:data:`MAX_3D` elements (an even subsample, said in the title): beyond a
few 1e4 points a 3-D scatter is a blur and costs minutes.

Elements are drawn at their positions in the centre-of-mass frame of the
whole system, coloured by the fragment they belong to at the end of the run
(so the colour shows where each final fragment came from); elements that end
as single-element fragments are drawn small and black. LAMMPS ``dump image``
is not used because the dump files hold everything needed and matplotlib
needs no rerun. These pictures cost seconds to minutes: they are made only
when asked for (``pictures=True`` / ``--pictures``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from matplotlib import colormaps

from rundir.atomic import atomic_write_bytes

from .figures import fixed_layout, new_figure, save_figure, set_title

__all__ = ["write_snapshots", "write_movie", "frame_positions", "write_slices", "slice_panel",
           "impact_plane", "subsample", "MAX_3D"]

#: Largest number of elements a 3-D panel draws (an even subsample beyond).
MAX_3D = 20_000


def impact_plane(derived):
    """The impact plane ``(u, v)``: unit vectors along the flight and, in the
    plane, perpendicular to it towards the projectile's offset from the
    target's centre of mass (for a head-on impact the horizontal
    perpendicular, so that a flight in the xy plane is cut by the xy
    plane). From ``derived.json`` (a :class:`rundir.records.Derived`);
    None without an impact or without the bodies' centres and flight."""
    imp = derived.impact
    proj = imp and derived.bodies.get(imp.projectile)
    targ = imp and derived.bodies.get(imp.target)
    if not proj or not targ or None in (proj.direction, proj.center, targ.center):
        return None
    d = np.asarray(proj.direction, dtype=float)
    sep = np.asarray(proj.center, dtype=float) - np.asarray(targ.center, dtype=float)
    if not np.linalg.norm(d) > 0:
        return None
    d = d / np.linalg.norm(d)
    off = sep - np.dot(sep, d) * d
    if np.linalg.norm(off) < 1e-9 * max(np.linalg.norm(sep), 1e-300):
        off = np.cross([0.0, 0.0, 1.0], d)
        if np.linalg.norm(off) < 1e-12:
            off = np.array([1.0, 0.0, 0.0])
    return d, off / np.linalg.norm(off)


def slice_panel(ax, x, colours, projectile, u, v, thickness, title, marker_size=None):
    """Draw the elements of ``x`` (N, 3) within ``thickness`` of the plane
    through the origin spanned by ``u`` and ``v``, in the plane's axes;
    ``colours`` (N, 4) or labels (N,) cycled through tab20; elements where
    ``projectile`` is true get a black outline. Returns how many were drawn."""
    n = np.cross(u, v)
    depth = x @ n
    sel = np.abs(depth) <= thickness
    pu, pv = x[sel] @ u, x[sel] @ v
    c = np.asarray(colours)
    if c.ndim == 1:
        c = colormaps["tab20"]((c[sel] - 1) % 20)
    else:
        c = c[sel]
    if len(pu):
        half = float(np.percentile(np.abs(np.concatenate([pu, pv])), 98)) * 1.08 + 1e-12
    else:
        half = 1.0
    size = marker_size if marker_size is not None else max(0.5, min(30.0, 4e4 / max(len(pu), 1) ** 1.0))
    proj = np.asarray(projectile)[sel]
    ax.scatter(pu[~proj], pv[~proj], c=c[~proj], s=size, lw=0, rasterized=True)
    if proj.any():
        ax.scatter(pu[proj], pv[proj], c=c[proj], s=size * 1.6, edgecolors="k", linewidths=0.6, rasterized=True)
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    ax.set_xlabel("along the flight (m)", fontsize=7)
    ax.set_ylabel("towards the offset (m)", fontsize=7)
    set_title(ax, title, fontsize=8)
    return int(sel.sum())


def _material_colours(codes):
    cmap = colormaps["Set2"]
    return np.array([cmap(int(k) % 8) for k in range(int(codes.max()) + 1)])[codes]


def write_slices(path, traj, masses, labels, sizes_of_label, times, plane, thickness, materials=None,
                 projectile=None, n_panels=4, note=None):
    """Cuts through the impact plane at ``n_panels`` times (see the module
    notes). ``plane`` = (u, v) from :func:`impact_plane` (None: the xy
    plane); ``thickness`` (m) the half-width of the slab; ``materials``
    ``(codes, names)`` per element (ascending id) or None; ``projectile``
    a boolean per element or None. Positions are taken to the
    centre-of-mass frame one snapshot at a time."""
    u, v = plane if plane is not None else (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    order = np.argsort(traj.ids)
    lab = np.asarray(labels)
    single = np.asarray(sizes_of_label) == 1
    frag_colours = colormaps["tab20"]((lab - 1) % 20)
    frag_colours[single] = (0.55, 0.55, 0.55, 1.0)
    proj = np.zeros(len(lab), dtype=bool) if projectile is None else np.asarray(projectile)
    idx = np.unique(np.round(np.linspace(0, traj.n_frames - 1, min(n_panels, traj.n_frames))).astype(int))
    rows = 2 if materials is not None else 1
    fig = new_figure((3.6 * len(idx), 3.6 * rows + 0.6))
    total = masses.sum()
    for p, i in enumerate(idx):
        x, _ = traj.frame(i)
        x = (x - masses @ x / total)[order]
        label = _time_label(traj.steps[i], times)
        slice_panel(fig.add_subplot(rows, len(idx), p + 1), x, frag_colours, proj, u, v, thickness, label)
        if materials is not None:
            slice_panel(fig.add_subplot(rows, len(idx), len(idx) + p + 1), x,
                        _material_colours(materials[0]), proj, u, v, thickness, label)
    title = (f"cut through the impact plane (|depth| <= {thickness:.3g} m), centre-of-mass frame, "
             "along the flight (horizontal) and towards the offset; top: final fragment (grey: single "
             "elements)" + ("; bottom: material " + ", ".join(
                 f"{n} = {c}" for n, c in zip(materials[1], ("green", "orange", "blue", "pink", "lime",
                                                              "yellow", "tan", "grey")))
                 if materials is not None else "") + "; black outline: projectile")
    if note:
        fig.suptitle(f"{note}\n{title}", fontsize=8, color="red", wrap=True)
    else:
        fig.suptitle(title, fontsize=8, wrap=True)
    fixed_layout(fig, rows=rows, cols=len(idx), left=0.6, right=0.15, bottom=0.45, top=0.7, wgap=0.65,
                 hgap=0.55, note=bool(note))
    save_figure(fig, path, dpi=100)


def subsample(n):
    """Indices of at most MAX_3D of ``n`` elements, evenly spread."""
    return np.arange(n) if n <= MAX_3D else np.unique(np.linspace(0, n - 1, MAX_3D).astype(np.int64))


def frame_positions(traj, masses, keep=None):
    """Positions of every snapshot in the centre-of-mass frame, of the
    elements ``keep`` (indices; all when None).

    Returns
    -------
    ndarray, shape (F, len(keep), 3)
        m.
    """
    keep = np.arange(traj.n_atoms) if keep is None else np.asarray(keep)
    out = np.empty((traj.n_frames, len(keep), 3))
    total = masses.sum()
    for i in range(traj.n_frames):
        x, _ = traj.frame(i)
        out[i] = x[keep] - masses @ x / total
    return out


def _colours(labels, sizes_of_label):
    cmap = colormaps["tab20"]
    rgba = np.array([cmap((lab - 1) % 20) for lab in labels])
    single = sizes_of_label == 1
    rgba[single] = (0.0, 0.0, 0.0, 1.0)
    size = np.where(single, 3.0, 9.0)
    return rgba, size


def _limits(positions):
    """Half-width of a cube around the origin holding most elements
    (98th percentile of |coordinate|, so a few fast ejecta do not shrink the
    bodies to dots). ``positions``: shape (N, 3) for one snapshot, or
    (F, N, 3) for the largest over all snapshots."""
    flat = np.abs(positions).reshape(-1, positions.shape[-2] * 3)
    return float(np.percentile(flat, 98, axis=1).max()) * 1.05 + 1e-12


def _draw(ax, x, rgba, size, half, title):
    inside = np.all(np.abs(x) <= half, axis=1)
    ax.scatter(x[inside, 0], x[inside, 1], x[inside, 2], c=rgba[inside], s=size[inside], depthshade=False, lw=0)
    for setter in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
        setter(-half, half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.set_zlabel("z (m)", fontsize=8)
    ax.tick_params(labelsize=6)
    ax.view_init(elev=35, azim=-60)
    set_title(ax, title, fontsize=9)


def _time_label(step, times):
    t = times.get(int(step))
    return f"t = {t * 1e3:.3f} ms (step {step})" if t is not None else f"step {step}"


def write_snapshots(path, traj, positions, labels, sizes_of_label, times, n_panels=6, note=None, total=None):
    """A grid of 3D snapshots at ``n_panels`` times spread over the run,
    each panel scaled to hold most elements at that time.

    Parameters
    ----------
    positions : ndarray, shape (F, N, 3)
        From :func:`frame_positions`.
    labels : ndarray, shape (N,)
        Final fragment id of each element (ascending atom id order).
    sizes_of_label : ndarray, shape (N,)
        Number of elements of each element's final fragment.
    times : dict
        ``{step: time_s}``.
    note : str, optional
        Written in red before the title (the mark of a run that is not final).
    total : int, optional
        The run's number of elements when ``positions`` hold a subsample
        (:func:`subsample`), said in the title.
    """
    rgba, size = _colours(labels, sizes_of_label)
    idx = np.unique(np.round(np.linspace(0, traj.n_frames - 1, min(n_panels, traj.n_frames))).astype(int))
    ncol = 3
    nrow = int(np.ceil(len(idx) / ncol))
    fig = new_figure((4.2 * ncol, 4.0 * nrow))
    for p, i in enumerate(idx):
        ax = fig.add_subplot(nrow, ncol, p + 1, projection="3d")
        _draw(ax, positions[i], rgba, size, _limits(positions[i]), _time_label(traj.steps[i], times))
    title = ("impact snapshots, centre-of-mass frame, each panel at its own scale; "
             "colour = fragment at the end of the run (black: single elements)"
             + (f"; {len(labels):,} of {total:,} elements drawn" if total and total > len(labels) else ""))
    if note:
        fig.suptitle(f"{note}\n{title}", fontsize=10, color="red")
    else:
        fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.03, wspace=0.1, hspace=0.15)
    save_figure(fig, path, dpi=90)


def write_movie(path, traj, positions, labels, sizes_of_label, times, max_frames=120, fps=10, note=None):
    """Animated GIF of the whole run (matplotlib animation, Pillow writer).

    At most ``max_frames`` snapshots, evenly spread, all at one scale (that
    of the most spread-out snapshot). The GIF is rendered in a temporary
    directory (the system's), then written atomically (:func:`rundir.atomic.atomic_write_bytes`),
    so ``path`` is never half written. ``note`` (the mark of a run that is
    not final) starts the title of every frame.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    rgba, size = _colours(labels, sizes_of_label)
    half = _limits(positions)
    idx = np.unique(np.round(np.linspace(0, traj.n_frames - 1, min(max_frames, traj.n_frames))).astype(int))
    fig = new_figure((5.5, 5.0))
    ax = fig.add_subplot(projection="3d")

    def update(i):
        ax.cla()
        label = _time_label(traj.steps[i], times)
        _draw(ax, positions[i], rgba, size, half, f"{note}: {label}" if note else label)
        return ()

    anim = FuncAnimation(fig, update, frames=list(idx), blit=False)
    path = Path(path)
    # rendered outside the run directory (a killed render leaves nothing
    # there), then written there atomically
    with tempfile.TemporaryDirectory(prefix="analysis-movie-") as tmp:
        movie = Path(tmp) / path.name    # Pillow picks the format from the suffix
        anim.save(movie, writer=PillowWriter(fps=fps), dpi=80)
        atomic_write_bytes(path, movie.read_bytes())
