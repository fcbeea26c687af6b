"""The catastrophic-disruption threshold Q* (``python -m workflow qstar``).

Q* is the specific impact energy ``Q = 0.5 m_p v^2 / M_t`` at which the
largest fragment holds half the target's mass (``M_lr / M_t = 0.5``).
Stewart & Leinhardt's reduced-mass threshold ``Q*_RD`` is the reduced
specific energy ``Q_R = 0.5 mu v^2 / M_tot`` at which ``M_lr / M_tot =
0.5``; their universal law (2009, 2012) is ``M_lr / M_tot = -0.5 (Q_R /
Q*_RD - 1) + 0.5``.

The search varies one scene key (``impact.speed`` by default; any positive
number on which Q grows) and runs an ensemble of members at each value:

1. **bracketing**: from the scene's own value, multiply (largest fraction
   above 0.5) or divide by ``factor`` until the ensemble mean crosses 0.5;
2. **refinement**: ``refine`` more values inside the bracket, each where
   the straight line through the bracket's two means (in ``ln x``) crosses
   0.5, kept to the middle half of the bracket;
3. **estimate**: a least-squares line ``f = a + b ln Q`` through every
   member's value at the points of the transition (ensemble means between
   0.15 and 0.85; at least one on each side of 0.5): ``Q* = exp((0.5 - a)
   / b)``. Near the threshold the ensembles' noise (a few hundredths)
   exceeds the change of the mean between refinement points, so the line
   uses the whole transition, not the two points around the crossing;
4. **interval**: a bootstrap over members (each point's members resampled
   with replacement, the line fitted again; 2.5 and 97.5 percentiles).

Everything the search ran is an ordinary sweep in ``DIR`` (members,
tables, figures; resumable: a search started again reruns no finished
member and, from the same results, makes the same choices), plus
``qstar.json`` and ``fig_qstar.png``.
"""
from dataclasses import dataclass
import math

import numpy as np

from .errors import ExitStatus, SceneError

__all__ = ["QPoint", "estimate", "search", "bootstrap", "run_qstar", "universal_law",
           "TARGET", "CONFIDENCE"]

TARGET = 0.5
CONFIDENCE = 0.95


def universal_law(q_over_qstar):
    """Stewart & Leinhardt (2009): ``M_lr / M_tot = -0.5 (Q_R/Q*_RD - 1) + 0.5``
    (clipped to [0, 1])."""
    return np.clip(-0.5 * (np.asarray(q_over_qstar, float) - 1.0) + 0.5, 0.0, 1.0)


class AxisOutOfRange(Exception):
    """The next value of the axis is outside what a scene allows."""


@dataclass
class QPoint:
    """One energy of the search: axis value ``x``, specific energy ``q`` and
    the members' values of the largest fraction."""
    x: float
    q: float
    values: np.ndarray
    name: str = ""

    @property
    def mean(self):
        return float(np.mean(self.values)) if len(self.values) else math.nan


#: The transition: points whose ensemble mean lies in this range are fitted.
TRANSITION = (0.15, 0.85)


def _window(points, target):
    """Indices (in Q order) of the points the line is fitted through: those
    whose means lie in TRANSITION, provided the means cross ``target``
    (one above it, one at or below it); None otherwise."""
    order = sorted(range(len(points)), key=lambda i: points[i].q)
    means = [points[i].mean for i in order]
    if not any(means[k] > target >= means[k + 1] for k in range(len(order) - 1)):
        return None
    lo, hi = TRANSITION
    win = [i for i, m in zip(order, means) if lo <= m <= hi]
    above = [i for i in win if points[i].mean > target]
    below = [i for i in win if points[i].mean <= target]
    return win if above and below else None


def _fit(qs, ys, target):
    """``(Q*, a, b)`` of the least-squares line ``y = a + b ln q``; Q* is
    NaN unless the line falls (b < 0)."""
    x = np.log(qs)
    xm = x.mean()
    sxx = float(((x - xm) ** 2).sum())
    if sxx == 0:
        return math.nan, math.nan, math.nan
    b = float(((x - xm) * (ys - ys.mean())).sum()) / sxx
    a = float(ys.mean()) - b * xm
    if not b < 0:
        return math.nan, a, b
    return math.exp((target - a) / b), a, b


def estimate(points, target=TARGET):
    """``(Q*, a, b, window)`` from the points (see the module notes); Q* is
    NaN without a crossing."""
    win = _window(points, target)
    if win is None:
        return math.nan, math.nan, math.nan, None
    qs = np.concatenate([np.full(len(points[i].values), points[i].q) for i in win])
    ys = np.concatenate([np.asarray(points[i].values, float) for i in win])
    qstar, a, b = _fit(qs, ys, target)
    return qstar, a, b, win


