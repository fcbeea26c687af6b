"""Time step, run length, output intervals and neighbour settings.

Provisional rule (issue 5's benchmarks will refine the factors; each is a key
of the scene's ``[numerics]`` table):

* spring: ``dt <= T_spring / steps_per_spring_period`` with
  ``T_spring = 2 pi sqrt(m_red / k)``, ``m_red = m/2`` (like elements);
* contact: ``dt <= contact_w0_dt / w0`` with ``w0 = vmax / (overlap d)``,
  ``d = r0_i + r0_j``, ``vmax = vmax_safety * v_ref`` where ``v_ref`` is the
  impact's relative speed (without ``[impact]``: twice the fastest element's
  speed, at least a tenth of the slowest sound speed);
* motion: the fastest element moves less than ``max_move_fraction * l0``
  per step.

``dt`` is the smallest of the three, then shortened so that the run length
is a whole number of snapshot intervals (the last step is in the dumps) and
the snapshot interval a whole number of thermo intervals. A user ``dt``
replaces the rule; it is an error if ``w0 dt > 0.5`` (the pair style refuses
it) and a warning if ``w0 dt > warn_w0_dt``, ``dt > T_spring /
warn_steps_per_period`` or the fastest element moves more than
``warn_move_fraction * l0`` per step.

Neighbours: ``neighbor SKIN bin`` with ``SKIN = max(skin_over_l0 * l0,
4 vmax dt)`` (lists are checked every step and rebuilt when an element moved
SKIN/2, so an element moving up to vmax dt per step is never missed), and a ghost cut-off
``max(lbar_max (1 + comm_margin), d_max, 1.5 l0_max) + SKIN`` so that every
bond up to its breakup length and every contact is seen across ranks (the
1.5 l0 term is LAMMPS's own bond-length heuristic for newton_bond on; below it
LAMMPS warns at every re-neighbouring and then suppresses all warnings). Neighbour lists are
built by ``nsq`` for systems of at most ``nsq_max_atoms`` elements (the
shrink-wrapped box grows to metres as fragments fly apart, and binning a
nearly empty box that size costs memory), else by ``bin``.
"""
from dataclasses import dataclass, field, asdict
import math

import numpy as np

from .errors import bad

W0_DT_MAX = 0.5   # hardcore/inelastic stops with an error above this


@dataclass
class Numerics:
    dt: float
    nsteps: int
    duration: float
    thermo_every: int
    snapshot_every: int
    skin: float
    neighbor_style: str
    comm_cutoff: float
    vmax: float
    overlap: float
    v_ref: float
    v_fast: float
    w0_max: float
    t_spring_min: float
    dt_rule: float
    dt_limits: dict
    pair: dict
    user_dt: bool
    warnings: list = field(default_factory=list)
    steps: list = field(default_factory=list)

    def as_dict(self):
        d = asdict(self)
        d["pair"] = {f"{i} {j}": v for (i, j), v in self.pair.items()}
        d.pop("steps")
        d["dt_limits"] = {k: (v if math.isfinite(v) else None)
                          for k, v in self.dt_limits.items()}
        return d


def contact_pairs(placed):
    """Contact parameters per type pair (i <= j): d = r0_i + r0_j, and
    eta = mean of the two materials' restitution (decision for unlike
    materials; for like materials it is that material's eta)."""
    out = {}
    for a in placed:
        for b in placed:
            if a.index <= b.index:
                out[(a.index, b.index)] = dict(
                    d=a.material.r0 + b.material.r0,
                    eta=0.5 * (a.material.eta + b.material.eta))
    return out


