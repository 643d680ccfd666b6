"""Fingerprint map (weighted kNN in RSS space) and the per-epoch RSS vectors, on synthetic data with
the expected values computed by hand in the tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pocketnav.errors import InputError, NotFittedError
from pocketnav.records import WifiScans
from pocketnav.rss.fingerprint import (
    FingerprintMap,
    align_columns,
    epoch_rss,
    scan_interval_s,
)

NAN = np.nan


def _grid_map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 1 m grid over 10 x 10 m, four transmitters at the corners, RSS = -40 - 20 log10(d)."""
    gx, gy = np.meshgrid(np.arange(11.0), np.arange(11.0))
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    tx = np.array([[-1.0, -1.0], [11.0, -1.0], [11.0, 11.0], [-1.0, 11.0]])

    def rss(p: np.ndarray) -> np.ndarray:
        d = np.hypot(p[:, None, 0] - tx[None, :, 0], p[:, None, 1] - tx[None, :, 1])
        return -40.0 - 20.0 * np.log10(d)

    return xy, rss(xy), rss(np.array([[3.3, 6.7]]))


def test_grid_map_recovers_a_grid_point_and_locates_between_them():
    xy, rss, q_off = _grid_map()
    fmap = FingerprintMap(k=4).fit(rss, xy, np.zeros(len(xy), int))
    # the query equal to the vector of grid point (7, 2): weight 1/eps = 1000 against <= 1/0.5
    i = 2 * 11 + 7
    p, fl, _ = fmap.predict(rss[[i]])
    np.testing.assert_allclose(p[0], [7.0, 2.0], atol=0.01)
    assert fl[0] == 0
    # off the grid: the four nearest vectors are the grid points around (3.3, 6.7)
    p, _, spread = fmap.predict(q_off)
    assert math.hypot(p[0, 0] - 3.3, p[0, 1] - 6.7) < 0.5
    assert 0.0 < spread[0] < 1.0  # the neighbours are within one grid cell of the estimate


# Three map vectors over two transmitters (hand-computed distances to q = [-55, -60]):
#   r0 = [-50, -60] at (0, 0), floor 0: d0 = 5
#   r1 = [-60, -50] at (10, 0), floor 0: d1 = sqrt(25 + 100) = sqrt(125)
#   r2 = [-70, -70] at (0, 10), floor 1: d2 = sqrt(225 + 100) = sqrt(325)
_R = np.array([[-50.0, -60.0], [-60.0, -50.0], [-70.0, -70.0]])
_XY = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
_FL = np.array([0, 0, 1])


def test_weighted_knn_position_and_spread_by_hand():
    fmap = FingerprintMap(k=2, eps_db=1.0).fit(_R, _XY, _FL, ["a", "b"])
    dist, idx = fmap.kneighbors([[-55.0, -60.0]])
    np.testing.assert_allclose(dist[0], [5.0, math.sqrt(125.0)])
    assert idx[0].tolist() == [0, 1]
    w0, w1 = 1.0 / (5.0 + 1.0), 1.0 / (math.sqrt(125.0) + 1.0)
    x = 10.0 * w1 / (w0 + w1)
    p, fl, spread = fmap.predict([[-55.0, -60.0]])
    np.testing.assert_allclose(p[0], [x, 0.0], rtol=1e-12)
    assert fl[0] == 0
    np.testing.assert_allclose(spread[0], math.sqrt((w0 * x**2 + w1 * (10.0 - x) ** 2) / (w0 + w1)))
    # k = 3 from one search equals predict with k = 3
    by_k = fmap.predict_ks([[-55.0, -60.0]], [1, 3])
    np.testing.assert_allclose(by_k[1][0], [[0.0, 0.0]])
    np.testing.assert_allclose(by_k[3][0], fmap.predict([[-55.0, -60.0]], k=3)[0])


def test_missing_transmitters_take_the_floor_value_and_unheard_ones_add_nothing():
    # a third transmitter heard by no map vector and not by the query changes nothing
    base = FingerprintMap(k=3, missing_dbm=-100.0).fit(_R, _XY, _FL)
    extra = FingerprintMap(k=3, missing_dbm=-100.0).fit(np.column_stack([_R, [NAN] * 3]), _XY, _FL)
    np.testing.assert_allclose(extra.kneighbors([[-55.0, -60.0, NAN]])[0],
                               base.kneighbors([[-55.0, -60.0]])[0])
    # transmitter b not heard by the query counts as -100 dBm: distances to [-55, -100]
    d, idx = base.kneighbors([[-55.0, NAN]])
    np.testing.assert_allclose(d[0], sorted([math.hypot(5, 40), math.hypot(5, 50),
                                             math.hypot(15, 30)]))
    assert idx[0].tolist() == [2, 0, 1]  # r2 (-70, -70) is now the nearest
    # RSS weaker than the floor is clipped to it (a barely heard transmitter = not heard)
    np.testing.assert_allclose(base.kneighbors([[-55.0, -120.0]])[0], d)


