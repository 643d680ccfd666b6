"""``sim.walker.gauss_markov``: the unit-variance first-order Gauss-Markov (AR(1)) sequence.

Closed form: ``g_k = c g_{k-1} + sqrt(1 - c^2) w_k`` with ``c = exp(-step / corr)`` and
``g_0 ~ N(0, 1)`` is stationary with mean 0, variance 1 and autocorrelation ``c^|j|``, i.e.
``exp(-|j| step / corr)``: the correlation time is ``corr``.

Tolerances: four standard errors of each estimator for an AR(1) of coefficient ``c`` over ``n``
samples (large-sample formulas, e.g. Box & Jenkins; Bartlett's formula for the variance):

- sample mean: ``Var = (1 / n) (1 + c) / (1 - c)``;
- sample variance: ``Var = (2 / n) (1 + c^2) / (1 - c^2)``;
- lag-1 autocorrelation ``c_hat``: ``Var = (1 - c^2) / n``, so the correlation time
  ``tau_hat = -step / ln c_hat`` has (delta method) standard error
  ``step sqrt((1 - c^2) / n) / (c ln(c)^2)``;
- across ``M`` independent sequences, the variance of ``g_j`` at a fixed index ``j``: ``Var = 2 / M``,
  and the correlation of ``(g_0, g_j)``: ``Var = (1 - rho^2)^2 / M``.

Fixed seeds keep the tests deterministic; the bounds say how far an honest estimate may stray.
"""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.sim.walker import gauss_markov

STEP = 0.05
CORR = 1.0  # 20 samples
N = 200_000


@pytest.fixture(scope="module")
def series() -> np.ndarray:
    return gauss_markov(np.random.default_rng(2024), N, STEP, CORR)


def test_stationary_mean_and_variance(series):
    c = np.exp(-STEP / CORR)
    assert series.shape == (N,)
    se_mean = np.sqrt((1 + c) / (1 - c) / N)
    se_var = np.sqrt(2.0 / N * (1 + c * c) / (1 - c * c))
    assert abs(series.mean()) < 4 * se_mean, (series.mean(), se_mean)
    assert abs(series.var() - 1.0) < 4 * se_var, (series.var(), se_var)


def test_correlation_time(series):
    c = np.exp(-STEP / CORR)
    g = series - series.mean()
    c_hat = float(np.dot(g[1:], g[:-1]) / np.dot(g, g))
    se_c = np.sqrt((1 - c * c) / N)
    assert abs(c_hat - c) < 4 * se_c, (c_hat, c, se_c)
    tau_hat = -STEP / np.log(c_hat)
    se_tau = STEP * se_c / (c * np.log(c) ** 2)
    assert abs(tau_hat - CORR) < 4 * se_tau, (tau_hat, se_tau)
    # the autocorrelation at one correlation time is 1/e (lag 20 samples); Bartlett's standard
    # error there is below sqrt((1 + c^2) / (1 - c^2) / N)
    lag = int(round(CORR / STEP))
    r = float(np.dot(g[lag:], g[:-lag]) / np.dot(g, g))
    assert abs(r - np.exp(-1.0)) < 4 * np.sqrt((1 + c * c) / (1 - c * c) / N), r


def test_stationary_from_the_first_sample():
    """Across M independent short sequences: unit variance at the first and later indices, and
    the exact correlation c^j between them (no start-up transient)."""
    m, j = 20_000, 5
    c = np.exp(-STEP / CORR)
    rng = np.random.default_rng(7)
    g = np.array([gauss_markov(rng, j + 1, STEP, CORR) for _ in range(m)])
    for col in (0, 1, j):
        assert abs(g[:, col].var() - 1.0) < 4 * np.sqrt(2.0 / m), (col, g[:, col].var())
    rho = float(np.corrcoef(g[:, 0], g[:, j])[0, 1])
    assert abs(rho - c**j) < 4 * (1 - c ** (2 * j)) / np.sqrt(m), (rho, c**j)


def test_edge_cases_and_reproducibility():
    assert gauss_markov(np.random.default_rng(1), 0, STEP, CORR).shape == (0,)
    one = gauss_markov(np.random.default_rng(1), 1, STEP, CORR)
    assert one.shape == (1,) and one[0] == np.random.default_rng(1).standard_normal(1)[0]
    a = gauss_markov(np.random.default_rng(3), 1000, STEP, CORR)
    b = gauss_markov(np.random.default_rng(3), 1000, STEP, CORR)
    np.testing.assert_array_equal(a, b)
    # a correlation time far below the step gives white noise: lag-1 correlation ~ 0
    w = gauss_markov(np.random.default_rng(4), N, STEP, 1e-3 * STEP)
    assert abs(np.corrcoef(w[1:], w[:-1])[0, 1]) < 4 / np.sqrt(N)
