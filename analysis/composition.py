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


def _type_rows(derived):
    """``{atom type: (body, material, r0, site volume)}`` from derived.json."""
    materials = derived["materials"]
    if isinstance(derived.get("atom_types"), dict):
        out = {}
        for t, row in derived["atom_types"].items():
            mat = materials[row["material"]]
            volume = row.get("site_volume")
            out[int(t)] = (str(row["body"]), str(row["material"]), float(row["r0"]),
                           float(volume if volume is not None else float(mat["l0"]) ** 3))
        return out
    out = {}
    for name, body in derived["bodies"].items():
        mat = materials[body["material"]]
        out[int(body["type"])] = (str(name), str(body["material"]), float(mat["r0"]),
                                  float(mat["l0"]) ** 3)
    return out


def element_info(derived, types):
    """:class:`ElementInfo` of the elements of atom ``types`` from the
    content of ``derived.json``; None when it does not describe the bodies
    (a hand-built run). Raises KeyError, TypeError or ValueError on a
    table that does not cover every type."""
    if not isinstance(derived, dict) or "bodies" not in derived or "materials" not in derived:
        return None
    rows = _type_rows(derived)
    types = np.asarray(types, dtype=np.int64)
    known = np.array(sorted(rows), dtype=np.int64)
    if len(types) and not np.isin(types, known).all():
        missing = int(types[~np.isin(types, known)][0])
        raise KeyError(f"atom type {missing}")
    body_names = [str(b) for b in derived["bodies"]]
    used = {rows[t][1] for t in rows}
    material_names = [m for m in derived["materials"] if m in used]
    size = int(known.max()) + 1

    def column(index, names=None):
        values = np.array([rows[t][index] for t in known], dtype=object if names else np.float64)
        if names is not None:
            values = np.array([names.index(v) for v in values], dtype=np.int64)
        full = np.zeros(size, dtype=values.dtype)
        full[known] = values
        return full[types]

    r0 = column(2)
    volume = column(3)
    if not np.all(np.isfinite(r0)) or np.any(r0 < 0) or not np.all(np.isfinite(volume)) or np.any(volume < 0):
        raise ValueError("a hard-core radius or site volume is negative or not finite")
    impact = derived.get("impact") if isinstance(derived.get("impact"), dict) else {}
    return ElementInfo(r0=r0, volume=volume,
                       materials=(column(1, material_names), material_names),
                       bodies=(column(0, body_names), body_names),
                       projectile=impact.get("projectile"), target=impact.get("target"))
