"""Figures of one run (matplotlib, object-oriented API, Agg canvas, PNG).

Labels use plain Unicode text, not mathtext (mathtext warns with the
installed pyparsing).

Each ``plot_*`` function draws on axes it is given, so the single figures
and the one-page sheet share the drawing code. No pyplot state is used.
PNG files carry no time stamp, so the same run gives the same bytes.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import Formatter, FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator

from rundir import files
from rundir.atomic import atomic_write_bytes

__all__ = [
    "new_figure", "save_figure", "fixed_layout", "set_title", "set_log",
    "plot_energy", "plot_speeds", "plot_mass", "plot_azimuth", "plot_elevation", "plot_speed_mass",
    "plot_sizes", "plot_mass_speed", "write_figures", "write_sheet", "mark_not_final",
]

DPI = 110
#: zlib level of the PNGs (PIL default 6)
PNG_OPTIONS = {"compress_level": 1}


def new_figure(figsize=(6.0, 4.2)):
    fig = Figure(figsize=figsize, dpi=DPI)    # the dpi it is saved at: one renderer, one text layout
    FigureCanvasAgg(fig)
    return fig


#: inches around an axes that hold its labels and title (left, right,
#: bottom, top): :func:`fixed_layout`'s margins, and the sheet's crop of a panel
PANEL_MARGINS = (0.75, 0.2, 0.55, 0.4)


def fixed_layout(fig, rows=1, cols=1, left=PANEL_MARGINS[0], right=PANEL_MARGINS[1],
                 bottom=PANEL_MARGINS[2], top=PANEL_MARGINS[3], wgap=0.85, hgap=0.85, note=False):
    """Place a grid of axes with margins and gaps in inches (room for tick
    labels, axis labels and a title at the sizes used here), and 0.35 in more
    at the top for a suptitle when ``note``. Instead of ``tight_layout``, which
    draws the figure once more to measure it: 45 % of a run's figure time
    (docs/decisions.md 5.2.38)."""
    width, height = fig.get_size_inches()
    top += 0.35 if note else 0.0
    axes_w = (width - left - right - (cols - 1) * wgap) / cols
    axes_h = (height - bottom - top - (rows - 1) * hgap) / rows
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                        top=1 - top / height, wspace=wgap / axes_w, hspace=hgap / axes_h)


def save_figure(fig, path, dpi=DPI):
    """Render ``fig`` to PNG at ``path`` atomically (no time stamp; no file
    when ``path`` is None); returns the PNG's bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None}, pil_kwargs=PNG_OPTIONS)
    if path is not None:
        atomic_write_bytes(path, buf.getvalue())
    return buf.getvalue()


def set_title(ax, text, **kwargs):
    """The axes' title at a fixed height above them. Left to itself,
    matplotlib measures every tick label at each draw to lift a title above
    a top axis, which no figure here has: 17 % of a run's figure time
    (docs/decisions.md 5.2.45)."""
    return ax.set_title(text, y=1.0, **kwargs)


def set_log(ax, axes="x"):
    """Logarithmic ``axes`` ("x", "y" or "xy") with minor ticks at 2 and
    5 x 10^k only, labelled in Unicode (:class:`UnicodeLogFormatter`).
    Every tick is a handful of matplotlib artists, and the default eight a
    decade were a quarter of a run's figure time; the default labels are
    mathtext, parsed by pyparsing at every figure (docs/decisions.md 5.2.45,
    5.2.57)."""
    for name in axes:
        axis = ax.xaxis if name == "x" else ax.yaxis
        (ax.set_xscale if name == "x" else ax.set_yscale)("log")
        axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0)))
        axis.set_major_formatter(UnicodeLogFormatter())
        axis.set_minor_formatter(UnicodeLogFormatter(minor=True))


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


class UnicodeLogFormatter(Formatter):
    """Log-axis labels as 10\u207b\u00b3 in plain text; minor ticks (2 and 5 x
    10^k) labelled only where the axis spans less than two decades, as
    matplotlib's default does, so that an axis of one decade still reads."""

    def __init__(self, minor=False):
        self.minor = minor

    def __call__(self, x, pos=None):
        if not np.isfinite(x) or x <= 0:
            return ""
        exponent = int(np.floor(np.log10(x) + 1e-9))
        mantissa = round(x / 10.0 ** exponent, 6)
        power = "10" + str(exponent).translate(_SUPERSCRIPT)
        if not self.minor:
            return power
        low, high = sorted(self.axis.get_view_interval())
        if low <= 0 or high / low >= 100.0:
            return ""
        return f"{mantissa:g}\u00d7{power}"


