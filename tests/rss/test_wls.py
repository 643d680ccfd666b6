"""WLS multilateration: exactness on noiseless ranges (property), degeneracy flags, covariance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from pocketnav.errors import ConfigError, InputError
from pocketnav.rss import wls, wls_csr

coord = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)


def _spread_ok(a: np.ndarray) -> bool:
    ev = np.maximum(np.linalg.eigvalsh(np.cov(a.T, bias=True)), 0.0)
    return np.sqrt(ev[0]) > max(2.0, 0.15 * np.sqrt(ev[1]))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(coord, coord), min_size=3, max_size=8), st.tuples(coord, coord))
def test_noiseless_ranges_give_the_true_position(anchor_list, p):
    a = np.array(anchor_list)
    p = np.array(p)
    assume(_spread_ok(a) and np.min(np.hypot(*(a - p).T)) >= 0.5)  # degenerate: the next test's
    d = np.hypot(*(a - p).T)
    res = wls(a, d[None, :])
    assert res.has_fix[0] and not res.degenerate[0]
    np.testing.assert_allclose(res.xy_m[0], p, atol=1e-5)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=8, unique=True),
       st.floats(-np.pi, np.pi), st.tuples(coord, coord), st.floats(-30, 30))
def test_collinear_anchors_are_flagged(ts, angle, origin, offset):
    u = np.array([np.cos(angle), np.sin(angle)])
    a = np.array(origin) + np.array(ts)[:, None] * u[None, :]
    assume(np.ptp(ts) >= 1.0)
    p = np.array(origin) + offset * np.array([-u[1], u[0]]) + 3.0 * u
    d = np.hypot(*(a - p).T)
    res = wls(a, d[None, :])
    assert res.degenerate[0]
    if abs(offset) > 1.0:  # off the line, J^T W J is regular: a fix is returned (module docstring)
        assert res.has_fix[0]
        # mirror ambiguity: the fix is the truth or its reflection across the anchor line
        q = res.xy_m[0] - np.array(origin)
        along, across = q @ u, q @ np.array([-u[1], u[0]])
        assert along == pytest.approx(3.0, abs=1e-3) and abs(across) == pytest.approx(abs(offset), abs=1e-3)


def test_hint_resolves_mirror_side():
    a = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    p = np.array([12.0, 5.0])
    d = np.hypot(*(a - p).T)[None, :]
    up = wls(a, d, hint_xy_m=np.array([[10.0, 3.0]]))
    down = wls(a, d, hint_xy_m=np.array([[10.0, -3.0]]))
    np.testing.assert_allclose(up.xy_m[0], [12.0, 5.0], atol=1e-6)
    np.testing.assert_allclose(down.xy_m[0], [12.0, -5.0], atol=1e-6)
    assert up.degenerate[0] and down.degenerate[0]


def test_few_anchors_nan_rows_and_counts():
    a = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    d = np.array([[5.0, np.nan, np.nan, 7.0], [np.nan] * 4, [7.07, 7.07, 7.07, 7.07]])
    res = wls(a, d)
    assert res.n_anchors.tolist() == [2, 0, 4]
    assert np.isnan(res.xy_m[:2]).all() and np.isnan(res.cov_m2[:2]).all()
    assert res.has_fix[2]
    assert res.summary()["with_fix"] == 1 and res.summary()["too_few_anchors"] == 2


def test_repeated_anchor_counts_once():
    # two ranges to anchor 0 (phone-only and watch-only observations) + one to anchor 1
    res = wls_csr([0, 3], [0, 0, 1], [[0, 0], [0, 0], [10, 0]], [5.0, 5.2, 5.0], [1.0, 1.0, 1.0])
    assert res.n_anchors[0] == 2 and not res.has_fix[0]


def test_matches_scipy_and_covariance_is_calibrated():
    rng = np.random.default_rng(3)
    n_ep, m = 3000, 5
    a = rng.uniform(0, 40, (m, 2))
    p = rng.uniform(5, 35, (n_ep, 2))
    true_d = np.hypot(p[:, None, 0] - a[None, :, 0], p[:, None, 1] - a[None, :, 1])
    sig = 0.3 + 0.05 * true_d
    d = true_d + rng.normal(0, 1, true_d.shape) * sig
    res = wls(a, d, sig)
    # same answer as scipy's least_squares started from the truth (not from our solution): a
    # far-from-degenerate, unimodal case, so both must land on the same minimum
    worst = 0.0
    for e in range(0, n_ep, 150):
        def fun(x, e=e):
            return (np.hypot(x[0] - a[:, 0], x[1] - a[:, 1]) - d[e]) / sig[e]
        sol = least_squares(fun, p[e], method="lm", xtol=1e-12, ftol=1e-12)
        worst = max(worst, float(np.max(np.abs(sol.x - res.xy_m[e]))))
    assert worst < 1e-5
    # normalised errors: (J^T W J)^-1 is the right covariance to first order
    err = res.xy_m - p
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(res.cov_m2), err)
    # chi-square with 2 dof: median 2 ln 2, 90 % below 4.605 (robust to the few nonlinear outliers)
    assert np.median(nees) == pytest.approx(2 * np.log(2), rel=0.1)
    assert np.mean(nees < 4.605) == pytest.approx(0.9, abs=0.03)
    res_r = wls(a, d, sig, cov_scale="residual")
    np.testing.assert_array_equal(res_r.xy_m, res.xy_m)


def test_bad_inputs():
    with pytest.raises(InputError):
        wls_csr([0, 2], [0, 1], [[0, 0], [1, 1]], [1.0], [1.0, 1.0])
    with pytest.raises(InputError):
        wls_csr([0, 2], [0, 1], [[0, 0], [1, 1]], [1.0, 2.0], [1.0, 0.0])
    with pytest.raises(ConfigError):
        wls_csr([0, 0], [], np.zeros((0, 2)), [], [], min_anchors=2)
    with pytest.raises(ConfigError):
        wls_csr([0, 0], [], np.zeros((0, 2)), [], [], cov_scale="nope")
