"""Volterra systems, regressors, the Fit metric and the GP Volterra estimators."""

import numpy as np
import pytest

from robogp.models.volterra import KERNELS, fit_percent, fit_volterra, lagged_inputs, spinelli_system, wiener_system


def test_lagged_inputs_hold_the_past_with_zeros_before_the_start():
    u = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(lagged_inputs(u, 2), [[1, 0, 0], [2, 1, 0], [3, 2, 1], [4, 3, 2]])


def test_spinelli_system_matches_equation_6_36_term_by_term():
    u = np.random.default_rng(0).normal(size=12)
    k = 9
    def p(j):
        return u[k - j]
    expected = (p(0) + 0.6 * p(1) + 0.35 * (p(2) + p(4)) - 0.25 * p(3) ** 2 + 0.2 * (p(5) + p(6))
                + 0.9 * p(3) + 0.25 * p(0) * p(1) + 0.75 * p(2) ** 3 - p(1) * p(2)
                + 0.5 * (p(0) ** 2 + p(0) * p(2) + p(1) * p(3)))
    assert spinelli_system(u)[k] == pytest.approx(expected, rel=1e-12)


def test_wiener_system_is_the_filter_recursion_raised_to_each_power():
    u = np.random.default_rng(1).normal(size=50)
    x = np.zeros(50)
    for k in range(50):
        x[k] = (1.8036 * (x[k - 1] if k >= 1 else 0) - 0.8338 * (x[k - 2] if k >= 2 else 0)
                + 10.0 * (u[k - 1] if k >= 1 else 0))
    np.testing.assert_allclose(wiener_system(u, 3), x + x ** 2 + x ** 3, rtol=1e-10)


def test_fit_percent_is_100_for_a_perfect_estimate_and_0_for_the_mean():
    z = np.random.default_rng(2).normal(size=30)
    assert fit_percent(z, z) == 100.0
    assert fit_percent(z, np.full(30, z.mean())) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="same length"):
        fit_percent(z, z[:-1])


@pytest.mark.parametrize("kernel", KERNELS)
def test_every_estimator_identifies_a_volterra_system_from_data(kernel):
    rng = np.random.default_rng(3)
    u, u_test = rng.normal(0, 1, 300), rng.normal(0, 1, 300)
    y = spinelli_system(u) + rng.normal(0, 0.3, 300)
    model = fit_volterra(u, y, memory=6, order=3, kernel=kernel, max_iter=60)
    assert fit_percent(spinelli_system(u_test), model.predict(u_test)) > 80.0


def test_fit_volterra_rejects_bad_input():
    u = np.zeros(10)
    with pytest.raises(ValueError, match="kernel must be one of"):
        fit_volterra(u, u, 2, 2, kernel="RBF")
    with pytest.raises(ValueError, match="same|length"):
        fit_volterra(u, u[:-1], 2, 2)
    with pytest.raises(ValueError, match="order"):
        fit_volterra(u, u, 2, 0)
    with pytest.raises(ValueError, match="memory"):
        lagged_inputs(u, -1)
    with pytest.raises(ValueError, match="NaN"):
        fit_volterra(np.full(10, np.nan), u, 2, 2)


def test_least_squares_on_the_true_terms_recovers_the_noiseless_system_exactly():
    from dataclasses import replace

    from robogp.diagrams.benches.volterra import QUICK, true_terms_fit

    assert true_terms_fit(2, 0, replace(QUICK, noise_std=0.0)) == pytest.approx(100.0, abs=1e-8)
    assert true_terms_fit(2, 0, QUICK) < 99.0  # σ_n = 4 on std-1 training inputs: it does err
