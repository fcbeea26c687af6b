"""LAMMPS data files (atom_style bond, units si) for a Snapshot.

The writer is separate from the Snapshot; the reader reads files written by
this module or by LAMMPS's ``write_data`` (used to check the round trip).
One format string per data section; header values use the shortest
string that reads back to the same float.
"""
import io

import numpy as np

from rundir.atomic import atomic_write_text
from .lammps_text import comment, identifier
from .snapshot import Snapshot

ATOM_STYLE = "bond"
_FMT = {
    "Atoms": "%d %d %d %.17g %.17g %.17g",      # id mol type x y z
    "Velocities": "%d %.17g %.17g %.17g",       # id vx vy vz
    "Bonds": "%d %d %d %d",                     # id type atom1 atom2
}


def _rows(fmt, columns):
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(columns), fmt=fmt)
    return buf.getvalue()


def write_data(path, snap, **options):
    """Write ``snap`` as a LAMMPS data file (atomically); ``options`` as
    for :func:`data_text`."""
    atomic_write_text(path, data_text(snap, **options))


def data_text(snap, title="", bond_coeffs=None, pair_coeffs=None,
              type_names=None, margin=0.0, pair_style="hardcore/inelastic"):
    """``snap`` as the text of a LAMMPS data file.

    ``bond_coeffs`` ({bond type: sequence}) and ``pair_coeffs``
    ({(i, j): sequence}) are written as ``Bond Coeffs`` / ``PairIJ Coeffs``
    sections when given (``pair_style`` names the style of the latter, which
    LAMMPS compares with the deck's); they also fix the number of bond types. The box is
    the elements' bounding box grown by ``margin`` (m) on each side (the deck
    uses shrink-wrapped boundaries, so LAMMPS resets it anyway).
    """
    masses = snap.type_masses()
    nbt = max(snap.nbondtypes, max(bond_coeffs) if bond_coeffs else 0)
    if bond_coeffs is not None:
        missing = set(range(1, nbt + 1)) - set(bond_coeffs)
        if missing:
            raise ValueError(f"bond_coeffs lacks bond types {sorted(missing)}")
    lo = snap.positions.min(axis=0) - margin
    hi = snap.positions.max(axis=0) + margin
    hi = np.where(hi > lo, hi, lo + 1e-9)
    names = {t: identifier(f"atom type {t} name", n) for t, n in (type_names or {}).items()}
    ids = np.arange(1, snap.N + 1)
    # LAMMPS skips the first line whatever it holds; the title is escaped
    # all the same so that no reader of the file can take it for more lines
    out = [f"LAMMPS data file (workflow.datafile; Bond Coeffs: k l0 lbar tau f, "
           f"PairIJ Coeffs: d eta): {comment(title or 'lattice-spring system')}", "",
           f"{snap.N} atoms", f"{len(snap.bonds)} bonds",
           f"{snap.ntypes} atom types", f"{nbt} bond types", ""]
    out += [f"{lo[i]!r} {hi[i]!r} {a}lo {a}hi" for i, a in enumerate("xyz")]
    out += ["", "Masses", ""]
    out += [f"{t} {float(m)!r}" + (f"  # {names[t]}" if t in names else "")
            for t, m in masses.items()]
    if bond_coeffs is not None:
        out += ["", "Bond Coeffs # harmonic/break", ""]
        out += [f"{t} " + " ".join(repr(float(c)) for c in bond_coeffs[t])
                for t in sorted(bond_coeffs)]
    if pair_coeffs is not None:
        out += ["", f"PairIJ Coeffs # {pair_style}", ""]
        out += [f"{i} {j} " + " ".join(repr(float(c)) for c in pair_coeffs[(i, j)])
                for i, j in sorted(pair_coeffs)]
    text = "\n".join(out) + "\n"
    text += f"\nAtoms  # {ATOM_STYLE}\n\n" + _rows(
        _FMT["Atoms"], [ids, snap.bodies, snap.types, snap.positions])
    text += "\nVelocities\n\n" + _rows(_FMT["Velocities"], [ids, snap.velocities])
    if len(snap.bonds):
        text += "\nBonds\n\n" + _rows(_FMT["Bonds"], [
            np.arange(1, len(snap.bonds) + 1), snap.bond_types, snap.bonds + 1])
    return text


_SECTIONS = {"Masses", "Atoms", "Velocities", "Bonds", "Bond Coeffs",
             "Pair Coeffs", "PairIJ Coeffs"}


def read_data(path):
    """Read an atom_style bond data file. Returns ``(snapshot, extra)``:
    the Snapshot with elements sorted by atom id and bonds as 0-based
    indices into it; ``extra`` has ``ids``, ``bond_coeffs``, ``pair_coeffs``
    and ``header`` counts."""
    with open(path) as fh:
        lines = [ln.split("#", 1)[0].strip() for ln in fh.readlines()[1:]]
    header, sections, current = {}, {}, None
    for ln in lines:
        if not ln:
            continue
        if ln in _SECTIONS:
            current = ln
            sections[current] = []
            continue
        if current is None:
            words = ln.split()
            for key in ("atoms", "bonds", "atom types", "bond types"):
                if ln.endswith(key) and len(words) == len(key.split()) + 1:
                    header[key] = int(words[0])
            continue
        sections[current].append(ln.split())
    if "Atoms" not in sections:
        raise ValueError(f"{path}: no Atoms section")
    atoms = np.array(sections["Atoms"], dtype=float)
    order = np.argsort(atoms[:, 0])
    atoms = atoms[order]
    ids = atoms[:, 0].astype(int)
    index_of = {i: n for n, i in enumerate(ids)}
    masses = {int(r[0]): float(r[1]) for r in sections.get("Masses", [])}
    types = atoms[:, 2].astype(int)
    vel = np.zeros((len(ids), 3))
    if "Velocities" in sections:
        v = np.array(sections["Velocities"], dtype=float)
        rows = [index_of[int(i)] for i in v[:, 0]]
        vel[rows] = v[:, 1:4]
    bonds = np.zeros((0, 2), dtype=int)
    btypes = np.zeros(0, dtype=int)
    if sections.get("Bonds"):
        b = np.array(sections["Bonds"], dtype=int)
        btypes = b[:, 1]
        bonds = np.vectorize(index_of.__getitem__)(b[:, 2:4])
    snap = Snapshot(atoms[:, 3:6], types, np.array([masses[t] for t in types]),
                    bodies=atoms[:, 1].astype(int), velocities=vel,
                    bonds=bonds.reshape(-1, 2), bond_types=btypes)
    extra = {
        "ids": ids,
        "header": header,
        "bond_coeffs": {int(r[0]): [float(x) for x in r[1:]]
                        for r in sections.get("Bond Coeffs", [])},
        "pair_coeffs": {(int(r[0]), int(r[1])): [float(x) for x in r[2:]]
                        for r in sections.get("PairIJ Coeffs", [])},
    }
    return snap, extra
