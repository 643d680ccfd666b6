"""The WiFi model of the simulator against its documented form (``pocketnav.sim.radio`` docstring).

The shadowing fields are checked against their closed-form covariance, the scan clock against its
period, and the reported RSS against the log-distance model recomputed here from the walker's
positions, with the walls' losses from an independent segment-crossing test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pocketnav.sim import REPLICA, load_scenario
from pocketnav.sim.engine import component_rng
from pocketnav.sim.radio import scan_times, shadowing_fields, simulate_wifi
from pocketnav.sim.scenario import Anchor, Wall
from pocketnav.sim.walker import simulate_motion

SMALL_OFFICE = REPLICA.parent / "small-office.toml"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SMALL_OFFICE)


@pytest.fixture(scope="module")
def motion(scenario):
    return simulate_motion(scenario.walker, scenario.path("walk"), component_rng(1, "test", "walker"))


def _quiet(scenario, anchors=None, walls=(), sensitivity_dbm=-129.0, miss_prob=0.0,
           body_loss_db=0.0):
    """The scenario reduced to the log-distance model: no shadowing, fading, offset or misses."""
    anchors = anchors if anchors is not None else tuple(
        Anchor(f"a{i}", float(x), float(y), -40.0, 0.0, 1 + (i % 13))
        for i, (x, y) in enumerate([(5, 10), (25, 10), (15, 3), (15, 17), (1, 1), (29, 19)]))
    phone = scenario.devices["phone"]
    wifi = dataclasses.replace(phone.wifi, offset_db=0.0, fading_sigma_db=0.0,
                               body_loss_db=body_loss_db, miss_prob=miss_prob,
                               sensitivity_dbm=sensitivity_dbm, scan_jitter_s=0.0)
    return dataclasses.replace(
        scenario, anchors=anchors, floor=dataclasses.replace(scenario.floor, walls=tuple(walls)),
        radio=dataclasses.replace(scenario.radio, shadowing_sigma_db=0.0),
        devices={"phone": dataclasses.replace(phone, wifi=wifi)})


def _free_space_dbm(sc, t, anchor_idx, motion):
    """``P0 - 10 alpha log10(max(d, d_min) / d0)`` at the walker's position at ``t``."""
    x = np.interp(t, motion.t_s, motion.x_m)
    y = np.interp(t, motion.t_s, motion.y_m)
    ax = np.array([a.x_m for a in sc.anchors])[anchor_idx]
    ay = np.array([a.y_m for a in sc.anchors])[anchor_idx]
    p0 = np.array([a.p0_dbm for a in sc.anchors])[anchor_idx]
    d = np.maximum(np.hypot(ax - x, ay - y), sc.radio.min_distance_m)
    return p0 - 10.0 * sc.radio.exponent * np.log10(d / sc.radio.ref_distance_m), x, y


def _crosses(p, q, a, b):
    """Whether segments p-q and a-b cross properly (rows of p, q against one segment a-b)."""
    def orient(u, v, w):
        return np.sign((v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1])
                       - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))
    a = np.broadcast_to(a, p.shape)
    b = np.broadcast_to(b, p.shape)
    return (orient(p, q, a) * orient(p, q, b) < 0) & (orient(a, b, p) * orient(a, b, q) < 0)


def _rows(sc, scans):
    ids = [a.id for a in sc.anchors]
    return np.array([ids.index(a) for a in scans.anchor_id])


# ------------------------------------------------------------------------------ shadowing fields


def test_shadowing_fields_have_the_configured_std_and_correlation(scenario):
    """Field std ``shadowing_sigma_db``; correlation ``exp(-(r / dc)^2)``: 1/e at ``r = dc``.

    Tolerance: for a Gaussian field with correlation ``rho(r)`` over an area ``A`` the sample
    variance has relative variance ``(2 / A) int rho^2 d^2r = pi dc^2 / A`` (Bartlett's formula;
    ``int exp(-2 r^2 / dc^2) d^2r = pi dc^2 / 2``), and the same bounds the variance of the lagged
    correlation; K independent fields divide it by K. Four standard errors are allowed.
    """
    dc, step, sigma = 4.0, 0.5, 4.0
    big = dataclasses.replace(
        scenario, floor=dataclasses.replace(scenario.floor, outline_m=((0.0, 0.0), (300.0, 0.0),
                                                                       (300.0, 300.0), (0.0, 300.0))),
        radio=dataclasses.replace(scenario.radio, shadowing_sigma_db=sigma,
                                  shadowing_decorrelation_m=dc, shadowing_grid_m=step))
    k = 4
    f = shadowing_fields(big, [component_rng(2, "field", str(i)) for i in range(k)])
    assert f.fields_db.shape[0] == k and f.step_m == step
    area = (f.fields_db.shape[1] * step) * (f.fields_db.shape[2] * step)
    tol = 4.0 * np.sqrt(np.pi * dc**2 / (area * k))
    v = f.fields_db
    var = float(np.mean(v * v))
    assert abs(var / sigma**2 - 1.0) < tol, (var, tol)
    assert abs(float(np.mean(v))) < 4.0 * sigma * np.sqrt(np.pi * dc**2 / (area * k))
    for lag_m, want in ((dc, np.exp(-1.0)), (2 * dc, np.exp(-4.0))):
        lag = int(round(lag_m / step))
        rho_x = float(np.mean(v * np.roll(v, lag, axis=2))) / var
        rho_y = float(np.mean(v * np.roll(v, lag, axis=1))) / var
        assert abs(rho_x - want) < tol and abs(rho_y - want) < tol, (lag_m, rho_x, rho_y, tol)