def _plain_log_ticks(axis):
    """Log axis ticked at 1, 2, 5 x 10^k, labelled as plain numbers (no
    minor ticks: nothing is left between those)."""
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def plot_energy(ax, thermo, e0, log_time=False):
    """Kinetic (and total) energy over the initial total energy vs time.

    ``e0 = ke + pe`` at step 0 (docs/model.md section 4, Figure 1 of the source);
    when it is 0 the energies are drawn in J. ``log_time``: a logarithmic
    time axis (from the first thermo step after 0), where the fast drop of
    the first microseconds and the slow damping afterwards both show.
    """
    t = thermo["time_s"].to_numpy()
    scale, unit = (1e6, "\u00b5s") if t.max() < 1e-4 else (1e3, "ms")
    if log_time:
        thermo = thermo[thermo["time_s"] > 0]
        t = thermo["time_s"].to_numpy()
        if not len(t):
            ax.text(0.5, 0.5, "no thermo step after t = 0", ha="center", va="center", transform=ax.transAxes)
            return
    norm, per = (e0, " / E₀") if e0 != 0 else (1.0, "")
    ax.plot(t * scale, thermo["ke_J"].to_numpy() / norm, color="C0", label=f"kinetic{per}")
    etot = thermo["ke_J"].to_numpy() + thermo["pe_J"].to_numpy()
    ax.plot(t * scale, etot / norm, color="C1", ls="--", lw=1, label=f"(kinetic + potential){per}")
    ax.set_xlabel(f"time t ({unit})")
    ax.set_ylabel("energy / initial total energy E₀ (-)" if e0 != 0 else "energy (J; initial total energy E₀ = 0)")
    if e0 > 0:
        ax.set_ylim(bottom=0)
    if log_time:
        set_log(ax, "x")
        set_title(ax, "energy history (logarithmic time)")
    else:
        ax.set_xlim(left=0)
        set_title(ax, "energy history")
    ax.legend(loc="upper right", fontsize=8)


def plot_speeds(ax, catalog):
    """Histogram of fragment centre-of-mass speeds."""
    s = catalog["speed_m_s"].to_numpy()
    edges = np.linspace(0.0, max(float(s.max()), 1e-12) * 1.0001, 31)
    ax.hist(s, bins=edges, color="C0", edgecolor="white", lw=0.3)
    med = float(np.median(s))
    ax.axvline(med, color="k", ls="--", lw=1, label=f"median {med:.3g} m/s")
    ax.set_xlabel("fragment speed (m/s, centre-of-mass frame)")
    ax.set_ylabel("number of fragments")
    ax.legend(fontsize=8)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    set_title(ax, "ejection speeds")


def plot_mass(ax, catalog, fit=None, element_mass=None):
    """Cumulative number of fragments N(>= m) vs m, log-log, with the fit.

    The fit line is the truncated discrete power law of
    :mod:`analysis.powerlaw` over its range, drawn as the cumulative count it
    predicts (plus the fragments above the range).
    """
    m = np.sort(catalog["mass_kg"].to_numpy())
    values, first = np.unique(m, return_index=True)
    n_ge = len(m) - first
    # N(>= m) is left-continuous: on (m_{k-1}, m_k] it equals N(>= m_k)
    ax.step(values, n_ge, where="pre", color="C0", lw=1)
    ax.plot(values, n_ge, "o", ms=3, color="C0", label="fragments")
    if fit is not None and element_mass is not None:
        n = np.arange(fit.n_min, fit.n_max + 1)
        sizes = catalog["n_elements"].to_numpy()
        above = int(np.sum(sizes > fit.n_max))
        model = above + fit.n_fit * fit.survival(n)
        ax.plot(n * element_mass, model, color="C3", lw=1.5,
                label=f"fit N(≥m) ∝ m^−b, b = {fit.exponent:.2f} ± {fit.exponent_err:.2f}")
    set_log(ax, "xy")
    ax.set_xlabel("fragment mass m (kg)")
    ax.set_ylabel("number of fragments N(>= m)")
    _plain_log_ticks(ax.yaxis)
    ax.legend(fontsize=8)
    set_title(ax, "cumulative mass distribution")


