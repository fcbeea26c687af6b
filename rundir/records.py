"""``derived.json`` and ``summary.json`` as validated records.

:class:`Derived` is what ``generate`` made of a scene (materials, bodies,
atom and bond types, system totals, numerics, impact); :class:`Summary`
is the analysis's summary of a run. Each is read once, here, into typed
fields: an entry that is present but not of its kind is a
:class:`~rundir.formats.RunFileError` naming the file and the entry; an
entry that is absent is None (a run directory built by hand, or written
before the entry existed, describes less, and the readers say what they
cannot know). ``document`` keeps the file's whole content; ``text()``
is the one writer of each file.

>>> derived = RunDir("results/paper").derived()
>>> derived.system.atoms, derived.numerics.dt, derived.body_mass(derived.impact.target)
"""
import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from . import files
from .formats import RunFileError

__all__ = ["Derived", "Material", "Body", "AtomType", "BondType", "SystemTotals", "Impact",
           "Numerics", "Summary", "SUMMARY_KEYS", "IMPACT_KEYS"]


class _Entries:
    """Typed access to one JSON object of a record, naming ``where`` on error."""

    def __init__(self, obj, where, path):
        self.obj, self.where, self.path = obj, where, path

    def _bad(self, key, value, kind):
        raise RunFileError(self.path, f"{self.where}{key} is {json.dumps(value)[:60]}, not {kind}")

    def number(self, key, required=False):
        value = self.obj.get(key)
        if value is None and not required:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self._bad(key, value, "a finite number")
        return float(value)

    def integer(self, key, required=False, low=0):
        value = self.obj.get(key)
        if value is None and not required:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 2 ** 53:
            self._bad(key, value, f"an integer from {low} to 2**53")
        return value

    def text(self, key, required=False):
        value = self.obj.get(key)
        if value is None and not required:
            return None
        if not isinstance(value, str):
            self._bad(key, value, "a string")
        return value

    def flag(self, key):
        value = self.obj.get(key)
        if value is not None and not isinstance(value, bool):
            self._bad(key, value, "true or false")
        return value

    def vector(self, key):
        value = self.obj.get(key)
        if value is None:
            return None
        if (not isinstance(value, list) or len(value) != 3
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                           and math.isfinite(c) for c in value)):
            self._bad(key, value, "three finite numbers")
        return tuple(float(c) for c in value)

    def table(self, key):
        """The object at ``key`` (None when absent)."""
        value = self.obj.get(key)
        if value is None:
            return None
        if not isinstance(value, dict):
            self._bad(key, value, "a table")
        return value

    def rows(self, key, make, integer_keys=False):
        """``{name: make(name, entries)}`` of the table at ``key`` (None when absent)."""
        table = self.table(key)
        if table is None:
            return None
        out = {}
        for name, row in table.items():
            where = f"{self.where}{key}.{name}"
            if not isinstance(row, dict):
                raise RunFileError(self.path, f"{where} is {json.dumps(row)[:60]}, not a table")
            if integer_keys:
                if not (name.isascii() and name.isdigit()):
                    raise RunFileError(self.path, f"{where}: a type must be a positive integer")
                name = int(name)
            out[name] = make(name, _Entries(row, where + ".", self.path))
        return out


# ---- derived.json

@dataclass(frozen=True)
class Material:
    """A material as derived (model units: element mass ``m`` in kg,
    spacing ``l0``, core radius ``r0``, breakup length ``lbar`` in m, ...)."""
    name: str
    m: float | None = None
    k: float | None = None
    l0: float | None = None
    r0: float | None = None
    lbar: float | None = None
    tau: float | None = None
    eta: float | None = None
    f: float | None = None
    vs: float | None = None
    site_volume: float | None = None
    lattice: str | None = None

    @classmethod
    def read(cls, name, e):
        return cls(name, **{k: e.number(k) for k in ("m", "k", "l0", "r0", "lbar", "tau", "eta",
                                                      "f", "vs", "site_volume")},
                   lattice=e.text("lattice"))


