"""Writing a run directory: scene copy, derivation, data file and settings.

Layout (what the deck and the analysis rely on): scene.toml, derived.json,
derivation.txt, system.data, settings.in, impact.in; the run adds log.lammps,
thermo.txt, dump.atoms, dump.bonds, breaks.txt, final.restart, run.json.
"""
from dataclasses import dataclass
from pathlib import Path
import shutil

import numpy as np

from rundir.atomic import atomic_write_bytes, atomic_write_text
from rundir import files as names
from rundir.files import GENERATED, PRODUCED
from rundir.records import Derived
from rundir.state import RunLock, run_outputs

from . import reproducible as exact
from .assemble import atom_types, bond_types, build_system
from .contact import CONTACT_METHODS, contact_method
from .datafile import data_text
from .derive import derive_materials
from .errors import SceneError
from .lammps_text import comment
from .limits import DEFAULT_LIMITS
from .numerics import choose_numerics
from .scene import Scene, load_scene, parse_scene, scene_toml

REPO = Path(__file__).resolve().parent.parent
DECK = REPO / "inputs" / names.DECK_FILE    # the deck every run directory copies
#: Inside the source tree only results/ (git-ignored) may hold runs.
RESULTS = REPO / "results"
RUN_FILES = GENERATED + PRODUCED


@dataclass
class Generated:
    """What ``generate`` made: the run directory ``out``, its :class:`Plan`
    (whose fields read as this object's: ``numerics``, ``derived``, ...) and
    the directory's lock when it was kept."""
    out: Path
    plan: object
    lock: object = None

    def __getattr__(self, name):
        if name == "plan":    # not set yet (copy, unpickling)
            raise AttributeError(name)
        return getattr(self.plan, name)


def check_out(out):
    """The resolved run directory ``out`` if a run may be written there:
    not a filesystem root, not inside the source tree (except results/),
    printable, not an existing file. Any other path works: LAMMPS runs in
    the directory and sees only names relative to it."""
    path = Path(out).expanduser().resolve()
    if path == Path(path.anchor) or path.parent == path:
        raise SceneError(f"--out {out}: a filesystem root; give a directory for this run")
    if path == Path.home().resolve():
        raise SceneError(f"--out {out}: the home directory; give a directory for this run")
    if (path == REPO or REPO in path.parents) and not (path == RESULTS or RESULTS in path.parents):
        raise SceneError(f"--out {out}: inside the source tree {REPO}; use "
                         f"{RESULTS}/NAME or a directory outside it")
    if not str(path).isprintable():
        raise SceneError(f"--out {str(out)!r}: a path with a newline, tab or other control "
                         "character; use printable characters")
    if path.exists() and not path.is_dir():
        raise SceneError(f"--out {out}: exists and is not a directory")
    return path


def prepare_out(out, force=False, lock=None):
    """Create the run directory ``out`` and take its lock (unless ``lock``,
    already held, is given); refuse if it already holds a run, unless
    ``force``: then every output of the previous run and of its analysis is
    removed (and nothing else). Returns ``(path, lock)``."""
    path = check_out(out)
    path.mkdir(parents=True, exist_ok=True)
    if lock is None:
        lock = RunLock(path).acquire()
    try:
        present = run_outputs(path)
        if present and not force:
            names = ", ".join(p.name for p in present[:6]) + (", ..." if len(present) > 6 else "")
            raise SceneError(f"--out {out}: already holds a run ({names}); use "
                             "--force to replace it, `python -m workflow resume` to "
                             "continue it, or another directory")
        for p in present:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
    except BaseException:
        lock.release()
        raise
    return path, lock


