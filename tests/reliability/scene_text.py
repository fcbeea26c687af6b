# SPDX-License-Identifier: GPL-2.0-or-later
"""Scenes as the cases write them: the small test scene, edited copies of
it, and TOML text of any dict (tomllib reads, it does not write)."""
import copy
import datetime
import json
import math
from pathlib import Path
import re
import tomllib

REPO = Path(__file__).resolve().parents[2]
SMALL = REPO / "inputs" / "small_test.toml"
PAPER = REPO / "inputs" / "paper_test_case.toml"

with open(SMALL, "rb") as _fh:
    BASE = tomllib.load(_fh)
with open(PAPER, "rb") as _fh:
    PAPER_SCENE = tomllib.load(_fh)


# ---------------------------------------------------------------------- TOML text
def toml_str(s):
    """A TOML basic string: JSON escapes are valid TOML escapes (DEL must be
    escaped in TOML, JSON leaves it raw)."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(k):
    return k if _BARE.fullmatch(k) else toml_str(k)


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_str(v)
    if isinstance(v, (datetime.datetime, datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(data):
    """``data`` (a dict as tomllib returns it) as TOML text."""
    lines = []

    def table(path, d):
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, dict)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        if path and (scalars or not subs):
            lines.append("[" + ".".join(toml_key(p) for p in path) + "]")
        lines.extend(f"{toml_key(k)} = {toml_value(v)}" for k, v in scalars)
        for k, v in subs:
            table(path + [k], v)

    table([], data)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- edited scenes
def edited(data, changes=None, drop=()):
    """A copy of ``data`` with dotted keys set (``changes``) or removed."""
    d = copy.deepcopy(data)
    for path, v in (changes or {}).items():
        *head, last = path.split(".")
        t = d
        for k in head:
            t = t.setdefault(k, {})
        t[last] = v
    for path in drop:
        *head, last = path.split(".")
        t = d
        for k in head:
            t = t[k]
        t.pop(last, None)
    return d


def small(**changes):
    """The small test scene with dotted keys changed: small(**{"a.b": 1})."""
    return edited(BASE, changes)


#: The scene of the signal cases: 1000 elements for 2e-3 s, no auto-stop,
#: a checkpoint every 2e-4 s.
LONG = edited(BASE, {"bodies.target.elements": [10, 10, 10], "numerics.duration": 2.0e-3,
                     "numerics.auto_stop": False, "output.checkpoint_interval": 2.0e-4})
