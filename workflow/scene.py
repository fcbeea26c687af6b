"""Reading and validating scene files (TOML).

Every key, its unit and its default is documented in ``inputs/README.md``.
Every invalid value raises :class:`~workflow.errors.SceneError` naming the
key (dotted path, e.g. ``materials.al.eta``), its value and the allowed range,
before anything is generated or run.
"""
from dataclasses import MISSING, dataclass, field, fields
import json
import math
import os
import stat
import tomllib

from rundir.styles import ENERGY_TOLERANCE

from . import reproducible as exact
from .contact import CONTACT_METHODS
from .errors import SceneError, bad
from .lammps_text import identifier, title
from .lattice import LATTICES, cell_edge, site_step, site_volume, sites_per_cell
from .limits import DEFAULT_LIMITS
from .materials import TABLE
from .shapes import MASK_VOXELS_PER_ELEMENT, SHAPES, Shape, load_mask

_REQUIRED = object()


@dataclass(frozen=True)
class MaterialSpec:
    """A material as written in the scene: ``mode`` is 'table' or 'direct';
    ``values`` holds the keys given (validated), SI."""
    name: str
    mode: str
    values: dict


@dataclass(frozen=True)
class LayerSpec:
    """A region of a body made of another material: ``shape`` (with its
    ``center`` and ``orientation`` in the body's frame)."""
    material: str
    shape: Shape


@dataclass(frozen=True)
class BodySpec:
    """A body: a lattice filling a shape.

    ``shape`` (:class:`~workflow.shapes.Shape`); for a block, ``elements``
    (Nx, Ny, Nz: sites along each axis on the sc lattice, cubic cells of 4
    sites on the fcc one) and/or ``size`` (m, checked against eq. (4));
    ``lattice`` 'sc' or 'fcc'; ``layers`` regions of other materials (a
    site takes the material of the last layer holding it, else the body's);
    ``cavities`` shapes left empty; ``center`` (m), position of its centre
    of mass; ``orientation`` (deg) rotations about x, then y, then z (fixed
    axes); ``velocity`` (m/s); ``flaws`` fraction of bonds broken at t=0.
    """
    name: str
    material: str
    elements: tuple | None = None
    center: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    flaws: float = 0.0
    size: tuple | None = None
    given: frozenset = frozenset()
    shape: Shape = Shape("block")
    lattice: str = "sc"
    layers: tuple = ()
    cavities: tuple = ()

    @property
    def materials(self):
        """The materials of the body, its own first, each once."""
        out = [self.material]
        for layer in self.layers:
            if layer.material not in out:
                out.append(layer.material)
        return out


@dataclass(frozen=True)
class ImpactSpec:
    """The impact: ``direction`` of flight (a 3-D vector, or ``azimuth_deg``
    and ``elevation_deg``); the line of flight's offset from the target's
    centre of mass in the plane perpendicular to the flight, ``offset``
    (u, v) along (e1, e2) of :func:`workflow.assemble.impact_frame`, or
    ``impact_parameter`` b at ``offset_angle_deg`` phi from e1, or
    ``impact_angle_deg`` theta (sphere targets: b = R sin theta from the
    sphere's centre). When ``direction`` is given, ``azimuth_deg`` and
    ``elevation_deg`` hold its angles."""
    projectile: str
    target: str
    speed: float
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    placement: str = "line_of_flight"
    gap: float = 1.0
    impact_parameter: float = 0.0
    direction: tuple | None = None
    offset: tuple | None = None
    impact_angle_deg: float | None = None
    offset_angle_deg: float = 0.0