def test_floor_by_weighted_vote_not_by_the_nearest_neighbour():
    r = np.array([[-50.0], [-51.5], [-48.5]])
    fmap = FingerprintMap(k=3, eps_db=1e-9).fit(r, np.zeros((3, 2)), [1, 0, 0])
    # query -49: floor 1 at d = 1 (w = 1), floor 0 twice at d = 2.5 and 0.5 ... make it explicit:
    # d = [1.0, 2.5, 0.5] -> w = [1, 0.4, 2]: floor 0 gets 2.4 > 1
    assert fmap.predict([[-49.0]])[1][0] == 0
    # query -50.5: d = [0.5, 1.0, 2.0] -> w = [2, 1, 0.5]: floor 1 gets 2 > 1.5
    assert fmap.predict([[-50.5]])[1][0] == 1
    # a tie goes to the nearest neighbour's floor: d = [1, 2, 2] -> w = [1, .5, .5]
    tie = FingerprintMap(k=3, eps_db=1e-12).fit(np.array([[-50.0], [-53.0], [-53.0]]),
                                                np.zeros((3, 2)), [1, 0, 0])
    assert tie.predict([[-51.0]])[1][0] == 1


def test_equal_distances_keep_map_order_and_k_is_capped():
    fmap = FingerprintMap(k=10).fit(np.array([[-60.0], [-60.0], [-60.0]]),
                                    [[0, 0], [2, 0], [4, 0]], [0, 0, 0])
    dist, idx = fmap.kneighbors([[-60.0]], k=2)
    assert idx[0].tolist() == [0, 1]
    p, _, spread = fmap.predict([[-60.0]])  # k = 10 capped at the 3 vectors: the mean
    np.testing.assert_allclose(p[0], [2.0, 0.0])
    np.testing.assert_allclose(spread[0], math.sqrt(8.0 / 3.0))


@pytest.mark.parametrize(("call", "match"), [
    (lambda: FingerprintMap(k=0), "k must be an integer >= 1"),
    (lambda: FingerprintMap(missing_dbm=5.0), "missing_dbm"),
    (lambda: FingerprintMap().fit([-50.0, -60.0], _XY[:2], [0, 0]), "2-D"),
    (lambda: FingerprintMap().fit(_R, _XY[:2], _FL), r"xy_m must be finite with shape \(3, 2\)"),
    (lambda: FingerprintMap().fit(_R, _XY, [0, 0.5, 1]), "floor must be"),
    (lambda: FingerprintMap().fit(_R, _XY, _FL, ["a", "a"]), "unique transmitter ids"),
    (lambda: FingerprintMap().fit(-_R, _XY, _FL), r"dBm within \[-130, 0\]"),
    (lambda: FingerprintMap().fit([[NAN, NAN], [-50, -50], [-60, NAN]], _XY, _FL),
     r"1 row\(s\) hear no transmitter \(first: row 0\)"),
    (lambda: FingerprintMap().fit(_R, _XY, _FL).predict([[-50.0, -50.0, -50.0]]),
     "expected 2 columns"),
    (lambda: FingerprintMap().fit(_R, _XY, _FL).predict([[-50.0, -50.0], [NAN, NAN]]),
     r"first: row 1"),
    (lambda: FingerprintMap().fit(_R, _XY, _FL).predict([[-50.0, np.inf]]), "inf"),
])
def test_bad_input_raises_input_error(call, match):
    with pytest.raises(InputError, match=match):
        call()


def test_predict_before_fit_raises():
    with pytest.raises(NotFittedError, match="call fit first"):
        FingerprintMap().predict([[-50.0]])


def _scans(t, ids, rss, device):
    t = np.asarray(t, float)
    _, sid = np.unique(t, return_inverse=True)
    return WifiScans(t, sid, np.asarray(ids), np.asarray(rss, float), device)


