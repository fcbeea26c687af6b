# SPDX-License-Identifier: GPL-2.0-or-later
"""Injection attacks: scene strings that once became LAMMPS commands,
data-file sections or paths."""
import copy
from pathlib import Path

from ..judging import default_ok, simple
from ..registry import case, scene_case
from ..scene_text import BASE, small, toml_text

KIND = "injection"
#: What the title's shell command would create.
PWNED = "/tmp/reliability-pwned"


def renamed(data, role, new):
    """``data`` with the body of ``impact.ROLE`` renamed ``new``."""
    d = copy.deepcopy(data)
    old = d["impact"][role]
    d["bodies"] = {(new if k == old else k): v for k, v in d["bodies"].items()}
    d["impact"][role] = new
    return d


def renamed_material(data, new):
    d = copy.deepcopy(data)
    d["materials"] = {new: d["materials"]["aluminium"]}
    for b in d["bodies"].values():
        b["material"] = new
    return d


def pwned_check(marker):
    def make(ctx):
        base = default_ok(ctx)

        def ok(res):
            if Path(marker).exists():
                Path(marker).unlink()
                return "silently wrong", f"the title's command ran: {marker} was created"
            return base(res)
        return ok
    return make


# (name, scene, words the error must name)
REFUSED = [
    ("title with newline + shell command", small(title=f"ok\nshell touch {PWNED}"), ["title"]),
    ("title with newline + include /etc/passwd", small(title="x\ninclude /etc/passwd"), ["title"]),
    ("title with newline + variable dt index 1e-3", small(title="x\nvariable dt index 1e-3"),
     ["title"]),
    ("title with carriage return + variable dt", small(title="x\rvariable dt index 1e-3"), ["title"]),
    ("title with U+2028 line separator", small(title="x\u2028shell id"), ["title"]),
    ("title with NUL", small(title="a\u0000b"), ["title"]),
    ("title with ANSI escape", small(title="\u001b[31mred\u001b[0m"), ["title"]),
    ("title of 201 characters", small(title="y" * 201), ["title"]),
    ("body name with newlines adds a Masses section", renamed(BASE, "target", "t\n\nMasses\n\n1 99"),
     ["bodies"]),
    ("body name with '#'", renamed(BASE, "projectile", "p # x"), ["bodies"]),
    ("body name starting with a digit", renamed(BASE, "projectile", "1p"), ["bodies"]),
    ("body name with $", renamed(BASE, "projectile", "p$x"), ["bodies"]),
    ("body name of 33 characters", renamed(BASE, "projectile", "p" * 33), ["bodies"]),
    ("body name non-ASCII", renamed(BASE, "projectile", "proj\u00e9"), ["bodies"]),
    ("material name with newline + Masses", renamed_material(BASE, "al\nMasses"), ["materials"]),
    ("impact.projectile naming a body with newline", small(**{"impact.projectile": "x\ninclude a"}),
     ["impact.projectile"]),
    ("materials table value with newline", small(**{"materials.aluminium.table": "Al\ninclude x"}),
     ["table"]),
    ("neighbor_style with a command", small(**{"numerics.neighbor_style": "bin\nshell id"}),
     ["neighbor_style"]),
]
for _n, _d, _names in REFUSED:
    scene_case(KIND, _n, _d, names=_names)

# (name, title): titles that are text, not commands; the run must go through
RUN = [
    ("title with trailing & (continuation) runs with its dt", 'tricky &'),
    ("title with ${dt} and $(v_x) runs with its dt", 'dt is ${dt} $(v_x) $x'),
    ("title with quotes and # runs with its dt", 'say "hi" \'there\' # not a comment'),
    ("title 'include /etc/passwd' on one line runs", "include /etc/passwd"),
    ("title non-ASCII (UTF-8) runs", "Aufprall \u00e4\u00f6\u00fc \u6e2c\u8a66 \u2014 ok"),
]
for _n, _title in RUN:
    scene_case(KIND, _n, small(title=_title), command="run", ok=pwned_check(PWNED))


@case(KIND, "unknown top-level key 'include'")
def _(ctx):
    scene = ctx.scene(toml_text({"include": "/etc/passwd", **BASE}))
    return simple(ctx, ctx.wf("generate", scene, "--out", ctx.run_dir), names=["include"])


@case(KIND, "scene.toml is a symlink to /etc/passwd")
def _(ctx):
    link = ctx.dir / "scene.toml"
    link.symlink_to("/etc/passwd")
    ctx.settle()
    res = ctx.wf("generate", link, "--out", ctx.run_dir)

    def err(r):
        if "root:" in r.err:
            return "silently wrong", "the error message shows the file's content"
        return None
    return simple(ctx, res, names=["TOML", "scene"], err=err)
