"""The Q* search on synthetic largest-fraction functions with a known
threshold: bracketing from either side, refinement, the line fit and the
bootstrap interval; the universal law of Stewart & Leinhardt."""
import math

import numpy as np
import pytest

from workflow.laws import universal_law
from workflow.qstar import QPoint, bootstrap, estimate, isotonic, search

QSTAR = 1000.0      # J/kg, the threshold of the synthetic functions


def speed_axis(f, noise=0.0, members=6, seed=1):
    """An evaluate(x) of the search: Q = 0.1 x^2 (x: a speed), member values
    f(Q) plus normal noise."""
    rng = np.random.default_rng(seed)
    calls = []

    def evaluate(x):
        q = 0.1 * x * x
        calls.append(x)
        return QPoint(x, q, f(q) + rng.normal(0.0, noise, members))
    return evaluate, calls


def log_law(q):
    """Falls linearly in ln Q through 0.5 at QSTAR: 0.5 - 0.4 ln(Q/QSTAR)."""
    return np.clip(0.5 - 0.4 * np.log(q / QSTAR), 0.0, 1.0)


def sl_law(q):
    return universal_law(q / QSTAR)


@pytest.mark.parametrize("x0", [30.0, 300.0])      # Q0 = 90 and 9000 J/kg: below and above
def test_noise_free_threshold_found_exactly(x0):
    evaluate, calls = speed_axis(log_law)
    points, bracketed = search(evaluate, x0, factor=1.5, refine=3)
    assert bracketed and len(points) == len(calls) <= 12
    est = estimate(points)
    # the function is a line in ln Q: interpolating in ln Q is exact
    assert est.qstar == pytest.approx(QSTAR, rel=1e-9)
    assert points[est.pair[0]].mean > 0.5 >= points[est.pair[1]].mean
    low, high, used = bootstrap(points, n=500)
    assert used == 500
    assert low == pytest.approx(QSTAR, rel=1e-9) and high == pytest.approx(QSTAR, rel=1e-9)


def test_bracketing_steps():
    evaluate, calls = speed_axis(log_law)
    search(evaluate, 30.0, factor=2.0, refine=0)
    # 30 (Q = 90, f > 0.5), 60 (Q = 360), 120 (Q = 1440, f < 0.5): bracket after three
    assert calls == [30.0, 60.0, 120.0]
    evaluate, calls = speed_axis(log_law)
    search(evaluate, 30.0, factor=2.0, refine=1)
    # the line through f(360) and f(1440) in ln x crosses 0.5 at Q = 1000 exactly
    assert 0.1 * calls[3] ** 2 == pytest.approx(QSTAR, rel=1e-9)


@pytest.mark.parametrize("members", [4, 8])
def test_noisy_interval_is_calibrated(members):
    """Members scattered by 0.03 (as the reference case's near Q*): over 60
    searches the 95 % interval holds the threshold in about 95 % of them
    and the estimate is unbiased (fixed seeds: the test is deterministic)."""
    estimates, covered, ratios = [], 0, []
    for seed in range(100, 160):
        evaluate, _ = speed_axis(log_law, noise=0.03, members=members, seed=seed)
        points, bracketed = search(evaluate, 50.0, factor=1.5, refine=3)
        qstar = estimate(points).qstar
        low, high, used = bootstrap(points, n=500, seed=1)
        assert bracketed and used == 500 and low <= qstar <= high
        estimates.append(qstar)
        covered += low < QSTAR < high
        ratios.append(high / low)
    assert covered >= 54                       # 90 %: 95 % less the binomial scatter
    assert abs(np.mean(estimates) / QSTAR - 1) < 0.01
    assert np.std(estimates) / QSTAR < 0.04 and np.median(ratios) < 1.3


def test_universal_law_shape():
    """The universal law is a line in Q, the interpolation one in ln Q:
    between the refined points around Q* the difference is below 0.1 %."""
    evaluate, _ = speed_axis(sl_law)
    points, _ = search(evaluate, 50.0, factor=1.5, refine=3)
    assert estimate(points).qstar == pytest.approx(QSTAR, rel=1e-3)


def test_no_crossing_is_reported():
    evaluate, calls = speed_axis(lambda q: np.full_like(q, 0.9) if np.ndim(q) else 0.9 + 0 * q)
    points, bracketed = search(evaluate, 30.0, factor=2.0, refine=2, max_points=5)
    assert not bracketed and len(points) == 5
    assert math.isnan(estimate(points).qstar) and estimate(points).pair is None
    assert bootstrap(points)[2] == 0


def test_estimate_by_hand():
    # means 0.7 at Q = e^6, 0.3 at e^7 (crossing at e^6.5); a mean at e^6.8
    # above its neighbour at lower energy is pooled with it (isotonic):
    # (0.3 * 2 + 0.5 * 2) / 4 = 0.4 at e^6.8 and e^7 -> crossing at
    # 6 + (0.7 - 0.5) / (0.7 - 0.4) * 0.8
    pts = [QPoint(1.0, math.exp(6.0), np.array([0.6, 0.8])),
           QPoint(3.0, math.exp(7.0), np.array([0.5, 0.5])),
           QPoint(2.0, math.exp(6.8), np.array([0.3, 0.3]))]
    est = estimate(pts)
    assert list(est.monotone) == pytest.approx([0.7, 0.4, 0.4])
    assert est.pair == (0, 2) and est.qstar == pytest.approx(math.exp(6.0 + 0.8 * 2.0 / 3.0))
    assert list(isotonic([0.9, 0.5, 0.6, 0.1], [1, 1, 3, 1])) == pytest.approx([0.9, 0.575, 0.575, 0.1])


def test_universal_law():
    assert list(universal_law([0.0, 1.0, 2.0, 3.0])) == [1.0, 0.5, 0.0, 0.0]


def test_bracketing_stops_at_the_end_of_the_range():
    from workflow.qstar import AxisOutOfRange
    evaluate, calls = speed_axis(log_law)

    def limited(x):
        if x > 100.0:           # e.g. the scene's largest speed
            raise AxisOutOfRange(f"impact.speed = {x}")
        return evaluate(x)
    points, bracketed = search(limited, 10.0, factor=2.0, refine=3)
    assert not bracketed and calls == [10.0, 20.0, 40.0, 80.0]


def test_a_point_where_no_member_finishes_ends_the_search(tmp_path):
    """The next speed needs more steps than --max-steps allows: its only
    member fails at planning, the point has no Q and no mean. The search
    ends there with a non-final qstar.json that says why (it was an
    internal error: NaN is no JSON)."""
    import json
    from commands import workflow
    from rundir.exits import ExitStatus
    out = tmp_path / "q"
    res = workflow("qstar", "inputs/small_test.toml", "--members", "1", "--factor", "3",
                   "--max-steps", "2000", "--out", out, "--no-figures")
    assert res.returncode == ExitStatus.OK, res.stderr
    result = json.loads((out / "qstar.json").read_text())
    assert result["final"] is False and result["qstar_J_kg"] is None
    assert result["reason"].startswith("no crossing of 0.5 found: the search ended where no "
                                       "member finished, at impact.speed = 9486 (q01_m000 failed: "
                                       "numerics.duration")
    last = result["points"][-1]
    assert (last["Q_J_kg"], last["done"], last["largest_over_target_mean"]) == (None, 0, None)
