"""Scenes for tests, written from dicts (the few TOML types scenes use)."""
import copy
import json
from pathlib import Path
import tomllib

REPO = Path(__file__).resolve().parent.parent
SMALL = REPO / "inputs" / "small_test.toml"


def load(path=SMALL):
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def toml_text(data):
    """A scene dict as TOML text."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)       # a TOML basic string accepts JSON escapes
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if not isinstance(v, dict):
            continue
        flat = {a: b for a, b in v.items() if not isinstance(b, dict)}
        if flat:
            lines.append(f"[{k}]")
            lines += [f"{a} = {value(b)}" for a, b in flat.items()]
        for name, table in v.items():
            if isinstance(table, dict):
                lines.append(f"[{k}.{json.dumps(name)}]")
                lines += [f"{a} = {value(b)}" for a, b in table.items()]
    return "\n".join(lines) + "\n"


def edited(data, **changes):
    """A copy of ``data`` with dotted keys set: edited(d, **{"numerics.duration": 1e-3})."""
    d = copy.deepcopy(data)
    for path, v in changes.items():
        *head, last = path.split(".")
        t = d
        for k in head:
            t = t.setdefault(k, {})
        t[last] = v
    return d


def write(path, data):
    Path(path).write_text(toml_text(data))
    return Path(path)