@dataclass(frozen=True)
class NumericsSpec:
    duration: float
    dt: float | None = None
    steps_per_spring_period: float = 50.0
    contact_w0_dt: float = 0.2    # docs/benchmarks.md (accuracy)
    vmax_safety: float = 1.5
    contact_overlap: float = 0.025    # docs/benchmarks.md (accuracy)
    # "spring": pair_style hardcore/inelastic; "impulse": hardcore/impulse;
    # "subcycle": hardcore/inelastic in substeps (fix nve/subcycle)
    contact_method: str = "spring"
    impulse_move_fraction: float = 0.1
    subcycle_move_fraction: float = 0.1
    max_move_fraction: float = 0.05
    skin_over_l0: float = 1.0    # docs/benchmarks.md (accuracy)
    comm_margin: float = 0.1
    warn_w0_dt: float = 0.3
    warn_steps_per_period: float = 10.0
    warn_move_fraction: float = 0.1
    seed: int = 12345
    perturbation: float = 0.0
    neighbor_style: str = "auto"
    nsq_max_atoms: int = 2000    # docs/benchmarks.md (accuracy)
    damping_dt_fraction: float = 0.05
    halt_move_fraction: float = 0.1
    energy_tolerance: float = ENERGY_TOLERANCE
    auto_stop: bool = True
    settle_time: float | None = None
    settle_transits: float = 4.0
    settle_contact_energy: float = 10.0


def numerics_defaults():
    """The ``[numerics]`` defaults by key (``duration`` has none)."""
    return {f.name: f.default for f in fields(NumericsSpec) if f.default is not MISSING}


@dataclass(frozen=True)
class OutputSpec:
    thermo_interval: float | None = None
    snapshot_interval: float | None = None
    checkpoint_interval: float | None = None    # default: a tenth of the duration
    checkpoint_wall_time: float = 600.0         # s of wall time; 0: by simulated time only


@dataclass(frozen=True)
class Scene:
    """A validated scene. ``source`` is the TOML text it was read from."""
    title: str
    materials: dict
    bodies: dict
    impact: ImpactSpec | None
    numerics: NumericsSpec
    output: OutputSpec
    source: str = field(default="", repr=False)
    interfaces: dict = field(default_factory=dict)
    base_dir: str | None = None


# ---------------------------------------------------------------- checks
def _number(key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise bad(key, v, "must be a number")
    v = float(v)
    if not math.isfinite(v):
        raise bad(key, v, "must be finite")
    return v


def positive(key, v):
    v = _number(key, v)
    if not v > 0:
        raise bad(key, v, "must be > 0")
    return v


def nonneg(key, v):
    v = _number(key, v)
    if not v >= 0:
        raise bad(key, v, "must be >= 0")
    return v


def number(key, v):
    return _number(key, v)


def interval(lo, hi, lo_open=False, hi_open=False):
    """A check for a number in [lo, hi] (brackets follow the openness)."""
    text = (("(" if lo_open else "[") + f"{lo:g}, {hi:g}" + (")" if hi_open else "]"))

    def check(key, v):
        v = _number(key, v)
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
        if not ok:
            raise bad(key, v, f"must be in {text}")
        return v
    return check


def string(key, v):
    if not isinstance(v, str) or not v:
        raise bad(key, v, "must be a non-empty string")
    return v


def one_of(*choices):
    def check(key, v):
        if v not in choices:
            raise bad(key, v, "must be one of " + ", ".join(map(repr, choices)))
        return v
    return check


def vector3(key, v):
    if not isinstance(v, list) or len(v) != 3:
        raise bad(key, v, "must be a list of 3 numbers")
    return tuple(_number(f"{key}[{i}]", x) for i, x in enumerate(v))


def bounded3(limit, unit):
    """A list of 3 numbers each within +-limit: positions and velocities of
    an impact scene, far from where sums of squares overflow."""
    def check(key, v):
        out = vector3(key, v)
        for i, x in enumerate(out):
            if abs(x) > limit:
                raise bad(f"{key}[{i}]", x, f"must be in [-{limit:g}, {limit:g}] {unit}")
        return out
    return check


def positive3(key, v):
    out = vector3(key, v)
    for i, x in enumerate(out):
        if not x > 0:
            raise bad(f"{key}[{i}]", x, "must be > 0")
    return out


def counts3(key, v):
    if not isinstance(v, list) or len(v) != 3:
        raise bad(key, v, "must be a list of 3 integers >= 1")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int) or x < 1:
            raise bad(f"{key}[{i}]", x, "must be an integer >= 1")
    return tuple(v)


