"""Metrics and evaluation: landmark reference path, error statistics, anchors, improvements."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.metrics import anchor_stats, error_stats, improvement_pct
from pocketnav.pipeline import evaluate_tracks
from pocketnav.records import Anchors, Landmarks, Trajectory, WifiScans
from pocketnav.reference import reference_positions
from pocketnav.session import Session


def test_reference_constant_speed_between_landmarks():
    lm = Landmarks([10.0, 20.0, 40.0], [0.0, 10.0, 10.0], [0.0, 0.0, 20.0])
    p = reference_positions(lm, [5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 41.0])
    assert np.all(np.isnan(p[0])) and np.all(np.isnan(p[-1]))
    np.testing.assert_allclose(p[1:-1], [[0, 0], [5, 0], [10, 0], [10, 10], [10, 20]])
    with pytest.raises(InputError, match="two landmark"):
        reference_positions(Landmarks([1.0], [0.0], [0.0]), [1.0])


def test_error_stats_known_values():
    e = np.arange(1.0, 101.0)  # 1..100
    st = error_stats(np.concatenate([e, [np.nan]]))
    assert st["n"] == 100
    assert st["rmse_m"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert st["p90_m"] == pytest.approx(90.1)
    assert st["p75_m"] == pytest.approx(75.25)
    assert st["ce95_m"] == pytest.approx(95.05)
    assert st["median_m"] == pytest.approx(50.5)
    assert st["mean_m"] == pytest.approx(50.5)
    assert st["max_m"] == 100.0
    empty = error_stats([np.nan])
    assert empty["n"] == 0 and empty["rmse_m"] is None
    assert improvement_pct(1.0, 2.0) == pytest.approx(50.0)
    assert improvement_pct(None, 2.0) is None


def _session():
    t = np.arange(0.0, 101.0, 0.01)
    truth = Trajectory(t, t * 1.0, np.zeros_like(t), "truth", heading_rad=np.zeros_like(t))
    # landmarks pressed 0.5 s late at x = 0, 50, 100 (the reference is then off by 0.5 m)
    lm = Landmarks([0.5, 50.5, 100.5], [0.0, 50.0, 100.0], [0.0, 0.0, 0.0])
    anchors = Anchors(["a", "b", "c", "d"], [0, 50, 100, 50], [10, 10, 10, -10])
    # phone hears a, b each epoch; watch hears b, c in even epochs -> combined 3 in half the epochs
    rows_p, rows_w = [], []
    for k in range(100):
        rows_p += [(k + 0.25, k, "a", -60.0), (k + 0.25, k, "b", -70.0)]
        if k % 2 == 0:
            rows_w += [(k + 0.75, k, "b", -65.0), (k + 0.75, k, "c", -75.0)]
    mk = lambda rows, dev: WifiScans([r[0] for r in rows], [r[1] for r in rows],  # noqa: E731
                                     [r[2] for r in rows], [r[3] for r in rows], dev)
    return Session(meta={"name": "synthetic"}, anchors=anchors, landmarks=lm, truth=truth,
                   wifi={"phone": mk(rows_p, "phone"), "watch": mk(rows_w, "watch")})


def test_anchor_stats():
    s = _session()
    a = anchor_stats(s)
    assert a["phone_ge3_share"] == 0.0
    assert a["n_epochs"] == 100  # t 0.25 .. 99.75 s (binary-exact offsets)
    assert a["combined_ge3_share"] == pytest.approx(50 / 100)
    # the paper's "increase in the number of measurements": 100 watch rows on 200 phone rows
    assert a["extra_measurements_pct"] == pytest.approx(100 * 100 / 200)
    # distinct (anchor, epoch) pairs: the watch's c adds 50 to the phone's 200 (its b adds none)
    assert a["extra_anchor_epoch_pairs_pct"] == pytest.approx(100 * 50 / 200)


def test_evaluate_tracks_reference_and_truth():
    s = _session()
    te = s.t_start_s + np.arange(1, 102)
    good = Trajectory(te, te, np.zeros_like(te), "ekf-smart")  # exact truth
    off = Trajectory(te, te, np.full_like(te, 2.0), "imu")
    holes = np.where(np.arange(len(te)) % 4 == 0, np.nan, 0.0)
    wls = Trajectory(te, te + holes, np.zeros_like(te) + holes, "wls-smart")
    m = evaluate_tracks(s, {"ekf-smart": good, "imu": off, "wls-smart": wls})
    inside = (te >= 0.5) & (te <= 100.5)
    assert m["methods"]["ekf-smart"]["n"] == int(inside.sum())
    # vs the reference, the exact truth is off by the 0.5 s press delay at 1 m/s
    assert m["methods"]["ekf-smart"]["rmse_m"] == pytest.approx(0.5, abs=1e-9)
    assert m["methods_vs_truth"]["ekf-smart"]["max_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["methods_vs_truth"]["imu"]["rmse_m"] == pytest.approx(2.0)
    assert m["reference_vs_truth"]["median_m"] == pytest.approx(0.5, abs=1e-9)
    assert m["methods"]["wls-smart"]["n_no_fix"] == int(np.sum(inside & np.isnan(holes)))
    assert 0.7 < m["methods"]["wls-smart"]["fix_share"] < 0.8
    assert "ekf-smart_vs_imu" in m["improvements_pct"]
    assert m["improvements_pct"]["ekf-smart_vs_imu"]["rmse"] > 0
    assert m["reference"]["length_m"] == pytest.approx(100.0)


def test_nis_summary():
    from pocketnav.metrics import nis_summary

    rng = np.random.default_rng(0)
    dof = np.where(rng.random(20000) < 0.5, 4.0, 2.0)
    nis = rng.chisquare(dof)
    s = nis_summary(np.r_[nis, np.nan], np.r_[dof, 0.0])
    assert s["n_updates"] == 20000
    assert abs(s["mean_per_dof"] - 1.0) < 0.03
    assert abs(s["share_above_chi2_95"] - 0.05) < 0.01
    assert nis_summary([np.nan], [0])["mean_per_dof"] is None


# ------------------------------------------------------------------------- error_cdf (issue 20)


def _cdf_by_counting(values):
    """P(e <= v) for each finite v, by counting (no sorting, no numpy)."""
    fin = [v for v in values if v == v and abs(v) != float("inf")]
    return {v: sum(1 for w in fin if w <= v) / len(fin) for v in fin}


def test_error_cdf_known_values():
    from pocketnav.metrics import error_cdf

    x, p = error_cdf([3.0, np.nan, 1.0, np.inf, 0.5, -np.inf, 2.0])
    assert x.tolist() == [0.5, 1.0, 2.0, 3.0]  # the finite errors, sorted
    assert p.tolist() == [0.25, 0.5, 0.75, 1.0]
    x, p = error_cdf([])
    assert x.size == 0 and p.size == 0
    x, p = error_cdf([np.nan, np.inf])
    assert x.size == 0 and p.size == 0


def test_error_cdf_is_the_counted_cdf_with_ties():
    from pocketnav.metrics import error_cdf

    rng = np.random.default_rng(5)
    e = np.round(rng.exponential(2.0, 200), 1)  # many ties
    e[::17] = np.nan
    x, p = error_cdf(e)
    want = _cdf_by_counting(e.tolist())
    assert len(x) == len(p) == sum(np.isfinite(e))
    assert np.all(np.diff(x) >= 0) and np.all(np.diff(p) > 0)
    # the step plot reads the last of equal values: that one is P(e <= v)
    last = {float(v): float(q) for v, q in zip(x, p, strict=True)}
    assert last == pytest.approx(want)


def test_rmse_of_position_differences_by_hand():
    from pocketnav.metrics import rmse

    d = np.array([[3.0, 4.0], [0.0, 0.0], [np.nan, 1.0], [6.0, 8.0]])  # norms 5, 0, (NaN), 10
    assert rmse(d) == pytest.approx(np.sqrt((25.0 + 0.0 + 100.0) / 3.0))


def test_nis_summary_by_hand():
    from pocketnav.metrics import nis_summary

    # chi2(2) 95 % point = 5.991; chi2(4) 95 % point = 9.488
    s = nis_summary([1.0, 6.5, 9.0, 12.0, np.nan], [2.0, 2.0, 4.0, 4.0, 2.0])
    assert s["n_updates"] == 4
    assert s["mean_per_dof"] == pytest.approx((1.0 + 6.5 + 9.0 + 12.0) / 12.0)
    assert s["share_above_chi2_95"] == pytest.approx(2 / 4)  # 6.5 > 5.99 and 12 > 9.49
    empty = nis_summary([np.nan], [0.0])
    assert empty == {"mean_per_dof": None, "share_above_chi2_95": None, "n_updates": 0}


def test_anchor_stats_share_of_epochs_with_three_or_more():
    s = _session()
    a = anchor_stats(s)
    # the phone hears a, b every epoch (2); phone + watch hear a, b, c in even epochs (3)
    assert a["phone_hist"] == [0, 0, 100] and a["combined_hist"] == [0, 0, 50, 50]
    assert a["phone_ge3_share"] == 0.0 and a["combined_ge3_share"] == 0.5
    assert a["anchor_epoch_pairs_phone"] == 200 and a["anchor_epoch_pairs_combined"] == 250


def test_nis_of_an_update_without_rows_is_not_counted():
    from pocketnav.metrics import nis_summary

    s = nis_summary([0.5, 3.0], [0.0, 2.0])  # a finite value with dof 0 is no update
    assert s["n_updates"] == 1 and s["mean_per_dof"] == pytest.approx(1.5)


def test_an_epoch_with_exactly_three_anchors_counts_as_three_or_more():
    t0 = 0.0
    rows = [(k + 0.5, k, a, -60.0) for k in range(4) for a in ("a", "b", "c")[: 3 if k < 2 else 2]]
    w = WifiScans([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows],
                  [r[3] for r in rows], "phone")
    s = Session(meta={"name": "x"}, anchors=Anchors(["a", "b", "c"], [0, 1, 2], [0, 0, 1]),
                wifi={"phone": w}, landmarks=Landmarks([t0, 4.0], [0.0, 1.0], [0.0, 0.0]))
    a = anchor_stats(s)
    assert a["phone_hist"][3] == 2 and a["phone_ge3_share"] == pytest.approx(2 / a["n_epochs"])