def bootstrap(points, window, target=TARGET, n=2000, seed=0, confidence=CONFIDENCE):
    """``(low, high, used)``: the bootstrap interval of Q* with the fit
    window kept, members resampled within each point; ``used`` resamples
    gave a falling line."""
    if window is None:
        return math.nan, math.nan, 0
    rng = np.random.default_rng(seed)
    vals = [np.asarray(points[i].values, float) for i in window]
    qs = np.concatenate([np.full(len(v), points[i].q) for i, v in zip(window, vals)])
    x = np.log(qs)
    xm = x.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    # every resample at once: (n, members) values
    ys = np.concatenate([v[rng.integers(0, len(v), size=(n, len(v)))] for v in vals], axis=1)
    ym = ys.mean(axis=1)
    b = (ys - ym[:, None]) @ dx / sxx
    a = ym - b * xm
    ok = b < 0
    if not ok.any():
        return math.nan, math.nan, 0
    q = np.exp((target - a[ok]) / b[ok])
    tail = 100 * (1 - confidence) / 2
    return float(np.percentile(q, tail)), float(np.percentile(q, 100 - tail)), int(ok.sum())


def search(evaluate, x0, factor=1.5, refine=3, max_points=16, target=TARGET, lo=0.0,
           hi=math.inf):
    """Bracket and refine (module notes). ``evaluate(x)`` runs the ensemble
    at axis value ``x`` and returns its :class:`QPoint` (or raises
    AxisOutOfRange: the bracketing ends there). Returns ``(points,
    bracketed)``."""
    if not factor > 1:
        raise SceneError(f"--factor {factor}: must be > 1")
    points = []

    def run(x):
        p = evaluate(x)
        points.append(p)
        return p

    p = run(x0)
    up = p.mean > target
    bracket = None
    x = x0
    while len(points) < max_points:
        if not math.isfinite(points[-1].mean):
            break
        x = x * factor if up else x / factor
        if not lo < x < hi:
            break
        try:
            q = run(x)
        except AxisOutOfRange:
            break
        if (q.mean <= target) if up else (q.mean > target):
            bracket = (points[-2], q) if up else (q, points[-2])
            break
    if bracket is None:
        return points, False
    low, high = bracket                # low: mean above target, smaller x
    for _ in range(refine):
        if len(points) >= max_points:
            break
        fl, fh = low.mean, high.mean
        t = (fl - target) / (fl - fh) if fl != fh else 0.5
        t = min(0.75, max(0.25, t))
        x = math.exp(math.log(low.x) + t * (math.log(high.x) - math.log(low.x)))
        p = run(x)
        if p.mean > target:
            low = p
        else:
            high = p
    return points, True


# ---------------------------------------------------------------- the command
def _axis_value(base, axis):
    from .sweep.spec import lookup
    v = lookup(base, axis)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v):
        raise SceneError(f"--axis {axis}: the scene's value {v!r} is not a positive number "
                         "to start the search from; give the key a value in the scene or "
                         "with --set")
    return float(v)