@dataclass(frozen=True)
class Body:
    """A body as placed: its first atom ``type``, ``material``, element
    ``count``, ``mass`` (kg), centre of mass, velocity and flight
    ``direction`` (a projectile's; unit vector)."""
    name: str
    type: int | None = None
    material: str | None = None
    count: int | None = None
    mass: float | None = None
    bonds: int | None = None
    center: tuple | None = None
    velocity: tuple | None = None
    direction: tuple | None = None

    @classmethod
    def read(cls, name, e):
        return cls(name, type=e.integer("type", low=1), material=e.text("material"),
                   count=e.integer("count"), mass=e.number("mass"), bonds=e.integer("bonds"),
                   center=e.vector("center"), velocity=e.vector("velocity"),
                   direction=e.vector("direction"))


@dataclass(frozen=True)
class AtomType:
    """An atom type: the ``body`` and ``material`` of its elements, their
    core radius ``r0`` and site volume (m^3)."""
    type: int
    body: str
    material: str
    r0: float
    site_volume: float | None = None
    mass: float | None = None

    @classmethod
    def read(cls, index, e):
        return cls(index, body=e.text("body", required=True),
                   material=e.text("material", required=True), r0=e.number("r0", required=True),
                   site_volume=e.number("site_volume"), mass=e.number("mass"))


@dataclass(frozen=True)
class BondType:
    """A bond type's breakup length ``lbar`` (m), weakening ``f`` and kind
    (``lattice``, ``interface``, ``weibull``, ...)."""
    type: int
    lbar: float
    f: float
    kind: str | None = None

    @classmethod
    def read(cls, index, e):
        return cls(index, lbar=e.number("lbar", required=True), f=e.number("f", required=True),
                   kind=e.text("kind"))


@dataclass(frozen=True)
class SystemTotals:
    """The whole system at the start: element and bond counts, mass (kg),
    kinetic energy (J)."""
    atoms: int | None = None
    bonds: int | None = None
    atom_types: int | None = None
    bond_types: int | None = None
    mass: float | None = None
    kinetic_energy: float | None = None

    @classmethod
    def read(cls, e):
        return cls(atoms=e.integer("atoms"), bonds=e.integer("bonds"),
                   atom_types=e.integer("atom_types"), bond_types=e.integer("bond_types"),
                   mass=e.number("mass"), kinetic_energy=e.number("kinetic_energy"))


@dataclass(frozen=True)
class Numerics:
    """The numerics chosen (:mod:`workflow.numerics`): time step ``dt`` (s),
    ``nsteps``, the contact method and the energy check's bounds."""
    dt: float | None = None
    nsteps: int | None = None
    contact_method: str | None = None
    energy_tolerance: float | None = None
    energy_floor: float | None = None

    @classmethod
    def read(cls, e):
        return cls(dt=e.number("dt"), nsteps=e.integer("nsteps"),
                   contact_method=e.text("contact_method"),
                   energy_tolerance=e.number("energy_tolerance"),
                   energy_floor=e.number("energy_floor"))


@dataclass(frozen=True)
class Impact:
    """The impact: ``projectile`` onto ``target`` at ``speed`` (m/s), and
    the projectile's kinetic energy per target mass (J/kg)."""
    projectile: str
    target: str
    speed: float | None = None
    azimuth_deg: float | None = None
    elevation_deg: float | None = None
    placement: str | None = None
    projectile_ke_per_target_mass: float | None = None
    reduced_ke: float | None = None

    @classmethod
    def read(cls, e):
        return cls(projectile=e.text("projectile", required=True),
                   target=e.text("target", required=True), speed=e.number("speed"),
                   azimuth_deg=e.number("azimuth_deg"), elevation_deg=e.number("elevation_deg"),
                   placement=e.text("placement"),
                   projectile_ke_per_target_mass=e.number("projectile_ke_per_target_mass"),
                   reduced_ke=e.number("reduced_ke"))


