"""The tightly-coupled EKF: equals a filterpy EKF, streaming == batch, ranges below 3 anchors, gate,
beats the loosely-coupled EKF on independent range noise, no-WiFi sessions, bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pocketnav.errors import ConfigError, InputError, PocketnavError
from pocketnav.frames import wrap_angle
from pocketnav.fusion.config import EkfConfig, TcEkfConfig
from pocketnav.fusion.ekf import measurement_arrays
from pocketnav.fusion.ekf_hb import HeadingBiasEkf, run_ekf_hb
from pocketnav.fusion.ekf_tc import TcEkf, run_ekf_tc, tc_track
from pocketnav.fusion.filterpy_models import FilterpyTcEkf
from pocketnav.fusion.methods import FusionInputs
from pocketnav.records import Landmarks, Trajectory
from pocketnav.rss.ranges import EpochRanges, epoch_ranges
from pocketnav.session import Session
from pocketnav.tuning import tune_filter


def _walk(n: int = 400, seed: int = 0, sigma_d: float = 2.0, outlier_share: float = 0.0,
          heard_p=(0.1, 0.25, 0.25, 0.2, 0.2)):
    """A slow circle (heading crosses +pi) in a field of 24 anchors; each epoch hears 0-4 random
    anchors within 45 m with independent Gaussian range noise (plus optional +30 m outliers); the
    PDR heading drifts 0.1 deg/s."""
    rng = np.random.default_rng(seed)
    dt = 1.0 + rng.uniform(-0.05, 0.05, n)
    t = 5.0 + np.cumsum(dt)
    psi = wrap_angle(3.0 + 0.02 * np.arange(n))
    v = 1.2 + 0.1 * np.sin(np.arange(n) / 25.0)
    xy = np.cumsum(np.column_stack([v * dt * np.cos(psi), v * dt * np.sin(psi)]), axis=0)
    lo, hi = xy.min(axis=0) - 10, xy.max(axis=0) + 10
    anchors = rng.uniform(lo, hi, (24, 2))
    off, aidx, dd = [0], [], []
    for k in range(n):
        dist = np.hypot(*(anchors - xy[k]).T)
        near = np.flatnonzero(dist < 45.0)
        m = min(rng.choice(5, p=heard_p), len(near))
        pick = rng.choice(near, m, replace=False)
        for j in pick:
            e = rng.normal(0, sigma_d) + (30.0 if rng.random() < outlier_share else 0.0)
            aidx.append(j)
            dd.append(max(dist[j] + e, 0.1))
        off.append(len(aidx))
    aidx = np.array(aidx, dtype=np.int64)
    d = np.array(dd)
    s = np.full(len(d), sigma_d)
    v_m = v + rng.normal(0, 0.05, n)
    h_m = wrap_angle(psi + np.deg2rad(0.1) * (t - t[0]) + rng.normal(0, 0.03, n))
    return dict(t=t, xy=xy, v=v_m, h=h_m, offsets=np.array(off, dtype=np.int64),
                axy=anchors[aidx], d=d, s=s, anchor=aidx, x0=np.array([0.0, 0.0, 1.0, 3.0]))


def _rmse(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.mark.parametrize("cfg", [
    TcEkfConfig(),
    TcEkfConfig(huber_c=1.5, order="given", gate_chi2=0.0, range_r0_m2=2.0),
    TcEkfConfig(huber_c=2.0, gate_chi2=3.84, range_k=1.5, min_dist_m=2.0),
    # a Huber threshold below 1 sigma is still Huber (mutation survivor: huber_c > 1 as the switch)
    TcEkfConfig(huber_c=0.5, gate_chi2=0.0),
])
def test_tc_equals_filterpy(cfg):
    w = _walk(n=250, seed=2, outlier_share=0.08)
    w["v"][7] = np.nan  # an epoch without the PDR speed
    ours = TcEkf(w["x0"], cfg)
    ref = FilterpyTcEkf(w["x0"], cfg)
    t_prev = 5.0
    gated = 0
    for k in range(len(w["t"])):
        ours.predict(w["t"][k] - t_prev)
        ref.predict(w["t"][k] - t_prev)
        t_prev = w["t"][k]
        a, b = w["offsets"][k], w["offsets"][k + 1]
        e1 = ours.update(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b])
        e2, dof, nu, ng = ref.update_epoch(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b])
        np.testing.assert_allclose(ours.x, ref.f.x.ravel(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.P, ref.f.P, rtol=0, atol=1e-9)
        assert abs(e1 - e2) < 1e-9
        assert (ours.dof, ours.n_used, ours.n_gated) == (dof, nu, ng)
        gated += ng
    if cfg.gate_chi2 > 0:
        assert gated > 0  # the outliers exercised the gate


def test_streaming_equals_batch():
    cfg = TcEkfConfig(huber_c=2.0)
    w = _walk(seed=4, outlier_share=0.05)
    run = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"], cfg)
    f = TcEkf(w["x0"], cfg)
    t_prev = 5.0
    for k in range(len(w["t"])):
        f.predict(w["t"][k] - t_prev)
        t_prev = w["t"][k]
        a, b = w["offsets"][k], w["offsets"][k + 1]
        nis = f.update(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b])
        assert np.array_equal(f.x, run.x[k])
        assert np.array_equal(f.P, run.P[k])
        assert (np.isnan(nis) and np.isnan(run.nis[k])) or nis == run.nis[k]
        assert (f.dof, f.n_used, f.n_gated) == (run.dof[k], run.n_ranges_used[k], run.n_ranges_gated[k])
    assert run.range_used.sum() == run.n_ranges_used.sum()
    # the separate PDR / range calls are the combined update
    g = TcEkf(w["x0"], cfg)
    g.predict(1.0)
    g.update_pdr(w["v"][0], w["h"][0])
    g.update_ranges(w["axy"][:3], w["d"][:3], w["s"][:3])
    h = TcEkf(w["x0"], cfg)
    h.predict(1.0)
    h.update(w["v"][0], w["h"][0], w["axy"][:3], w["d"][:3], w["s"][:3])
    assert np.array_equal(g.x, h.x) and np.array_equal(g.P, h.P)


@pytest.mark.parametrize("n_anchors", [1, 2])
def test_one_or_two_anchors_move_the_position(n_anchors):
    cfg = TcEkfConfig(gate_chi2=0.0)
    f = TcEkf([0.0, 0.0, 1.0, 0.0], cfg)
    f.predict(1.0)
    prior = f.x.copy()
    anchors = np.array([[10.0, 0.0], [1.0, 8.0]])[:n_anchors]
    true_p = np.array([3.0, 1.5])  # the filter thinks it is at (1, 0)
    d = np.hypot(*(anchors - true_p).T)
    f.update(1.0, 0.0, anchors, d, np.full(n_anchors, 1.0))
    assert f.n_used == n_anchors and f.dof == 2 + n_anchors
    moved = f.x[:2] - prior[:2]
    assert np.hypot(*moved) > 0.3
    # it moved towards the truth along the anchors' directions
    assert np.hypot(*(f.x[:2] - true_p)) < np.hypot(*(prior[:2] - true_p))
    # the loosely-coupled filter has no fix here: speed and heading only, position (nearly) kept
    lc = HeadingBiasEkf([0.0, 0.0, 1.0, 0.0], EkfConfig())
    lc.predict(1.0)
    lc.update([np.nan, np.nan, 1.0, 0.0])
    assert np.hypot(*(lc.x[:2] - prior[:2])) < 0.05


def test_gate_rejects_a_gross_outlier_and_huber_softens_it():
    base = dict(p0_xy_m2=4.0, range_k=1.0, range_r0_m2=0.0)
    f = TcEkf([0.0, 0.0, 1.0, 0.0], TcEkfConfig(gate_chi2=6.63, **base))
    x_before, P_before = f.state()
    a = np.array([[10.0, 0.0]])
    f.update_ranges(a, [110.0], [2.0])  # 100 m too long
    assert f.n_gated == 1 and f.n_used == 0 and np.isnan(f.nis)
    assert np.array_equal(f.x, x_before) and np.array_equal(f.P, P_before)
    f.update_ranges(a, [11.0], [2.0])  # a consistent range passes the gate
    assert f.n_used == 1 and f.n_gated == 0
    # without the gate, Huber inflation pulls less than the plain update
    plain = TcEkf([0.0, 0.0, 1.0, 0.0], TcEkfConfig(gate_chi2=0.0, huber_c=0.0, **base))
    hub = TcEkf([0.0, 0.0, 1.0, 0.0], TcEkfConfig(gate_chi2=0.0, huber_c=2.0, **base))
    plain.update_ranges(a, [40.0], [2.0])
    hub.update_ranges(a, [40.0], [2.0])
    assert 0 < abs(hub.x[0]) < abs(plain.x[0])


def test_near_zero_distance_does_not_blow_up():
    f = TcEkf([5.0, 5.0, 1.0, 0.0], TcEkfConfig(gate_chi2=0.0))
    f.update_ranges([[5.0, 5.0], [5.0 + 1e-12, 5.0]], [0.0, 0.5], [1.0, 1.0])
    assert np.all(np.isfinite(f.x)) and np.all(np.isfinite(f.P))
    assert np.all(np.linalg.eigvalsh(f.P) > 0)


def test_beats_the_loosely_coupled_ekf_on_independent_range_noise():
    w = _walk(n=600, seed=11, sigma_d=2.5)
    tc = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"],
                    TcEkfConfig(range_r0_m2=0.0, gate_chi2=0.0, q_bias_rad2ps=1e-5))
    r_tc = _rmse(tc.x[:, :2], w["xy"])
    from pocketnav.rss.wls import wls_csr

    fx = wls_csr(w["offsets"], w["anchor"], w["axy"], w["d"], w["s"])
    assert 0.3 < np.mean(np.isfinite(fx.xy_m[:, 0])) < 0.7
    # the loosely-coupled filter with its best fix variance (chosen on the truth: favours it)
    r_lc = np.inf
    for r_xy in (2.0, 4.0, 9.0, 16.0, 36.0):
        cfg = EkfConfig(r_xy_m2=r_xy, q_bias_rad2ps=1e-5, q_psi_rad2ps=0.2, r_psi_rad2=0.04)
        z, R, mask = measurement_arrays(fx.xy_m, w["v"], w["h"], cfg)
        lc = run_ekf_hb(w["x0"], 5.0, w["t"], z, R, mask, cfg)
        r_lc = min(r_lc, _rmse(lc.x[:, :2], w["xy"]))
    assert r_tc < 0.85 * r_lc, (r_tc, r_lc)


def _inputs_of(w) -> FusionInputs:
    return FusionInputs(t0_s=5.0, t_s=w["t"], start_pose=(0.0, 0.0, 3.0), imu=object(),
                        imu_xy_m=np.zeros((len(w["t"]), 2)), v_mps=w["v"], heading_rad=w["h"])


def _ranges_of(w) -> EpochRanges:
    return EpochRanges(w["t"], w["offsets"], w["axy"], w["d"], w["s"], w["anchor"],
                       np.ones(len(w["d"]), dtype=np.int64), "wls-smart")


def test_tc_track_and_tuning_on_a_synthetic_calibration_walk():
    w = _walk(n=300, seed=5, sigma_d=2.0, outlier_share=0.05)
    inp, rg = _inputs_of(w), _ranges_of(w)
    tr, run = tc_track(inp, rg, "ekf-smart-tc", TcEkfConfig())
    assert tr.method == "ekf-smart-tc" and np.all(tr.has_fix) and tr.cov_m2.shape == (300, 2, 2)
    for k in ("nis", "nis_dof", "n_ranges_used", "n_ranges_gated", "heading_bias_rad", "n_anchors"):
        assert tr.extra[k].shape == (300,)
    assert np.array_equal(tr.extra["n_ranges_used"] + tr.extra["n_ranges_gated"], rg.n_per_epoch)
    truth = Trajectory(w["t"], w["xy"][:, 0], w["xy"][:, 1], "truth", heading_rad=np.zeros(300))
    s = Session(meta={}, truth=truth,
                landmarks=Landmarks(w["t"][[0, -1]], w["xy"][[0, -1], 0], w["xy"][[0, -1], 1]))
    grid = {"range_k": (0.25, 0.5), "gate_chi2": (0.0, 10.83)}  # k far too small: extended up
    base = TcEkfConfig(huber_c=0.0, range_r0_m2=0.0)
    inp.ranges["wls-smart"] = rg
    res = tune_filter(s, None, "ekf_tc", inputs=inp, grid=grid, base=base, methods=("ekf-smart-tc",))
    assert res.scored_against == "truth"
    assert res.config.range_k > 0.5 and any(r.get("extended") == "range_k" for r in res.table)
    assert res.score_m == min(r["score_m"] for r in res.table)
    d = res.to_dict()
    assert d["grid_size"] == len(res.table) and TcEkfConfig.from_dict(d["config"]) == res.config


def test_epoch_ranges_of_the_replica_and_no_wifi_dead_reckoning(replica_dir):
    import warnings

    from pocketnav.calibration import calibrate
    from pocketnav.fusion.methods import filter_track, prepare_inputs
    from pocketnav.rss import wls_fixes
    from pocketnav.session import read_session

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calib = read_session(replica_dir / "calibration")
        model = calibrate([calib])
        res = tune_filter(calib, model, "ekf_tc",
                          grid={"range_k": (1.0, 2.0), "gate_chi2": (0.0, 6.63)})
        assert res.score_m < 10.0 and res.scored_against == "truth"
        assert TcEkfConfig.from_dict(res.to_dict()["config"]) == res.config
        json.dumps(res.to_dict())  # JSON-ready for the model file
        s = read_session(replica_dir / "path3")
        for method in ("wls-smart", "wls-phone"):
            rg = epoch_ranges(s, model, method)
            fx = wls_fixes(s, model, method)
            assert np.allclose(rg.t_s, fx.t_s)
            assert np.array_equal(rg.n_anchors, fx.extra["n_anchors"].astype(int))
            assert len(rg) > 0 and np.all(rg.sigma_m > 0) and np.all(np.isfinite(rg.d_m))
            if method == "wls-phone":
                assert np.all(rg.case == 1)  # phone-only observations
        inp = prepare_inputs(s, model, ["imu", "ekf-smart"])
        tr, run = tc_track(inp, epoch_ranges(s, model, "wls-smart"), "ekf-smart-tc")
        below3 = (rg.n_anchors > 0) & (rg.n_anchors < 3)
        assert below3.any() and np.all(run.n_ranges_used[below3] + run.n_ranges_gated[below3] > 0)
        # no WiFi: no ranges, a note, and the filter runs on speed and heading alone (dead
        # reckoning), the same track as the loosely-coupled heading-bias EKF without fixes
        s.wifi = {}
        empty = epoch_ranges(s, model, "wls-smart")
        assert len(empty) == 0 and empty.notes and "no WiFi" in empty.notes[0]
        inp0 = prepare_inputs(s, model, ["imu", "ekf-smart-hb"])
        cfg = TcEkfConfig()
        tr0, run0 = tc_track(inp0, empty, "ekf-smart-tc", cfg)
        assert np.all(tr0.has_fix) and np.all(run0.dof <= 2) and run0.n_ranges_used.sum() == 0
        hb = EkfConfig(q_xy_m2ps=cfg.q_xy_m2ps, q_v_m2ps3=cfg.q_v_m2ps3, q_psi_rad2ps=cfg.q_psi_rad2ps,
                       q_bias_rad2ps=cfg.q_bias_rad2ps, r_v_m2ps2=cfg.r_v_m2ps2,
                       r_psi_rad2=cfg.r_psi_rad2, p0_xy_m2=cfg.p0_xy_m2, p0_v_m2ps2=cfg.p0_v_m2ps2,
                       p0_psi_rad2=cfg.p0_psi_rad2, p0_bias_rad2=cfg.p0_bias_rad2)
        dr, _ = filter_track(inp0, "ekf-smart-hb", hb)
        np.testing.assert_allclose(tr0.xy_m, dr.xy_m, rtol=0, atol=1e-9)
        assert epoch_ranges(s, None, "wls-smart").notes


def test_bad_inputs_raise_pocketnav_errors():
    with pytest.raises(ConfigError):
        TcEkfConfig(range_k=0.0)
    with pytest.raises(ConfigError):
        TcEkfConfig(order="farthest")
    with pytest.raises(ConfigError):
        TcEkfConfig(gate_chi2=float("nan"))
    with pytest.raises(ConfigError):
        TcEkfConfig.from_dict({"range_q": 1.0})
    assert TcEkfConfig.from_dict(TcEkfConfig().to_dict()) == TcEkfConfig()
    with pytest.raises(InputError):
        TcEkf([0.0, 0.0, 1.0])
    f = TcEkf([0.0, 0.0, 1.0, 0.0])
    with pytest.raises(InputError):
        f.predict(-1.0)
    with pytest.raises(InputError):
        f.update(1.0, 0.0, [[0.0, 0.0]], [1.0, 2.0], [1.0, 1.0])
    with pytest.raises(InputError):
        f.update_ranges([[0.0, 0.0]], [1.0], [0.0])  # sigma must be > 0
    with pytest.raises(InputError):
        f.update_ranges([[0.0, 0.0]], [np.nan], [1.0])
    with pytest.raises(InputError):
        f.update(1.0, 0.0, [[0.0, 0.0]], [1.0], None)
    w = _walk(n=20, seed=1)
    args = (w["x0"], 5.0, w["t"], w["v"], w["h"])
    with pytest.raises(InputError):
        run_ekf_tc(*args, w["offsets"][:-1], w["axy"], w["d"], w["s"])
    with pytest.raises(InputError):
        run_ekf_tc(w["x0"], 5.0, w["t"][::-1], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"])
    with pytest.raises(InputError):
        run_ekf_tc(*args, w["offsets"].astype(float), w["axy"], w["d"], w["s"])
    with pytest.raises(PocketnavError):
        tc_track(_inputs_of(w), EpochRanges.empty(w["t"][:-1], "wls-smart", "x"), "ekf-smart-tc")
    with pytest.raises(InputError):
        EpochRanges(w["t"], w["offsets"] + 1, w["axy"], w["d"], w["s"], w["anchor"], w["anchor"], "x")
    with pytest.raises(ConfigError):
        epoch_ranges(Session(meta={}), None, "wls-magic")


# ------------------------------------------------------------------------ per-anchor range biases

_BIAS_CFGS = [
    TcEkfConfig(range_bias_sigma_m=3.0, range_bias_tau_s=40.0),
    TcEkfConfig(range_bias_sigma_m=1.5, range_bias_tau_s=300.0, huber_c=2.0, order="nearest",
                gate_chi2=6.63, range_r0_m2=1.0),
]


@pytest.mark.parametrize("cfg", _BIAS_CFGS)
def test_range_bias_equals_filterpy(cfg):
    w = _walk(n=200, seed=2, outlier_share=0.08)
    w["v"][7] = np.nan
    w["h"][9] = np.nan
    ours = TcEkf(w["x0"], cfg, n_anchors=24)
    ref = FilterpyTcEkf(w["x0"], cfg, n_anchors=24)
    assert ours.x.shape == (29,) and ours.n_bias == 24
    t_prev = 5.0
    for k in range(len(w["t"])):
        ours.predict(w["t"][k] - t_prev)
        ref.predict(w["t"][k] - t_prev)
        t_prev = w["t"][k]
        a, b = w["offsets"][k], w["offsets"][k + 1]
        e1 = ours.update(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b],
                         w["anchor"][a:b])
        e2, dof, nu, ng = ref.update_epoch(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b],
                                           w["s"][a:b], w["anchor"][a:b])
        np.testing.assert_allclose(ours.x, ref.f.x.ravel(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.P, ref.f.P, rtol=0, atol=1e-9)
        assert abs(e1 - e2) < 1e-9
        assert (ours.dof, ours.n_used, ours.n_gated) == (dof, nu, ng)
    assert np.any(np.abs(ours.x[5:]) > 0.1)  # the biases moved


def test_range_bias_streaming_equals_batch():
    cfg = _BIAS_CFGS[1]
    w = _walk(seed=4, outlier_share=0.05)
    run = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"],
                     cfg, anchor=w["anchor"], n_anchors=24)
    assert run.x.shape == (len(w["t"]), 29) and run.range_bias_m.shape == (len(w["t"]), 24)
    f = TcEkf(w["x0"], cfg, n_anchors=24)
    t_prev = 5.0
    for k in range(len(w["t"])):
        f.predict(w["t"][k] - t_prev)
        t_prev = w["t"][k]
        a, b = w["offsets"][k], w["offsets"][k + 1]
        nis = f.update(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b],
                       w["anchor"][a:b])
        assert np.array_equal(f.x, run.x[k]) and np.array_equal(f.P, run.P[k])
        assert (np.isnan(nis) and np.isnan(run.nis[k])) or nis == run.nis[k]
        assert (f.dof, f.n_used, f.n_gated) == (run.dof[k], run.n_ranges_used[k], run.n_ranges_gated[k])
    # the separate PDR / range calls are the combined update
    g, h = TcEkf(w["x0"], cfg, 24), TcEkf(w["x0"], cfg, 24)
    g.predict(1.0)
    g.update_pdr(w["v"][0], w["h"][0])
    g.update_ranges(w["axy"][:3], w["d"][:3], w["s"][:3], w["anchor"][:3])
    h.predict(1.0)
    h.update(w["v"][0], w["h"][0], w["axy"][:3], w["d"][:3], w["s"][:3], w["anchor"][:3])
    assert np.array_equal(g.x, h.x) and np.array_equal(g.P, h.P)
    # n_anchors defaults to max(anchor) + 1
    r2 = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"],
                    cfg, anchor=w["anchor"])
    assert r2.x.shape[1] == 5 + int(w["anchor"].max()) + 1


def test_range_bias_learns_a_constant_bias_and_lowers_the_error():
    w = _walk(n=600, seed=9, sigma_d=1.5, heard_p=(0.05, 0.15, 0.3, 0.25, 0.25))
    j = int(np.bincount(w["anchor"]).argmax())
    d = w["d"].copy()
    d[w["anchor"] == j] += 5.0  # one anchor's ranges are all 5 m long (e.g. behind a wall)
    base = dict(gate_chi2=0.0, range_k=1.0)
    args = (w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], d, w["s"])
    off = run_ekf_tc(*args, TcEkfConfig(**base))
    on = run_ekf_tc(*args, TcEkfConfig(range_bias_sigma_m=3.0, range_bias_tau_s=1e4, **base),
                    anchor=w["anchor"], n_anchors=24)
    half = len(w["t"]) // 2
    assert abs(on.range_bias_m[half:, j].mean() - 5.0) < 0.6
    assert abs(on.range_bias_m[-1, j] - 5.0) < 0.6
    others = np.delete(on.range_bias_m[-1], j)
    assert np.max(np.abs(others)) < 1.5  # the unbiased anchors stay near 0
    assert _rmse(on.x[:, :2], w["xy"]) < 0.9 * _rmse(off.x[:, :2], w["xy"])
    assert _rmse(on.x[half:, :2], w["xy"][half:]) < 0.9 * _rmse(off.x[half:, :2], w["xy"][half:])


def test_range_bias_off_is_the_five_state_filter_bit_for_bit():
    from pocketnav.fusion.smoother import rts_smooth

    w = _walk(seed=6, outlier_share=0.05)
    cfg = TcEkfConfig(huber_c=2.0)
    assert not cfg.range_bias and TcEkfConfig().range_bias_sigma_m == 0.0  # off by default
    plain = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"],
                       w["s"], cfg)
    with_idx = run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"],
                          w["s"], cfg.replace(range_bias_tau_s=5.0), anchor=w["anchor"],
                          n_anchors=24)
    # the reference: the 5-state streaming filter fed epoch by epoch (its own code path, not the
    # batch loop that run_ekf_tc shares)
    f = TcEkf(w["x0"], cfg)
    n = len(w["t"])
    xs, Ps, nis, dof, nu = np.empty((n, 5)), np.empty((n, 5, 5)), np.empty(n), np.empty(n, int), \
        np.empty(n, int)
    t_prev = 5.0
    for k in range(n):
        f.predict(w["t"][k] - t_prev)
        t_prev = w["t"][k]
        a, b = w["offsets"][k], w["offsets"][k + 1]
        nis[k] = f.update(w["v"][k], w["h"][k], w["axy"][a:b], w["d"][a:b], w["s"][a:b])
        xs[k], Ps[k], dof[k], nu[k] = f.x, f.P, f.dof, f.n_used
    for run in (plain, with_idx):
        assert run.x.shape == (n, 5) and run.range_bias_m.shape == (n, 0)
        for a, b in zip((run.x, run.P, run.nis, run.dof, run.n_ranges_used), (xs, Ps, nis, dof, nu),
                        strict=True):
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        assert run.range_used.sum() == nu.sum()
    # the smoother of such a run: the call methods.py makes equals the run's own model
    s1, s2 = rts_smooth(plain, cfg.q_per_s), rts_smooth(plain)
    assert np.array_equal(s1.x, s2.x) and np.array_equal(s1.P, s2.P)


def test_range_bias_tc_track_and_bad_inputs():
    w = _walk(n=120, seed=5)
    cfg = TcEkfConfig(range_bias_sigma_m=2.0, range_bias_tau_s=60.0)
    rg = EpochRanges(w["t"], w["offsets"], w["axy"], w["d"], w["s"], w["anchor"],
                     np.ones(len(w["d"]), dtype=np.int64), "wls-smart", [], 30)
    tr, run = tc_track(_inputs_of(w), rg, "ekf-smart-tc", cfg)
    assert run.x.shape == (120, 35) and tr.extra["range_bias_rms_m"].shape == (120,)
    assert set(_ranges_of(w).__dict__) == set(rg.__dict__)
    tr0, run0 = tc_track(_inputs_of(w), _ranges_of(w), "ekf-smart-tc", TcEkfConfig())
    assert run0.x.shape == (120, 5) and "range_bias_rms_m" not in tr0.extra
    with pytest.raises(ConfigError):
        TcEkfConfig(range_bias_tau_s=0.0)
    with pytest.raises(ConfigError):
        TcEkfConfig(range_bias_sigma_m=-1.0)
    with pytest.raises(InputError, match="n_anchors"):
        TcEkf(w["x0"], cfg)
    f = TcEkf(w["x0"], cfg, n_anchors=3)
    with pytest.raises(InputError, match="anchor index"):
        f.update_ranges([[0.0, 0.0]], [1.0], [1.0])  # no anchor index
    with pytest.raises(InputError, match=r"\[0, 3\)"):
        f.update(1.0, 0.0, [[0.0, 0.0]], [1.0], [1.0], [3])
    with pytest.raises(InputError, match="integers"):
        f.update_ranges([[0.0, 0.0]], [1.0], [1.0], [0.5])
    with pytest.raises(InputError):
        run_ekf_tc(w["x0"], 5.0, w["t"], w["v"], w["h"], w["offsets"], w["axy"], w["d"], w["s"], cfg)
    with pytest.raises(InputError, match="anchor table"):
        EpochRanges(w["t"], w["offsets"], w["axy"], w["d"], w["s"], w["anchor"], w["anchor"], "x",
                    [], 2)


def test_tc_start_state_is_checked_for_shape_and_finiteness_each_alone():
    """Mutation survivor (``shape != ... or not finite`` -> ``and``): a start state of the right
    size with a NaN, and a finite one of the wrong size, are each refused; with range biases the
    state is 5 + n_anchors long, the biases starting at 0."""
    with pytest.raises(InputError, match="finite numbers"):
        TcEkf([0.0, 0.0, np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match="finite numbers"):
        TcEkf(np.zeros(7))
    cfg = TcEkfConfig(range_bias_sigma_m=2.0, range_bias_tau_s=25.0)
    with pytest.raises(InputError, match="finite numbers"):
        TcEkf(np.zeros(6), cfg, n_anchors=3)
    f = TcEkf([1.0, 2.0, 1.0, 0.5], cfg, n_anchors=3)
    np.testing.assert_array_equal(f.x, [1.0, 2.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(np.diag(f.P)[5:], [4.0, 4.0, 4.0])  # sigma^2 per bias
