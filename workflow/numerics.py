"""Time step, run length, output intervals and neighbour settings.

Provisional rule (issue 5's benchmarks will refine the factors; each is a key
of the scene's ``[numerics]`` table):

* spring: ``dt <= T_spring / steps_per_spring_period`` with
  ``T_spring = 2 pi sqrt(m_red / k)``, ``m_red = m/2`` (like elements);
* contact: with ``contact_method = "spring"`` (``pair_style
  hardcore/inelastic``) ``dt <= contact_w0_dt / w0`` with ``w0 = vmax /
  (overlap d)``, ``d = r0_i + r0_j``, ``vmax = vmax_safety * v_ref`` where
  ``v_ref`` is the impact's relative speed (without ``[impact]``: twice the
  fastest element's speed, at least a tenth of the slowest sound speed);
  with ``contact_method = "impulse"`` (``pair_style hardcore/impulse``,
  perfectly hard cores whose collisions are resolved exactly within a
  step) ``dt <= impulse_move_fraction * d_min / vmax``: a pair approaching
  at ``vmax`` closes by at most that fraction of its contact distance per
  step (docs/decisions.md 5.2.34);
* motion: the fastest element moves less than ``max_move_fraction * l0``
  per step;
* damping: ``dt <= damping_dt_fraction * tau_min`` (the explicit dashpot
  along a bond multiplies the relative velocity by ``1 - 2 dt/tau`` per step:
  unstable beyond ``dt = tau``, decay rate off by about ``dt/tau``); no limit
  when no material is damped (``tau = 0``).

``dt`` is the smallest of the four, then shortened so that the run length
is a whole number of snapshot intervals (the last step is in the dumps) and
the snapshot interval a whole number of thermo intervals. A user ``dt``
replaces the rule; it is an error if ``w0 dt > 0.5`` (the pair style refuses
it) and a warning if ``w0 dt > warn_w0_dt``, ``dt > T_spring /
warn_steps_per_period`` or the fastest element moves more than
``warn_move_fraction * l0`` per step.

Run-time checks (``fix halt`` in inputs/impact.in, every thermo interval,
i.e. only on the steps that compute energies anyway): the fastest element
moving more than ``halt_move_fraction * l0`` in one step, the total energy
above its initial value by more than ``energy_tolerance`` of it, or NaN
energy stop the run with a message naming the limit and a stable time step
(the fastest element's speed ``v`` needs ``dt <= stable_step_length / v``,
``stable_step_length = min(max_move_fraction l0, halt_move_fraction l0, contact_w0_dt overlap d_min
/ vmax_safety)``). Auto-stop (``auto_stop``): the run ends on the first
thermo step at which no bond has broken and no energetic contact has been
seen for ``settle_time``: at every thermo step no single pair within
contact range holds more than ``settle_contact_energy`` times the energy of
breaking one bond, ``0.5 k (lbar - l0)^2``, counting the elastic energy of
its overlap and its approach energy ``0.5 m_red v_n^2`` if it closes. A
per-pair test: a sum over pairs grows with the number of contacts in a
vibrating remnant and never settles a large one. The settle time is
``settle_time`` or by default ``settle_transits`` times the longest sound transit
``max(N) l0 / vs`` of a body). Resting and slow contacts between fragments
persist to the end of the reference case, so "no contact at all"
(``settle_contact_energy = 0``) would never stop it (docs/benchmarks.md).

Snapshots: every ``snapshot_interval`` when the scene asks for it, else only
the first and the last step (the analysis needs those two).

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
from types import SimpleNamespace

from scipy.spatial import cKDTree


from . import reproducible as exact
from .contact import contact_method
from .errors import SceneError, bad
from .limits import DEFAULT_LIMITS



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
    check_every: int = 1
    checkpoint_every: int = 0
    checkpoint_wall_s: float = 0.0
    halt_move_fraction: float = 0.1
    stable_step_length: float = 0.0
    l0_min: float = 0.0
    energy_tolerance: float = 0.02
    auto_stop: bool = True
    settle_time: float = 0.0
    settle_samples: int = 1
    settle_epair: float = 0.0
    energy_floor: float = 0.0
    contact_method: str = "spring"
    substeps: int = 1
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
    """Contact parameters per atom-type pair (i <= j): d = r0_i + r0_j, and
    eta = mean of the two materials' restitution (decision for unlike
    materials; for like materials it is that material's eta)."""
    from .assemble import atom_types
    types = atom_types(placed)
    out = {}
    for a in types:
        for b in types:
            if a.index <= b.index:
                out[(a.index, b.index)] = dict(
                    d=a.material.r0 + b.material.r0,
                    eta=0.5 * (a.material.eta + b.material.eta))
    return out


