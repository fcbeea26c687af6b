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
3. **estimate**: the ensemble means, made non-increasing in Q by isotonic
   regression (pool adjacent violators, weighted by members: a mean that
   rises with energy is noise), and their crossing of 0.5 interpolated
   linearly in ln Q between the two points around it. No shape is assumed:
   the curves of the lattice model range from a line in ln Q (the reference
   block) to a plateau and a step (small spheres, where members either keep
   a half or split it);
4. **interval**: bootstrap bands of the means (each point's members
   resampled; mean +- Student quantile times the bootstrap standard error,
   made non-increasing), inverted: the energies whose band holds 0.5
   (:func:`bootstrap`). It measures the ensembles' scatter, with the mean
   taken as linear in ln Q between the points; where members agree and the
   mean steps between two points (small, little chaotic targets) the two
   energies around the crossing (``fit.bracket_J_kg`` in qstar.json) are
   the resolution of the search.

Everything the search ran is an ordinary sweep in ``DIR`` (members,
tables, figures; resumable: a search started again reruns no finished
member and, from the same results, makes the same choices), plus
``qstar.json`` and ``fig_qstar.png``.
"""
from dataclasses import dataclass
import math

import numpy as np

from rundir.exits import ExitStatus

from . import reproducible as exact

from .errors import SceneError

__all__ = ["QPoint", "estimate", "search", "bootstrap", "run_qstar",
           "TARGET", "CONFIDENCE"]

TARGET = 0.5
CONFIDENCE = 0.95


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


def isotonic(y, w):
    """The non-increasing sequence closest to ``y`` in weighted least squares
    (pool adjacent violators); ``w`` the weights (members per point)."""
    blocks = []                      # [mean, weight, count]
    for yi, wi in zip(y, w):
        blocks.append([float(yi), float(wi), 1])
        while len(blocks) > 1 and blocks[-2][0] < blocks[-1][0]:
            m2, w2, c2 = blocks.pop()
            m1, w1, c1 = blocks.pop()
            blocks.append([(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2, c1 + c2])
    return np.repeat([b[0] for b in blocks], [b[2] for b in blocks])


def _crossing(lnq, f, target):
    """``(ln Q*, k)``: where the non-increasing ``f`` (at ascending ``lnq``)
    crosses ``target``, by linear interpolation between points k and k + 1;
    (NaN, None) if it does not."""
    for k in range(len(f) - 1):
        if f[k] > target >= f[k + 1]:
            t = (f[k] - target) / (f[k] - f[k + 1])
            return lnq[k] + t * (lnq[k + 1] - lnq[k]), k
    return math.nan, None


@dataclass
class Estimate:
    """Q* of a set of points: ``pair`` the indices (into the points) of the
    two it lies between, ``order`` the indices in Q order, ``monotone`` the
    isotonic means in that order."""
    qstar: float
    pair: tuple | None
    order: list
    monotone: np.ndarray


def estimate(points, target=TARGET):
    """Q* from the points (module notes): the isotonic (non-increasing in Q)
    regression of the ensemble means, weighted by members, and its crossing
    of ``target`` interpolated linearly in ln Q."""
    use = [i for i, p in enumerate(points) if len(p.values) and math.isfinite(p.q) and p.q > 0]
    order = sorted(use, key=lambda i: points[i].q)
    if len(order) < 2:
        return Estimate(math.nan, None, order, np.array([]))
    lnq = exact.log(np.array([points[i].q for i in order]))
    mono = isotonic([points[i].mean for i in order], [len(points[i].values) for i in order])
    lq, k = _crossing(lnq, mono, target)
    if k is None:
        return Estimate(math.nan, None, order, mono)
    return Estimate(exact.exp(lq), (order[k], order[k + 1]), order, mono)


def bootstrap(points, target=TARGET, n=2000, seed=0, confidence=CONFIDENCE):
    """``(low, high, used)``: the interval of Q* from bootstrap bands of the
    ensemble means. Each point's members are resampled ``n`` times (their
    deviations from the mean scaled by ``sqrt(k/(k-1))``, so that the
    resampled means spread as the mean does); the band at a point is its
    mean +- the Student quantile for ``k - 1`` degrees of freedom times the
    bootstrap standard error (a percentile band of 4 members is far too
    narrow); the bands, made non-increasing, are inverted: the interval
    runs from where the lower band crosses ``target`` to where the upper
    one does (the energies whose band holds 0.5). ``high`` is inf when the
    upper band stays above ``target`` at every point, ``low`` 0 when the
    lower one is below at the first; ``used``: the resamples (0 without a
    crossing).

    Why bands, not the percentiles of the resampled crossing: those are
    narrower than the estimate's real scatter (the crossing jumps between
    the points the search placed): over 160 noisy synthetic searches of 8
    members they held the threshold in 86 % of them; the bands hold it in
    about 95 % with 4 or 8 members (tests/test_workflow_qstar.py)."""
    from scipy.stats import t as student
    est = estimate(points, target)
    if est.pair is None:
        return math.nan, math.nan, 0
    rng = np.random.default_rng(seed)
    lo_band, hi_band, w = [], [], []
    for i in est.order:
        v = np.asarray(points[i].values, float)
        k = len(v)
        c = v.mean() + (v - v.mean()) * (math.sqrt(k / (k - 1)) if k > 1 else 1.0)
        se = float(c[rng.integers(0, k, size=(n, k))].mean(axis=1).std())
        half = student.ppf((1 + confidence) / 2, k - 1) * se if k > 1 else 0.0
        lo_band.append(v.mean() - half)
        hi_band.append(v.mean() + half)
        w.append(k)
    lnq = exact.log(np.array([points[i].q for i in est.order]))
    lo_band, hi_band = isotonic(lo_band, w), isotonic(hi_band, w)
    a, ka = _crossing(lnq, lo_band, target)
    b, kb = _crossing(lnq, hi_band, target)
    low = exact.exp(a) if ka is not None else (0.0 if lo_band[0] <= target else math.nan)
    high = exact.exp(b) if kb is not None else (math.inf if hi_band[-1] > target else math.nan)
    return low, high, n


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
        x = exact.exp(exact.log(low.x) + t * (exact.log(high.x) - exact.log(low.x)))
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
    return {"name": name, axis: p.x, "Q_J_kg": _finite(p.q), "Q_R_J_kg": qr[0] if qr else None,
            "members": len(rows), "done": n,
            "largest_over_target_mean": _finite(p.mean) if n else None,
            "largest_over_target_se": float(np.std(p.values, ddof=1) / math.sqrt(n)) if n > 1 else None,
            "largest_over_target": [float(v) for v in p.values],
            "largest_fraction": [float(v) for v in lf]}


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def run_qstar(args, base, source, limits, scheduler, base_dir=None):
    """``python -m workflow qstar``: the search over ensembles, qstar.json,
    fig_qstar.png; every rank but the coordinator serves members."""
    from .runner import find_driver, find_mpirun
    from .sweep import Study, execute
    from .sweep.spec import _expand, parse_key
    parse_key(args.axis, "--axis")
    x0 = _axis_value(base, args.axis)
    find_driver()
    find_mpirun()
    spec0 = _expand("Q* search", base, source, [], 1e-6, limits, False, base_dir)
    study = Study(args.out, spec0, "qstar", limits, member_figures=args.figures,
                  figures=not args.no_figures)
    job = _SearchJob(args, x0, base, source, limits, base_dir)
    execute(study, scheduler, force=args.force, job=job)
    return ExitStatus.OK


class _SearchJob:
    """The search as the study's job (:func:`workflow.sweep.execute`): each
    point added to the study as the search asks for it and its members
    run; then the estimates, qstar.json and fig_qstar.png."""

    def __init__(self, args, x0, base, source, limits, base_dir):
        self.args, self.x0 = args, x0
        self.base, self.source, self.limits, self.base_dir = base, source, limits, base_dir
        self.raw = []          # (name, {axis: x}, members) of each point, in order
        self.limit_hit = []    # why a next value of the axis was refused
        self.no_member = None  # the point where no member finished (the search ends there)

    def __call__(self, study, sched):
        from rundir.atomic import atomic_write_json
        from .sweep.figures import write_qstar_figure
        args = self.args

        def evaluate(x):
            return self.evaluate(study, sched, x)
        points, bracketed = search(evaluate, self.x0, args.factor, args.refine, args.max_points)
        rp = self.bracket_reduced(study, evaluate, points, bracketed)
        est, est_r = estimate(points), estimate(rp)
        ci, ci_r = bootstrap(points, n=args.bootstrap), bootstrap(rp, n=args.bootstrap)
        result = self.result(study, points, rp, bracketed, est, est_r, ci, ci_r)
        atomic_write_json(study.out / "qstar.json", result)
        if study.figures:
            write_qstar_figure(study.out / "fig_qstar.png", result, points, rp)
        else:
            (study.out / "fig_qstar.png").unlink(missing_ok=True)
        sched.say(_conclusion(result, est.qstar, ci, est_r.qstar, ci_r, study.out / "qstar.json"))

    def evaluate(self, study, sched, x):
        """Run the ensemble at axis value ``x``: its :class:`QPoint`
        (AxisOutOfRange when the scene refuses the value)."""
        from .sweep import run_members
        from .sweep.spec import _expand
        args = self.args
        name = f"q{len(self.raw):02d}"
        try:
            spec = _expand(study.spec.title, self.base, self.source,
                           self.raw + [(name, {args.axis: x}, args.members)], 1e-6, self.limits,
                           False, self.base_dir)
        except SceneError as exc:
            self.limit_hit.append(str(exc))
            raise AxisOutOfRange(str(exc)) from None
        self.raw.append((name, {args.axis: x}, args.members))
        study.extend(spec)
        members = [m for m in study.spec.members() if m.point == name]
        run_members(study, sched, members)
        rows = [study.rows[m.name] for m in members if m.name in study.rows]
        done = [r for r in rows if r["status"] == "done"]
        q = next((r["Q_J_kg"] for r in rows if r.get("Q_J_kg") is not None), math.nan)
        p = QPoint(x, q, np.array([r["largest_over_target"] for r in done], float), name)
        if not done and self.no_member is None:
            why = next((f"{r['name']} {r['status']}: {' '.join(str(r.get('error') or r.get('limit') or '').split())[:200]}"
                        for r in rows), "no member ran")
            self.no_member = f"{args.axis} = {x:.6g} ({why})"
        sched.say(f"Q* search: {args.axis} = {x:.6g}, Q = {q:.4g} J/kg: largest/target "
                  f"{p.mean:.3f} ({len(done)} of {len(rows)} members)")
        return p

    def reduced(self, study, points):
        """Stewart & Leinhardt's variables: M_lr / M_tot against Q_R."""
        rp = []
        for (name, _, _), p in zip(self.raw, points):
            rows = [r for r in study.rows.values() if r["point"] == name]
            done = [r for r in rows if r["status"] == "done"]
            qr = next((r["Q_R_J_kg"] for r in rows if r.get("Q_R_J_kg") is not None),
                      math.nan)
            rp.append(QPoint(p.x, qr, np.array([r["largest_fraction"] for r in done],
                                               float), name))
        return rp

    def bracket_reduced(self, study, evaluate, points, bracketed):
        """The reduced points (:meth:`reduced`), more energies run (added
        to ``points``) until their means cross 0.5 too."""
        args = self.args
        rp = self.reduced(study, points)
        # M_lr = 0.5 M_tot is a larger remnant than 0.5 M_t: bracket it too
        while bracketed and estimate(rp).pair is None and len(points) < args.max_points:
            if all(p.mean <= TARGET for p in rp if math.isfinite(p.mean)):
                x = min(p.x for p in points) / args.factor
            else:
                x = max(p.x for p in points) * args.factor
            try:
                points.append(evaluate(x))
            except AxisOutOfRange:
                break
            rp = self.reduced(study, points)
        return rp

    def result(self, study, points, rp, bracketed, est, est_r, ci, ci_r):
        """The content of qstar.json: the estimates ``est`` (M_lr / M_t
        against Q) and ``est_r`` (reduced), their intervals ``ci`` and
        ``ci_r`` (:func:`bootstrap`), every point."""
        args, raw = self.args, self.raw
        (low, high, used), (low_r, high_r, used_r) = ci, ci_r
        final = bool(bracketed and math.isfinite(est.qstar))
        result = dict(
            final=final, bracketed=bracketed, axis=args.axis, members_per_point=args.members,
            criterion="M_lr / M_t = 0.5 (largest fragment, half the target mass), "
                      "Q = 0.5 m_p v^2 / M_t",
            criterion_R="M_lr / M_tot = 0.5, Q_R = 0.5 mu v^2 / M_tot (Stewart & Leinhardt)",
            qstar_J_kg=_finite(est.qstar), ci_low_J_kg=_finite(low), ci_high_J_kg=_finite(high),
            qstar_R_J_kg=_finite(est_r.qstar), ci_R_low_J_kg=_finite(low_r),
            ci_R_high_J_kg=_finite(high_r), confidence=CONFIDENCE,
            bootstrap_resamples=args.bootstrap, bootstrap_used=used, bootstrap_used_R=used_r,
            fit=dict(method="isotonic (non-increasing in Q) regression of the ensemble means, "
                            "weighted by members; crossing of 0.5 interpolated linearly in ln Q",
                     **_fit_record(est, points, raw), R=_fit_record(est_r, rp, raw)),
            points=[_point_record(p, raw[i][0], args.axis,
                                  [r for r in study.rows.values() if r["point"] == raw[i][0]])
                    for i, p in enumerate(points)])
        if not final:
            if not bracketed and self.no_member:
                result["reason"] = ("no crossing of 0.5 found: the search ended where no member "
                                    f"finished, at {self.no_member}")
            else:
                result["reason"] = (("no crossing of 0.5 found within --max-points energies"
                                     + (f" (the next value is out of range: {self.limit_hit[-1]})"
                                        if self.limit_hit else ""))
                                    if not bracketed else "the means do not cross 0.5")
        return result


def _fit_record(e, pts, raw):
    """qstar.json's account of the estimate ``e`` of the points ``pts``
    (``raw``: the points as the search ran them, for their names)."""
    return dict(between=[raw[i][0] for i in e.pair] if e.pair else [],
                bracket_J_kg=[_finite(pts[i].q) for i in e.pair] if e.pair else [],
                monotone_mean={raw[i][0]: _finite(m) for i, m in zip(e.order, e.monotone)})


def _conclusion(result, qstar, ci, qr_star, ci_r, path):
    """The line that says what the search found (``path``: qstar.json)."""
    if not result["final"]:
        return f"Q* not found: {result['reason']}; see {path}"
    (low, high, _), (low_r, high_r, _) = ci, ci_r
    rd = (f"Q*_RD = {qr_star:.4g} J/kg ({low_r:.4g} - {high_r:.4g})"
          if math.isfinite(qr_star) else "Q*_RD not found")
    return (f"Q* = {qstar:.4g} J/kg ({100 * CONFIDENCE:.0f} % interval {low:.4g} - "
            f"{high:.4g}); {rd}; {path}")