def _angle_histogram(ax, values, limit, tick_step, color, xlabel, title, weights=None):
    """Histogram of angles in [-limit, limit] degrees, 10-degree bins, of
    the fragments' count or (``weights``, kg) their mass."""
    ax.hist(values, bins=np.arange(-limit, limit + 1, 10), weights=weights, color=color,
            edgecolor="white", lw=0.3)
    ax.set_xlim(-limit, limit)
    ax.set_xticks(np.arange(-limit, limit + 1, tick_step))
    ax.set_xlabel(xlabel)
    if weights is None:
        ax.set_ylabel("number of fragments")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    else:
        ax.set_ylabel("mass of fragments (kg)")
    set_title(ax, title if weights is None else f"{title}, by mass")


def plot_azimuth(ax, catalog, by_mass=False):
    """Histogram of fragment azimuths (xy plane, from +x), by count or mass."""
    _angle_histogram(ax, catalog["azimuth_deg"].to_numpy(), 180, 60, "C2",
                     "azimuth of velocity in xy plane, from +x (deg)", "azimuth",
                     catalog["mass_kg"].to_numpy() if by_mass else None)


def plot_elevation(ax, catalog, by_mass=False):
    """Histogram of fragment elevations (from the xy plane), by count or mass."""
    _angle_histogram(ax, catalog["elevation_deg"].to_numpy(), 90, 30, "C4",
                     "elevation of velocity from xy plane (deg)", "elevation",
                     catalog["mass_kg"].to_numpy() if by_mass else None)


def plot_sizes(ax, table):
    """The cumulative size distribution N(>= D) against the equivalent
    diameter D, log-log (``table``: :func:`analysis.fragments.size_distribution`)."""
    ax.set_xlabel("equivalent diameter D (m)")
    ax.set_ylabel("number of fragments N(>= D)")
    set_title(ax, "cumulative size distribution")
    if not len(table):
        ax.text(0.5, 0.5, f"no fragment volumes\n({files.DERIVED_FILE} has no site volumes)",
                ha="center", va="center", transform=ax.transAxes)
        return
    d, n = table["diameter_m"].to_numpy(), table["n_fragments_ge"].to_numpy()
    ax.step(d, n, where="post", color="C0", lw=1)
    ax.plot(d, n, "o", ms=3, color="C0")
    set_log(ax, "xy")
    _plain_log_ticks(ax.yaxis)


def plot_mass_speed(ax, table):
    """The cumulative mass fraction M(>= v)/M against the fragment speed v
    (``table``: :func:`analysis.fragments.mass_above_speed`)."""
    v, f = table["speed_m_s"].to_numpy(), table["mass_fraction_ge"].to_numpy()
    ax.step(v, f, where="post", color="C3", lw=1)
    ax.plot(v, f, "o", ms=3, color="C3")
    ax.set_xlabel("fragment speed v (m/s, centre-of-mass frame)")
    ax.set_ylabel("mass fraction at speed >= v")
    ax.set_ylim(0, 1.02)
    if (v > 0).sum() > 1:
        set_log(ax, "x")
        ax.set_xlim(left=v[v > 0].min() * 0.8)
    set_title(ax, "cumulative mass against speed")


def plot_speed_mass(ax, catalog):
    """Fragment speed vs mass, log-log (fragments at rest are not shown)."""
    m = catalog["mass_kg"].to_numpy()
    s = catalog["speed_m_s"].to_numpy()
    ok = s > 0
    ax.set_xlabel("fragment mass (kg)")
    ax.set_ylabel("fragment speed (m/s)")
    set_title(ax, "speed vs mass")
    if not ok.any():    # e.g. a single fragment: at rest in the centre-of-mass frame
        ax.text(0.5, 0.5, "no fragment moves\n(all at rest in the centre-of-mass frame)",
                ha="center", va="center", transform=ax.transAxes)
        return
    ax.scatter(m[ok], s[ok], s=10, color="C0", alpha=0.7, lw=0)
    set_log(ax, "xy")
    _plain_log_ticks(ax.yaxis)


def _angles_figure(catalog):
    fig = new_figure((10.0, 7.6))
    (a1, a2), (a3, a4) = fig.subplots(2, 2)
    plot_azimuth(a1, catalog)
    plot_elevation(a2, catalog)
    plot_azimuth(a3, catalog, by_mass=True)
    plot_elevation(a4, catalog, by_mass=True)
    return fig


def mark_not_final(fig, note):
    """Write ``note`` (``NOT FINAL (...)``) in red across the top of ``fig``;
    nothing when ``note`` is None (:func:`fixed_layout` leaves the room)."""
    if note:
        fig.suptitle(note, color="red", fontsize=10, fontweight="bold")