def bounded2(limit, unit):
    """A list of 2 numbers each within +-limit."""
    def check(key, v):
        if not isinstance(v, list) or len(v) != 2:
            raise bad(key, v, "must be a list of 2 numbers")
        out = tuple(_number(f"{key}[{i}]", x) for i, x in enumerate(v))
        for i, x in enumerate(out):
            if abs(x) > limit:
                raise bad(f"{key}[{i}]", x, f"must be in [-{limit:g}, {limit:g}] {unit}")
        return out
    return check


def nonzero3(key, v):
    """A direction: 3 numbers, not all zero, each of magnitude <= 1e6."""
    out = bounded3(1e6, "")(key, v)
    if not any(out):
        raise bad(key, list(v), "must be a non-zero vector")
    return out


def lengths3(key, v):
    """3 lengths (m), each in (0, MAX_DISTANCE]."""
    out = vector3(key, v)
    for i, x in enumerate(out):
        if not 0 < x <= MAX_DISTANCE:
            raise bad(f"{key}[{i}]", x, f"must be in (0, {MAX_DISTANCE:g}] m")
    return out


def tables(key, v):
    """A list of tables (TOML: an array of inline tables or [[...]])."""
    if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
        raise bad(key, v, "must be a list of tables, e.g. [{shape = \"sphere\", radius = 0.01}]")
    if len(v) > 100:
        raise bad(key, f"{len(v)} entries", "at most 100")
    return v


def boolean(key, v):
    if not isinstance(v, bool):
        raise bad(key, v, "must be true or false")
    return v


def interval_int(lo, hi):
    """A check for an integer in [lo, hi]."""
    def check(key, v):
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise bad(key, v, f"must be an integer in [{lo}, {hi}]")
        return v
    return check


def _table(key, v):
    if not isinstance(v, dict):
        raise bad(key, v, "must be a table")
    return v


def _parse(path, raw, schema):
    """Validate the table ``raw`` at dotted ``path`` against ``schema``
    ({key: (check, default)}); unknown and missing keys are errors."""
    raw = _table(path, raw)
    unknown = sorted(set(raw) - set(schema))
    if unknown:
        shown = [k if k.isidentifier() else repr(k) for k in unknown[:10]]
        raise SceneError(f"{path or 'scene'}: unknown key(s) {', '.join(shown)}; "
                         f"allowed: {', '.join(schema)}")
    out = {}
    for key, (check, default) in schema.items():
        full = f"{path}.{key}" if path else key
        if key in raw:
            out[key] = check(full, raw[key])
        elif default is _REQUIRED:
            raise SceneError(f"{full}: missing required key")
        elif default is not None:
            out[key] = default
    return out