def _point_record(p, name, axis, rows):
    lf = [r["largest_fraction"] for r in rows if r["status"] == "done"]
    qr = [r["Q_R_J_kg"] for r in rows if r.get("Q_R_J_kg") is not None]
    n = len(p.values)
    return {"name": name, axis: p.x, "Q_J_kg": p.q, "Q_R_J_kg": qr[0] if qr else None,
            "members": len(rows), "done": n,
            "largest_over_target_mean": p.mean if n else None,
            "largest_over_target_se": float(np.std(p.values, ddof=1) / math.sqrt(n)) if n > 1 else None,
            "largest_over_target": [float(v) for v in p.values],
            "largest_fraction": [float(v) for v in lf]}


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def run_qstar(args, base, source, limits, scheduler):
    """``python -m workflow qstar``: the search over ensembles, qstar.json,
    fig_qstar.png; every rank but the coordinator serves members."""
    from .atomic import atomic_write_json
    from .runner import find_driver, find_mpirun
    from .sweep import Study, execute, run_members
    from .sweep.spec import _expand, parse_key
    from .sweep.figures import write_qstar_figure
    parse_key(args.axis, "--axis")
    x0 = _axis_value(base, args.axis)
    find_driver()
    find_mpirun()
    spec0 = _expand("Q* search", base, source, [], 1e-6, limits, False)
    study = Study(args.out, spec0, "qstar", limits)
    raw = []     # (name, {axis: x}, members)
    result = {}
    limit_hit = []

    def job(study, sched):
        def evaluate(x):
            name = f"q{len(raw):02d}"
            try:
                spec = _expand(study.spec.title, base, source,
                               raw + [(name, {args.axis: x}, args.members)], 1e-6, limits, False)
            except SceneError as exc:
                limit_hit.append(str(exc))
                raise AxisOutOfRange(str(exc)) from None
            raw.append((name, {args.axis: x}, args.members))
            study.extend(spec)
            members = [m for m in study.spec.members() if m.point == name]
            run_members(study, sched, members)
            rows = [study.rows[m.name] for m in members if m.name in study.rows]
            done = [r for r in rows if r["status"] == "done"]
            q = next((r["Q_J_kg"] for r in rows if r.get("Q_J_kg") is not None), math.nan)
            p = QPoint(x, q, np.array([r["largest_over_target"] for r in done], float), name)
            sched.say(f"Q* search: {args.axis} = {x:.6g}, Q = {q:.4g} J/kg: largest/target "
                      f"{p.mean:.3f} ({len(done)} of {len(rows)} members)")
            return p
        points, bracketed = search(evaluate, x0, args.factor, args.refine, args.max_points)
        qstar, a, b, win = estimate(points)
        low, high, used = bootstrap(points, win, n=args.bootstrap)

        def reduced():
            """Stewart & Leinhardt's variables: M_lr / M_tot against Q_R."""
            rp = []
            for (name, _, _), p in zip(raw, points):
                rows = [r for r in study.rows.values() if r["point"] == name]
                done = [r for r in rows if r["status"] == "done"]
                qr = next((r["Q_R_J_kg"] for r in rows if r.get("Q_R_J_kg") is not None),
                          math.nan)
                rp.append(QPoint(p.x, qr, np.array([r["largest_fraction"] for r in done],
                                                   float), name))
            return rp
        rp = reduced()
        # M_lr = 0.5 M_tot is a larger remnant than 0.5 M_t: bracket it too
        while bracketed and estimate(rp)[3] is None and len(points) < args.max_points:
            if all(p.mean <= TARGET for p in rp if math.isfinite(p.mean)):
                x = min(p.x for p in points) / args.factor
            else:
                x = max(p.x for p in points) * args.factor
            try:
                points.append(evaluate(x))
            except AxisOutOfRange:
                break
            rp = reduced()
        qr_star, ar, br, win_r = estimate(rp)
        low_r, high_r, used_r = bootstrap(rp, win_r, n=args.bootstrap)
        final = bool(bracketed and math.isfinite(qstar))
        result.update(
            final=final, bracketed=bracketed, axis=args.axis, members_per_point=args.members,
            criterion="M_lr / M_t = 0.5 (largest fragment, half the target mass), "
                      "Q = 0.5 m_p v^2 / M_t",
            criterion_R="M_lr / M_tot = 0.5, Q_R = 0.5 mu v^2 / M_tot (Stewart & Leinhardt)",
            qstar_J_kg=_finite(qstar), ci_low_J_kg=_finite(low), ci_high_J_kg=_finite(high),
            qstar_R_J_kg=_finite(qr_star), ci_R_low_J_kg=_finite(low_r),
            ci_R_high_J_kg=_finite(high_r), confidence=CONFIDENCE,
            bootstrap_resamples=args.bootstrap, bootstrap_used=used, bootstrap_used_R=used_r,
            fit=dict(form="largest/target = a + b ln Q", a=_finite(a), b=_finite(b),
                     points=[raw[i][0] for i in win] if win else [],
                     a_R=_finite(ar), b_R=_finite(br),
                     points_R=[raw[i][0] for i in win_r] if win_r else []),
            points=[_point_record(p, raw[i][0], args.axis,
                                  [r for r in study.rows.values() if r["point"] == raw[i][0]])
                    for i, p in enumerate(points)])
        if not final:
            result["reason"] = (("no crossing of 0.5 found within --max-points energies"
                                 + (f" (the next value is out of range: {limit_hit[-1]})"
                                    if limit_hit else ""))
                                if not bracketed else "the fitted line does not fall")
        atomic_write_json(study.out / "qstar.json", result)
        write_qstar_figure(study.out / "fig_qstar.png", result, points, rp)
        if final:
            rd = (f"Q*_RD = {qr_star:.4g} J/kg ({low_r:.4g} - {high_r:.4g})"
                  if math.isfinite(qr_star) else "Q*_RD not found")
            sched.say(f"Q* = {qstar:.4g} J/kg ({100 * CONFIDENCE:.0f} % interval {low:.4g} - "
                      f"{high:.4g}); {rd}; {study.out / 'qstar.json'}")
        else:
            sched.say(f"Q* not found: {result['reason']}; see {study.out / 'qstar.json'}")

    execute(study, scheduler, force=args.force, job=job)
    return ExitStatus.OK
