"""Pictures of the impact: snapshots and an animated GIF (matplotlib 3D).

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

from .figures import new_figure, save_figure
from .io import atomic_write_bytes

__all__ = ["write_snapshots", "write_movie", "frame_positions"]


def frame_positions(traj, masses):
    """Positions of every snapshot in the centre-of-mass frame.

    Returns
    -------
    ndarray, shape (F, N, 3)
        m.
    """
    out = np.empty((traj.n_frames, traj.n_atoms, 3))
    total = masses.sum()
    for i in range(traj.n_frames):
        x, _ = traj.frame(i)
        out[i] = x - masses @ x / total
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
    ax.set_title(title, fontsize=9)


def _time_label(step, times):
    t = times.get(int(step))
    return f"t = {t * 1e3:.3f} ms (step {step})" if t is not None else f"step {step}"


def write_snapshots(path, traj, positions, labels, sizes_of_label, times, n_panels=6, note=None):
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
             "colour = fragment at the end of the run (black: single elements)")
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
    directory (the system's), then written atomically (:func:`workflow.atomic.atomic_write_bytes`),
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
