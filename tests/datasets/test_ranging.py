"""pocketnav.datasets.ranging: nees_stats against hand-computed normalised errors, and the fold
wiring of cross_validate (who is trained on what) with fakes whose outputs are known exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from pocketnav.datasets import ranging
from pocketnav.records import Trajectory
from pocketnav.session import Session, new_meta


def _truth_session(n: int = 10, name: str = "s") -> Session:
    t = np.arange(float(n))
    return Session(meta=new_meta(name=name),
                   truth=Trajectory(t, t.copy(), np.zeros(n), "truth", heading_rad=np.zeros(n)))


def test_nees_stats_hand_computed():
    s = _truth_session(6)
    t = np.arange(6.0)
    ex = np.array([1.0, -2.0, 0.5, 0.0, 3.0, np.nan])
    ey = np.array([0.0, 1.0, -0.5, 2.0, 0.0, 0.0])
    a, b, c = 2.0, 0.5, 1.0  # C = [[a, b], [b, c]]
    cov = np.tile([[a, b], [b, c]], (6, 1, 1))
    track = Trajectory(t, t + ex, ey, "x", cov_m2=cov)
    # e^T C^-1 e with the explicit 2x2 inverse, over the five fixes
    want = sorted((c * x * x - 2 * b * x * y + a * y * y) / (a * c - b * b)
                  for x, y in zip(ex[:5], ey[:5], strict=True))
    assert want == pytest.approx(np.array([1, 1, 8, 8, 9]) / 1.75)  # by hand, det C = 1.75
    st = ranging.nees_stats(track, s)
    assert st["nees_median"] == pytest.approx(want[2])
    assert st["nees_frac_below_4.605"] == pytest.approx(4 / 5)


def test_nees_stats_without_covariance_or_fix():
    s = _truth_session(4)
    t = np.arange(4.0)
    assert ranging.nees_stats(Trajectory(t, t, np.zeros(4), "x"), s) == {
        "nees_median": None, "nees_frac_below_4.605": None}
    nan = np.full(4, np.nan)
    none = Trajectory(t, nan, nan, "x", cov_m2=np.tile(np.eye(2), (4, 1, 1)))
    assert ranging.nees_stats(none, s)["nees_median"] is None
    # epochs outside the truth's time span have no reference and are left out
    out = Trajectory(t + 100, t, np.zeros(4), "x", cov_m2=np.tile(np.eye(2), (4, 1, 1)))
    assert ranging.nees_stats(out, s)["nees_median"] is None


def test_nees_stats_consistent_covariance_is_chi2_2():
    """Errors drawn from the stated covariance: the fraction below 4.605 lies in the two-sided
    99.9 % binomial interval around 0.9 for n = 4000 (+-0.0156), and a covariance twice too small
    lands outside it."""
    n = 4000
    rng = np.random.default_rng(11)
    t = np.arange(float(n))
    s = _truth_session(n)
    L = np.array([[1.5, 0.0], [0.8, 0.6]])
    cov = np.tile(L @ L.T, (n, 1, 1))
    e = rng.standard_normal((n, 2)) @ L.T
    half = 3.29 * np.sqrt(0.9 * 0.1 / n)
    st = ranging.nees_stats(Trajectory(t, t + e[:, 0], e[:, 1], "x", cov_m2=cov), s)
    assert abs(st["nees_frac_below_4.605"] - 0.9) < half
    assert chi2.ppf(0.45, 2) < st["nees_median"] < chi2.ppf(0.55, 2)
    bad = ranging.nees_stats(Trajectory(t, t + e[:, 0], e[:, 1], "x", cov_m2=cov / 2), s)
    assert abs(bad["nees_frac_below_4.605"] - 0.9) > half


# ------------------------------------------------------------------------------ cross_validate


class _Obs:
    def __init__(self, n):
        self.n = n


class _Labelled:
    def __init__(self, d):
        self.obs = _Obs(len(d))
        self.d_m = d


class _Model:
    def __init__(self, names):
        self.train = sorted(names)
        self.rss = type("R", (), {"window_s": 1.0, "epoch_s": 1.0})()
        self.fit_stats = {"pathloss": {"phone": {"n0_dbm": -40.0, "ranging": {"x": 1}}}}


@pytest.fixture
def fakes(monkeypatch):
    """calibrate records its training set; ranges are the truth + (number of training sessions)
    for path loss and - 0.5 m for the GMM; WLS fixes are the truth + (3, 4) m except every 4th
    epoch (no fix)."""
    calls = []

    def calibrate(sessions, cfg):
        m = _Model([s.name for s in sessions])
        calls.append(m.train)
        return m

    def labelled(s, devices, window_s, epoch_s):
        assert devices == ("phone",)
        return _Labelled(np.linspace(2.0, 9.0, 8))

    def estimate(obs, anchors, rss_model, kind, **kw):
        model = next(m for m in models if m.rss is rss_model)
        d = np.linspace(2.0, 9.0, obs.n)
        return (d + len(model.train) if kind == "pathloss" else d - 0.5), None

    def fixes(s, model, meth, wls_config):
        tr = s.truth
        x, y = tr.x_m + 3.0, tr.y_m + 4.0
        x[::4] = np.nan
        return Trajectory(tr.t_s, x, y, meth)

    models = []

    def calibrate_and_keep(sessions, cfg):
        m = calibrate(sessions, cfg)
        models.append(m)
        return m

    monkeypatch.setattr(ranging, "calibrate", calibrate_and_keep)
    monkeypatch.setattr(ranging, "labelled_observations", labelled)
    monkeypatch.setattr(ranging, "estimate_ranges", estimate)
    monkeypatch.setattr(ranging, "wls_fixes", fixes)
    monkeypatch.setattr(ranging, "_anchors", lambda s: None)
    return calls


def _sessions():
    return {u: _truth_session(12, u) for u in ("u1", "u2", "u3", "u4", "u5")}


GROUPS = {"u1": "walk", "u2": "walk", "u3": "circle", "u4": "track", "u5": "track"}


def test_cross_validate_leaves_each_group_out(fakes):
    metrics, errors = ranging.cross_validate(_sessions(), GROUPS)
    train = {"u1": ["u3", "u4", "u5"], "u2": ["u3", "u4", "u5"], "u3": ["u1", "u2", "u4", "u5"],
             "u4": ["u1", "u2", "u3"], "u5": ["u1", "u2", "u3"]}
    assert sorted(metrics) == sorted(errors) == sorted(GROUPS)
    assert sorted(map(tuple, fakes)) == sorted({tuple(v) for v in train.values()})  # one fit per fold
    for u, m in metrics.items():
        assert m["group"] == GROUPS[u] and sorted(m["trained_on"]) == train[u]
        # path loss error = the fold's training-set size; GMM 0.5 m; WLS 5 m on 9 of 12 epochs
        np.testing.assert_array_equal(errors[u]["pathloss"], np.full(8, float(len(train[u]))))
        np.testing.assert_array_equal(errors[u]["gmm"], np.full(8, 0.5))
        assert m["ranging"]["pathloss"]["rmse_m"] == pytest.approx(len(train[u]))
        assert m["ranging"]["gmm"]["p90_m"] == pytest.approx(0.5)
        for meth in ("wls-phone", "wls-phone-gmm"):
            e = errors[u][meth]
            assert np.isnan(e[::4]).all() and np.allclose(np.delete(e, np.s_[::4]), 5.0)
            w = m["wls"][meth]
            assert (w["epochs"], w["epochs_with_fix"], w["n"]) == (12, 9, 9)
            assert w["rmse_m"] == pytest.approx(5.0)
        assert m["pathloss"] == {"phone": {"n0_dbm": -40.0}}  # the per-observation part dropped


def test_cross_validate_per_device_trains_on_the_same_receiver_only(fakes):
    device = {"u1": "A", "u2": "B", "u3": "A", "u4": "B", "u5": "A"}
    metrics, _ = ranging.cross_validate(_sessions(), GROUPS, device_of=device)
    want = {"u1": ["u3", "u5"], "u2": ["u4"], "u3": ["u1", "u5"], "u4": ["u2"], "u5": ["u1", "u3"]}
    assert {u: sorted(m["trained_on"]) for u, m in metrics.items()} == want
    # receiver C (only u4) and B (now only u2) have no other group to train on: no fold
    metrics, _ = ranging.cross_validate(_sessions(), GROUPS, device_of={**device, "u4": "C"})
    assert sorted(metrics) == ["u1", "u3", "u5"]
