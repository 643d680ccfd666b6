"""GMM ranging: MAP against brute force, closed-form moments against sampling, persistence, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning

from pocketnav.errors import InputError, NotFittedError
from pocketnav.rss import GmmRanging, PathLossModel, select_feature


def _two_receivers(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    d = 10 ** rng.uniform(0.0, 1.6, n)
    shadow = rng.normal(0, 3.0, n)  # common to both receivers
    pp = -40 - 22 * np.log10(d) + shadow + rng.normal(0, 4.0, n)
    pw = -44 - 20 * np.log10(d) + shadow + rng.normal(0, 4.0, n)
    return np.column_stack([pp, pw]), d


@pytest.fixture(scope="module")
def fitted():
    r, d = _two_receivers()
    return GmmRanging(max_components=3).fit(r, d), r, d


def _joint_logpdf(g, rss, f):
    """Reference ``ln p(r, f)`` straight from the fitted mixture's weights, means and full
    covariances (scipy.stats.multivariate_normal; no code of GmmRanging's conditional)."""
    from scipy.special import logsumexp
    from scipy.stats import multivariate_normal

    x = np.column_stack([rss, f])
    gm = g.gmm_
    comp = [np.log(w) + multivariate_normal(mu, cov).logpdf(x)
            for w, mu, cov in zip(gm.weights_, gm.means_, gm.covariances_, strict=True)]
    return logsumexp(np.stack(comp, axis=-1), axis=-1)


@pytest.mark.parametrize("feature", ["log10d", "d"])
def test_map_equals_brute_force(feature):
    r, d = _two_receivers(3000, seed=1)
    g = GmmRanging(feature=feature, n_components=3).fit(r, d)
    q = r[:60]
    f_map = g.map_feature(q)
    lo, hi = (np.log10(0.5), 2.5) if feature == "log10d" else (0.5, 150.0)
    grid = np.linspace(lo, hi, 20001)
    ll = np.stack([_joint_logpdf(g, np.broadcast_to(row, (grid.size, row.size)), grid)
                   for row in q])
    best = ll.max(axis=1)
    ours = _joint_logpdf(g, q, f_map)
    assert np.all(ours >= best - 1e-7)  # never worse than the dense grid
    step = grid[1] - grid[0]
    assert np.max(np.abs(f_map - grid[ll.argmax(axis=1)])) <= 2 * step + 1e-9
    # the same through the public joint log-likelihood
    np.testing.assert_allclose(g.log_likelihood(q, g.from_feature(f_map)), ours, rtol=1e-12, atol=1e-9)


def test_conditional_moments_match_sampling(fitted):
    g, _, _ = fitted
    rng = np.random.default_rng(5)
    x, _ = g.gmm_.sample(400000)
    x = x[rng.permutation(len(x))]
    sel = (np.abs(x[:, 0] + 65) < 0.5) & (np.abs(x[:, 1] + 68) < 0.5)
    d_s = 10 ** x[sel, 2]
    mean, sd = g.conditional_moments(np.array([[-65.0, -68.0]]))
    assert sel.sum() > 500
    assert mean[0] == pytest.approx(d_s.mean(), rel=0.05)
    assert sd[0] == pytest.approx(d_s.std(), rel=0.1)


def test_two_receivers_beat_one_and_gmm_beats_pathloss(fitted):
    g, _, _ = fitted
    r, d = _two_receivers(4000, seed=9)
    g1 = GmmRanging(max_components=3).fit(*_two_receivers()[0][:, :1].T, _two_receivers()[1])
    e2 = np.abs(g.distance(r)[0] - d).mean()
    e1 = np.abs(g1.distance(r[:, :1])[0] - d).mean()
    pl = PathLossModel().fit(_two_receivers()[0][:, 0], _two_receivers()[1])
    ep = np.abs(pl.distance(r[:, 0])[0] - d).mean()
    assert e2 < e1 < ep
    em = np.abs(g.distance(r, method="mean")[0] - d).mean()
    assert em < e1


def test_bic_and_fixed_components(fitted):
    g, r, d = fitted
    assert set(g.bic_) == {1, 2, 3}
    assert g.n_components_ == min(g.bic_, key=g.bic_.get)
    g2 = GmmRanging(n_components=2).fit(r, d)
    assert g2.n_components_ == 2 and list(g2.bic_) == [2]


def test_round_trip_is_exact(fitted):
    g, r, _ = fitted
    g2 = GmmRanging.from_dict(g.to_dict())
    for meth in ("map", "mean"):
        a, sa = g.distance(r[:500], method=meth)
        b, sb = g2.distance(r[:500], method=meth)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(sa, sb)
    x = np.column_stack([r[:100], np.log10(np.full(100, 5.0))])
    np.testing.assert_allclose(g2.gmm_.score_samples(x), g.gmm_.score_samples(x), rtol=1e-12)


def test_errors_and_warnings():
    g = GmmRanging()
    with pytest.raises(NotFittedError):
        g.distance(np.zeros((2, 1)))
    r, d = _two_receivers(500)
    with pytest.raises(InputError):
        g.fit(r, d[:-1])
    with pytest.raises(InputError):
        g.fit(r[:5], d[:5])
    g.fit(r, d)
    with pytest.raises(InputError):
        g.distance(np.zeros((3, 1)))  # fitted on 2 RSS columns
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        GmmRanging(n_components=4, max_iter=1, tol=1e-12).fit(r, d)
    bad = g.to_dict()
    bad["weights"] = [0.9] * len(bad["weights"])  # sums to 0.9 k != 1 for any k components
    with pytest.raises(InputError, match="weights"):
        GmmRanging.from_dict(bad)
    bad = g.to_dict()
    del bad["means"]
    with pytest.raises(InputError, match="means"):
        GmmRanging.from_dict(bad)


def test_select_feature_reports_both():
    r, d = _two_receivers(3000, seed=3)
    fold = (np.arange(d.size) // 200) % 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        best, scores = select_feature(r, d, fold, n_components=2)
    # multiplicative (log-normal) ranging noise: the log feature must win on predictive density
    assert best == "log10d" and set(scores) == {"log10d", "d"}
    assert scores["log10d"]["nll"] < scores["d"]["nll"] and scores["d"]["n"] == d.size
    with pytest.raises(InputError):
        select_feature(r, d, np.zeros(d.size, int))


def test_conditional_logpdf_is_a_density(fitted):
    g, _, _ = fitted
    d = np.linspace(0.5, 400, 200001)
    r = np.repeat([[-70.0, -72.0]], d.size, axis=0)
    p = np.exp(g.conditional_logpdf(r, d))
    assert np.trapezoid(p, d) == pytest.approx(1.0, abs=2e-3)
    gd = GmmRanging(feature="d", n_components=2).fit(*_two_receivers(2000)[::1])
    pd_ = np.exp(gd.conditional_logpdf(r, d))
    assert np.trapezoid(pd_, d) == pytest.approx(1.0, abs=2e-2)


def test_logsumexp_is_scipys():
    """The GMM's own logsumexp (scipy.special's import cost more than the ranging) against
    scipy's: within 4 ulp of the result over random rows of 1-6 terms spanning 1e3 in log,
    exactly the term for one term, and -inf / +inf rows as scipy gives them."""
    from scipy.special import logsumexp as ref

    from pocketnav.rss.gmm import logsumexp

    rng = np.random.default_rng(7)
    for k in range(1, 7):
        a = rng.uniform(-500.0, 500.0, (400, k)) * rng.uniform(0.0, 1.0, (400, 1))
        got, want = logsumexp(a, axis=1), ref(a, axis=1)
        assert np.all(np.abs(got - want) <= 4 * np.spacing(np.abs(want))), k
        a3 = a.reshape(20, 20, k)
        np.testing.assert_array_equal(logsumexp(a3, axis=2).shape, (20, 20))
    one = rng.normal(size=(50, 1)) * 100
    np.testing.assert_array_equal(logsumexp(one, axis=1), one[:, 0])
    edge = np.array([[-np.inf, -np.inf], [np.inf, 1.0], [-np.inf, 2.0]])
    np.testing.assert_array_equal(logsumexp(edge, axis=1), ref(edge, axis=1))