# ---------------------------------------------------------------- schemas
# Bounds of the geometry: a km-scale scene at up to 1000 km/s stays many
# orders of magnitude inside double precision in every derived quantity.
MAX_DISTANCE = 1.0e6    # m
MAX_SPEED = 1.0e6       # m/s
_TABLE_MATERIAL = {
    "table": (one_of(*TABLE), _REQUIRED),
    "density": (interval(0, 1e5, lo_open=True), _REQUIRED),   # kg/m^3
    "vs": (interval(0, 1e5, lo_open=True), _REQUIRED),        # m/s
    "l0": (interval(1e-12, 1e4), _REQUIRED),                 # m
    "eta": (interval(0, 1), _REQUIRED),
    "f": (interval(0, 1, lo_open=True), 1.0),
    "Pbar": (positive, None),
    "eps": (positive, None),
    "lambda": (positive, None),
    "Tf": (positive, None),
    "r0_over_l0": (positive, None),
    "lbar_over_l0": (positive, None),
    "tau": (nonneg, None),
    "tau_over_l0_vs": (nonneg, None),
    "Q": (positive, None),
}
_DIRECT_MATERIAL = {
    "m": (positive, _REQUIRED),
    "k": (positive, _REQUIRED),
    "l0": (interval(1e-12, 1e4), _REQUIRED),                 # m
    "r0": (positive, _REQUIRED),
    "lbar": (positive, _REQUIRED),
    "tau": (nonneg, _REQUIRED),
    "eta": (interval(0, 1), _REQUIRED),
    "f": (interval(0, 1, lo_open=True), 1.0),
}
_WEIBULL = {
    "weibull_modulus": (interval(0.5, 100), None),
    "weibull_scale": (interval(0, 10, lo_open=True), None),     # breakup strain
    "weibull_types": (interval_int(2, 1000), None),
}
_TABLE_MATERIAL.update({"E": (interval(0, 1e13, lo_open=True), None)}, **_WEIBULL)
_TABLE_MATERIAL["density"] = (interval(0, 1e5, lo_open=True), None)
_TABLE_MATERIAL["vs"] = (interval(0, 1e5, lo_open=True), None)
_DIRECT_MATERIAL.update(_WEIBULL)
_LENGTH = interval(0, MAX_DISTANCE, lo_open=True)     # m
#: The keys of each shape (a body's block may also give ``elements``).
SHAPE_KEYS = {
    "block": {"size": positive3},
    "sphere": {"radius": _LENGTH},
    "ellipsoid": {"semi_axes": lengths3},
    "cylinder": {"radius": _LENGTH, "height": _LENGTH},
    "mask": {"mask": None, "voxel": _LENGTH},
}
_ALL_SHAPE_KEYS = sorted({k for keys in SHAPE_KEYS.values() for k in keys} | {"elements"})
_PLACE = {
    "center": (bounded3(MAX_DISTANCE, "m"), None),
    "orientation": (bounded3(360.0, "deg"), None),
}
_BODY = {
    "material": (string, _REQUIRED),
    "shape": (one_of(*SHAPES), None),
    "lattice": (one_of(*LATTICES), None),
    "elements": (counts3, None),
    "size": (positive3, None),
    "radius": (_LENGTH, None),
    "height": (_LENGTH, None),
    "semi_axes": (lengths3, None),
    "mask": (string, None),
    "voxel": (_LENGTH, None),
    "center": (bounded3(MAX_DISTANCE, "m"), None),
    "orientation": (bounded3(360.0, "deg"), None),
    "velocity": (bounded3(MAX_SPEED, "m/s"), None),
    "flaws": (interval(0, 1, hi_open=True), None),
    "layers": (tables, None),
    "cavities": (tables, None),
}
_REGION = dict({k: (v[0], None) for k, v in _BODY.items() if k in _ALL_SHAPE_KEYS
                and k != "elements"}, shape=(one_of(*SHAPES), _REQUIRED), **_PLACE)