#: The fcc lattice's fastest mode is 2 omega_pair (omega_pair^2 = 2k/m,
#: the isolated pair), the sc lattice's sqrt(2) omega_pair: an fcc body's
#: spring limit is shortened by sqrt(2) so that both lattices resolve their
#: fastest mode with the same number of steps (docs/decisions.md 5.2.26).
FASTEST_MODE_FACTOR = {"sc": 1.0, "fcc": math.sqrt(2.0)}


def spring_periods(placed):
    """The spring period that limits the step, per bond type (or material):
    ``2 pi sqrt(m_red/k)`` of the pair, ``m_red`` from the masses the bond
    joins (``m/2`` inside a material), over the lattice's
    :data:`FASTEST_MODE_FACTOR`. Returns ``{label: (period, text)}``."""
    out = {}
    for b in placed:
        for m in b.materials:
            if m.name in out:
                continue
            t = 2 * math.pi * math.sqrt(0.5 * m.m / m.k)
            text = f"2 pi sqrt({0.5 * m.m:.6g}/{m.k:.6g}) = {t:.6g} s"
            factor = FASTEST_MODE_FACTOR[m.lattice]
            if factor != 1.0:
                t /= factor
                text += f", / sqrt(2) on the fcc lattice = {t:.6g} s"
            out[m.name] = (t, text)
        by_name = {p.material.name: p.material for p in b.parts}
        for bt in b.bond_table:
            if bt.kind != "interface":
                continue
            ma, mb = by_name[bt.materials[0]], by_name[bt.materials[1]]
            m_red = ma.m * mb.m / (ma.m + mb.m)
            t = 2 * math.pi * math.sqrt(m_red / bt.coeffs[0]) / FASTEST_MODE_FACTOR[b.lattice]
            out[f"{b.name}: {ma.name}/{mb.name}"] = (
                t, f"2 pi sqrt({m_red:.6g}/{bt.coeffs[0]:.6g})"
                   + (" / sqrt(2)" if b.lattice == "fcc" else "") + f" = {t:.6g} s")
    return out


def _derived(what, value, cause):
    """A derived value that must be a positive finite number; else a
    SceneError naming what it was derived from."""
    if not (math.isfinite(value) and value > 0):
        raise SceneError(f"{what} = {value!r} is not a positive finite number: "
                         f"{cause} are out of range")
    return value


def time_to_reach(scene, placed):
    """A lower bound of the time before the projectile first touches the
    target (their closest elements' distance less the contact distance, at
    the impact speed); None without an impact."""
    imp = scene.impact
    if imp is None:
        return None
    by_name = {b.name: b for b in placed}
    proj, targ = by_name[imp.projectile], by_name[imp.target]
    gap = float(cKDTree(targ.positions).query(proj.positions, k=1)[0].min())
    gap -= proj.material.r0 + targ.material.r0
    return max(gap, 0.0) / imp.speed


