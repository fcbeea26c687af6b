"""What each element is: its body, material, hard-core radius and volume.

The run directory's ``derived.json`` (written by ``workflow generate``)
maps every atom type to its body and material (``atom_types``, with the
material's ``r0`` and the volume of one lattice site). Run directories
written before layered bodies existed have one atom type per body
(``bodies.NAME.type``) on the simple-cubic lattice: a site's volume is
``l0^3``. :func:`element_info` reads either into per-element arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ElementInfo", "element_info"]


@dataclass
class ElementInfo:
    """Per-element properties (in the order of the ``types`` given).

    ``r0`` (m) and ``volume`` (m^3) arrays; ``materials`` and ``bodies``
    are ``(codes, names)``: per element an index into ``names`` (names in
    the order of ``derived.json``). ``projectile``, ``target``: the impact's
    body names (None without an impact)."""
    r0: np.ndarray
    volume: np.ndarray
    materials: tuple
    bodies: tuple
    projectile: str | None = None
    target: str | None = None


def element_info(derived, types):
    """:class:`ElementInfo` of the elements of atom ``types`` from
    ``derived.json`` (a :class:`rundir.records.Derived`); None when it does
    not describe the bodies (a hand-built run). Raises KeyError on a type
    the table does not cover, RunFileError on a table that misses what the
    rows need."""
    if not derived.describes_bodies:
        return None
    rows = derived.type_rows()
    types = np.asarray(types, dtype=np.int64)
    known = np.array(sorted(rows), dtype=np.int64)
    if len(types) and not np.isin(types, known).all():
        missing = int(types[~np.isin(types, known)][0])
        raise KeyError(f"atom type {missing}")
    body_names = list(derived.bodies)
    used = {row.material for row in rows.values()}
    material_names = [m for m in derived.materials if m in used]
    size = int(known.max()) + 1

    def column(attribute, names=None):
        values = np.array([getattr(rows[t], attribute) for t in known],
                          dtype=object if names else np.float64)
        if names is not None:
            values = np.array([names.index(v) for v in values], dtype=np.int64)
        full = np.zeros(size, dtype=values.dtype)
        full[known] = values
        return full[types]

    r0 = column("r0")
    volume = column("site_volume")
    if not np.all(np.isfinite(r0)) or np.any(r0 < 0) or not np.all(np.isfinite(volume)) or np.any(volume < 0):
        raise ValueError("a hard-core radius or site volume is negative or not finite")
    impact = derived.impact
    return ElementInfo(r0=r0, volume=volume,
                       materials=(column("material", material_names), material_names),
                       bodies=(column("body", body_names), body_names),
                       projectile=impact and impact.projectile, target=impact and impact.target)