@dataclass(frozen=True)
class Derived:
    """``derived.json``. ``materials`` and ``bodies`` by name, ``atom_types``
    and ``bond_types`` by type number (None in a directory written before
    they had entries: :meth:`type_rows` then derives them from the
    bodies); ``system``, ``impact`` None when absent."""
    title: str | None = None
    materials: dict = field(default_factory=dict)
    bodies: dict = field(default_factory=dict)
    atom_types: dict | None = None
    bond_types: dict | None = None
    system: SystemTotals | None = None
    numerics: Numerics = field(default_factory=Numerics)
    impact: Impact | None = None
    seed: int | None = None
    document: dict = field(default_factory=dict, repr=False, compare=False)
    path: Path = field(default=Path(files.DERIVED_FILE), repr=False, compare=False)

    @classmethod
    def from_document(cls, doc, path=files.DERIVED_FILE):
        """The record of ``derived.json``'s content ``doc`` (a dict)."""
        if not isinstance(doc, dict):
            raise RunFileError(path, f"not a JSON object (a {type(doc).__name__})")
        e = _Entries(doc, "", path)
        system, numerics, impact = e.table("system"), e.table("numerics"), e.table("impact")
        return cls(
            title=e.text("title"),
            materials=e.rows("materials", Material.read) or {},
            bodies=e.rows("bodies", Body.read) or {},
            atom_types=e.rows("atom_types", AtomType.read, integer_keys=True),
            bond_types=e.rows("bond_types", BondType.read, integer_keys=True),
            system=None if system is None else SystemTotals.read(_Entries(system, "system.", path)),
            numerics=Numerics() if numerics is None else Numerics.read(_Entries(numerics, "numerics.", path)),
            impact=None if impact is None else Impact.read(_Entries(impact, "impact.", path)),
            seed=e.integer("seed"), document=doc, path=Path(path))

    def text(self):
        """The text of ``derived.json``."""
        return json.dumps(self.document, indent=2, default=float) + "\n"

    @property
    def describes_bodies(self):
        """Whether it says which body and material each atom type is (a
        hand-built run directory may not)."""
        return bool(self.bodies) and bool(self.materials)

    def body_mass(self, name):
        """The mass (kg) of body ``name``; RunFileError when unknown."""
        body = self.bodies.get(name)
        if body is None or body.mass is None:
            raise RunFileError(self.path, f"bodies.{name}.mass is missing")
        return body.mass

    def material(self, name, where):
        mat = self.materials.get(name)
        if mat is None:
            raise RunFileError(self.path, f"{where}: material {name!r} is not in materials")
        return mat

    def type_rows(self):
        """``{atom type: AtomType}``: the atom types' entries, or in the
        older layout one per body (its material's core radius, site volume
        ``l0**3``; so too an entry without its site volume). RunFileError
        when an entry the rows need is missing."""
        if self.atom_types is not None:
            out = {}
            for t, row in self.atom_types.items():
                mat = self.material(row.material, f"atom_types.{t}")
                if row.site_volume is None:    # written before site volumes: the sc lattice's
                    if mat.l0 is None:
                        raise RunFileError(self.path, f"atom_types.{t}: no site_volume and "
                                                      f"materials.{mat.name} no l0")
                    row = replace(row, site_volume=mat.l0 ** 3)
                out[t] = row
            return out
        out = {}
        for name, body in self.bodies.items():
            if body.type is None or body.material is None:
                raise RunFileError(self.path, f"bodies.{name}: no type or material")
            mat = self.material(body.material, f"bodies.{name}")
            if mat.r0 is None or mat.l0 is None:
                raise RunFileError(self.path, f"materials.{mat.name}: no r0 or l0")
            out[body.type] = AtomType(body.type, name, mat.name, mat.r0, mat.l0 ** 3)
        return out

    def bond_rows(self):
        """``{bond type: BondType}``: the bond types' entries, or in the
        older layout one per body (its material's ``lbar`` and ``f``)."""
        if self.bond_types is not None:
            return dict(self.bond_types)
        out = {}
        for name, body in self.bodies.items():
            if body.type is None or body.material is None:
                raise RunFileError(self.path, f"bodies.{name}: no type or material")
            mat = self.material(body.material, f"bodies.{name}")
            if mat.lbar is None or mat.f is None:
                raise RunFileError(self.path, f"materials.{mat.name}: no lbar or f")
            out[body.type] = BondType(body.type, mat.lbar, mat.f)
        return out