def choose_numerics(scene, placed, snap, size_limits=DEFAULT_LIMITS):
    """The :class:`Numerics` of a scene (placed bodies, COM-frame snapshot),
    in stages: the limits of the time step (:func:`_limits`), the step and
    its checks (:func:`_time_step`), the run's steps and outputs
    (:func:`_outputs`), the lists and checks (:func:`_lists`) and auto-stop
    (:func:`_settling`). Each stage appends the derivation lines it stands
    for to ``steps`` (derivation.txt) and its warnings to ``warnings``."""
    nm = scene.numerics
    steps, warnings = [], []
    lim = _limits(scene, placed, snap, steps)
    dt0 = _time_step(nm, lim, steps, warnings)
    run = _outputs(scene, placed, nm, dt0, lim.dt_rule, size_limits, steps, warnings)
    lists = _lists(nm, lim, run, steps)
    settle = _settling(nm, placed, snap, lim, run, steps, warnings)
    style = nm.neighbor_style
    if style == "auto":
        style = "nsq" if snap.N <= nm.nsq_max_atoms else "bin"
    steps.append(f"neighbor {style} ({snap.N} elements; nsq up to {nm.nsq_max_atoms})")
    substeps = lim.method.substeps(nm, run.dt, lim.w0)
    if lim.method.subcycled:
        steps.append(f"contact substeps = ceil(dt w0 / contact_w0_dt) = ceil({run.dt:.6g} * "
                     f"{lim.w0:.6g} / {nm.contact_w0_dt:g}) = {substeps} (substep "
                     f"{run.dt / substeps:.6g} s, fix nve/subcycle)")
    return Numerics(dt=run.dt, nsteps=run.nsteps, duration=run.duration,
                    thermo_every=run.thermo_every, snapshot_every=run.snapshot_every,
                    skin=lists.skin, neighbor_style=style, comm_cutoff=lists.comm, vmax=lim.vmax,
                    overlap=nm.contact_overlap, v_ref=lim.v_ref, v_fast=lim.v_fast,
                    w0_max=lim.w0, t_spring_min=lim.t_min, dt_rule=lim.dt_rule,
                    dt_limits=lim.limits, pair=lim.pair, user_dt=nm.dt is not None,
                    check_every=run.thermo_every, checkpoint_every=run.checkpoint_every,
                    checkpoint_wall_s=run.checkpoint_wall_s,
                    halt_move_fraction=nm.halt_move_fraction,
                    stable_step_length=lists.stable_len, l0_min=lim.l0_min,
                    energy_tolerance=nm.energy_tolerance, auto_stop=nm.auto_stop,
                    settle_time=settle.time, settle_samples=settle.samples,
                    settle_epair=settle.epair, energy_floor=settle.energy_floor,
                    contact_method=nm.contact_method, substeps=substeps, warnings=warnings,
                    steps=steps)


def _limits(scene, placed, snap, steps):
    """The time step's limits by spring, contact, motion and damping, and
    the rule's step (their smallest)."""
    nm = scene.numerics
    method = contact_method(nm.contact_method)
    mats = {m.name: m for b in placed for m in b.materials}
    periods = spring_periods(placed)
    t_spring = {n: t for n, (t, _) in periods.items()}
    for n, (t, text) in periods.items():
        if n in mats:
            steps.append(f"T_spring({n}) = 2 pi sqrt(m_red/k), m_red = m/2: {text}")
        else:
            steps.append(f"T_spring(interface {n}) = 2 pi sqrt(m_red/k): {text}")
    for n, t in t_spring.items():
        _derived(f"T_spring({n})", t, f"the mass and spring constant of materials.{n}"
                 if n in mats else f"the masses and interface spring of {n}")
    t_min = min(t_spring.values())
    speeds = exact.row_norms(snap.velocities)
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
                     f"{p['eta']:g}, {method.pair_text(nm, vmax, p)}")
    w0 = max(p["w0"] for p in pair.values())
    l0_min = min(m.l0 for m in mats.values())
    d_min = min(p["d"] for p in pair.values())
    limits = {
        "spring": t_min / nm.steps_per_spring_period,
        "contact": method.dt_limit(nm, vmax, w0, d_min),
        "motion": (nm.max_move_fraction * l0_min / v_fast) if v_fast > 0 else math.inf,
    }
    taus = [m.tau for m in mats.values() if m.tau > 0]
    limits["damping"] = nm.damping_dt_fraction * min(taus) if taus else math.inf
    steps.append(f"dt limits: spring T/{nm.steps_per_spring_period:g} = "
                 f"{limits['spring']:.6g} s; {method.limit_text(nm, vmax, d_min)} = "
                 f"{limits['contact']:.6g} s; motion {nm.max_move_fraction:g} l0/"
                 f"v_fast ({v_fast:.6g} m/s) = {limits['motion']:.6g} s; damping "
                 f"{nm.damping_dt_fraction:g} tau_min = {limits['damping']:.6g} s")
    dt_rule = _derived("the time step of the rule", min(limits.values()),
                       "the materials' parameters or [numerics] factors")
    return SimpleNamespace(method=method, mats=mats, t_min=t_min, v_fast=v_fast, v_ref=v_ref,
                           vmax=vmax, pair=pair, w0=w0, l0_min=l0_min, d_min=d_min,
                           limits=limits, taus=taus, dt_rule=dt_rule)


