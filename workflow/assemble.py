"""Placing the bodies of a scene and assembling them into one Snapshot.

Each body is its lattice (:mod:`workflow.lattice`) filling its shape
(:mod:`workflow.shapes`) less its cavities; a site takes the material of
the last layer holding it, else the body's. The body's centre of mass is
put at its ``center`` and the body rotated by its ``orientation``.

Types (docs/decisions.md 5.2.27): one atom type per (body, material), one bond
type per (body, material) for the bonds inside a material (``weibull_types``
of them for a Weibull-strength material, 5.2.29) and one per (body, pair of
materials) for the bonds across an interface (5.2.28), numbered body by
body in the scene's order; the molecule id is the body's index. A scene of
single-material bodies thus has atom type = bond type = molecule id = body
index, as before.

Impact geometry (docs/model.md sec. 3 and 5.1.3, decision): the projectile
moves along the unit vector ``d`` (``impact.direction``, or ``(cos e cos a,
cos e sin a, sin e)`` from azimuth ``a`` and elevation ``e``) at ``speed``
relative to the target; with ``placement = 'line_of_flight'`` its line of
flight passes through the target's centre of mass plus an offset ``u e1 + v
e2`` in the plane perpendicular to ``d`` (:func:`impact_frame`), and it
starts upstream on that line so that its nearest element is ``gap``
lattice spacings from the nearest element of the target. Everything is then
shifted to the centre-of-mass frame of the whole system.
"""
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from . import reproducible as exact
from .errors import SceneError, bad
from .lattice import (block_offsets, cell_edge, fill, flaw_mask, inside_block,
                      perturbation_displacements, rotation_matrix, site_step, site_volume)
from .materials import interface_bond, weibull_breakup_strains
from .snapshot import Snapshot

#: A body's centre of mass closer than this (in l0) to its shape's centre
#: is taken as the centre itself (round-off of a symmetric lattice).
COM_ROUNDOFF = 1e-9


@dataclass(frozen=True)
class AtomType:
    """Atom type ``index``: the elements of material ``material`` (a
    :class:`~workflow.materials.Material`) in body ``body``."""
    index: int
    body: str
    material: object


@dataclass(frozen=True)
class BondType:
    """Bond type ``index`` of body ``body``: ``kind`` is 'bulk' (inside one
    material), 'weibull' (inside one material, quantile ``quantile`` of its
    strength distribution) or 'interface' (between ``materials[0]`` and
    ``materials[1]``); ``coeffs`` = (k, l0, lbar, tau, f) of
    ``bond_style harmonic/break``; ``rule`` says where they come from."""
    index: int
    body: str
    kind: str
    materials: tuple
    coeffs: tuple
    rule: str = ""
    quantile: dict | None = None

    def as_dict(self):
        k, l0, lbar, tau, f = self.coeffs
        out = dict(body=self.body, kind=self.kind, materials=list(self.materials),
                   k=k, l0=l0, lbar=lbar, tau=tau, f=f, rule=self.rule)
        if self.quantile is not None:
            out["quantile"] = dict(self.quantile)
        return out


