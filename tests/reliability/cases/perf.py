# SPDX-License-Identifier: GPL-2.0-or-later
"""Performance traps: far-away bodies (atom sorting, neighbour bins), long
runs, large scenes, many outputs."""
import copy

from ..judging import default_ok, simple
from ..registry import case, scene_case
from ..scene_text import BASE, edited, small
from ..tmpfs import du

KIND = "perf"


def timed_ok(ctx, limit_s):
    def ok(res):
        c, n = default_ok(ctx)(res)
        return c, f"{n}, {res.wall:.1f} s wall"
    return ok


# (name, scene, timeout s): runs that must end, and in time
RUNS = [
    ("a body placed 100 m away (placement given)",
     small(**{"impact.placement": "given", "bodies.projectile.center": [-100.0, 0.0, 0.0],
              "impact.azimuth_deg": 0.0}), 60),
    ("a body placed 100 m away, neighbor_style = 'bin'",
     small(**{"impact.placement": "given", "bodies.projectile.center": [-100.0, 0.0, 0.0],
              "impact.azimuth_deg": 0.0, "numerics.neighbor_style": "bin"}), 60),
    ("a bystander body 1e6 m away on every axis, bin",
     edited(BASE, {"bodies.far": {"material": "aluminium", "elements": [1, 1, 1],
                                  "center": [1e6, 1e6, 1e6]},
                   "numerics.neighbor_style": "bin"}), 60),
    ("a bystander body 1e6 m away on every axis, auto",
     edited(BASE, {"bodies.far": {"material": "aluminium", "elements": [1, 1, 1],
                                  "center": [1e6, 1e6, 1e6]}}), 60),
    ("projectile 1e5 l0 upstream (gap = 1e5, 2 km)", small(**{"impact.gap": 1e5}), 60),
    ("207 elements to 0.015 s, auto_stop = false",
     small(**{"numerics.duration": 0.015, "numerics.auto_stop": False,
              "output.snapshot_interval": 1.5e-3}), 120),
    ("207 elements to 0.015 s, auto-stop (default)", small(**{"numerics.duration": 0.015}), 120),
    ("impact at 1000 km/s (speed = 1e6, the largest allowed)",
     small(**{"impact.speed": 1e6}), 120),
    ("checkpoint at every thermo step (checkpoint_interval 1e-12)",
     small(**{"output.checkpoint_interval": 1e-12}), 60),
    ("snapshot at every thermo step", small(**{"output.snapshot_interval": 2e-7}), 60),
    ("1000 elements in one line (elements = [1000, 1, 1])",
     small(**{"bodies.target.elements": [1000, 1, 1]}), 60),
    ("8000-element target with neighbor_style = 'nsq'",
     small(**{"bodies.target.elements": [20, 20, 20], "numerics.neighbor_style": "nsq",
              "numerics.duration": 2e-6, "output.snapshot_interval": 2e-6,
              "output.thermo_interval": 2e-7}), 120),
]
for _n, _d, _to in RUNS:
    scene_case(KIND, _n, _d, command="run", timeout=_to,
               ok=lambda ctx, _to=_to: timed_ok(ctx, _to))


@case(KIND, "60 bodies of one element each (generate)")
def _(ctx):
    d = copy.deepcopy(BASE)
    for i in range(60):
        d["bodies"][f"b{i}"] = {"material": "aluminium", "elements": [1, 1, 1],
                                "center": [0.5 + 0.1 * (i % 10), 0.1 * (i // 10) + 0.5, 0.0]}
    scene = ctx.scene(d)
    res = ctx.wf("generate", scene, "--out", ctx.run_dir)
    return simple(ctx, res, ok=timed_ok(ctx, 60))


@case(KIND, "1 M elements (elements = [100, 100, 100], generate)")
def _(ctx):
    scene = ctx.scene(small(**{"bodies.target.elements": [100, 100, 100]}))
    res = ctx.wf("generate", scene, "--out", ctx.run_dir, timeout=90)

    def ok(r):
        c, n = default_ok(ctx)(r)
        return c, f"{n}, {r.wall:.1f} s wall, {du(ctx.run_dir) / 1e6:.0f} MB written"
    return simple(ctx, res, ok=ok)


# refused before anything runs
scene_case(KIND, "6 M elements, above --max-elements",
           small(**{"bodies.target.elements": [200, 200, 150]}), names=["elements", "max-elements"])
scene_case(KIND, "duration = 1e3 s (centuries of steps)", small(**{"numerics.duration": 1e3}),
           names=["duration", "max-steps"])
scene_case(KIND, "thermo_interval = 1e-12 (a line per step of a long run)",
           small(**{"output.thermo_interval": 1e-12, "numerics.duration": 1.0}),
           names=["thermo_interval", "duration"])
scene_case(KIND, "snapshot_interval = 1e-12", small(**{"output.snapshot_interval": 1e-12}),
           names=["snapshot_interval"])
scene_case(KIND, "--max-steps 10 on a 1050-step run", BASE, names=["--max-steps", "steps"],
           extra=("--max-steps", "10"))
scene_case(KIND, "--max-elements 100 on a 207-element scene", BASE,
           names=["--max-elements", "elements"], extra=("--max-elements", "100"))
