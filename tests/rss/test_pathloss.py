"""Path-loss model: fit recovers parameters, inversion, errors, persistence."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError, NotFittedError
from pocketnav.rss import PathLossModel


def _data(n=4000, p0=-40.0, alpha=2.2, sigma=5.0, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.0, 40.0, n)
    rss = p0 - 10 * alpha * np.log10(d) + rng.normal(0, sigma, n)
    return d, rss


def test_fit_recovers_parameters():
    d, rss = _data()
    m = PathLossModel().fit(rss, d)
    assert m.n_ == d.size
    assert abs(m.p0_dbm_ + 40.0) < 0.8
    assert abs(m.alpha_ - 2.2) < 0.08
    assert abs(m.sigma_db_ - 5.0) < 0.2


def test_inversion_is_inverse_of_prediction_and_sigma_grows_with_distance():
    d, rss = _data()
    m = PathLossModel().fit(rss, d)
    dd = np.array([1.0, 3.0, 10.0, 30.0])
    d_hat, sd = m.distance(m.predict_rss(dd))
    np.testing.assert_allclose(d_hat, dd, rtol=1e-12)
    np.testing.assert_allclose(sd / d_hat, np.log(10) * m.sigma_db_ / (10 * m.alpha_))
    lo, hi = m.distance_interval(m.predict_rss(dd), 0.9)
    assert np.all(lo < dd) and np.all(hi > dd)


def test_interval_coverage():
    d, rss = _data(seed=3)
    m = PathLossModel(min_distance_m=1e-3).fit(rss, d)
    lo, hi = m.distance_interval(rss, 0.8)
    cover = np.mean((d >= lo) & (d <= hi))
    assert abs(cover - 0.8) < 0.03


def test_clipping_of_tiny_distances():
    d, rss = _data()
    d = np.concatenate([d, [0.0, 0.01]])
    rss = np.concatenate([rss, [-30.0, -30.0]])
    m = PathLossModel(min_distance_m=0.5).fit(rss, d)
    assert np.isfinite(m.alpha_)
    d_hat, _ = m.distance(np.array([0.0, -200.0]))
    assert d_hat[0] == 0.5 and d_hat[1] > 1e3
    m2 = PathLossModel(max_distance_m=100.0).fit(rss, d)
    assert m2.distance(np.array([-200.0]))[0][0] == 100.0


def test_fixed_alpha_fits_offset_only():
    d, rss = _data(alpha=2.0)
    m = PathLossModel(fixed_alpha=2.0).fit(rss, d)
    assert m.alpha_ == 2.0 and abs(m.p0_dbm_ + 40) < 0.5


def test_not_fitted_and_bad_inputs():
    m = PathLossModel()
    with pytest.raises(NotFittedError):
        m.distance([-60.0])
    with pytest.raises(InputError):
        m.fit([-40.0], [1.0, 2.0])
    with pytest.raises(InputError):
        m.fit([-40.0, -45.0, -50.0], [1.0, 2.0, np.nan])
    with pytest.raises(InputError):
        m.fit([-40.0, -45.0, -50.0], [2.0, 2.0, 2.0])
    with pytest.raises(InputError, match="alpha"):
        m.fit([-70.0, -60.0, -50.0], [1.0, 5.0, 10.0])


def test_dict_round_trip():
    d, rss = _data()
    m = PathLossModel(max_distance_m=80.0).fit(rss, d)
    m2 = PathLossModel.from_dict(m.to_dict())
    x = np.linspace(-95, -30, 7)
    np.testing.assert_array_equal(m.distance(x)[0], m2.distance(x)[0])
    bad = m.to_dict()
    del bad["alpha"]
    with pytest.raises(InputError, match="alpha"):
        PathLossModel.from_dict(bad)


def test_log_likelihood_takes_the_measurements_first():
    """The normal log-density of the RSS around the model's mean at d, in fit's (rss, d) order."""
    import math

    from pocketnav.rss import PathLossModel

    m = PathLossModel.from_dict({"params": PathLossModel().get_params(), "p0_dbm": -40.0,
                                 "alpha": 2.0, "sigma_db": 4.0, "n": 10})
    # at d = 10 m the mean RSS is -40 - 20 log10(10) = -60 dBm; rss -56 is one sigma above it
    ll = m.log_likelihood(-56.0, 10.0)
    assert math.isclose(float(ll), -0.5 - math.log(4.0 * math.sqrt(2.0 * math.pi)), rel_tol=1e-12)