_LAYER = dict(_REGION, material=(string, _REQUIRED))
_INTERFACE = {
    "materials": (lambda key, v: v, _REQUIRED),
    "k": (positive, None),                                       # N/m
    "lbar_over_l0": (interval(1, 10, lo_open=True), None),
    "tau": (nonneg, None),                                       # s
    "f": (interval(0, 1, lo_open=True), None),
}
# Defaults of optional keys are those of the dataclasses (None here: left
# to the dataclass), so each default is written once.
_IMPACT = {
    "projectile": (string, _REQUIRED),
    "target": (string, _REQUIRED),
    "speed": (interval(0, MAX_SPEED, lo_open=True), _REQUIRED),
    "azimuth_deg": (interval(-180, 180), None),
    "elevation_deg": (interval(-90, 90), None),
    "placement": (one_of("line_of_flight", "given"), None),
    "gap": (interval(0, 1e4, lo_open=True), None),              # lattice spacings
    "impact_parameter": (interval(0, MAX_DISTANCE), None),     # m
    "direction": (nonzero3, None),
    "offset": (bounded2(MAX_DISTANCE, "m"), None),
    "impact_angle_deg": (interval(0, 90, hi_open=True), None),
    "offset_angle_deg": (interval(-180, 180), None),
}
_NUMERICS = {
    "duration": (positive, _REQUIRED),
    "dt": (positive, None),
    "steps_per_spring_period": (interval(1, 1e6), None),
    "contact_w0_dt": (interval(0, 0.5, lo_open=True), None),
    "vmax_safety": (interval(1, 100), None),
    "contact_overlap": (interval(0, 0.5, lo_open=True, hi_open=True), None),
    "contact_method": (one_of(*CONTACT_METHODS), None),
    "impulse_move_fraction": (interval(0, 0.5, lo_open=True), None),
    "subcycle_move_fraction": (interval(0, 0.5, lo_open=True), None),
    "max_move_fraction": (interval(0, 0.5, lo_open=True), None),
    "skin_over_l0": (interval(0, 10, lo_open=True), None),
    "comm_margin": (interval(0, 10), None),
    "warn_w0_dt": (interval(0, 0.5, lo_open=True), None),
    "warn_steps_per_period": (interval(1, 1e6), None),
    "warn_move_fraction": (interval(0, 1, lo_open=True), None),
    "seed": (interval_int(0, 2**31 - 1), None),
    "perturbation": (interval(0, 0.01), None),
    "neighbor_style": (one_of("auto", "bin", "nsq"), None),
    "nsq_max_atoms": (interval_int(0, 10**9), None),
    "damping_dt_fraction": (interval(0, 1, lo_open=True), None),
    "halt_move_fraction": (interval(0, 1, lo_open=True), None),
    "energy_tolerance": (interval(0, 10, lo_open=True), None),
    "auto_stop": (boolean, None),
    "settle_time": (positive, None),
    "settle_transits": (interval(0.1, 1e4), None),
    "settle_contact_energy": (nonneg, None),
}
_OUTPUT = {
    "thermo_interval": (positive, None),
    "snapshot_interval": (positive, None),
    "checkpoint_interval": (nonneg, None),
    "checkpoint_wall_time": (interval(0, 1e6), None),
}
_TOP = {
    "title": (title, ""),
    "materials": (_table, _REQUIRED),
    "bodies": (_table, _REQUIRED),
    "impact": (_table, None),
    "numerics": (_table, _REQUIRED),
    "output": (_table, {}),
    "interfaces": (tables, None),
}


# ---------------------------------------------------------------- parsing
def _material(name, raw):
    path = f"materials.{name}"
    identifier("materials: table name", name)
    raw = _table(path, raw)
    if "table" in raw:
        v = _parse(path, raw, _TABLE_MATERIAL)
        given = [k for k in ("tau", "tau_over_l0_vs", "Q") if k in v]
        if len(given) != 1:
            raise SceneError(f"{path}: give exactly one of tau (s), "
                             f"tau_over_l0_vs, Q; got {given or 'none'}")
        row = TABLE[v["table"]]
        if "density" not in v and row.get("density") is None:
            raise SceneError(f"{path}.density: missing required key (table entry "
                             f"{v['table']!r} has no density)")
        if "vs" in v and "E" in v:
            raise SceneError(f"{path}: give one of vs (m/s) or E (Pa) for the spring "
                             "constant, not both")
        if "vs" not in v and "E" not in v and row.get("vs") is None and row.get("E") is None:
            raise SceneError(f"{path}.vs: missing required key (table entry "
                             f"{v['table']!r} has no sound speed; give vs or E)")
        mode = "table"
    else:
        v = _parse(path, raw, _DIRECT_MATERIAL)
        mode = "direct"
    for key in ("weibull_scale", "weibull_types"):
        if key in v and "weibull_modulus" not in v:
            raise SceneError(f"{path}.{key}: only used with weibull_modulus")
    return MaterialSpec(name, mode, v)


def _shape_of(path, v, kind, base_dir, limits, own):
    """The :class:`Shape` of a body (``own``), layer or cavity from its
    validated keys ``v``: the keys of ``kind`` present, no other shape's."""
    allowed = set(SHAPE_KEYS[kind]) | ({"elements"} if own and kind == "block" else set())
    extra = [k for k in _ALL_SHAPE_KEYS if k in v and k not in allowed]
    if extra:
        raise SceneError(f"{path}.{extra[0]}: not a key of shape = {kind!r} (its keys: "
                         f"{', '.join(sorted(allowed))})")
    if kind == "block" and not ({"elements", "size"} & set(v)):
        raise SceneError(f"{path}.{'elements' if own else 'size'}: missing required key"
                         + (" (a block gives elements or size)" if own else ""))
    need = [k for k in SHAPE_KEYS[kind] if k != "size" and k not in v]
    if need:
        raise SceneError(f"{path}: shape = {kind!r} needs {', '.join(need)}")
    mask = info = raw = None
    if kind == "mask":
        mask, info, raw = load_mask(f"{path}.mask", v["mask"], base_dir,
                                    MASK_VOXELS_PER_ELEMENT * limits.max_elements)
    return Shape(kind=kind, size=v.get("size"), radius=v.get("radius"),
                 height=v.get("height"), semi_axes=v.get("semi_axes"), mask=mask,
                 voxel=v.get("voxel"), mask_info=info, mask_bytes=raw,
                 center=v.get("center", (0.0, 0.0, 0.0)),
                 orientation=v.get("orientation", (0.0, 0.0, 0.0)))