def test_field_lookup_is_bilinear_between_grid_nodes(scenario):
    f = shadowing_fields(scenario, [component_rng(3, "field", str(i)) for i in range(2)])
    iy, ix = 7, 11
    x = f.x0_m + ix * f.step_m
    y = f.y0_m + iy * f.step_m
    k = np.array([1, 1, 0])
    got = f.at(k, np.array([x, x + 0.5 * f.step_m, x]), np.array([y, y, y + 0.25 * f.step_m]))
    g1, g0 = f.fields_db[1], f.fields_db[0]
    np.testing.assert_allclose(got, [g1[iy, ix], 0.5 * (g1[iy, ix] + g1[iy, ix + 1]),
                                     0.75 * g0[iy, ix] + 0.25 * g0[iy + 1, ix]], atol=1e-12)


def test_shadowing_fields_follow_their_generators(scenario):
    a = shadowing_fields(scenario, [component_rng(4, "x", "0"), component_rng(4, "x", "1")])
    b = shadowing_fields(scenario, [component_rng(4, "x", "1")])
    np.testing.assert_array_equal(a.fields_db[1], b.fields_db[0])
    assert not np.allclose(a.fields_db[0], a.fields_db[1])


# ------------------------------------------------------------------------------------ scan clock


def test_scan_times_without_jitter_are_one_period_apart(scenario):
    dev = dataclasses.replace(scenario.devices["phone"].wifi, scan_period_s=1.25, scan_jitter_s=0.0)
    t = scan_times(dev, 600.0, np.random.default_rng(5))
    np.testing.assert_allclose(np.diff(t), 1.25, rtol=0, atol=1e-9)
    assert 0.0 <= t[0] < 1.25
    assert t[-1] <= 600.0 - dev.scan_duration_s < t[-1] + 1.25


def test_scan_times_with_jitter_keep_the_mean_period(scenario):
    """Intervals ``period + jitter * N(0, 1)`` (clipped far out in the tail): the mean interval is the
    period within four standard errors ``4 jitter / sqrt(n)``, their std the jitter within
    ``4 jitter / sqrt(2 (n - 1))`` (the standard error of a normal sample's std)."""
    dev = dataclasses.replace(scenario.devices["phone"].wifi, scan_period_s=1.0, scan_jitter_s=0.05)
    t = scan_times(dev, 5000.0, np.random.default_rng(6))
    dt = np.diff(t)
    n = dt.size
    assert n > 4900
    assert abs(dt.mean() - 1.0) < 4 * 0.05 / np.sqrt(n)
    assert abs(dt.std(ddof=1) - 0.05) < 4 * 0.05 / np.sqrt(2 * (n - 1))
    assert dt.min() >= max(0.3 * dev.scan_period_s, dev.scan_duration_s + 1e-3)
    assert t[0] >= 0.0 and t[-1] <= 5000.0 - dev.scan_duration_s


# ---------------------------------------------------------------------------------- simulate_wifi


def test_free_space_rss_is_the_log_distance_model(scenario, motion):
    sc = _quiet(scenario)
    fields = shadowing_fields(sc, [component_rng(1, "f", a.id) for a in sc.anchors])
    w = simulate_wifi(sc, "phone", motion, fields, np.random.default_rng(7))
    assert w.device == "phone" and len(w) > 100
    k = _rows(sc, w)
    p, _, _ = _free_space_dbm(sc, w.t_s, k, motion)
    want = np.clip(np.round(p), -130.0, -1.0)
    diff = np.abs(w.rss_dbm - want)
    assert diff.max() <= 1.0 and np.mean(diff > 0) < 1e-3  # only rounding ties at x.5 may flip
    # every anchor of every scan is reported (no misses, sensitivity below every value)
    assert len(w) == len(np.unique(w.scan_id)) * len(sc.anchors)
    # rows of a scan are stamped across the scan by channel: t = scan start + duration (ch - 1) / 13
    dev = sc.devices["phone"].wifi
    ch = np.array([a.channel for a in sc.anchors])[k]
    start = w.t_s - dev.scan_duration_s * (ch - 1.0) / 13.0
    for sid in np.unique(w.scan_id)[:50]:
        assert np.ptp(start[w.scan_id == sid]) < 2e-6
    assert np.all(np.diff(w.t_s[np.r_[True, np.diff(w.scan_id) != 0]]) > 0)


