"""The power-law fit recovers known exponents from synthetic samples."""

import numpy as np
import pytest

from analysis import fit_power_law
from analysis.powerlaw import sample_discrete_power_law


@pytest.mark.parametrize("alpha", [1.8, 2.5, 3.2])
def test_recovers_known_exponent_within_its_uncertainty(alpha):
    rng = np.random.default_rng(12345)
    sizes = sample_discrete_power_law(alpha, 1, 60, 3000, rng)
    fit = fit_power_law(sizes, n_min=1, n_max=60)
    assert fit.n_fit == 3000
    assert abs(fit.alpha - alpha) < 3 * fit.alpha_err
    assert fit.exponent == pytest.approx(fit.alpha - 1)
    assert 0.005 < fit.alpha_err < 0.1


def test_uncertainty_has_the_right_coverage():
    # over many samples about 68 % of the estimates fall within one sigma
    rng = np.random.default_rng(7)
    alpha, hits, trials = 2.2, 0, 300
    for _ in range(trials):
        fit = fit_power_law(sample_discrete_power_law(alpha, 1, 30, 400, rng), n_min=1, n_max=30)
        hits += abs(fit.alpha - alpha) < fit.alpha_err
    assert 0.60 < hits / trials < 0.76


def test_model_survival_matches_the_sample():
    rng = np.random.default_rng(1)
    sizes = sample_discrete_power_law(2.0, 1, 40, 5000, rng)
    fit = fit_power_law(sizes, 1, 40)
    n = np.arange(1, 41)
    empirical = np.array([(sizes >= k).mean() for k in n])
    np.testing.assert_allclose(fit.survival(n), empirical, atol=0.02)
    assert fit.survival([0.5])[0] == 1.0 and fit.survival([41])[0] == 0.0
    np.testing.assert_allclose(fit.pmf(n).sum(), 1.0)


def test_range_restricts_the_sample():
    sizes = np.array([1] * 50 + [2] * 20 + [3] * 8 + [500])
    fit = fit_power_law(sizes, n_min=1, n_max=3)
    assert fit.n_fit == 78 and fit.n_max == 3


@pytest.mark.parametrize(
    "sizes, why",
    [([1, 1, 1, 1, 1, 1], "one size only"), ([1, 2, 3], "too few"), ([], "empty")],
)
def test_no_fit_when_the_data_cannot_support_one(sizes, why):
    assert fit_power_law(np.array(sizes, dtype=int), n_min=1, n_max=10) is None, why


def test_sizes_must_be_whole_elements():
    with pytest.raises(ValueError, match="integers >= 1"):
        fit_power_law(np.array([0.5, 1, 2, 3, 4, 5]))
