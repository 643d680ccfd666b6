"""Partial pooling of the step-length constant over phone models (:mod:`pocketnav.venue.pooling`,
:func:`pocketnav.venue.build.per_device_pdr`)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.venue import prepare
from pocketnav.venue.build import calibrate_pdr, per_device_pdr
from pocketnav.venue.pooling import between_variance, ratio_variance, shrink
from venue_synth import walk


def test_the_ratio_variance_is_cochrans_by_hand():
    length, wsum = np.array([10.0, 12.0, 9.0]), np.array([20.0, 25.0, 21.0])
    k = 31.0 / 66.0
    by_hand = 3 / 2 * ((10 - 20 * k) ** 2 + (12 - 25 * k) ** 2 + (9 - 21 * k) ** 2) / 66.0 ** 2
    assert ratio_variance(length, wsum) == pytest.approx(by_hand, rel=1e-12)
    assert np.isnan(ratio_variance(length[:1], wsum[:1]))  # one walk has no spread
    assert np.isnan(ratio_variance(length, np.zeros(3)))  # no steps


def test_the_ratio_variance_matches_the_spread_of_simulated_surveys():
    """The variance it estimates is the one of the ratio over repeated surveys of the same phone."""
    rng = np.random.default_rng(3)
    ks, vs = [], []
    for _ in range(4000):
        wsum = rng.uniform(30.0, 90.0, 12)
        length = wsum * (0.5 + 0.03 * rng.standard_normal(12))
        ks.append(length.sum() / wsum.sum())
        vs.append(ratio_variance(length, wsum))
    assert np.mean(vs) == pytest.approx(np.var(ks), rel=0.08)


def test_between_variance_is_dersimonian_laird_by_hand():
    est, var = [0.45, 0.49, 0.47], [1e-4, 4e-4, 2e-4]
    w = np.array([1e4, 2.5e3, 5e3])
    mean = float(w @ est / w.sum())
    q = float(w @ (np.array(est) - mean) ** 2)
    by_hand = (q - 2) / (w.sum() - (w ** 2).sum() / w.sum())
    assert between_variance(est, var) == pytest.approx(by_hand, rel=1e-12)
    assert between_variance([0.45, 0.4501], [1e-4, 1e-4]) == 0.0  # agree within their errors
    assert between_variance([0.45], [1e-4]) == 0.0  # one phone: nothing between phones


def test_shrink_takes_a_share_of_the_own_estimate():
    assert shrink(0.5, 1e-4, 0.4, 3e-4) == pytest.approx((0.4 + 0.75 * 0.1, 0.75))
    assert shrink(0.5, 1e-4, 0.4, 0.0) == (0.4, 0.0)


def _phones(step_b_m: float):
    a = [prepare(walk(r, s, device="A")) for r in ("loop", "ell") for s in (1, 2)]
    b = [prepare(walk(r, s, step_len_m=step_b_m, device="B")) for r in ("loop", "ell") for s in (3, 4)]
    return a + b


def test_phones_that_differ_keep_their_own_constants():
    walks = _phones(0.8)
    got = per_device_pdr(walks)
    for dev in ("A", "B"):
        assert got[dev]["pooling_weight"] > 0.99
        assert got[dev]["weinberg_k"] == pytest.approx(got[dev]["weinberg_k_own"], rel=2e-3)
        assert got[dev]["weinberg_k_se"] > 0
    assert got["B"]["weinberg_k"] / got["A"]["weinberg_k"] == pytest.approx(0.8 / 0.7, rel=0.03)


def _survey_k(rng, k_true, n_walks, sd=0.03):
    wsum = rng.uniform(30.0, 90.0, n_walks)
    length = wsum * k_true * (1.0 + sd * rng.standard_normal(n_walks))
    return length, wsum


@pytest.mark.parametrize("k_b, better", [(0.50, True), (0.55, False)])
def test_pooling_beats_the_own_constants_when_phones_agree_and_keeps_them_when_they_differ(
        k_b, better):
    """Two phones, 6 walks each with 3 % scatter, over many simulated surveys: when both phones
    step alike (``k_b`` = 0.50, as phone A), the pooled constants are nearer the truth than each
    phone's own; when they differ by 10 %, they are within 5 % of the own ones' error (1.30
    against 1.26 % RMS), where one constant for both is four times as far off."""
    rng = np.random.default_rng(11)
    own_err, pooled_err, one_err = [], [], []
    for _ in range(2000):
        surveys = [_survey_k(rng, 0.50, 6), _survey_k(rng, k_b, 6)]
        own = [ln.sum() / ws.sum() for ln, ws in surveys]
        var = [ratio_variance(ln, ws) for ln, ws in surveys]
        venue = sum(ln.sum() for ln, _ in surveys) / sum(ws.sum() for _, ws in surveys)
        tau2 = between_variance(own, var)
        pooled = [shrink(o, v, venue, tau2)[0] for o, v in zip(own, var, strict=True)]
        for est, errs in ((own, own_err), (pooled, pooled_err), ([venue, venue], one_err)):
            errs.append([abs(est[0] - 0.50) / 0.50, abs(est[1] - k_b) / k_b])
    own_rms, pooled_rms, one_rms = (float(np.sqrt(np.mean(np.square(e))))
                                    for e in (own_err, pooled_err, one_err))
    if better:
        assert pooled_rms < 0.85 * own_rms
    else:
        assert pooled_rms < 1.05 * own_rms and one_rms > 3.0 * pooled_rms


def test_a_phone_with_too_few_walks_still_counts_in_the_spread_between_phones():
    """Phone B has 2 walks (fewer than MIN_DEVICE_WALKS: no constant of its own) with longer
    steps: the venue's constant is off for phone A, and B's walks show that phones differ, so A
    keeps its own."""
    a = [prepare(walk(r, s, device="A")) for r in ("loop", "ell") for s in (1, 2)]
    b = [prepare(walk(r, 3, step_len_m=0.8, device="B")) for r in ("loop", "ell")]
    got = per_device_pdr(a + b)
    assert set(got) == {"A"}
    venue_k = calibrate_pdr(a + b)["weinberg_k"]
    assert abs(venue_k / got["A"]["weinberg_k_own"] - 1.0) > 0.03
    assert got["A"]["pooling_weight"] > 0.99
