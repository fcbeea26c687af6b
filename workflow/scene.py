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

from .errors import SceneError, bad
from .lammps_text import identifier, title
from .limits import DEFAULT_LIMITS
from .materials import TABLE

_REQUIRED = object()


@dataclass(frozen=True)
class MaterialSpec:
    """A material as written in the scene: ``mode`` is 'table' or 'direct';
    ``values`` holds the keys given (validated), SI."""
    name: str
    mode: str
    values: dict


@dataclass(frozen=True)
class BodySpec:
    """A rectangular block of a simple-cubic lattice.

    ``elements`` (Nx, Ny, Nz); ``center`` (m), position of its centre of
    mass; ``orientation`` (deg) rotations about x, then y, then z (fixed
    axes); ``velocity`` (m/s); ``flaws`` fraction of bonds broken at t=0;
    ``size`` (m) optional lx, ly, lz checked against eq. (4).
    """
    name: str
    material: str
    elements: tuple
    center: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    flaws: float = 0.0
    size: tuple | None = None
    given: frozenset = frozenset()


@dataclass(frozen=True)
class ImpactSpec:
    projectile: str
    target: str
    speed: float
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    placement: str = "line_of_flight"
    gap: float = 1.0
    impact_parameter: float = 0.0


@dataclass(frozen=True)
class NumericsSpec:
    duration: float
    dt: float | None = None
    steps_per_spring_period: float = 50.0
    contact_w0_dt: float = 0.2    # docs/benchmarks.md (accuracy)
    vmax_safety: float = 1.5
    contact_overlap: float = 0.025    # docs/benchmarks.md (accuracy)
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
    energy_tolerance: float = 0.02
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
_BODY = {
    "material": (string, _REQUIRED),
    "elements": (counts3, _REQUIRED),
    "center": (bounded3(MAX_DISTANCE, "m"), None),
    "orientation": (bounded3(360.0, "deg"), None),
    "velocity": (bounded3(MAX_SPEED, "m/s"), None),
    "flaws": (interval(0, 1, hi_open=True), None),
    "size": (positive3, None),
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
}
_NUMERICS = {
    "duration": (positive, _REQUIRED),
    "dt": (positive, None),
    "steps_per_spring_period": (interval(1, 1e6), None),
    "contact_w0_dt": (interval(0, 0.5, lo_open=True), None),
    "vmax_safety": (interval(1, 100), None),
    "contact_overlap": (interval(0, 0.5, lo_open=True, hi_open=True), None),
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
}
_TOP = {
    "title": (title, ""),
    "materials": (_table, _REQUIRED),
    "bodies": (_table, _REQUIRED),
    "impact": (_table, None),
    "numerics": (_table, _REQUIRED),
    "output": (_table, {}),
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
        return MaterialSpec(name, "table", v)
    return MaterialSpec(name, "direct", _parse(path, raw, _DIRECT_MATERIAL))


def _body(name, raw, materials):
    path = f"bodies.{name}"
    identifier("bodies: table name", name)
    v = _parse(path, raw, _BODY)
    if v["material"] not in materials:
        raise bad(f"{path}.material", v["material"],
                  "must name a table under [materials]: "
                  + ", ".join(sorted(materials)))
    given = frozenset(k for k in ("center", "velocity") if k in v)
    return BodySpec(name=name, given=given, **v)


def _check_size(bodies, limits):
    """The element count, before any array is allocated."""
    total = 0
    for b in bodies.values():
        n = b.elements[0] * b.elements[1] * b.elements[2]
        if n > limits.max_elements:
            raise bad(f"bodies.{b.name}.elements", list(b.elements),
                      f"{n:,} elements; at most {limits.max_elements:,} "
                      "(raise with --max-elements)")
        total += n
    if total > limits.max_elements:
        raise SceneError(f"bodies: {total:,} elements in all; at most "
                         f"{limits.max_elements:,} (raise with --max-elements)")


def parse_scene(data, source="", limits=DEFAULT_LIMITS):
    """Validate a scene given as a dict (as returned by ``tomllib``)."""
    top = _parse("", data, _TOP)
    if not top["materials"]:
        raise SceneError("materials: at least one material is required")
    materials = {n: _material(n, r) for n, r in top["materials"].items()}
    if not top["bodies"]:
        raise SceneError("bodies: at least one body is required")
    bodies = {n: _body(n, r, materials) for n, r in top["bodies"].items()}
    _check_size(bodies, limits)
    impact = None
    if "impact" in top:
        iv = _parse("impact", top["impact"], _IMPACT)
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
        if iv.get("placement", ImpactSpec.placement) == "line_of_flight":
            if "center" in proj.given:
                raise SceneError(
                    f"bodies.{proj.name}.center: not allowed with "
                    "impact.placement = 'line_of_flight' (the projectile is "
                    "placed on the line of flight); use placement = 'given'")
        else:
            for key in ("gap", "impact_parameter"):
                if key in iv:
                    raise SceneError(f"impact.{key}: only used with "
                                     "impact.placement = 'line_of_flight'")
        impact = ImpactSpec(**iv)
    numerics = NumericsSpec(**_parse("numerics", top["numerics"], _NUMERICS))
    output = OutputSpec(**_parse("output", top["output"], _OUTPUT))
    return Scene(title=top["title"], materials=materials, bodies=bodies,
                 impact=impact, numerics=numerics, output=output,
                 source=source)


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
    return parse_scene(data, source=text, limits=limits)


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