def _time_step(nm, lim, steps, warnings):
    """The rule's step, or the user's with its checks."""
    if nm.dt is None:
        return lim.dt_rule
    dt0 = nm.dt
    warnings += lim.method.check_user_dt(nm, dt0, lim.vmax, lim.w0, lim.d_min, lim.dt_rule)
    if dt0 > lim.t_min / nm.warn_steps_per_period:
        warnings.append(f"numerics.dt = {dt0:g}: fewer than "
                        f"{nm.warn_steps_per_period:g} steps per spring period "
                        f"({lim.t_min:.4g} s)")
    if lim.taus and dt0 > min(lim.taus):
        warnings.append(f"numerics.dt = {dt0:g}: longer than the damping time "
                        f"tau = {min(lim.taus):.4g} s, the dashpots are unstable")
    if lim.v_fast * dt0 > nm.warn_move_fraction * lim.l0_min:
        warnings.append(f"numerics.dt = {dt0:g}: the fastest element moves "
                        f"{lim.v_fast * dt0 / lim.l0_min:.3g} l0 per step (> "
                        f"{nm.warn_move_fraction:g})")
    steps.append(f"dt = {dt0:g} s given by the user (rule: {lim.dt_rule:.6g} s)")
    return dt0


def _outputs(scene, placed, nm, dt0, dt_rule, size_limits, steps, warnings):
    """The run's steps and its output intervals (whole multiples: the last
    step is a snapshot, snapshots and checkpoints fall on thermo steps),
    within the limits of ``size_limits``."""
    out = scene.output
    if nm.duration / dt0 > size_limits.max_steps:
        raise bad("numerics.duration", nm.duration,
                  f"needs {nm.duration / dt0:.3g} steps of {dt0:.3g} s; at most "
                  f"{size_limits.max_steps:,} (raise with --max-steps)")
    for key, iv in (("thermo_interval", out.thermo_interval),
                    ("snapshot_interval", out.snapshot_interval),
                    ("checkpoint_interval", out.checkpoint_interval)):
        if iv is not None and iv > nm.duration:
            raise bad(f"output.{key}", iv, f"must be at most numerics.duration = {nm.duration:g} s")
    for key, iv, most in (("thermo_interval", out.thermo_interval, size_limits.max_thermo_lines),
                          ("snapshot_interval", out.snapshot_interval, size_limits.max_snapshots)):
        if iv is not None and nm.duration / max(iv, dt0) > most:
            raise bad(f"output.{key}", iv, f"gives {nm.duration / max(iv, dt0):.3g} "
                      f"outputs in numerics.duration; at most {most:,}")
    thermo_iv = out.thermo_interval or nm.duration / 1000
    thermo_every = max(1, math.floor(thermo_iv / dt0 * (1 + 1e-9)))
    if out.snapshot_interval:
        snapshot_every = max(1, round(out.snapshot_interval / (dt0 * thermo_every))) * thermo_every
        nsteps = math.ceil(nm.duration / (dt0 * snapshot_every) * (1 - 1e-12)) * snapshot_every
    else:   # snapshots only when asked: the first and the last step
        nsteps = math.ceil(nm.duration / (dt0 * thermo_every) * (1 - 1e-12)) * thermo_every
        snapshot_every = nsteps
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
    ck_iv = out.checkpoint_interval if out.checkpoint_interval is not None else duration / 10
    if ck_iv > 0:    # on thermo steps, where a resumed run picks up its outputs
        checkpoint_every = max(1, round(ck_iv / (dt * thermo_every))) * thermo_every
        wall = out.checkpoint_wall_time
        steps.append(f"checkpoints every {checkpoint_every} steps ({checkpoint_every * dt:.4g} s)"
                     + (f", and sooner, on a thermo step, once a run has gone {wall:g} s of wall "
                        "time past its last (the first after two thermo intervals, to measure "
                        "the step rate)" if wall > 0 else ""))
    else:
        checkpoint_every, wall = 0, 0.0
        steps.append("no checkpoints (output.checkpoint_interval = 0)")
    reach = time_to_reach(scene, placed)
    if reach is not None and reach > duration:
        warnings.append(f"numerics.duration = {duration:.4g} s: the projectile cannot "
                        f"reach the target in that time (it needs at least {reach:.4g} s "
                        f"at impact.speed = {scene.impact.speed:g} m/s)")
    return SimpleNamespace(dt=dt, nsteps=nsteps, duration=duration, thermo_every=thermo_every,
                           snapshot_every=snapshot_every, checkpoint_every=checkpoint_every,
                           checkpoint_wall_s=wall)