# ---- summary.json

@dataclass(frozen=True)
class Summary:
    """``summary.json``: the run's summary numbers, in the file's order
    (README, "A run directory", says what each holds). The nested entries
    (``n_by_size``, ``mass_power_law``, ``future_contacts``,
    ``validation``) stay JSON objects."""
    n_elements: int
    n_fragments: int
    largest_fraction: float
    second_fraction: float
    n_by_size: dict
    median_speed_m_s: float
    speed_p90_m_s: float
    kinetic_energy_ratio_final: float | None
    bonds_initial: int
    bonds_broken: int
    mass_power_law: dict | None
    wall_time_s: float | None
    steps: int
    Q_J_kg: float | None = None
    projectile_mass_kg: float | None = None
    target_mass_kg: float | None = None
    mass_weighted_median_speed_m_s: float | None = None
    median_b_over_a: float | None = None
    median_c_over_a: float | None = None
    largest_projectile_fraction: float | None = None
    future_contacts: dict | None = None
    validation: dict | None = None
    run_state: str | None = None
    final: bool = True
    path: Path = field(default=Path(files.SUMMARY_FILE), repr=False, compare=False)

    @classmethod
    def from_document(cls, doc, path=files.SUMMARY_FILE):
        """The record of ``summary.json``'s content ``doc`` (a dict)."""
        if not isinstance(doc, dict):
            raise RunFileError(path, f"not a JSON object (a {type(doc).__name__})")
        e = _Entries(doc, "", path)
        values = {}
        for name in SUMMARY_KEYS:
            kind = _SUMMARY_KINDS.get(name, "number")
            required = name in _SUMMARY_REQUIRED
            if kind == "table":
                values[name] = e.table(name)
            elif kind == "integer":
                values[name] = e.integer(name, required=required)
            elif kind == "text":
                values[name] = e.text(name)
            elif kind == "flag":
                final = e.flag(name)
                values[name] = True if final is None else final
            else:
                values[name] = e.number(name, required=required)
        values["n_by_size"] = values["n_by_size"] or {}
        return cls(**values, path=Path(path))

    def as_document(self):
        """The content of ``summary.json`` (a dict, in the file's order)."""
        return {k: getattr(self, k) for k in SUMMARY_KEYS}

    def text(self):
        """The text of ``summary.json`` (strict JSON: no NaN or infinity)."""
        return json.dumps(self.as_document(), indent=2, allow_nan=False) + "\n"


_SUMMARY_KINDS = dict(n_elements="integer", n_fragments="integer", bonds_initial="integer",
                      bonds_broken="integer", steps="integer", n_by_size="table",
                      mass_power_law="table", future_contacts="table", validation="table",
                      run_state="text", final="flag")
#: The entries every summary has (the others may be null).
_SUMMARY_REQUIRED = ("n_elements", "n_fragments", "largest_fraction", "second_fraction",
                     "median_speed_m_s", "speed_p90_m_s", "bonds_initial", "bonds_broken", "steps")
#: Keys of ``summary.json``, in order.
SUMMARY_KEYS = [f.name for f in fields(Summary) if f.name != "path"]
#: The entries of the impact, the shapes and the composition
#: (:func:`analysis.pipeline.impact_summary`).
IMPACT_KEYS = SUMMARY_KEYS[SUMMARY_KEYS.index("Q_J_kg"):SUMMARY_KEYS.index("future_contacts")]
