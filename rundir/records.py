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
import typing
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path

from . import files
from .formats import RunFileError

__all__ = ["Derived", "Material", "Body", "AtomType", "BondType", "SystemTotals", "Impact",
           "Numerics", "Summary", "SUMMARY_KEYS", "IMPACT_KEYS"]


class _Entries:
    """Typed access to one JSON object of a record, naming ``where`` on error."""

    def __init__(self, obj, where, path):
        self.obj, self.where, self.path = obj, where, path

    def value(self, key, kind, low=0, required=False):
        """The entry ``key`` as a ``kind`` (float, int from ``low``, str, bool,
        tuple: three numbers, dict: a table); None when absent or null,
        unless ``required``."""
        value = self.obj.get(key)
        if value is None and not required:
            return None
        if kind is float and _finite(value):
            return float(value)
        if kind is tuple and isinstance(value, list) and len(value) == 3 and all(map(_finite, value)):
            return tuple(float(c) for c in value)
        if kind is int and isinstance(value, int) and not isinstance(value, bool) and low <= value <= 2 ** 53:
            return value
        if kind not in (float, tuple, int) and isinstance(value, kind):
            return value
        raise RunFileError(self.path, f"{self.where}{key} is {json.dumps(value)[:60]}, not "
                                      + _KIND_NAMES.get(kind, f"an integer from {low} to 2**53"))

    def table(self, key):
        """The object at ``key`` (None when absent)."""
        return self.value(key, dict)

    def rows(self, key, cls, name_field, integer_keys=False):
        """``{name: cls}`` of the table at ``key``, each row's name its
        ``name_field`` (None when absent)."""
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
            out[name] = _read(cls, _Entries(row, where + ".", self.path), **{name_field: name})
        return out


_KIND_NAMES = {float: "a finite number", tuple: "three finite numbers", str: "a string",
               bool: "true or false", dict: "a table"}


def _finite(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _read(cls, entries, **given):
    """The record ``cls`` with the fields ``given`` and every other field
    read from ``entries`` by its annotation (``T`` or ``T | None``; an
    ``int`` field's ``metadata['low']`` is its least value). A field that
    is neither optional nor defaulted must be there; an absent or null
    entry of a defaulted field takes the default."""
    values = dict(given)
    for f in fields(cls):
        if f.name in given:
            continue
        options = typing.get_args(f.type) or (f.type,)
        kind = next(k for k in options if k is not type(None))
        defaulted = f.default is not MISSING or f.default_factory is not MISSING
        value = entries.value(f.name, kind, low=f.metadata.get("low", 0),
                              required=not (type(None) in options or defaulted))
        if value is None and defaulted:
            value = f.default if f.default is not MISSING else f.default_factory()
        values[f.name] = value
    return cls(**values)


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



@dataclass(frozen=True)
class Body:
    """A body as placed: its first atom ``type``, ``material``, element
    ``count``, ``mass`` (kg), centre of mass, velocity and flight
    ``direction`` (a projectile's; unit vector)."""
    name: str
    type: int | None = field(default=None, metadata={"low": 1})
    material: str | None = None
    count: int | None = None
    mass: float | None = None
    bonds: int | None = None
    center: tuple | None = None
    velocity: tuple | None = None
    direction: tuple | None = None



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



@dataclass(frozen=True)
class BondType:
    """A bond type's breakup length ``lbar`` (m), weakening ``f`` and kind
    (``lattice``, ``interface``, ``weibull``, ...)."""
    type: int
    lbar: float
    f: float
    kind: str | None = None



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



@dataclass(frozen=True)
class Numerics:
    """The numerics chosen (:mod:`workflow.numerics`): time step ``dt`` (s),
    ``nsteps``, the contact method and the energy check's bounds."""
    dt: float | None = None
    nsteps: int | None = None
    contact_method: str | None = None
    energy_tolerance: float | None = None
    energy_floor: float | None = None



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
            title=e.value("title", str),
            materials=e.rows("materials", Material, "name") or {},
            bodies=e.rows("bodies", Body, "name") or {},
            atom_types=e.rows("atom_types", AtomType, "type", integer_keys=True),
            bond_types=e.rows("bond_types", BondType, "type", integer_keys=True),
            system=None if system is None else _read(SystemTotals, _Entries(system, "system.", path)),
            numerics=Numerics() if numerics is None else _read(Numerics, _Entries(numerics, "numerics.", path)),
            impact=None if impact is None else _read(Impact, _Entries(impact, "impact.", path)),
            seed=e.value("seed", int), document=doc, path=Path(path))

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

@dataclass(frozen=True, kw_only=True)
class Summary:
    """``summary.json``: the run's summary numbers, in the file's order
    (README, "A run directory", says what each holds). The nested entries
    (``n_by_size``, ``mass_power_law``, ``future_contacts``,
    ``validation``) stay JSON objects."""
    n_elements: int
    n_fragments: int
    largest_fraction: float
    second_fraction: float
    n_by_size: dict = field(default_factory=dict)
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
        return _read(cls, _Entries(doc, "", path), path=Path(path))

    def as_document(self):
        """The content of ``summary.json`` (a dict, in the file's order)."""
        return {k: getattr(self, k) for k in SUMMARY_KEYS}

    def text(self):
        """The text of ``summary.json`` (strict JSON: no NaN or infinity)."""
        return json.dumps(self.as_document(), indent=2, allow_nan=False) + "\n"


#: Keys of ``summary.json``, in order.
SUMMARY_KEYS = [f.name for f in fields(Summary) if f.name != "path"]
#: The entries of the impact, the shapes and the composition
#: (:func:`analysis.pipeline.impact_summary`).
IMPACT_KEYS = SUMMARY_KEYS[SUMMARY_KEYS.index("Q_J_kg"):SUMMARY_KEYS.index("future_contacts")]