@dataclass
class PlacedBody:
    name: str
    index: int            # 1-based: molecule id (and, single material, atom and bond type)
    material: object      # the body's own material (its first part)
    n: tuple | None       # block: sites (sc) or cubic cells (fcc) per axis; else None
    rotation: np.ndarray
    center: np.ndarray
    velocity: np.ndarray
    local: np.ndarray     # positions relative to the centre of mass, rotated
    bonds: np.ndarray     # local indices, surviving bonds
    nbonds_lattice: int
    nflaws: int
    info: dict = field(default_factory=dict)
    atom_types: np.ndarray | None = None    # global atom type of each element
    bond_types: np.ndarray | None = None    # global bond type of each surviving bond
    parts: list = field(default_factory=list)       # AtomType of each material, in order
    bond_table: list = field(default_factory=list)  # BondType of the body
    shape: object = None
    lattice: str = "sc"
    extent: float = 0.0        # largest dimension (m): the sound transit of auto-stop
    body_com: np.ndarray = field(default_factory=lambda: np.zeros(3))   # COM in the shape's frame
    cavities: tuple = ()

    @property
    def positions(self):
        return self.local + self.center

    @property
    def materials(self):
        """The Material of each part (atom type) of the body."""
        return [p.material for p in self.parts] or [self.material]

    @property
    def masses(self):
        m = {p.index: p.material.m for p in self.parts}
        return np.array([m[t] for t in self.atom_types]) if self.parts else \
            np.full(len(self.local), self.material.m)

    @property
    def geometric_center(self):
        """The centre of the body's shape, world frame (m)."""
        return self.center - exact.matvec(self.rotation, self.body_com)

    def to_body_frame(self, points):
        """World points (N, 3) in the frame of the body's shape."""
        return exact.points_times(np.asarray(points) - self.center, self.rotation) + self.body_com

    def region_contains(self, points, pad):
        """True for world points inside the body's region: its shape less
        its cavities, grown by ``pad - step/2`` (``step`` the lattice's grid
        step, the depth of a block's outer sites below its faces), so that
        for a block it is the box of its outer sites grown by ``pad``. A mask
        has no region (its voxels may be coarser than the lattice): only the
        contact distance is checked for it."""
        if self.shape.kind == "block" and self.lattice == "sc" and not self.cavities:
            # a simple-cubic block: the box of its outer sites grown by pad
            return inside_block(points, self.n, self.material.l0, self.center,
                                self.rotation, pad)
        if self.shape.kind == "mask":
            return np.zeros(len(points), dtype=bool)
        grow = pad - 0.5 * site_step(self.lattice, self.material.l0)
        q = self.to_body_frame(points)
        ok = self.shape.contains(q, grow)
        for cav in self.cavities:
            ok[ok] &= ~cav.contains(_in_region(cav, q[ok]), -grow)
        return ok


def impact_direction(azimuth_deg, elevation_deg):
    (ca, sa), (ce, se) = exact.cos_sin_deg(azimuth_deg), exact.cos_sin_deg(elevation_deg)
    return np.array([ce * ca, ce * sa, se])


def flight_direction(impact):
    """The unit vector of the projectile's flight relative to the target."""
    if impact.direction is not None:
        d = np.asarray(impact.direction, dtype=float)
        return d / exact.norm(d)
    return impact_direction(impact.azimuth_deg, impact.elevation_deg)


def impact_frame(d):
    """The plane perpendicular to the flight ``d``: ``e1 = z x d`` normalised
    (horizontal; +x for a vertical flight) and ``e2 = d x e1`` (upwards for a
    horizontal flight). An offset ``(u, v)`` is ``u e1 + v e2``."""
    perp = np.cross([0.0, 0.0, 1.0], d)
    if exact.norm(perp) < 1e-12:
        perp = np.array([1.0, 0.0, 0.0])
    perp /= exact.norm(perp)
    return perp, np.cross(d, perp)


def aim(impact, target):
    """Where the line of flight passes: ``(point, offset (u, v), key)``,
    the point on the line nearest the target's reference point (its centre
    of mass; for ``impact_angle_deg`` the centre of its sphere), the offset
    there and the scene key that gave it."""
    d = flight_direction(impact)
    e1, e2 = impact_frame(d)
    ref = target.center
    if impact.offset is not None:
        (u, v), key = impact.offset, "impact.offset"
    elif impact.impact_angle_deg is not None:
        b = target.shape.radius * exact.sin_deg(impact.impact_angle_deg)
        cos_phi, sin_phi = exact.cos_sin_deg(impact.offset_angle_deg)
        u, v, key = b * cos_phi, b * sin_phi, "impact.impact_angle_deg"
        ref = target.geometric_center
    else:
        b, key = impact.impact_parameter, "impact.impact_parameter"
        if impact.offset_angle_deg == 0:
            u, v = b, 0.0
        else:
            cos_phi, sin_phi = exact.cos_sin_deg(impact.offset_angle_deg)
            u, v = b * cos_phi, b * sin_phi
    return ref + (u * e1 + v * e2), (u, v), key