def _derived_dict(scene, materials, placed, snap, num):
    bodies = {}
    for b in placed:
        sel = snap.bodies == b.index
        m = exact.total(snap.masses[sel])
        com = exact.weighted_sum(snap.masses[sel], snap.positions[sel]) / m
        vcom = exact.weighted_sum(snap.masses[sel], snap.velocities[sel]) / m
        shape = b.shape.kind
        bodies[b.name] = dict(
            type=b.parts[0].index, material=b.material.name,
            elements=list(b.n) if b.n is not None else None,
            count=int(sel.sum()), mass=m,
            size=(list(b.shape.size) if shape == "block"
                  else (2 * b.shape.half_extent()).tolist()),
            bonds_lattice=b.nbonds_lattice, flaws=b.nflaws,
            bonds=int(len(b.bonds)), orientation_matrix=b.rotation.tolist(),
            center=com.tolist(), velocity=vcom.tolist(), **b.info)
        if b.n is None:
            bodies[b.name].pop("elements")
    ke = snap.kinetic_energy()
    out = dict(
        units="si", title=scene.title,
        materials={n: m.as_dict() for n, m in materials.items()},
        bodies=bodies,
        atom_types={str(t.index): dict(body=t.body, material=t.material.name,
                                       mass=t.material.m, r0=t.material.r0,
                                       site_volume=t.material.site_volume)
                    for t in atom_types(placed)},
        bond_types={str(t.index): t.as_dict() for t in bond_types(placed)},
        system=dict(atoms=snap.N, bonds=int(len(snap.bonds)),
                    atom_types=snap.ntypes, bond_types=len(bond_types(placed)),
                    mass=snap.total_mass(), kinetic_energy=ke,
                    momentum=snap.momentum().tolist(), frame="centre of mass"),
        numerics=num.as_dict(), seed=scene.numerics.seed)
    if scene.impact is not None:
        imp = scene.impact
        proj, targ = bodies[imp.projectile], bodies[imp.target]
        mp, mt = proj["mass"], targ["mass"]
        out["impact"] = dict(
            projectile=imp.projectile, target=imp.target, speed=imp.speed,
            azimuth_deg=imp.azimuth_deg, elevation_deg=imp.elevation_deg,
            placement=imp.placement,
            projectile_ke_lab=0.5 * mp * exact.square(imp.speed),
            projectile_ke_per_target_mass=0.5 * mp * exact.square(imp.speed) / mt,
            reduced_ke=0.5 * mp * mt / (mp + mt) * exact.square(imp.speed))
    return out


def _derivation_text(scene, materials, placed, derived, num):
    lines = [f"Derivation for scene: {scene.title or '(untitled)'}",
             "Equations numbered as in docs/model.md section 1 (SI units).", ""]
    for m in materials.values():
        lines += m.steps + [f"    => m = {m.m:.6g} kg, k = {m.k:.6g} N/m, "
                            f"vs = {m.vs:.6g} m/s, r0 = {m.r0:.6g} m, lbar = "
                            f"{m.lbar:.6g} m, tau = {m.tau:.6g} s", ""]
    for b in placed:
        d = derived["bodies"][b.name]
        if b.shape.kind == "block" and b.lattice == "sc" and len(b.parts) == 1 and not b.cavities:
            lines.append(f"body {b.name} (type {b.index}, material {b.material.name}):"
                         f" {b.n[0]} x {b.n[1]} x {b.n[2]} = {d['count']} elements")
            lines.append(f"    (4) size = N l0 = {' x '.join(f'{s:.6g}' for s in d['size'])} m;"
                         f" (2) M = N m = {d['mass']:.6g} kg")
        else:
            info = b.info
            lines.append(f"body {b.name} (molecule {b.index}, {b.lattice} lattice): "
                         f"{b.shape.describe()}, {d['count']} elements")
            exact = b.shape.volume() - sum(c.volume() for c in b.cavities)
            lines.append(f"    volume: {d['count']} sites x {info['site_volume']:.6g} m^3 = "
                         f"{info['volume_lattice']:.6g} m^3 (shape less cavities: {exact:.6g} m^3);"
                         f" M = {d['mass']:.6g} kg")
            for c in b.cavities:
                lines.append(f"    cavity: {c.describe()} at {list(c.center)} m")
            for p in b.parts:
                lines.append(f"    atom type {p.index}: {p.material.name}, "
                             f"{info['elements_by_material'][p.material.name]} elements")
        for t in b.bond_table:
            if t.kind == "interface":
                k, l0, lbar, tau, f = t.coeffs
                lines.append(f"    bond type {t.index}: interface {t.materials[0]}/{t.materials[1]}"
                             f" ({t.rule}): k = {k:.6g} N/m, lbar/l0 = {lbar / l0:.6g}, "
                             f"tau = {tau:.6g} s, f = {f:g}")
        weib = [t for t in b.bond_table if t.kind == "weibull"]
        if weib:
            lines.append(f"    bond types {weib[0].index}-{weib[-1].index}: Weibull quantiles of "
                         f"{weib[0].materials[0]}, lbar/l0 {weib[0].coeffs[2] / weib[0].coeffs[1]:.6g}"
                         f" to {weib[-1].coeffs[2] / weib[-1].coeffs[1]:.6g}")
        lines.append(f"    bonds: {d['bonds_lattice']} nearest-neighbour, {d['flaws']}"
                     f" flaws, {d['bonds']} at start")
        lines.append(f"    centre of mass (COM frame) {np.round(d['center'], 9).tolist()} m,"
                     f" velocity {np.round(d['velocity'], 6).tolist()} m/s")
    if "impact" in derived:
        imp = derived["impact"]
        lines += ["", f"impact: {imp['projectile']} -> {imp['target']} at "
                  f"{imp['speed']:g} m/s, azimuth {imp['azimuth_deg']:g} deg, "
                  f"elevation {imp['elevation_deg']:g} deg ({imp['placement']})",
                  f"    projectile KE per target mass = {imp['projectile_ke_per_target_mass']:.4g} J/kg"]
    lines += ["", "numerics (workflow/numerics.py):"] + ["    " + s for s in num.steps]
    lines += ["    WARNING: " + w for w in num.warnings]
    return "\n".join(lines) + "\n"