def _lists(nm, lim, run, steps):
    """Neighbour skin, ghost cut-off, and the step length the checks call stable."""
    skin = max(nm.skin_over_l0 * lim.l0_min, 4 * lim.vmax * run.dt)
    lbar_max = max(m.lbar for m in lim.mats.values())
    d_max = max(p["d"] for p in lim.pair.values())
    l0_max = max(m.l0 for m in lim.mats.values())
    comm = max(lbar_max * (1 + nm.comm_margin), d_max, 1.5 * l0_max) + skin
    steps.append(f"skin = max({nm.skin_over_l0:g} l0, 4 vmax dt) = {skin:.6g} m; "
                 f"comm cutoff = max(lbar_max (1 + {nm.comm_margin:g}), d_max, "
                 f"1.5 l0_max) + skin = {comm:.6g} m")
    # the step suggested by a stop message must itself pass the move check
    contact_len = lim.method.stable_length(nm, lim.d_min)
    stable_len = min(nm.max_move_fraction * lim.l0_min, nm.halt_move_fraction * lim.l0_min, contact_len)
    steps.append(f"checks every {run.thermo_every} steps: halt if an element moves more than "
                 f"{nm.halt_move_fraction:g} l0 per step, if the total energy rises "
                 f"above its initial value by {nm.energy_tolerance:g} of it, or on NaN;"
                 f" stable dt for speed v: {stable_len:.6g} m / v")
    return SimpleNamespace(skin=skin, comm=comm, stable_len=stable_len)


def _settling(nm, placed, snap, lim, run, steps, warnings):
    """Auto-stop's window and thresholds, and the energy check's floor."""
    thermo_every, dt = run.thermo_every, run.dt
    if nm.settle_time is not None:
        settle = nm.settle_time
        steps.append(f"settle time {settle:.6g} s (given)")
    else:
        transit = max(b.extent / b.material.vs for b in placed)
        settle = nm.settle_transits * transit
        steps.append(f"settle time = {nm.settle_transits:g} * longest transit extent/vs"
                     f" ({transit:.6g} s) = {settle:.6g} s")
    # a window of one thermo step would settle at the first quiet step after contact
    settle_samples = max(3, math.ceil(settle / (thermo_every * dt) * (1 - 1e-9)) + 1)
    transit_min = min(b.extent / b.material.vs for b in placed)
    if nm.auto_stop and settle < transit_min:
        warnings.append(f"auto-stop: the settle time {settle:.4g} s is shorter than a sound "
                        f"transit of the smallest body ({transit_min:.4g} s); the run may end "
                        "before the fragment catalog is settled")
    e_break = min(0.5 * m.k * exact.square(m.lbar - m.l0) for m in lim.mats.values())
    # energy check relative to max(|E0|, energy_floor): a body at rest has
    # E0 of round-off size, which round-off alone would "exceed"
    energy_floor = 1e-6 * snap.N * e_break
    settle_epair = nm.settle_contact_energy * e_break
    if nm.auto_stop:
        steps.append(f"auto-stop: end once no bond broke and no pair within contact range "
                     f"held more than {nm.settle_contact_energy:g} * E_break = "
                     f"{settle_epair:.6g} J (elastic plus approach energy; E_break = "
                     f"min 0.5 k (lbar - l0)^2 = {e_break:.6g} J) at {settle_samples} thermo "
                     f"steps in a row ({(settle_samples - 1) * thermo_every * dt:.6g} s)")
    else:
        steps.append("auto-stop off: the run lasts the whole duration")
    return SimpleNamespace(time=settle, samples=settle_samples, epair=settle_epair,
                           energy_floor=energy_floor)