def _min_distance(a, tree):
    return float(tree.query(a, k=1)[0].min())


def _place_on_line(proj, target, impact, l0):
    """Set ``proj.center`` upstream of the target on the line of flight."""
    d = flight_direction(impact)
    foot, (u, v), key = aim(impact, target)
    tree = cKDTree(target.positions)
    want = impact.gap * l0

    def dist(s):
        return _min_distance(proj.local + foot - s * d, tree)

    if dist(0.0) >= want:
        value = {"impact.offset": list(impact.offset or ()),
                 "impact.impact_angle_deg": impact.impact_angle_deg}.get(key, impact.impact_parameter)
        raise bad(key, value,
                  "too large: the projectile passes the target without its "
                  f"elements coming closer than gap = {want:g} m")
    reach = (np.abs(proj.local).max(axis=0).sum()
             + np.abs(target.local).max(axis=0).sum())
    lo, hi = 0.0, reach + 2 * want + l0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if dist(mid) >= want else (mid, hi)
    proj.center = foot - hi * d
    e1, e2 = impact_frame(d)
    info = dict(start_distance=hi, min_gap=dist(hi), direction=d.tolist(),
                aim_point=foot.tolist())
    if impact.direction is not None or impact.offset is not None or \
            impact.impact_angle_deg is not None or impact.offset_angle_deg != 0:
        info.update(offset_m=[u, v], offset_axes=[e1.tolist(), e2.tolist()])
        if target.shape.kind == "sphere":    # from the sphere's centre
            r = target.geometric_center - foot
            b = exact.norm(r - exact.dot(r, d) * d)
            info["impact_angle_deg"] = exact.asin_deg(min(1.0, b / target.shape.radius))
    proj.info.update(info)


def _check_overlaps(bodies):
    for a_i, a in enumerate(bodies):
        for b in bodies[a_i + 1:]:
            pad = max(m.r0 for m in a.materials + b.materials)
            if b.region_contains(a.positions, pad).any() or a.region_contains(b.positions, pad).any():
                raise SceneError(f"bodies.{a.name} and bodies.{b.name} overlap "
                                 "at start: move them apart (center) or use "
                                 "impact.placement = 'line_of_flight'")
            r0a = np.array([p.material.r0 for p in a.parts])[a.atom_types - a.parts[0].index]
            r0b = np.array([p.material.r0 for p in b.parts])[b.atom_types - b.parts[0].index]
            dist, j = cKDTree(b.positions).query(a.positions, k=1)
            contact = r0a + r0b[j]
            hit = dist <= contact
            if hit.any():
                i = int(np.argmin(dist - contact))
                raise SceneError(f"bodies.{a.name} and bodies.{b.name} overlap "
                                 f"at start: nearest elements {float(dist.min()):g} m apart, "
                                 f"hard-core contact distance {float(contact[i]):g} m")


def _in_region(region, q):
    """Points ``q`` of a body's frame in the frame of a layer or cavity."""
    rot = rotation_matrix(region.orientation)
    return exact.points_times(np.asarray(q) - np.asarray(region.center), rot)