def choose_numerics(scene, placed, snap):
    """The :class:`Numerics` of a scene (placed bodies, COM-frame snapshot)."""
    nm, out = scene.numerics, scene.output
    mats = {b.material.name: b.material for b in placed}
    steps = []
    t_spring = {n: 2 * math.pi * math.sqrt(0.5 * m.m / m.k) for n, m in mats.items()}
    for n, t in t_spring.items():
        steps.append(f"T_spring({n}) = 2 pi sqrt(m_red/k), m_red = m/2: "
                     f"2 pi sqrt({0.5 * mats[n].m:.6g}/{mats[n].k:.6g}) = {t:.6g} s")
    t_min = min(t_spring.values())
    speeds = np.linalg.norm(snap.velocities, axis=1)
    v_fast = float(speeds.max()) if snap.N else 0.0
    if scene.impact is not None:
        v_ref = scene.impact.speed
        steps.append(f"v_ref = impact speed = {v_ref:g} m/s")
    else:
        floor = 0.1 * min(m.vs for m in mats.values())
        v_ref = max(2 * v_fast, floor)
        steps.append(f"v_ref = max(2 * fastest speed, 0.1 vs_min) = {v_ref:g} m/s")
    vmax = nm.vmax_safety * v_ref
    steps.append(f"vmax = vmax_safety * v_ref = {nm.vmax_safety:g} * {v_ref:g} = {vmax:g} m/s")
    pair = contact_pairs(placed)
    for (i, j), p in pair.items():
        p["w0"] = vmax / (nm.contact_overlap * p["d"])
        steps.append(f"pair {i} {j}: d = r0_i + r0_j = {p['d']:.6g} m, eta = "
                     f"{p['eta']:g}, w0 = vmax/(overlap d) = {vmax:g}/"
                     f"({nm.contact_overlap:g} * {p['d']:.6g}) = {p['w0']:.6g} 1/s")
    w0 = max(p["w0"] for p in pair.values())
    l0_min = min(m.l0 for m in mats.values())
    limits = {
        "spring": t_min / nm.steps_per_spring_period,
        "contact": nm.contact_w0_dt / w0,
        "motion": (nm.max_move_fraction * l0_min / v_fast) if v_fast > 0 else math.inf,
    }
    steps.append(f"dt limits: spring T/{nm.steps_per_spring_period:g} = "
                 f"{limits['spring']:.6g} s; contact {nm.contact_w0_dt:g}/w0 = "
                 f"{limits['contact']:.6g} s; motion {nm.max_move_fraction:g} l0/"
                 f"v_fast ({v_fast:.6g} m/s) = {limits['motion']:.6g} s")
    dt_rule = min(limits.values())
    warnings = []
    if nm.dt is not None:
        dt0 = nm.dt
        if w0 * dt0 > W0_DT_MAX:
            raise bad("numerics.dt", dt0, f"too large: w0 dt = {w0 * dt0:.3g} > "
                      f"{W0_DT_MAX} (contact unstable); the rule gives {dt_rule:.4g} s,"
                      f" allowed dt <= {W0_DT_MAX / w0:.4g} s")
        if w0 * dt0 > nm.warn_w0_dt:
            warnings.append(f"numerics.dt = {dt0:g}: w0 dt = {w0 * dt0:.3g} > "
                            f"{nm.warn_w0_dt:g}, contacts poorly resolved")
        if dt0 > t_min / nm.warn_steps_per_period:
            warnings.append(f"numerics.dt = {dt0:g}: fewer than "
                            f"{nm.warn_steps_per_period:g} steps per spring period "
                            f"({t_min:.4g} s)")
        if v_fast * dt0 > nm.warn_move_fraction * l0_min:
            warnings.append(f"numerics.dt = {dt0:g}: the fastest element moves "
                            f"{v_fast * dt0 / l0_min:.3g} l0 per step (> "
                            f"{nm.warn_move_fraction:g})")
        steps.append(f"dt = {dt0:g} s given by the user (rule: {dt_rule:.6g} s)")
    else:
        dt0 = dt_rule
    thermo_iv = out.thermo_interval or nm.duration / 1000
    snap_iv = out.snapshot_interval or nm.duration / 20
    thermo_every = max(1, math.floor(thermo_iv / dt0 * (1 + 1e-9)))
    snapshot_every = max(1, round(snap_iv / (dt0 * thermo_every))) * thermo_every
    nsteps = math.ceil(nm.duration / (dt0 * snapshot_every) * (1 - 1e-12)) * snapshot_every
    if nm.dt is None:
        dt = nm.duration / nsteps
        duration = nm.duration
        steps.append(f"dt = duration / nsteps = {nm.duration:g} / {nsteps} = {dt:.6g} s"
                     f" (<= rule {dt_rule:.6g} s)")
    else:
        dt, duration = dt0, nsteps * dt0
        steps.append(f"nsteps = {nsteps}, simulated time {duration:.6g} s")
    steps.append(f"thermo every {thermo_every} steps ({thermo_every * dt:.4g} s), "
                 f"snapshots every {snapshot_every} steps ({snapshot_every * dt:.4g} s)")
    skin = max(nm.skin_over_l0 * l0_min, 4 * vmax * dt)
    lbar_max = max(m.lbar for m in mats.values())
    d_max = max(p["d"] for p in pair.values())
    l0_max = max(m.l0 for m in mats.values())
    comm = max(lbar_max * (1 + nm.comm_margin), d_max, 1.5 * l0_max) + skin
    steps.append(f"skin = max({nm.skin_over_l0:g} l0, 4 vmax dt) = {skin:.6g} m; "
                 f"comm cutoff = max(lbar_max (1 + {nm.comm_margin:g}), d_max, "
                 f"1.5 l0_max) + skin = {comm:.6g} m")
    style = nm.neighbor_style
    if style == "auto":
        style = "nsq" if snap.N <= nm.nsq_max_atoms else "bin"
    steps.append(f"neighbor {style} ({snap.N} elements; nsq up to {nm.nsq_max_atoms})")
    return Numerics(dt=dt, nsteps=nsteps, duration=duration,
                    thermo_every=thermo_every, snapshot_every=snapshot_every,
                    skin=skin, neighbor_style=style, comm_cutoff=comm, vmax=vmax,
                    overlap=nm.contact_overlap, v_ref=v_ref, v_fast=v_fast,
                    w0_max=w0, t_spring_min=t_min, dt_rule=dt_rule,
                    dt_limits=limits, pair=pair, user_dt=nm.dt is not None,
                    warnings=warnings, steps=steps)
