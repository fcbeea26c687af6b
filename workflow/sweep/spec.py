"""Sweep files and their members.

A sweep is a base scene plus the parameter points to run it at; every point
is run as an ensemble of ``members`` runs that differ only by the seeded
perturbation of the lattice (``numerics.perturbation``, and through
``numerics.seed`` the flaws and random strengths). The format (every key:
README.md, "Sweeps, ensembles and Q*"):

.. code-block:: toml

    title = "speed sweep"        # printable text, optional
    members = 4                  # runs per point (default 1)
    perturbation = 1e-6          # l0; for points of more than one member (default 1e-6)
    mode = "grid"                # [axes]: "grid" (every combination) or "zip"

    [axes]                       # dotted scene keys (or "members") -> lists of values
    "impact.speed" = [2000.0, 3162.0, 5000.0]

    # or, instead of [axes], a list of points:
    # [[points]]
    # name = "slow"              # optional identifier
    # "impact.speed" = 2000.0
    # members = 8

    [scene]                      # the base scene, as in a scene file (or --scene FILE)
    ...

Member ``j`` of a point runs with ``numerics.seed = S + j`` (``S``: the
point's seed, default 12345) and, when the point has more than one member
and the scene no perturbation of its own, ``numerics.perturbation =
perturbation``; a point of one member is the scene itself. Member names are
``<point>_m<j>`` (``p000_m000``, ...): they come from the point's index or
its validated name, never from a path. The file is untrusted input: every
member's scene is validated (:func:`workflow.scene.parse_scene`) before
anything runs, and a bad value is a one-line SceneError naming the key.
"""
from dataclasses import dataclass, field
import itertools
import math
import os
import re
import stat
import tomllib

from ..errors import SceneError, bad
from ..lammps_text import identifier, title as check_title
from ..limits import DEFAULT_LIMITS
from ..overrides import parse_key, scene_with_overrides

__all__ = ["SweepSpec", "Point", "Member", "read_toml", "parse_sweep", "ensemble_spec",
           "DEFAULT_PERTURBATION", "MEMBER_NAME", "MAX_POINTS", "MAX_MEMBERS",
           "lookup"]

#: numerics.perturbation (in l0) of ensemble members when the scene has
#: none: the value of the accuracy study (docs/benchmarks.md), far below
#: every physical scale.
DEFAULT_PERTURBATION = 1e-6
MAX_POINTS = 10_000
MAX_MEMBERS = 100_000
MAX_PER_POINT = 10_000
#: Names of members (directories under DIR/members/).
MEMBER_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")
MEMBERS_KEY = "members"
_TOP = ("title", "members", "perturbation", "mode", "axes", "points", "scene")


@dataclass(frozen=True)
class Member:
    """One run of a sweep: ``name`` (its directory under ``DIR/members``),
    its ``point`` and index there, the point's ``params`` (key -> value) and
    the ``overrides`` of the base scene it runs with."""
    name: str
    point: str
    index: int
    params: tuple
    overrides: tuple
    seed: int
    perturbation: float

    def record(self):
        """JSON-able identity, compared when a sweep is started again."""
        return {"name": self.name, "point": self.point, "index": self.index,
                "overrides": [[".".join(p), v] for p, v in self.overrides]}