def test_epoch_vectors_are_causal_windows_with_means():
    # WiFi scans at 0.5 s and 4.5 s (AP a both times: -60 then -70; AP b only at 4.5 s: -80)
    wifi = _scans([0.5, 4.5, 4.5], ["a", "a", "b"], [-60, -70, -80], "wifi")
    # a BLE advertisement at exactly 3.0 s
    ble = _scans([3.0], ["B1"], [-90], "ble")
    v = epoch_rss({"wifi": wifi, "ble": ble}, {"wifi": 4.0, "ble": 1.0}, 0.0, 6.0)
    assert v.transmitters == ["ble:B1", "wifi:a", "wifi:b"]
    np.testing.assert_allclose(v.t_s, np.arange(1.0, 8.0))  # epoch k ends at k + 1
    a = v.rss_dbm[:, 1]
    # epoch ends 1..4 hold the 0.5 s scan ((t-4, t] contains 0.5); 5..7 hold 4.5; 8 would not
    np.testing.assert_allclose(a, [-60, -60, -60, -60, -70, -70, -70])
    np.testing.assert_allclose(v.rss_dbm[:, 2], [NAN] * 4 + [-80] * 3)
    # the advertisement at 3.0 is in the epoch ending at 3.0 (closed end) and not the one at 4.0
    # (open start of (3, 4])
    np.testing.assert_allclose(v.rss_dbm[:, 0], [NAN, NAN, -90, NAN, NAN, NAN, NAN])
    np.testing.assert_allclose(v.t_meas_s[:2], [0.5, 0.5])
    np.testing.assert_allclose(v.t_meas_s[2], (0.5 + 3.0) / 2)
    # a 6 s window over both scans averages a: (-60 - 70) / 2 at the epoch ending at 6 (0.5 in
    # (0, 6]); WiFi only (BLE not selected); columns fixed by the caller, unknown ones NaN
    w = epoch_rss({"wifi": wifi, "ble": ble}, {"wifi": 6.0}, 0.0, 6.0, ["wifi:a", "wifi:zz"])
    assert w.transmitters == ["wifi:a", "wifi:zz"]
    np.testing.assert_allclose(w.rss_dbm[5, 0], -65.0)
    np.testing.assert_allclose(w.rss_dbm[6, 0], -70.0)  # (1, 7] no longer holds 0.5
    assert np.isnan(w.rss_dbm[:, 1]).all()
    assert w.heard.tolist() == [True] * 7


def test_epoch_rss_inputs_and_helpers():
    wifi = _scans([0.0, 2.0, 2.0, 6.0], ["a", "a", "b", "a"], [-60, -61, -62, -63], "wifi")
    assert scan_interval_s(wifi) == 2.0 * 1.5  # intervals 2 and 4: median 3
    with pytest.raises(InputError, match="no receiver kind"):
        epoch_rss({"wifi": wifi}, {}, 0.0, 5.0)
    with pytest.raises(InputError, match="window of 'wifi' must be > 0"):
        epoch_rss({"wifi": wifi}, {"wifi": 0.0}, 0.0, 5.0)
    empty = epoch_rss({}, {"wifi": 4.0}, 0.0, 2.5)
    assert empty.rss_dbm.shape == (3, 0) and not empty.heard.any()
    out = align_columns([[1.0, 2.0]], ["x", "y"], ["y", "z", "x"])
    np.testing.assert_allclose(out, [[2.0, NAN, 1.0]])


def test_a_search_around_a_prior_only_takes_the_vectors_within_its_radius():
    fmap = FingerprintMap(k=2, eps_db=1.0).fit(_R, _XY, _FL, ["a", "b"])
    q = [[-55.0, -60.0]]
    near0 = fmap.predict(q, centers_m=[[0.0, 0.0]], radius_m=1.0)  # only map row 0 is near
    np.testing.assert_allclose(near0[0], [_XY[0]])
    assert near0[2][0] == 0.0
    far = fmap.predict(q, centers_m=[[_XY[1][0], _XY[1][1]]], radius_m=1.0)  # only row 1
    np.testing.assert_allclose(far[0], [_XY[1]])
    none = fmap.predict(q, centers_m=[[500.0, 500.0]], radius_m=1.0)
    assert np.isnan(none[0]).all()
    # an infinite radius is the global search
    np.testing.assert_allclose(fmap.predict(q, centers_m=[[500.0, 500.0]],
                                            radius_m=float("inf"))[0], fmap.predict(q)[0])