def _panels(fig, name, axes, panels):
    """Crop each axes of ``fig``, just rendered at its own dpi, with the
    margins :func:`fixed_layout` gives its labels and title
    (:data:`PANEL_MARGINS`) out of the canvas into ``panels[(name, index)]``
    (PIL images). The margins are fixed, so no text needs measuring: each
    axes' tight box was a tenth of the figures' time (docs/decisions.md 5.2.57)."""
    from PIL import Image
    renderer = fig.canvas.get_renderer()
    image = Image.frombuffer("RGBA", (int(renderer.width), int(renderer.height)),
                             fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    width, height = image.size
    left, right, bottom, top = (round(m * fig.dpi) for m in PANEL_MARGINS)
    boxes = [ax.bbox for ax in axes]    # pixels from the lower left
    for index, box in enumerate(boxes):
        # not into the right margin of an axes to the left (its last tick label)
        x0 = max([box.x0 - left] + [b.x1 + right for b in boxes if b.x1 <= box.x0 and b.y1 > box.y0
                                    and b.y0 < box.y1])
        crop = (max(0, int(x0)), max(0, int(height - box.y1) - top),
                min(width, int(box.x1) + right + 1), min(height, int(height - box.y0) + bottom + 1))
        panels[(name, index)] = image.crop(crop).convert("RGB")


def write_figures(run_dir, thermo, e0, catalog, fit, element_mass, note=None, panels=None):
    """Write the figures of a run; returns their file names.

    ``note``, when given, is written in red above each figure (the mark of
    a run that is not final). ``panels``, a dict, receives each axes as
    drawn, ``(file name, axes index)``: image (the sheet's pieces)."""
    out = {}

    def save(name, fig, axes):
        save_figure(fig, run_dir / name)
        if panels is not None:
            _panels(fig, name, axes, panels)
        out[name] = name

    def one(name, draw):
        fig = new_figure()
        ax = fig.add_subplot()
        draw(ax)
        fixed_layout(fig, note=bool(note))
        mark_not_final(fig, note)
        save(name, fig, [ax])

    from .fragments import mass_above_speed, size_distribution

    def two(name, left, right):
        fig = new_figure((11.0, 4.2))
        a1, a2 = fig.subplots(1, 2)
        left(a1)
        right(a2)
        fixed_layout(fig, cols=2, note=bool(note))
        mark_not_final(fig, note)
        save(name, fig, [a1, a2])

    two(files.ENERGY_FIGURE, lambda ax: plot_energy(ax, thermo, e0),
        lambda ax: plot_energy(ax, thermo, e0, log_time=True))
    two(files.DISTRIBUTIONS_FIGURE, lambda ax: plot_sizes(ax, size_distribution(catalog)),
        lambda ax: plot_mass_speed(ax, mass_above_speed(catalog)))
    one(files.SPEED_FIGURE, lambda ax: plot_speeds(ax, catalog))
    one(files.MASS_FIGURE, lambda ax: plot_mass(ax, catalog, fit, element_mass))
    fig = _angles_figure(catalog)
    fixed_layout(fig, rows=2, cols=2, note=bool(note))
    mark_not_final(fig, note)
    save(files.ANGLES_FIGURE, fig, fig.axes)
    one(files.SPEED_MASS_FIGURE, lambda ax: plot_speed_mass(ax, catalog))
    return sorted(out)


def _summary_text(summary):
    """The sheet's text panel from a :class:`rundir.records.Summary`."""
    pl = summary.mass_power_law or {}
    if pl.get("exponent") is not None:
        pl_text = (f"{pl['exponent']:.2f} +/- {pl['uncertainty']:.2f}\n"
                   f"  over {pl['n_min_elements']}..{pl['n_max_elements']} elements "
                   f"({pl['n_fragments_fit']} fragments)")
    else:
        pl_text = f"no fit ({pl.get('reason', '')})"
    items = [f"{k}:{v}" for k, v in summary.n_by_size.items()]
    by_size = "\n".join(f"{'by size (n:count)' if i == 0 else '':20}{', '.join(items[i:i + 5])}"
                        for i in range(0, min(len(items), 15), 5))
    if len(items) > 15:
        by_size += " ..."
    lines = [
        f"elements            {summary.n_elements}",
        f"fragments           {summary.n_fragments}",
        f"largest / total     {summary.largest_fraction:.3f}",
        f"second / total      {summary.second_fraction:.3f}",
        by_size,
        f"median speed        {summary.median_speed_m_s:.3g} m/s",
        f"90th pct speed      {summary.speed_p90_m_s:.3g} m/s",
        f"final KE / E0       {summary.kinetic_energy_ratio_final:.3f}"
        if summary.kinetic_energy_ratio_final is not None else "final KE / E0       n/a (E0 = 0)",
        f"bonds               {summary.bonds_initial} initial, {summary.bonds_broken} broken",
        f"N(>=m) exponent     {pl_text}",
        f"steps               {summary.steps}",
        f"wall time           {summary.wall_time_s:.1f} s" if summary.wall_time_s is not None
        else "wall time           n/a",
    ]
    if summary.Q_J_kg is not None:
        lines.append(f"Q = m_p v^2/(2 M_t)  {summary.Q_J_kg:.4g} J/kg")
    if summary.mass_weighted_median_speed_m_s is not None:
        lines.append(f"mass-wtd median v   {summary.mass_weighted_median_speed_m_s:.3g} m/s")
    if summary.median_b_over_a is not None:
        lines.append(f"median b/a, c/a     {summary.median_b_over_a:.2f}, {summary.median_c_over_a:.2f}"
                     " (>= 10 elements)")
    if summary.largest_projectile_fraction is not None:
        lines.append(f"projectile in largest {summary.largest_projectile_fraction:.3f}")
    if summary.run_state is not None or not summary.final:
        lines.append(f"run state           {summary.run_state or 'no ' + files.RUN_JSON}"
                     + ("" if summary.final else " (NOT FINAL)"))
    fc = summary.future_contacts
    if fc is not None:
        lines.append(f"future contacts     {'' if fc.get('complete', True) else '>= '}"
                     f"{fc['pairs']} fragment pairs"
                     + (f", <= {fc['max_approach_speed_m_s']:.3g} m/s" if fc["pairs"] else "")
                     + ("" if fc.get("complete", True)
                        else f" (pairs of the {fc['checked']:,} heaviest only)"))
    return "\n".join(lines)


#: The sheet's panels, two rows of three: (figure file, axes index) of
#: :func:`write_figures` (the energy against linear time, the mass
#: distribution, speed against mass; the speeds, azimuths, elevations).
SHEET_PANELS = (((files.ENERGY_FIGURE, 0), (files.MASS_FIGURE, 0), (files.SPEED_MASS_FIGURE, 0)),
                ((files.SPEED_FIGURE, 0), (files.ANGLES_FIGURE, 0), (files.ANGLES_FIGURE, 1)))
SHEET_DPI = 90


def write_sheet(path, title, summary, panels, note=None):
    """One PNG page: six panels of the run's figures as :func:`write_figures`
    drew them (``panels``), and the summary numbers; ``note`` (the mark of
    a run that is not final) follows the title, in red. The panels are
    pasted, not drawn again: drawing them was half the figures' time
    (docs/decisions.md 5.2.56)."""
    from PIL import Image
    scale = SHEET_DPI / DPI
    rows = [[panels[key] for key in row] for row in SHEET_PANELS]
    cell_w = max(im.width for row in rows for im in row)
    cell_h = [max(im.height for im in row) for row in rows]
    header = round(0.75 * DPI)    # the title line
    text = _text_image(_summary_text(summary), height=sum(cell_h))
    sheet = Image.new("RGB", (3 * cell_w + text.width, header + sum(cell_h)), "white")
    sheet.paste(_text_image(f"{title} \u2014 {note}" if note else title, fontsize=14,
                            color="red" if note else "black", height=header), (0, 0))
    y = header
    for row, h in zip(rows, cell_h):
        for col, im in enumerate(row):
            sheet.paste(im, (col * cell_w, y))
        y += h
    sheet.paste(text, (3 * cell_w, header))
    sheet = sheet.resize((round(sheet.width * scale), round(sheet.height * scale)), Image.BILINEAR)
    buf = io.BytesIO()
    sheet.save(buf, format="png", **PNG_OPTIONS)
    atomic_write_bytes(path, buf.getvalue())


def _text_image(text, fontsize=10, color="black", height=None):
    """``text`` in the monospace font of the figures, as a PIL image at DPI
    (one text artist on an empty figure: no axes to lay out)."""
    from PIL import Image
    lines = text.count("\n") + 1
    longest = max(len(line) for line in text.splitlines() or [""])
    width_in = 0.3 + 0.62 * fontsize / 72 * max(longest, 1)
    height_in = (height / DPI) if height else 0.3 + 1.25 * fontsize / 72 * lines
    fig = new_figure((width_in, height_in))
    fig.text(0.15 / width_in, 1 - 0.15 / height_in, text, va="top", ha="left", family="monospace",
             fontsize=fontsize, color=color)
    return Image.open(io.BytesIO(save_figure(fig, None))).convert("RGB")