@dataclass(frozen=True)
class Point:
    name: str
    params: tuple         # ((key, value), ...): the scene keys set at this point
    members: int


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base scene dict, the parameter keys (in table
    order), the points and the perturbation of ensemble members."""
    title: str
    base: dict
    base_source: str
    keys: tuple
    points: tuple
    perturbation: float = DEFAULT_PERTURBATION
    members_list: tuple = field(default=(), repr=False)
    base_dir: str | None = None     # where the base scene's mask files are

    def members(self):
        return list(self.members_list)


# ---------------------------------------------------------------- reading
def read_toml(path, what, limits=DEFAULT_LIMITS):
    """The dict of the TOML file ``path`` (a regular UTF-8 file of at most
    ``limits.max_scene_bytes``), with the checks of a scene file; ``what``
    names it in errors."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise SceneError(f"{what} {path}: not a regular file")
        with open(path, "rb") as fh:
            raw = fh.read(limits.max_scene_bytes + 1)
    except OSError as exc:
        raise SceneError(f"{what} {path}: {exc.strerror or exc}") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if len(raw) > limits.max_scene_bytes:
        raise SceneError(f"{what} {path}: larger than {limits.max_scene_bytes:,} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{what} {path}: not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{what} {path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(f"{what} {path}: not valid TOML: nested too deeply") from None


def lookup(data, key):
    """The value at dotted ``key`` of a scene dict, or None."""
    for part in key.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


# ---------------------------------------------------------------- checks
def _count(key, v, lo=1, hi=MAX_PER_POINT):
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise bad(key, v, f"must be an integer in [{lo}, {hi}]")
    return v


def _flatten(where, table, leaf_ok, prefix=()):
    """``{dotted key: value}`` of a (nested) table; dicts are followed,
    anything else is a leaf checked by ``leaf_ok(key, value)``."""
    out = {}
    for k, v in table.items():
        if not isinstance(k, str):
            raise SceneError(f"{where}: keys must be text")
        parts = prefix + tuple(k.split("."))
        key = ".".join(parts)
        if isinstance(v, dict):
            out.update(_flatten(where, v, leaf_ok, parts))
            continue
        if key != MEMBERS_KEY and key != "name":
            parse_key(key, f"{where} {key}")
        if key in out:
            raise SceneError(f"{where}: key {key} given twice")
        out[key] = leaf_ok(f"{where}.{key}" if where else key, v)
    return out


def _axis_values(key, v):
    if not isinstance(v, list) or not v:
        raise bad(key, v, "an axis must be a non-empty list of values")
    if len(v) > MAX_POINTS:
        raise bad(key, f"{len(v)} values", f"at most {MAX_POINTS:,} values")
    return v


# ---------------------------------------------------------------- parsing
def _points_from_axes(axes, mode, default_members):
    keys = list(axes)
    if mode == "zip":
        lengths = {k: len(v) for k, v in axes.items()}
        if len(set(lengths.values())) > 1:
            raise SceneError("axes: mode = 'zip' needs axes of equal length; got "
                             + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        combos = list(zip(*axes.values()))
    else:
        total = math.prod(len(v) for v in axes.values())
        if total > MAX_POINTS:
            raise SceneError(f"axes: the grid has {total:,} points; at most {MAX_POINTS:,}")
        combos = list(itertools.product(*axes.values()))
    raw = []
    for combo in combos:
        values = dict(zip(keys, combo))
        members = values.pop(MEMBERS_KEY, default_members)
        raw.append((None, values, _count(f"axes.{MEMBERS_KEY}", members)))
    return raw


def _points_from_list(points, default_members):
    if not isinstance(points, list) or not points or not all(isinstance(p, dict) for p in points):
        raise SceneError("points: must be a non-empty list of tables ([[points]])")
    if len(points) > MAX_POINTS:
        raise SceneError(f"points: {len(points):,} points; at most {MAX_POINTS:,}")
    raw = []
    for i, p in enumerate(points):
        flat = _flatten(f"points[{i}]", p, lambda k, v: v)
        name = flat.pop("name", None)
        if name is not None:
            identifier(f"points[{i}].name", name)
        members = _count(f"points[{i}].{MEMBERS_KEY}", flat.pop(MEMBERS_KEY, default_members))
        raw.append((name, flat, members))
    return raw


def _expand(title, base, base_source, raw_points, perturbation, limits, varied_members,
            base_dir=None):
    """Validate every point and member; the SweepSpec."""
    keys = []
    for _, values, _ in raw_points:
        keys += [k for k in values if k not in keys]
    if varied_members:
        keys.append(MEMBERS_KEY)
    width = max(3, len(str(len(raw_points) - 1)))
    names, points, members = set(), [], []
    total = sum(m for _, _, m in raw_points)
    if total > MAX_MEMBERS:
        raise SceneError(f"the sweep has {total:,} members; at most {MAX_MEMBERS:,}")
    base_pert = lookup(base, "numerics.perturbation") or 0.0
    for i, (name, values, nmem) in enumerate(raw_points):
        name = name or f"p{i:0{width}d}"
        if name in names:
            raise SceneError(f"points[{i}].name = {name!r}: given twice")
        names.add(name)
        overrides = tuple((tuple(k.split(".")), v) for k, v in values.items())
        shown = ", ".join(f"{k} = {v!r}" for k, v in values.items()) or "base scene"
        scene = scene_with_overrides(base, overrides, limits=limits,
                                     where=f"sweep point {name} ({shown})", base_dir=base_dir)
        point_params = tuple(values.items()) + (((MEMBERS_KEY, nmem),) if varied_members else ())
        points.append(Point(name, point_params, nmem))
        mwidth = max(3, len(str(nmem - 1)))
        perturb = nmem > 1 and not scene.numerics.perturbation and not base_pert
        for j in range(nmem):
            extra = ()
            seed = scene.numerics.seed
            if nmem > 1:
                seed = scene.numerics.seed + j
                extra = ((("numerics", "seed"), seed),)
            pert = scene.numerics.perturbation
            if perturb:
                pert = perturbation
                extra += ((("numerics", "perturbation"), perturbation),)
            mname = f"{name}_m{j:0{mwidth}d}"
            if not MEMBER_NAME.fullmatch(mname):
                raise SceneError(f"sweep point {name}: member name {mname!r} is too long")
            ov = tuple((p, v) for p, v in overrides if p not in dict(extra)) + extra
            if extra and j == nmem - 1:
                # the seed may leave its range: the point's members differ only in
                # the seed, which grows with j, so its last member stands for all
                # (one validation per point, not per member: 0.27 ms a member)
                scene_with_overrides(base, ov, limits=limits,
                                     where=f"sweep member {mname} ({shown})", base_dir=base_dir)
            members.append(Member(mname, name, j, point_params, ov, int(seed), float(pert)))
    return SweepSpec(title, base, base_source, tuple(keys), tuple(points), perturbation,
                     tuple(members), base_dir)


def parse_sweep(data, base=None, base_source=None, limits=DEFAULT_LIMITS, base_dir=None):
    """Validate the sweep dict ``data`` (as ``tomllib`` reads a sweep file).
    ``base``: the base scene dict given apart (``--scene``), else the file's
    ``[scene]`` table."""
    if not isinstance(data, dict):
        raise SceneError("sweep: must be a table")
    unknown = sorted(set(data) - set(_TOP))
    if unknown:
        raise SceneError(f"sweep: unknown key(s) {', '.join(map(repr, unknown[:10]))}; "
                         f"allowed: {', '.join(_TOP)}")
    title = check_title("title", data.get("title", ""))
    members = _count(MEMBERS_KEY, data.get(MEMBERS_KEY, 1))
    perturbation = data.get("perturbation", DEFAULT_PERTURBATION)
    if isinstance(perturbation, bool) or not isinstance(perturbation, (int, float)) \
            or not 0 < perturbation <= 0.01:
        raise bad("perturbation", perturbation, "must be in (0, 0.01] (l0)")
    mode = data.get("mode", "grid")
    if mode not in ("grid", "zip"):
        raise bad("mode", mode, "must be one of 'grid', 'zip'")
    if "scene" in data:
        if base is not None:
            raise SceneError("sweep: the base scene is given twice ([scene] in the "
                             "file and --scene); give one")
        if not isinstance(data["scene"], dict):
            raise bad("scene", data["scene"], "must be a table: the base scene")
        base, base_source = data["scene"], None
    if base is None:
        raise SceneError("sweep: no base scene: add a [scene] table (a scene, as "
                         "in a scene file) or give --scene SCENE.toml")
    if "axes" in data and "points" in data:
        raise SceneError("sweep: give [axes] or [[points]], not both")
    if "mode" in data and "axes" not in data:
        raise SceneError("mode: only used with [axes]")
    varied = False
    if "axes" in data:
        if not isinstance(data["axes"], dict) or not data["axes"]:
            raise bad("axes", data["axes"], "must be a table of axes (key = [values])")
        axes = _flatten("axes", data["axes"], _axis_values)
        varied = MEMBERS_KEY in axes
        raw = _points_from_axes(axes, mode, members)
    elif "points" in data:
        raw = _points_from_list(data["points"], members)
        varied = any(MEMBERS_KEY in p for p in data["points"] if isinstance(p, dict))
    else:
        raw = [(None, {}, members)]
    return _expand(title, base, base_source, raw, perturbation, limits, varied, base_dir)


def ensemble_spec(base, base_source, members, perturbation=DEFAULT_PERTURBATION,
                  limits=DEFAULT_LIMITS, title="", base_dir=None):
    """The sweep of ``python -m workflow ensemble``: one point of ``members``."""
    _count("--members", members)
    return _expand(title, base, base_source, [("ensemble", {}, members)], perturbation,
                   limits, False, base_dir)