def _block_cells(name, spec, mat):
    """Cells per axis of a block body and its size, checked against eq. (4)."""
    a = cell_edge(spec.lattice, mat.l0)
    what = "l0" if spec.lattice == "sc" else "the cubic cell sqrt(2) l0"
    if spec.elements is not None:
        cells = spec.elements
        if spec.size is not None:
            for axis, (lx, nx) in enumerate(zip(spec.size, cells)):
                if not np.isclose(lx / nx, a, rtol=1e-6, atol=0):
                    raise bad(f"bodies.{name}.size[{axis}]", lx,
                              f"eq. (4) needs size/elements = {what} = {a:g} m,"
                              f" i.e. {nx * a:g} m")
        return tuple(cells)
    cells = []
    for axis, lx in enumerate(spec.size):
        nx = round(lx / a)
        if nx < 1 or not np.isclose(lx / nx, a, rtol=1e-6, atol=0):
            raise bad(f"bodies.{name}.size[{axis}]", lx,
                      f"eq. (4) needs a whole number of cells of {what} = {a:g} m "
                      f"(size/cell = {lx / a:.6g})")
        cells.append(nx)
    return tuple(cells)


def _fill_body(name, spec, mat):
    """Sites (shape frame) and bonds of a body, its resolved shape, block
    cells (or None) and extent."""
    shape = spec.shape
    if shape.kind == "block":
        cells = _block_cells(name, spec, mat)
        a = cell_edge(spec.lattice, mat.l0)
        shape = replace(shape, size=tuple(float(c * a) for c in cells))
        offset, parity = block_offsets(spec.lattice, cells)
        extent = max(cells) * a
    else:
        cells, offset, parity = None, np.zeros(3), 0
        extent = 2 * float(shape.half_extent().max())

    def inside(p):
        ok = shape.contains(p)
        for cav in spec.cavities:
            ok[ok] &= ~cav.contains(_in_region(cav, p[ok]))
        return ok

    pos, bonds = fill(spec.lattice, mat.l0, shape.half_extent(), inside, offset, parity)
    if not len(pos):
        raise SceneError(f"bodies.{name}: holds no element (its shape, less its cavities, "
                         f"contains no site of the {spec.lattice} lattice of spacing "
                         f"{mat.l0:g} m)")
    return pos, bonds, shape, cells, extent


def _parts(name, spec, pos):
    """Material index (into ``spec.materials``) of each site."""
    names = spec.materials
    part = np.zeros(len(pos), dtype=np.int64)
    for i, layer in enumerate(spec.layers):
        held = layer.shape.contains(_in_region(layer.shape, pos))
        if not held.any():
            raise SceneError(f"bodies.{name}.layers[{i}]: holds no element (no site of the "
                             f"body's lattice lies inside it)")
        part[held] = names.index(layer.material)
    return part


class _Types:
    """Running numbering of atom and bond types over the bodies."""

    def __init__(self, interfaces):
        self.atoms, self.bonds = [], []
        self.interfaces = interfaces

    def atom(self, body, material):
        t = AtomType(len(self.atoms) + 1, body, material)
        self.atoms.append(t)
        return t

    def bond(self, body, kind, materials, coeffs, rule, quantile=None):
        t = BondType(len(self.bonds) + 1, body, kind, tuple(materials),
                     tuple(float(c) for c in coeffs), rule, quantile)
        self.bonds.append(t)
        return t

    def bulk(self, body, mat):
        """The bond types inside material ``mat`` of ``body``: one, or one
        per Weibull quantile."""
        if mat.weibull is None:
            return [self.bond(body, "bulk", (mat.name, mat.name),
                              (mat.k, mat.l0, mat.lbar, mat.tau, mat.f), "material")]
        w = mat.weibull
        strains = weibull_breakup_strains(w["scale"], w["modulus"], w["types"])
        out = []
        for q, e in enumerate(strains):
            out.append(self.bond(body, "weibull", (mat.name, mat.name),
                                 (mat.k, mat.l0, mat.l0 * (1 + e), mat.tau, mat.f),
                                 "Weibull quantile",
                                 dict(q=q, probability=(q + 0.5) / w["types"], strain=float(e))))
        return out

    def interface(self, body, a, b):
        coeffs = interface_bond(a, b)
        rule = "interface rule (docs/decisions.md 5.2.28)"
        over = self.interfaces.get(tuple(sorted((a.name, b.name))))
        if over:
            if "k" in over:
                coeffs["k"] = over["k"]
            if "lbar_over_l0" in over:
                coeffs["lbar"] = over["lbar_over_l0"] * coeffs["l0"]
            for key in ("tau", "f"):
                if key in over:
                    coeffs[key] = over[key]
            rule += "; overridden by [[interfaces]]: " + ", ".join(sorted(over))
        return self.bond(body, "interface", (a.name, b.name),
                         (coeffs["k"], coeffs["l0"], coeffs["lbar"], coeffs["tau"], coeffs["f"]), rule)