def _regions(path, entries, schema, materials, base_dir, limits):
    out = []
    for i, raw in enumerate(entries):
        where = f"{path}[{i}]"
        v = _parse(where, raw, schema)
        shape = _shape_of(where, v, v["shape"], base_dir, limits, own=False)
        if "material" in v:
            if v["material"] not in materials:
                raise bad(f"{where}.material", v["material"], "must name a table under "
                          "[materials]: " + ", ".join(sorted(materials)))
            out.append(LayerSpec(v["material"], shape))
        else:
            out.append(shape)
    return tuple(out)


def _body(name, raw, materials, base_dir=None, limits=DEFAULT_LIMITS):
    path = f"bodies.{name}"
    identifier("bodies: table name", name)
    v = _parse(path, raw, _BODY)
    if v["material"] not in materials:
        raise bad(f"{path}.material", v["material"],
                  "must name a table under [materials]: "
                  + ", ".join(sorted(materials)))
    kind = v.pop("shape", "block")
    # the body's own shape is not placed: its centre is the body's
    shape = _shape_of(path, {k: x for k, x in v.items() if k not in _PLACE}, kind,
                      base_dir, limits, own=True)
    for key in ("radius", "height", "semi_axes", "mask", "voxel"):
        v.pop(key, None)
    layers = _regions(f"{path}.layers", v.pop("layers", []), _LAYER, materials, base_dir, limits)
    cavities = _regions(f"{path}.cavities", v.pop("cavities", []), _REGION, materials,
                        base_dir, limits)
    given = frozenset(k for k in ("center", "velocity") if k in v)
    spec = BodySpec(name=name, given=given, shape=shape, layers=layers, cavities=cavities, **v)
    l0 = materials[spec.material].values["l0"]
    for i, layer in enumerate(layers):
        other = materials[layer.material].values["l0"]
        if other != l0:
            raise bad(f"{path}.layers[{i}].material", layer.material,
                      f"has l0 = {other:g} m; the body's lattice has l0 = {l0:g} m "
                      f"(materials.{spec.material}): every material of a body shares its lattice")
    return spec


def _estimated_count(spec, materials):
    """An upper estimate of a body's element count and the size of the
    grid its lattice is laid over, before anything is allocated."""
    l0 = materials[spec.material].values["l0"]
    lat = spec.lattice
    step = site_step(lat, l0)
    if spec.shape.kind == "block":
        if spec.elements is not None:
            cells = spec.elements
        else:
            cells = [max(1, round(x / cell_edge(lat, l0))) for x in spec.size]
        count = math.prod(cells) * sites_per_cell(lat)
        half = [0.5 * c * cell_edge(lat, l0) for c in cells]
    else:
        half = spec.shape.half_extent().tolist()
        count = math.ceil(spec.shape.volume() / site_volume(lat, l0)) + 1
    grid = math.prod(2 * h / step + 2 for h in half)
    return count, grid


