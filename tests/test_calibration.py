"""Calibration on synthetic sessions, the model file round trip, wls_fixes and the calibrate CLI."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from pocketnav.calibration import CalibrationConfig, calibrate, labelled_observations
from pocketnav.cli import main
from pocketnav.errors import ConfigError, InputError
from pocketnav.model import FORMAT_VERSION, load_model, save_model
from pocketnav.records import Landmarks
from pocketnav.rss import CASES, estimate_ranges, wls_fixes
from pocketnav.session import write_session
from rss_synth import make_session


@pytest.fixture(scope="module")
def cal_session():
    return make_session(1, 900, "cal")


@pytest.fixture(scope="module")
def model(cal_session):
    return calibrate([cal_session], CalibrationConfig(gmm_max_components=4))


@pytest.fixture(scope="module")
def test_session():
    return make_session(2, 500, "test")


def test_calibration_recovers_path_loss_and_fits_every_case(model):
    pl = model.rss.pathloss
    assert set(pl) == {"phone", "watch"}
    # the synthetic building's exponent is 2.2; the watch is 4 dB weaker
    assert abs(pl["phone"].alpha_ - 2.2) < 0.25
    assert 2.0 < pl["phone"].p0_dbm_ - pl["watch"].p0_dbm_ < 6.0
    assert set(model.rss.gmm) == {"A", "B", "C", "phone"}
    fs = model.fit_stats["feature_selection"]
    assert fs["chosen"] == min(fs["pooled_nll"], key=fs["pooled_nll"].get)
    assert set(fs["pooled_nll"]) == {"log10d", "d"} and set(fs["per_case"]) == {"A", "B", "C", "phone"}
    assert all(g.feature == fs["chosen"] for g in model.rss.gmm.values())
    by = {k: g["components_by"] for k, g in model.fit_stats["gmm"].items()}
    n = {k: g["n"] for k, g in model.fit_stats["gmm"].items()}
    assert all((by[k] == "bic") == (n[k] >= 2000) for k in by)
    assert CalibrationConfig(gmm_bic_min_count=0).gmm_bic_min_count == 0
    assert model.inputs[0]["positions"] == "truth"


def test_case_a_ranging_beats_case_b(model, test_session):
    lo = labelled_observations(test_session, ("phone", "watch"), model.rss.window_s)
    d, s = estimate_ranges(lo.obs, test_session.anchors, model.rss, "gmm")
    err = {c: np.abs(d - lo.d_m)[lo.obs.case == i] for i, c in enumerate(CASES)}
    assert np.sqrt(np.mean(err["A"] ** 2)) < np.sqrt(np.mean(err["B"] ** 2))
    assert np.all(s > 0)


def _rmse(tr, session):
    ref = np.column_stack([np.interp(tr.t_s, session.truth.t_s, session.truth.x_m),
                           np.interp(tr.t_s, session.truth.t_s, session.truth.y_m)])
    e = np.hypot(*(tr.xy_m - ref).T)
    return float(np.sqrt(np.nanmean(e**2)))


def test_wls_fixes_grid_and_smart_beats_phone(model, test_session):
    tracks = {m: wls_fixes(test_session, model, m) for m in ("wls-phone", "wls-smart", "wls-phone-gmm")}
    n = len(tracks["wls-phone"])
    for tr in tracks.values():
        assert len(tr) == n and tr.cov_m2.shape == (n, 2, 2)
        assert set(tr.extra) >= {"n_anchors", "degenerate"}
        nofix = ~tr.has_fix
        assert np.all(np.isnan(tr.cov_m2[nofix]))
        assert np.all(tr.extra["n_anchors"][tr.has_fix] >= 3)
    assert tracks["wls-smart"].has_fix.sum() >= tracks["wls-phone"].has_fix.sum()
    assert _rmse(tracks["wls-smart"], test_session) < _rmse(tracks["wls-phone"], test_session)
    with pytest.raises(ConfigError):
        wls_fixes(test_session, model, "wls-tablet")


def test_round_trip_is_exact(model, test_session, tmp_path):
    p = save_model(model, tmp_path / "m.json")
    m2 = load_model(p)
    for meth in ("wls-phone", "wls-smart", "wls-phone-gmm"):
        a, b = wls_fixes(test_session, model, meth), wls_fixes(test_session, m2, meth)
        np.testing.assert_array_equal(a.xy_m, b.xy_m)
        np.testing.assert_array_equal(a.cov_m2, b.cov_m2)
    d = json.loads(p.read_text())
    assert d["format"] == "pocketnav-model" and d["format_version"] == FORMAT_VERSION
    assert d["config"]["window_s"] == model.rss.window_s and d["inputs"][0]["name"] == "cal"
    assert len(d["rss"]["gmm"]["A"]["weights"]) == model.rss.gmm["A"].n_components_


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.update(format_version=99), "format_version"),
    (lambda d: d.update(format="something-else"), "not a pocketnav model"),
    (lambda d: d["rss"].pop("gmm"), "gmm"),
    (lambda d: d["rss"]["gmm"]["A"].update(covariances=[[[1.0]]]), "shapes"),
    (lambda d: d["rss"]["pathloss"]["phone"].update(alpha=-1.0), "alpha"),
])
def test_malformed_model_files(model, tmp_path, mutate, match):
    d = model.to_dict()
    d = json.loads(json.dumps(d))
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=match) as ei:
        load_model(p)
    assert str(p) in str(ei.value)


def test_not_json_and_missing(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(InputError, match="JSON"):
        load_model(p)
    with pytest.raises(InputError, match="not found"):
        load_model(tmp_path / "nope.json")


def test_landmark_reference_when_no_truth():
    s = make_session(4, 400, "lm")
    s.truth = None
    s.landmarks = Landmarks(s.landmarks.t_s, s.landmarks.x_m, s.landmarks.y_m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = calibrate([s], CalibrationConfig(gmm_max_components=2, feature="log10d"))
    assert m.inputs[0]["positions"] == "landmark reference"
    assert abs(m.rss.pathloss["phone"].alpha_ - 2.2) < 0.4
    s.landmarks = None
    with pytest.raises(InputError, match="landmark"):
        calibrate([s])


def test_per_anchor_models_need_enough_data(cal_session):
    m = calibrate([cal_session], CalibrationConfig(per_anchor=True, per_anchor_min_count=100,
                                                    gmm_components=2, feature="log10d"))
    per = m.rss.pathloss_per_anchor["phone"]
    assert len(per) >= 1 and all(p.n_ >= 100 for p in per.values())
    assert m.rss.pathloss_for("phone", "not-an-anchor") is m.rss.pathloss["phone"]


def test_cli_calibrate(cal_session, tmp_path, capsys):
    folder = write_session(cal_session, tmp_path / "cal")
    out = tmp_path / "model.json"
    rc = main(["calibrate", str(folder), "--out", str(out), "--components", "2", "--feature", "log10d"])
    assert rc == 0, capsys.readouterr().err
    m = load_model(out)
    assert m.rss.gmm["A"].n_components_ == 2
    assert "wrote" in capsys.readouterr().out
    rc = main(["calibrate", str(tmp_path / "missing"), "--out", str(tmp_path / "m2.json")])
    assert rc == 2 and not (tmp_path / "m2.json").exists()
    rc = main(["calibrate", str(folder), "--out", str(tmp_path / "m3.json"), "--feature", "cm"])
    assert rc == 2
