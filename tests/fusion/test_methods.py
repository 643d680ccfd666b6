"""The five methods: EKF fusion of synthetic fixes + drifting PDR; names; no-WiFi sessions."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fusion_synth import _inputs
from pocketnav.errors import InputError
from pocketnav.fusion.config import EkfConfig, FusionConfig
from pocketnav.fusion.methods import (
    METHODS,
    FusionWarning,
    filter_track,
    imu_track,
    prepare_inputs,
    run_method,
    run_methods,
)
from pocketnav.records import Trajectory


def _rmse(track: Trajectory, xy: np.ndarray) -> float:
    d = track.xy_m - xy
    return float(np.sqrt(np.nanmean(np.sum(d * d, axis=1))))


def test_ekf_beats_drifting_pdr_and_noisy_fixes():
    inp, xy = _inputs()
    ekf, run = filter_track(inp, "ekf-smart", EkfConfig())
    imu = imu_track(inp)
    wls = inp.fixes["wls-smart"]
    assert ekf.method == "ekf-smart" and np.all(ekf.has_fix)
    r_ekf, r_imu, r_wls = _rmse(ekf, xy), _rmse(imu, xy), _rmse(wls, xy)
    assert r_ekf < 0.6 * r_imu, (r_ekf, r_imu)
    assert r_ekf < r_wls, (r_ekf, r_wls)
    # epochs without a fix used speed and heading only
    nofix = ~wls.has_fix
    assert np.all(run.dof[nofix] == 2) and np.all(run.dof[~nofix] == 4)
    assert np.array_equal(ekf.extra["nis_dof"], run.dof.astype(float))
    assert ekf.cov_m2 is not None and ekf.cov_m2.shape == (len(ekf), 2, 2)


def test_degenerate_fixes_update_speed_and_heading_only():
    inp, _ = _inputs(seed=4)
    fx = inp.fixes["wls-smart"]
    deg = np.zeros(len(fx))
    deg[np.flatnonzero(fx.has_fix)[::3]] = 1.0
    flagged = Trajectory(fx.t_s, fx.x_m, fx.y_m, fx.method, cov_m2=fx.cov_m2,
                         extra={**fx.extra, "degenerate": deg})
    inp.fixes["wls-smart"] = flagged
    _, run = filter_track(inp, "ekf-smart", EkfConfig())
    used = fx.has_fix & (deg == 0)
    assert np.all(run.dof[used] == 4) and np.all(run.dof[~used] == 2)
    # the same as giving the EKF no fix at those epochs
    nofix = fx.xy_m.copy()
    nofix[deg > 0] = np.nan
    inp.fixes["wls-smart"] = Trajectory(fx.t_s, nofix[:, 0], nofix[:, 1], fx.method, cov_m2=fx.cov_m2,
                                        extra=fx.extra)
    _, run2 = filter_track(inp, "ekf-smart", EkfConfig())
    assert np.array_equal(run.x, run2.x)


def test_adaptive_r_uses_fix_covariance():
    inp, xy = _inputs(seed=5)
    fixed, _ = filter_track(inp, "ekf-smart", EkfConfig(r_xy_m2=100.0))
    adaptive, _ = filter_track(inp, "ekf-smart", EkfConfig(r_xy_m2=100.0, adaptive_r=True))
    # the fix covariance (9 m^2) is the right one here: adaptive must beat a badly mis-set fixed R
    assert _rmse(adaptive, xy) < _rmse(fixed, xy)


def test_method_names_are_checked():
    assert METHODS == ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")
    with pytest.raises(InputError, match="unknown method"):
        run_method(None, None, "ekf-magic")  # type: ignore[arg-type]


def test_no_wifi_session_gives_imu_track_and_a_note(replica_dir):
    from pocketnav.session import read_session

    s = read_session(replica_dir / "path3")
    s.wifi = {}
    res = run_methods(s, None, METHODS)
    assert "imu" in res.tracks and np.all(res.tracks["imu"].has_fix)
    assert not res.tracks["wls-smart"].has_fix.any()
    assert any("no WLS fixes" in n or "no positioning model" in n for n in res.notes)
    # the EKF still runs, on speed and heading alone
    ekf = res.tracks["ekf-smart"]
    assert np.all(ekf.has_fix)
    assert np.all(ekf.extra["nis_dof"] <= 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tr = run_method(s, None, "imu")
    assert len(tr) == len(res.tracks["imu"])
    assert all(issubclass(w.category, FusionWarning) for w in caught)


def test_every_extra_method_runs_and_the_smoothers_end_where_their_filters_end(replica_dir):
    """The beyond-the-paper methods on a replica walk with a calibrated model: each is a complete
    track; an -rts track equals its filter's at the last epoch (no future to use) and differs
    before; the tightly-coupled filter also corrects in epochs with 1-2 anchors."""
    from pocketnav.calibration import calibrate
    from pocketnav.fusion.methods import TABLE, method_names
    from pocketnav.session import read_session

    model = calibrate([read_session(replica_dir / "calibration")])
    s = read_session(replica_dir / "path3")
    res = run_methods(s, model, list(TABLE))
    for m in method_names(paper=False):
        tr = res.tracks[m]
        assert np.all(tr.has_fix), m
        fm = TABLE[m]
        if fm.smoother == "rts":
            base = res.tracks[m.removesuffix("-rts")]
            np.testing.assert_array_equal(tr.xy_m[-1], base.xy_m[-1])
            assert np.nanmax(np.abs(tr.xy_m - base.xy_m)) > 0.1, m
        if fm.filter == "tight" and fm.causal:
            used = tr.extra["n_ranges_used"]
            assert np.any((used > 0) & (tr.extra["n_anchors"] < 3)), m
    # the tightly-coupled runs are the ones of the model's configuration (defaults here)
    one = run_method(s, model, "ekf-smart-tc")
    np.testing.assert_array_equal(one.xy_m, res.tracks["ekf-smart-tc"].xy_m)
    with pytest.raises(InputError, match="must be a FusionConfig"):
        run_method(s, model, "ekf-smart-tc", EkfConfig())
    inp = prepare_inputs(s, model, ["ekf-smart-tc"])
    with pytest.raises(InputError, match="expected a TcEkfConfig"):
        filter_track(inp, "ekf-smart-tc", EkfConfig())
    tuned = FusionConfig(ekf_tc=FusionConfig().ekf_tc.replace(range_k=4.0))
    other = run_method(s, model, "ekf-smart-tc", tuned)
    assert np.nanmax(np.abs(other.xy_m - one.xy_m)) > 0.01


def test_no_wifi_session_tightly_coupled_is_dead_reckoning(replica_dir):
    from pocketnav.calibration import calibrate
    from pocketnav.session import read_session

    model = calibrate([read_session(replica_dir / "calibration")])
    s = read_session(replica_dir / "path3")
    s.wifi = {}
    res = run_methods(s, model, ["ekf-smart-tc", "ekf-smart-tc-rts", "ekf-phone-tc"])
    for tr in res.tracks.values():
        assert np.all(tr.has_fix) and np.all(tr.extra["n_ranges_used"] == 0)
    assert any("no WiFi" in n for n in res.notes)
    # each WLS method says it had no WiFi, the two-receiver one too (mutation survivor: the note
    # came only from wls-phone's check, wls-smart went on to range nothing)
    res = run_methods(s, model, ["wls-smart", "ekf-smart"])
    assert "wls-smart: no WiFi from phone or watch in the session: no WLS fixes; the EKF runs on " \
        "PDR speed and heading alone" in res.notes, res.notes
    assert not res.tracks["wls-smart"].has_fix.any() and np.all(res.tracks["ekf-smart"].has_fix)
    # the watch alone still gives wls-smart its fixes; wls-phone has none and says so
    s = read_session(replica_dir / "path3")
    del s.wifi["phone"]
    res = run_methods(s, model, ["wls-smart", "wls-phone"])
    assert res.tracks["wls-smart"].has_fix.any()
    assert not any(n.startswith("wls-smart:") for n in res.notes), res.notes
    assert "wls-phone: no WiFi from phone in the session: no WLS fixes" in res.notes, res.notes
    # without a model, strict: the error names the methods that need the missing fixes, only them
    with pytest.raises(InputError, match=r"^ekf-phone, wls-phone needs a positioning model"):
        run_methods(s, None, ["ekf-smart", "ekf-phone", "wls-phone"], strict=True)