def test_sensitivity_cut_is_exact(scenario, motion):
    sens = -65.0
    sc = _quiet(scenario, sensitivity_dbm=sens)
    fields = shadowing_fields(sc, [component_rng(1, "f", a.id) for a in sc.anchors])
    w = simulate_wifi(sc, "phone", motion, fields, np.random.default_rng(8))
    dev = sc.devices["phone"].wifi
    ch_all = np.array([a.channel for a in sc.anchors])
    k = _rows(sc, w)
    start = w.t_s - dev.scan_duration_s * (ch_all[k] - 1.0) / 13.0
    heard = set(zip(w.scan_id.tolist(), k.tolist(), strict=True))
    for sid in np.unique(w.scan_id):
        t0 = float(start[w.scan_id == sid][0])
        kk = np.arange(len(sc.anchors))
        p, _, _ = _free_space_dbm(sc, t0 + dev.scan_duration_s * (ch_all - 1.0) / 13.0, kk, motion)
        for j in kk:
            if abs(p[j] - sens) > 1e-6:
                assert ((int(sid), int(j)) in heard) == bool(p[j] >= sens), (sid, j, p[j])


def test_walls_subtract_their_loss_on_the_line_of_sight(scenario, motion):
    wall = Wall(((10.0, 0.0), (10.0, 20.0)), 7.0)
    sc = _quiet(scenario, walls=(wall,))
    fields = shadowing_fields(sc, [component_rng(1, "f", a.id) for a in sc.anchors])
    w = simulate_wifi(sc, "phone", motion, fields, np.random.default_rng(9))
    k = _rows(sc, w)
    p, x, y = _free_space_dbm(sc, w.t_s, k, motion)
    axy = np.array([(a.x_m, a.y_m) for a in sc.anchors])[k]
    crossed = _crosses(np.column_stack([x, y]), axy, np.array(wall.points_m[0]),
                       np.array(wall.points_m[1]))
    assert 0.1 < crossed.mean() < 0.9  # both kinds of rows occur
    want = np.clip(np.round(p - 7.0 * crossed), -130.0, -1.0)
    diff = np.abs(w.rss_dbm - want)
    assert diff.max() <= 1.0 and np.mean(diff > 0) < 1e-3


def test_miss_probabilities_combine(scenario, motion):
    """A row is kept with probability ``(1 - miss_anchor) (1 - miss_device)``: 0.7 * 0.8 = 0.56
    here, over S scans x 40 anchors Bernoulli trials (four binomial standard errors)."""
    anchors = tuple(Anchor(f"g{i}", float(2 + (i % 8) * 3.5), float(2 + (i // 8) * 4.0), -40.0,
                           0.3, 1 + (i % 13)) for i in range(40))
    sc = _quiet(scenario, anchors=anchors, miss_prob=0.2)
    fields = shadowing_fields(sc, [component_rng(1, "f", a.id) for a in sc.anchors])
    w = simulate_wifi(sc, "phone", motion, fields, np.random.default_rng(10))
    n_scans = int(w.scan_id.max()) + 1
    trials = n_scans * len(anchors)
    share = len(w) / trials
    assert abs(share - 0.56) < 4 * np.sqrt(0.56 * 0.44 / trials), (share, trials)


def test_body_shadowing_only_behind_the_walker(scenario, motion):
    """``- L max(0, -cos beta)``: no loss towards anchors ahead of the outward direction, at most L
    (phone azimuth 0 deg, no arm swing: beta = direction to the anchor - heading)."""
    loss = 10.0
    free = _quiet(scenario)
    body = _quiet(scenario, body_loss_db=loss)
    fields = shadowing_fields(free, [component_rng(1, "f", a.id) for a in free.anchors])
    a = simulate_wifi(free, "phone", motion, fields, np.random.default_rng(11))
    b = simulate_wifi(body, "phone", motion, fields, np.random.default_rng(11))
    np.testing.assert_array_equal(a.t_s, b.t_s)
    k = _rows(free, a)
    _, x, y = _free_space_dbm(free, a.t_s, k, motion)
    axy = np.array([(q.x_m, q.y_m) for q in free.anchors])[k]
    psi = np.interp(a.t_s, motion.t_s, motion.heading_rad)
    beta = np.arctan2(axy[:, 1] - y, axy[:, 0] - x) - psi
    want = np.round(loss * np.maximum(0.0, -np.cos(beta)))
    drop = a.rss_dbm - b.rss_dbm
    assert np.all(np.abs(drop - want) <= 1.0)
    ahead = np.cos(beta) > 0.05
    assert ahead.any() and (~ahead).any()
    assert np.all(drop[ahead] == 0.0)
    assert drop.max() <= loss