def _check_size(bodies, limits, materials=None):
    """The element count, before any array is allocated."""
    total = 0
    for b in bodies.values():
        if b.shape.kind == "block" and b.elements is not None and b.lattice == "sc":
            n = b.elements[0] * b.elements[1] * b.elements[2]
            key, shown, grid = "elements", list(b.elements), n
        else:
            n, grid = _estimated_count(b, materials)
            key = {"block": "size" if b.elements is None else "elements", "sphere": "radius",
                   "ellipsoid": "semi_axes", "cylinder": "radius", "mask": "voxel"}[b.shape.kind]
            shown = getattr(b.shape, key, None) if key != "elements" else list(b.elements)
            shown = list(shown) if isinstance(shown, tuple) else shown
        if n > limits.max_elements:
            raise bad(f"bodies.{b.name}.{key}", shown,
                      f"{n:,} elements; at most {limits.max_elements:,} "
                      "(raise with --max-elements)")
        if grid > 8 * limits.max_elements + 1e6:
            raise bad(f"bodies.{b.name}.{key}", shown,
                      f"its bounding box holds {grid:,.0f} lattice points; at most "
                      f"{8 * limits.max_elements + 10**6:,} (raise with --max-elements)")
        total += n
    if total > limits.max_elements:
        raise SceneError(f"bodies: {total:,} elements in all; at most "
                         f"{limits.max_elements:,} (raise with --max-elements)")


def _interfaces(entries, materials):
    """Overrides of the interface bond rule, by sorted material pair."""
    out = {}
    for i, raw in enumerate(entries):
        path = f"interfaces[{i}]"
        v = _parse(path, raw, _INTERFACE)
        pair = v.pop("materials")
        if (not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(x, str) for x in pair)
                or pair[0] == pair[1]):
            raise bad(f"{path}.materials", pair, "must be a list of two different material names")
        for name in pair:
            if name not in materials:
                raise bad(f"{path}.materials", pair, "must name tables under [materials]: "
                          + ", ".join(sorted(materials)))
        key = tuple(sorted(pair))
        if key in out:
            raise bad(f"{path}.materials", pair, "given twice")
        if not v:
            raise SceneError(f"{path}: give at least one of k, lbar_over_l0, tau, f")
        out[key] = v
    return out


def _lattice_of_materials(bodies):
    """Each material's lattice; a material on two lattices is an error."""
    out = {}
    for b in bodies.values():
        for m in b.materials:
            if out.setdefault(m, (b.lattice, b.name))[0] != b.lattice:
                raise bad(f"bodies.{b.name}.lattice", b.lattice,
                          f"materials.{m} is also used on the {out[m][0]!r} lattice (bodies."
                          f"{out[m][1]}); its derived parameters depend on the lattice, so "
                          "define a second material for it")
    return {m: lat for m, (lat, _) in out.items()}


def _impact(raw, bodies):
    iv = _parse("impact", raw, _IMPACT)
    for role in ("projectile", "target"):
        if iv[role] not in bodies:
            raise bad(f"impact.{role}", iv[role], "must name a table "
                      "under [bodies]: " + ", ".join(sorted(bodies)))
    if iv["projectile"] == iv["target"]:
        raise bad("impact.target", iv["target"],
                  "must differ from impact.projectile")
    proj = bodies[iv["projectile"]]
    if "velocity" in proj.given:
        raise SceneError(f"bodies.{proj.name}.velocity: not allowed, "
                         "the projectile's velocity is set by [impact]")
    if "direction" in iv:
        for key in ("azimuth_deg", "elevation_deg"):
            if key in iv:
                raise SceneError(f"impact.{key}: give the direction of flight either as "
                                 "impact.direction or by azimuth_deg and elevation_deg")
        dx, dy, dz = iv["direction"]
        iv["azimuth_deg"] = exact.atan2_deg(dy, dx)
        iv["elevation_deg"] = exact.atan2_deg(dz, exact.norm([dx, dy]))
    aims = [k for k in ("impact_parameter", "offset", "impact_angle_deg") if k in iv]
    if len(aims) > 1:
        raise SceneError(f"impact.{aims[1]}: give one of impact.impact_parameter, "
                         f"impact.offset, impact.impact_angle_deg (got {', '.join(aims)})")
    if "offset_angle_deg" in iv and not {"impact_parameter", "impact_angle_deg"} & set(iv):
        raise SceneError("impact.offset_angle_deg: only used with impact.impact_parameter "
                         "or impact.impact_angle_deg")
    if iv.get("placement", ImpactSpec.placement) == "line_of_flight":
        if "center" in proj.given:
            raise SceneError(
                f"bodies.{proj.name}.center: not allowed with "
                "impact.placement = 'line_of_flight' (the projectile is "
                "placed on the line of flight); use placement = 'given'")
        if "impact_angle_deg" in iv:
            target = bodies[iv["target"]]
            if target.shape.kind != "sphere":
                raise bad("impact.impact_angle_deg", iv["impact_angle_deg"],
                          f"needs a target of shape = 'sphere' (offset = R sin(angle)); "
                          f"bodies.{target.name} is a {target.shape.kind}: give "
                          "impact.offset or impact.impact_parameter")
    else:
        for key in ("gap", "impact_parameter", "offset", "impact_angle_deg", "offset_angle_deg"):
            if key in iv:
                raise SceneError(f"impact.{key}: only used with "
                                 "impact.placement = 'line_of_flight'")
    return ImpactSpec(**iv)


