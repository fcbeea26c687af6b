"""Placing the bodies of a scene and assembling them into one Snapshot.

Impact geometry (docs/model.md sec. 3, decision): the projectile moves along the
unit vector ``d = (cos e cos a, cos e sin a, sin e)`` (azimuth ``a`` from +x
in the xy plane, elevation ``e``) at ``speed`` relative to the target; with
``placement = 'line_of_flight'`` its line of flight passes at distance
``impact_parameter`` from the target's centre of mass, and it starts upstream
on that line so that its nearest element is ``gap`` lattice spacings from the
nearest element of the target. Everything is then shifted to the
centre-of-mass frame of the whole system.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .errors import SceneError, bad
from .lattice import (block_bonds, block_positions, flaw_mask, inside_block,
                      perturbation_displacements, rotation_matrix)
from .snapshot import Snapshot


@dataclass
class PlacedBody:
    name: str
    index: int            # 1-based: atom type, bond type and molecule id
    material: object
    n: tuple
    rotation: np.ndarray
    center: np.ndarray
    velocity: np.ndarray
    local: np.ndarray     # positions relative to the centre, rotated
    bonds: np.ndarray     # local indices, surviving bonds
    nbonds_lattice: int
    nflaws: int
    info: dict = field(default_factory=dict)

    @property
    def positions(self):
        return self.local + self.center


def impact_direction(azimuth_deg, elevation_deg):
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def _min_distance(a, tree):
    return float(tree.query(a, k=1)[0].min())


def _place_on_line(proj, target, impact, l0):
    """Set ``proj.center`` upstream of the target on the line of flight."""
    d = impact_direction(impact.azimuth_deg, impact.elevation_deg)
    perp = np.cross([0.0, 0.0, 1.0], d)
    if np.linalg.norm(perp) < 1e-12:
        perp = np.array([1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    foot = target.center + impact.impact_parameter * perp
    tree = cKDTree(target.positions)
    want = impact.gap * l0

    def dist(s):
        return _min_distance(proj.local + foot - s * d, tree)

    if dist(0.0) >= want:
        raise bad("impact.impact_parameter", impact.impact_parameter,
                  "too large: the projectile passes the target without its "
                  f"elements coming closer than gap = {want:g} m")
    reach = (np.abs(proj.local).max(axis=0).sum()
             + np.abs(target.local).max(axis=0).sum())
    lo, hi = 0.0, reach + 2 * want + l0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if dist(mid) >= want else (mid, hi)
    proj.center = foot - hi * d
    proj.info.update(start_distance=hi, min_gap=dist(hi), direction=d.tolist(),
                     aim_point=foot.tolist())


def _check_overlaps(bodies):
    for a_i, a in enumerate(bodies):
        for b in bodies[a_i + 1:]:
            pad = max(a.material.r0, b.material.r0)
            if (inside_block(a.positions, b.n, b.material.l0, b.center,
                             b.rotation, pad).any()
                    or inside_block(b.positions, a.n, a.material.l0, a.center,
                                    a.rotation, pad).any()):
                raise SceneError(f"bodies.{a.name} and bodies.{b.name} overlap "
                                 "at start: move them apart (center) or use "
                                 "impact.placement = 'line_of_flight'")
            dmin = _min_distance(a.positions, cKDTree(b.positions))
            contact = a.material.r0 + b.material.r0
            if dmin <= contact:
                raise SceneError(f"bodies.{a.name} and bodies.{b.name} overlap "
                                 f"at start: nearest elements {dmin:g} m apart, "
                                 f"hard-core contact distance {contact:g} m")


def place_bodies(scene, materials):
    """The bodies of ``scene`` as :class:`PlacedBody` objects (lab frame)."""
    seed = scene.numerics.seed
    placed = []
    for index, (name, spec) in enumerate(scene.bodies.items(), start=1):
        mat = materials[spec.material]
        if spec.size is not None:
            for axis, (lx, nx) in enumerate(zip(spec.size, spec.elements)):
                if not np.isclose(lx / nx, mat.l0, rtol=1e-6, atol=0):
                    raise bad(f"bodies.{name}.size[{axis}]", lx,
                              f"eq. (4) needs size/elements = l0 = {mat.l0:g} m,"
                              f" i.e. {nx * mat.l0:g} m")
        rot = rotation_matrix(spec.orientation)
        local = block_positions(spec.elements, mat.l0) @ rot.T
        local = local + perturbation_displacements(
            len(local), scene.numerics.perturbation, mat.l0, seed, stream=index)
        bonds = block_bonds(spec.elements)
        broken = flaw_mask(len(bonds), spec.flaws, seed, stream=index)
        placed.append(PlacedBody(
            name=name, index=index, material=mat, n=spec.elements,
            rotation=rot, center=np.array(spec.center, dtype=float),
            velocity=np.array(spec.velocity, dtype=float), local=local,
            bonds=bonds[~broken], nbonds_lattice=len(bonds),
            nflaws=int(broken.sum())))
    impact = scene.impact
    if impact is not None:
        by_name = {b.name: b for b in placed}
        proj, target = by_name[impact.projectile], by_name[impact.target]
        d = impact_direction(impact.azimuth_deg, impact.elevation_deg)
        proj.velocity = target.velocity + impact.speed * d
        if impact.placement == "line_of_flight":
            _place_on_line(proj, target, impact,
                           max(proj.material.l0, target.material.l0))
        else:
            closing = np.dot(target.center - proj.center, d)
            if not closing > 0:
                raise bad("impact.azimuth_deg/elevation_deg",
                          (impact.azimuth_deg, impact.elevation_deg),
                          "the projectile moves away from the target (its "
                          "velocity relative to the target must point towards "
                          "the target's centre of mass)")
    _check_overlaps(placed)
    return placed


def assemble(placed):
    """One :class:`Snapshot` from placed bodies, in the centre-of-mass frame.
    Atom type, bond type and molecule id are the body's 1-based index."""
    pos, vel, types, masses, bonds, offset = [], [], [], [], [], 0
    for b in placed:
        n = len(b.local)
        pos.append(b.positions)
        vel.append(np.broadcast_to(b.velocity, (n, 3)))
        types.append(np.full(n, b.index))
        masses.append(np.full(n, b.material.m))
        bonds.append(b.bonds + offset)
        offset += n
    bonds = np.concatenate(bonds)
    bond_types = np.concatenate([np.full(len(b.bonds), b.index) for b in placed])
    types = np.concatenate(types)
    snap = Snapshot(np.concatenate(pos), types, np.concatenate(masses),
                    bodies=types.copy(), velocities=np.concatenate(vel),
                    bonds=bonds, bond_types=bond_types)
    return snap.to_com_frame()


def build_system(scene, materials):
    """Placed bodies and the assembled Snapshot of ``scene``."""
    placed = place_bodies(scene, materials)
    return placed, assemble(placed)