def place_bodies(scene, materials, types=None):
    """The bodies of ``scene`` as :class:`PlacedBody` objects (lab frame)."""
    types = types if types is not None else _Types(scene.interfaces)
    # body by body in the scene's order: the numbering of the types
    placed = [_place_body(scene, index, name, spec, materials, types)
              for index, (name, spec) in enumerate(scene.bodies.items(), start=1)]
    if scene.impact is not None:
        _aim_projectile(scene.impact, placed)
    _check_overlaps(placed)
    return placed


def _place_body(scene, index, name, spec, materials, types):
    """Body ``name`` (``index``, 1-based) as a :class:`PlacedBody`: filled,
    typed, centred on its centre of mass, rotated, perturbed and flawed."""
    seed = scene.numerics.seed
    mat = materials[spec.material]
    pos, bonds, shape, cells, extent = _fill_body(name, spec, mat)
    part = _parts(name, spec, pos)
    mats = [materials[m] for m in spec.materials]
    present = np.bincount(part, minlength=len(mats)) > 0
    parts, atype = _atom_types(types, name, mats, present)
    btype, table = _bond_types(types, name, mats, present, part, bonds, seed, index)
    masses = np.array([m.m for m in mats])[part]
    com = exact.weighted_sum(masses, pos) / exact.total(masses)
    if exact.norm(com) <= COM_ROUNDOFF * mat.l0:
        com = np.zeros(3)
    else:
        pos = pos - com
    rot = rotation_matrix(spec.orientation)
    local = exact.points_times(pos, rot.T)
    local = local + perturbation_displacements(
        len(local), scene.numerics.perturbation, mat.l0, seed, stream=index)
    broken = flaw_mask(len(bonds), spec.flaws, seed, stream=index)
    info = _body_info(spec, mat, shape, parts, atype[part], len(pos), com)
    return PlacedBody(
        name=name, index=index, material=parts[0].material, n=cells,
        rotation=rot, center=np.array(spec.center, dtype=float),
        velocity=np.array(spec.velocity, dtype=float), local=local,
        bonds=bonds[~broken], nbonds_lattice=len(bonds),
        nflaws=int(broken.sum()), info=info, atom_types=atype[part],
        bond_types=btype[~broken], parts=parts, bond_table=table, shape=shape,
        lattice=spec.lattice, extent=extent, body_com=com, cavities=spec.cavities)


def _atom_types(types, name, mats, present):
    """The :class:`AtomType` of each material ``present`` in body ``name``,
    and the global atom type by material index (0 where absent)."""
    atype = np.zeros(len(mats), dtype=np.int64)
    parts = []
    for i, m in enumerate(mats):
        if present[i]:
            parts.append(types.atom(name, m))
            atype[i] = parts[-1].index
    return parts, atype


