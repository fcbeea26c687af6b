"""Overrides of scene keys: ``--set KEY=VALUE`` on the command line and the
axes and points of a sweep file (:mod:`workflow.sweep`).

An override names a key of the scene by its dotted path (``impact.speed``,
``numerics.seed``, ``bodies.target.elements``) and gives it a value. The
overrides are applied to the *raw* scene dict, as ``tomllib`` reads it,
before the one validation of every scene (:func:`workflow.scene.parse_scene`),
so an overridden value is checked exactly as if it were in the file, and a
bad one gets the same one-line error naming the key and the allowed range.

* A key is one to eight segments of at most 64 letters, digits or ``_``,
  each starting with a letter or ``_`` (every scene key and every material
  and body name is of this form), joined by ``.``.
* A value on the command line is a TOML value (``5000``, ``1e-3``, ``true``,
  ``"text"``, ``[10, 10, 10]``, ``{ duration = 1e-3 }``) or a bare word
  (``nsq``, ``given``), which is taken as a string.
* Tables on the way to the key are created when missing; a key below a
  value that is not a table is an error.
"""
import copy
import json
import re
import tomllib

from .errors import SceneError
from .limits import DEFAULT_LIMITS
from .scene import load_scene, parse_scene, scene_toml

__all__ = ["SEGMENT", "parse_key", "parse_override", "parse_overrides",
           "apply_overrides", "describe", "scene_with_overrides", "scene_data"]

SEGMENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
MAX_DEPTH = 8
_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_+-]{0,199}")
#: Longest ``KEY=VALUE`` accepted on the command line.
MAX_TEXT = 10_000


def parse_key(key, where="--set"):
    """The tuple of segments of the dotted ``key``; SceneError naming
    ``where`` if it is not a key."""
    if not isinstance(key, str) or not key:
        raise SceneError(f"{where}: a key must be a non-empty dotted name such as "
                         "impact.speed")
    parts = key.split(".")
    if len(parts) > MAX_DEPTH or not all(SEGMENT.fullmatch(p) for p in parts):
        shown = key if len(key) <= 80 else key[:77] + "..."
        raise SceneError(f"{where}: key {shown!r} is not a dotted scene key: "
                         f"1 to {MAX_DEPTH} names of letters, digits or '_' "
                         "(starting with a letter or '_'), joined by '.', "
                         "e.g. impact.speed or bodies.target.elements")
    return tuple(parts)


def _value(text, where):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        pass
    if _BARE_WORD.fullmatch(text):
        return text
    raise SceneError(f"{where}: the value must be a TOML value (a number, true or "
                     "false, a quoted string, an array such as [10, 10, 10]) or a "
                     "bare word such as nsq; quote text with spaces: "
                     "KEY='\"some text\"'")


def parse_override(text):
    """``(segments, value)`` of one ``KEY=VALUE`` text."""
    if not isinstance(text, str) or len(text) > MAX_TEXT:
        raise SceneError(f"--set: an override must be KEY=VALUE text of at most "
                         f"{MAX_TEXT:,} characters")
    if not text.isprintable():
        raise SceneError("--set: an override must be printable single-line text")
    key, sep, raw = text.partition("=")
    where = f"--set {text if len(text) <= 80 else text[:77] + '...'}"
    if not sep:
        raise SceneError(f"{where}: give KEY=VALUE, e.g. impact.speed=5000")
    parts = parse_key(key.strip(), where)
    raw = raw.strip()
    if not raw:
        raise SceneError(f"{where}: no value after '='")
    return parts, _value(raw, where)


def parse_overrides(texts):
    """The overrides of repeated ``--set`` options, in order: ``[(segments,
    value)]``; the same key twice is an error."""
    out, seen = [], {}
    for text in texts or ():
        parts, value = parse_override(text)
        if parts in seen:
            raise SceneError(f"--set {'.'.join(parts)}: given twice "
                             f"({seen[parts]!r} and {text!r})")
        seen[parts] = text
        out.append((parts, value))
    return out


def apply_overrides(data, overrides, where="--set"):
    """A deep copy of the scene dict ``data`` with each ``(segments, value)``
    of ``overrides`` set (missing tables created)."""
    data = copy.deepcopy(data)
    for parts, value in overrides:
        table = data
        for i, name in enumerate(parts[:-1]):
            nxt = table.get(name)
            if nxt is None:
                nxt = table[name] = {}
            elif not isinstance(nxt, dict):
                above = ".".join(parts[:i + 1])
                raise SceneError(f"{where} {'.'.join(parts)}: {above} is a value "
                                 f"({nxt!r:.40}), not a table")
            table = nxt
        if isinstance(table.get(parts[-1]), dict) and not isinstance(value, dict):
            raise SceneError(f"{where} {'.'.join(parts)}: is a table; set one of its "
                             "keys instead")
        table[parts[-1]] = copy.deepcopy(value)
    return data


def describe(overrides):
    """``key=value`` text of overrides, for messages and table columns."""
    return ", ".join(f"{'.'.join(p)}={v!r}" for p, v in overrides)


def scene_data(path, limits=DEFAULT_LIMITS):
    """``(dict, text, Scene)`` of the scene file at ``path``: read and
    validated by :func:`workflow.scene.load_scene` (every check of a scene
    file), the dict as ``tomllib`` gives it."""
    scene = load_scene(path, limits)
    return tomllib.loads(scene.source), scene.source, scene


def scene_with_overrides(data, overrides, source=None, limits=DEFAULT_LIMITS, where=None,
                         base_dir=None):
    """The validated :class:`~workflow.scene.Scene` of the dict ``data`` with
    ``overrides`` applied. Its ``source`` (the run directory's scene.toml)
    is ``source`` when there are no overrides, else the TOML of the
    overridden dict with the overrides in a first comment line.
    ``where`` prefixes a validation error (e.g. the sweep point);
    ``base_dir``: the directory of the file the scene came from, against
    which its mask files are read (None: a scene without a file)."""
    if overrides:
        data = apply_overrides(data, overrides)
        header = "# with overrides: " + json.dumps(
            ["=".join(('.'.join(p), json.dumps(v))) for p, v in overrides], ensure_ascii=True)
        source = header + "\n" + scene_toml(data)
    elif source is None:
        source = scene_toml(data)
    try:
        return parse_scene(data, source=source, limits=limits, base_dir=base_dir)
    except SceneError as exc:
        if where:
            raise SceneError(f"{where}: {exc}") from None
        raise