def settings_text(scene, num, data_title=""):
    """settings.in: the scene-specific index variables of inputs/impact.in."""
    rows = [
        ("dt", repr(num.dt), "time step (s)"),
        ("nsteps", str(num.nsteps), f"steps: {num.duration:.6g} s simulated"),
        ("thermo_every", str(num.thermo_every), "steps between thermo lines"),
        ("snapshot_every", str(num.snapshot_every), "steps between snapshots"),
        ("skin", repr(float(num.skin)), "neighbour skin (m)"),
        ("neighbor_style", num.neighbor_style, "neighbour list build: nsq or bin"),
        ("comm_cutoff", repr(float(num.comm_cutoff)), "ghost cut-off (m)"),
        ("vmax", repr(float(num.vmax)), "contact design speed (m/s)"),
        ("overlap", repr(float(num.overlap)), "contact overlap at vmax / d"),
        ("contact_method", num.contact_method,
         " or ".join(f"{m.name} (pair {m.pair_style})" for m in CONTACT_METHODS.values())),
        ("substeps", str(num.substeps), "contact substeps per step (subcycle: fix nve/subcycle)"),
        ("seed", str(scene.numerics.seed), "flaw seed (used by the generator)"),
        ("check_every", str(num.check_every), "steps between stability / settle checks"),
        ("checkpoint_every", str(num.checkpoint_every), "steps between checkpoints (0: none)"),
        ("checkpoint_wall", repr(float(num.checkpoint_wall_s)),
         "wall seconds between checkpoints (0: by steps only)"),
        ("l0_min", repr(float(num.l0_min)), "shortest lattice spacing (m)"),
        ("halt_move_fraction", repr(float(num.halt_move_fraction)),
         "halt: fastest element moves more l0 per step"),
        ("stable_step_length", repr(float(num.stable_step_length)),
         "stable dt = this / fastest speed (m)"),
        ("dt_rule", repr(float(num.dt_rule)), "time step of the rule (s)"),
        ("energy_tolerance", repr(float(num.energy_tolerance)),
         "halt: total energy above initial by this fraction"),
        ("energy_floor", repr(float(num.energy_floor)),
         "of max(|E0|, this) (J): E0 of a body at rest is round-off"),
        ("auto_stop", str(int(num.auto_stop)), "1: end once the catalog is settled"),
        ("settle_samples", str(num.settle_samples),
         f"thermo steps in a row without break or contact ({num.settle_time:.4g} s)"),
        ("settle_epair", repr(float(num.settle_epair)),
         "contacts count as active above this pair energy (J)"),
    ]
    out = [f"# {names.SETTINGS_FILE} -- generated by `python -m workflow` for the scene titled "
           f"{comment(scene.title or '(untitled)')}",
           "# Index variables: a -var on the command line takes precedence.", ""]
    out += [f"variable {n:<15s} index {v:<24s} # {c}" for n, v, c in rows]
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class Plan:
    """Everything a run directory will hold, validated, nothing written:
    the scene, its derivations and the text of every generated file
    (``files``: name -> text, in the order they are written) and the mask
    files the scene reads (``masks``: path relative to the directory ->
    bytes), copied so that the directory holds all it needs."""
    scene: object
    materials: dict
    placed: list
    snapshot: object
    numerics: object
    derived: Derived
    files: dict
    masks: dict = None

    def __iter__(self):    # (materials, placed, snapshot, numerics, derived)
        return iter((self.materials, self.placed, self.snapshot, self.numerics,
                     self.derived))

    def __getitem__(self, i):
        return tuple(self)[i]