def _bond_types(types, name, mats, present, part, bonds, seed, index):
    """The global bond type of each lattice bond of body ``name`` and the
    body's :class:`BondType` list: inside each material, then across each
    interface."""
    pa, pb = part[bonds[:, 0]], part[bonds[:, 1]]
    btype = np.zeros(len(bonds), dtype=np.int64)
    table = []
    weibull = {}
    for i, m in enumerate(mats):
        if present[i]:
            ts = types.bulk(name, m)
            table += ts
            inside = (pa == i) & (pb == i)
            if len(ts) == 1:
                btype[inside] = ts[0].index
            else:
                weibull[i] = (ts[0].index, len(ts), inside)
    if weibull:
        # one uniform number per lattice bond of the body (flaws or not),
        # stream separate from the flaws' and the perturbation's
        u = np.random.default_rng([seed, 2000 + index]).random(len(bonds))
        for i, (first, count, inside) in weibull.items():
            q = np.minimum((u[inside] * count).astype(np.int64), count - 1)
            btype[inside] = first + q
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    for i in range(len(mats)):
        for j in range(i + 1, len(mats)):
            across = (lo == i) & (hi == j)
            if across.any():
                t = types.interface(name, mats[i], mats[j])
                table.append(t)
                btype[across] = t.index
    return btype, table


def _body_info(spec, mat, shape, parts, element_types, n_sites, com):
    """The description of a body that is not a plain simple-cubic block
    (its shape, lattice, elements by material, cavities, layers; in
    ``derived.json`` and the derivation); {} for a plain block."""
    if spec.shape.kind == "block" and spec.lattice == "sc" and not spec.layers and not spec.cavities:
        return {}
    info = dict(shape=shape.as_dict(), lattice=spec.lattice,
                site_volume=site_volume(spec.lattice, mat.l0),
                elements_by_material={p.material.name: int(np.sum(element_types == p.index))
                                      for p in parts},
                volume_lattice=float(n_sites * site_volume(spec.lattice, mat.l0)),
                cavities=[c.as_dict() for c in spec.cavities],
                layers=[dict(material=ly.material, **ly.shape.as_dict())
                        for ly in spec.layers])
    if np.any(com):
        info["com_in_shape_frame"] = com.tolist()
    return info


def _aim_projectile(impact, placed):
    """Give the projectile its velocity relative to the target and, for
    ``line_of_flight``, its place upstream; otherwise check that it moves
    towards the target."""
    by_name = {b.name: b for b in placed}
    proj, target = by_name[impact.projectile], by_name[impact.target]
    d = flight_direction(impact)
    proj.velocity = target.velocity + impact.speed * d
    if impact.placement == "line_of_flight":
        _place_on_line(proj, target, impact,
                       max(proj.material.l0, target.material.l0))
    else:
        closing = exact.dot(target.center - proj.center, d)
        if not closing > 0:
            raise bad("impact.azimuth_deg/elevation_deg",
                      (impact.azimuth_deg, impact.elevation_deg),
                      "the projectile moves away from the target (its "
                      "velocity relative to the target must point towards "
                      "the target's centre of mass)")


def atom_types(placed):
    """Every :class:`AtomType` of the placed bodies, by index order."""
    return [p for b in placed for p in b.parts]


def bond_types(placed):
    """Every :class:`BondType` of the placed bodies, by index order."""
    return [t for b in placed for t in b.bond_table]


def assemble(placed):
    """One :class:`Snapshot` from placed bodies, in the centre-of-mass frame.
    Atom and bond types as in the module notes; the molecule id is the
    body's 1-based index."""
    pos, vel, types, masses, bonds, bodies, offset = [], [], [], [], [], [], 0
    for b in placed:
        n = len(b.local)
        pos.append(b.positions)
        vel.append(np.broadcast_to(b.velocity, (n, 3)))
        types.append(b.atom_types)
        masses.append(b.masses)
        bodies.append(np.full(n, b.index))
        bonds.append(b.bonds + offset)
        offset += n
    bonds = np.concatenate(bonds)
    bond_types = np.concatenate([b.bond_types for b in placed])
    snap = Snapshot(np.concatenate(pos), np.concatenate(types), np.concatenate(masses),
                    bodies=np.concatenate(bodies), velocities=np.concatenate(vel),
                    bonds=bonds, bond_types=bond_types)
    return snap.to_com_frame()


def build_system(scene, materials):
    """Placed bodies and the assembled Snapshot of ``scene``."""
    placed = place_bodies(scene, materials)
    return placed, assemble(placed)