def parse_scene(data, source="", limits=DEFAULT_LIMITS, base_dir=None):
    """Validate a scene given as a dict (as returned by ``tomllib``).
    ``base_dir`` is the scene file's directory, against which mask files
    are found (None: a scene without a file, which cannot use masks)."""
    top = _parse("", data, _TOP)
    if not top["materials"]:
        raise SceneError("materials: at least one material is required")
    materials = {n: _material(n, r) for n, r in top["materials"].items()}
    if not top["bodies"]:
        raise SceneError("bodies: at least one body is required")
    bodies = {n: _body(n, r, materials, base_dir, limits) for n, r in top["bodies"].items()}
    _check_size(bodies, limits, materials)
    _lattice_of_materials(bodies)
    interfaces = _interfaces(top.get("interfaces", []), materials)
    impact = _impact(top["impact"], bodies) if "impact" in top else None
    numerics = NumericsSpec(**_parse("numerics", top["numerics"], _NUMERICS))
    output = OutputSpec(**_parse("output", top["output"], _OUTPUT))
    return Scene(title=top["title"], materials=materials, bodies=bodies,
                 impact=impact, numerics=numerics, output=output,
                 source=source, interfaces=interfaces,
                 base_dir=None if base_dir is None else str(base_dir))


def lattices(scene):
    """The lattice of each material used by a body of ``scene``."""
    return _lattice_of_materials(scene.bodies)


def load_scene(path, limits=DEFAULT_LIMITS):
    """Read and validate the scene file at ``path`` (UTF-8 TOML)."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise SceneError(f"scene file {path}: not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(limits.max_scene_bytes + 1)
    except OSError as exc:
        raise SceneError(f"scene file {path}: {exc.strerror or exc}") from None
    if raw.startswith(b"\xef\xbb\xbf"):    # a UTF-8 byte-order mark, as some editors save
        raw = raw[3:]
    if len(raw) > limits.max_scene_bytes:
        raise SceneError(f"scene file {path}: larger than {limits.max_scene_bytes:,} "
                         "bytes; a scene is a few hundred")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"scene file {path}: not UTF-8 text (byte {exc.start}: "
                         f"{raw[exc.start:exc.start + 1]!r})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"scene file {path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"scene file {path}: not valid TOML: nested too deeply") from None
    return parse_scene(data, source=text, limits=limits,
                       base_dir=os.path.dirname(os.path.abspath(path)))


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if v != v else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)    # JSON string escapes are TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):    # an inline table (a layer, a cavity, an interface)
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise SceneError(f"a scene value of type {type(v).__name__} has no TOML form: {v!r:.60}")


def scene_toml(data):
    """TOML text of a scene dict (top-level values, tables, sub-tables), so
    that a scene given as a dict is kept in its run directory as a file."""
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in data.items()
             if not isinstance(v, dict)]

    def table(prefix, d):
        values = {k: v for k, v in d.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in d.items() if isinstance(v, dict)}
        if values or not tables:
            lines.append(f"\n[{prefix}]")
            lines.extend(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in values.items())
        for k, v in tables.items():
            table(f"{prefix}.{json.dumps(k)}", v)
    for k, v in data.items():
        if isinstance(v, dict):
            table(json.dumps(k), v)
    return "\n".join(lines) + "\n"