def _as_scene(scene, limits):
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, dict):
        return parse_scene(scene, source=scene_toml(scene), limits=limits)
    return load_scene(scene, limits)


def plan(scene, limits=DEFAULT_LIMITS):
    """Every derivation and check of a scene, and the text of every file of
    its run directory, without touching the disk. ``scene``: a validated
    :class:`~workflow.scene.Scene`, a dict (as ``tomllib`` gives) or the
    path of a scene file. Unpacks as ``(materials, placed, snapshot,
    numerics, derived)``."""
    scene = _as_scene(scene, limits)
    materials = derive_materials(scene)
    placed, snap = build_system(scene, materials)
    num = choose_numerics(scene, placed, snap, limits)
    num.warnings[:0] = [w for m in materials.values() for w in m.warnings]
    derived = Derived.from_document(_derived_dict(scene, materials, placed, snap, num))
    document = derived.document
    bond_coeffs = {t.index: t.coeffs for t in bond_types(placed)}
    pair_coeffs = {ij: (p["d"], p["eta"]) for ij, p in num.pair.items()}
    files = {
        names.SCENE_FILE: scene.source,
        names.DATA_FILE: data_text(snap, title=scene.title, bond_coeffs=bond_coeffs,
                                 pair_coeffs=pair_coeffs,
                                 type_names={t.index: t.body for t in atom_types(placed)},
                                 margin=max(m.l0 for m in materials.values()),
                                 pair_style=contact_method(num.contact_method).pair_style),
        names.SETTINGS_FILE: settings_text(scene, num),
        names.DECK_FILE: DECK.read_text(),
        names.DERIVATION_FILE: _derivation_text(scene, materials, placed, document, num),
        names.DERIVED_FILE: derived.text(),
    }
    return Plan(scene, materials, placed, snap, num, derived, files, _mask_files(scene))


def _mask_files(scene):
    """``{relative path: bytes}`` of every mask the scene's bodies, layers and
    cavities read (the paths load_mask accepted: relative, inside the
    scene's directory)."""
    masks = {}
    for body in scene.bodies.values():
        regions = list(body.layers) + list(body.cavities)    # layers carry a shape, cavities are one
        for shape in [body.shape] + [getattr(r, "shape", r) for r in regions]:
            if shape.mask_bytes is not None:
                masks[shape.mask_info["file"]] = shape.mask_bytes
    return masks


def _inside(out, rel):
    """``out / rel`` when it stays inside ``out`` through no symbolic link,
    else a SceneError (a mask copy is never written elsewhere)."""
    path = out / rel
    node = out
    for part in Path(rel).parts[:-1]:
        node = node / part
        if node.is_symlink():
            raise SceneError(f"{node}: a symbolic link inside the run directory; the copy of "
                             f"the mask {rel} is not written through it")
    if path.is_symlink() or not path.resolve().is_relative_to(out.resolve()):
        raise SceneError(f"{path}: the copy of the mask {rel} must stay inside the run directory")
    return path


def generate(scene, out, force=False, limits=DEFAULT_LIMITS, lock=None,
             keep_lock=False):
    """Write the run directory of ``scene`` (a path, a dict, a Scene or a
    :class:`Plan`; no LAMMPS run). Everything is checked before any file is
    written; each file is written atomically, and if one cannot be written
    (disk full, read-only) those already written are removed again, so the
    directory never holds half a run. The directory's lock is held while
    writing: ``lock`` if the caller holds it already (and keeps it), else
    taken here and released, unless ``keep_lock`` (then it is
    ``Generated.lock``, for the run that follows)."""
    p = scene if isinstance(scene, Plan) else plan(scene, limits)
    owns_lock = lock is None
    out, lock = prepare_out(out, force, lock)
    written = []
    try:
        for name, text in p.files.items():
            atomic_write_text(out / name, text)
            written.append(out / name)
        for rel, raw in (p.masks or {}).items():
            path = _inside(out, rel)
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, raw)
            written.append(path)
    except BaseException:
        for f in written:
            f.unlink(missing_ok=True)
        if owns_lock:
            lock.release()
        raise
    if owns_lock and not keep_lock:
        lock.release()
    return Generated(out=out, plan=p, lock=lock)
