"""The model file: format 2 round trip with the FusionConfig stored once, format-1 files still load
(their tuned filters moved into ``fusion``), other versions and bad sections get a clear error."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pocketnav.errors import InputError
from pocketnav.fusion.config import EkfConfig, FusionConfig, TcEkfConfig
from pocketnav.model import FORMAT_VERSION, PositioningModel, load_model, save_model
from pocketnav.pipeline import read_fusion_file, resolve_fusion
from pocketnav.rss import PathLossModel
from pocketnav.rss.models import RssModels


def _model(tuned: bool) -> PositioningModel:
    pl = PathLossModel.from_dict({"params": PathLossModel().get_params(), "p0_dbm": -40.0,
                                  "alpha": 2.5, "sigma_db": 4.0, "n": 100})
    fusion = FusionConfig(EkfConfig(r_xy_m2=36.0, gate_chi2=9.21), EkfConfig(q_bias_rad2ps=1e-5),
                          TcEkfConfig(range_k=4.0))
    return PositioningModel(RssModels(pathloss={"phone": pl}), fusion=fusion if tuned else
                            FusionConfig(), fusion_tuned=tuned, config={"window_s": 1.0})


def test_format_2_round_trip(tmp_path: Path) -> None:
    m = _model(tuned=True)
    p = save_model(m, tmp_path / "m.json")
    d = json.loads(p.read_text())
    assert d["format_version"] == FORMAT_VERSION == 2
    assert set(d["fusion"]) == {"ekf", "ekf_hb", "ekf_tc"} and "ekf" not in d["config"]
    back = load_model(p)
    assert back.fusion == m.fusion and back.fusion_tuned and back.config == {"window_s": 1.0}
    assert back.rss.pathloss["phone"].alpha_ == 2.5
    untuned = load_model(save_model(_model(tuned=False), tmp_path / "u.json"))
    assert json.loads((tmp_path / "u.json").read_text())["fusion"] is None
    assert not untuned.fusion_tuned and untuned.fusion == FusionConfig()


def test_format_1_files_still_load(tmp_path: Path) -> None:
    d = _model(tuned=False).to_dict()
    d["format_version"] = 1
    del d["fusion"]
    old_ekf = dict(EkfConfig(r_xy_m2=64.0).to_dict())
    old_ekf["gate_nis"] = old_ekf.pop("gate_chi2")  # the name in format 1
    d["config"] = {"window_s": 1.0, "ekf": old_ekf,
                   "ekf_tc": TcEkfConfig(gate_chi2=6.63).to_dict()}
    p = tmp_path / "v1.json"
    p.write_text(json.dumps(d))
    m = load_model(p)
    assert m.fusion_tuned and m.config == {"window_s": 1.0}
    assert m.fusion.ekf == EkfConfig(r_xy_m2=64.0)
    assert m.fusion.ekf_hb == m.fusion.ekf  # format 1 without ekf_hb: the paper's filter's
    assert m.fusion.ekf_tc == TcEkfConfig(gate_chi2=6.63)


@pytest.mark.parametrize(("change", "match"), [
    ({"format_version": 3}, "format_version 3 is not supported"),
    ({"format": "other"}, "not a pocketnav model file"),
    ({"fusion": {"ekf": {"r_xy_m2": -1.0}}}, "fusion section.*r_xy_m2"),
    ({"fusion": {"ekf_xx": {}}}, "fusion section.*unknown key"),
    ({"fusion": {"ekf": [1, 2]}}, "fusion section.*expected an object"),
])
def test_bad_files_name_the_file_and_the_problem(tmp_path: Path, change: dict, match: str) -> None:
    d = _model(tuned=True).to_dict()
    d.update(change)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=match) as exc:
        load_model(p)
    assert "bad.json" in str(exc.value)


def test_ekf_config_files_replace_the_models_configuration(tmp_path: Path) -> None:
    m = _model(tuned=True)
    assert resolve_fusion(m) == m.fusion and resolve_fusion(None) == FusionConfig()
    own = tmp_path / "ekf.json"
    own.write_text(json.dumps({"r_xy_m2": 16.0}))  # EkfConfig values: both loose filters
    f = resolve_fusion(m, own)
    assert f.ekf == f.ekf_hb == EkfConfig(r_xy_m2=16.0) and f.ekf_tc == m.fusion.ekf_tc
    res = tmp_path / "results.json"
    res.write_text(json.dumps({"config": {**FusionConfig().to_dict(), "tuned_on": None}}))
    assert resolve_fusion(m, res) == FusionConfig()
    save_model(m, tmp_path / "m.json")
    assert read_fusion_file(tmp_path / "m.json") == {"ekf": m.fusion.ekf, "ekf_hb": m.fusion.ekf_hb,
                                                      "ekf_tc": m.fusion.ekf_tc}
    (tmp_path / "bad.json").write_text('{"r_xy_m3": 1}')
    with pytest.raises(Exception, match="bad.json.*r_xy_m3"):
        resolve_fusion(m, tmp_path / "bad.json")


def test_the_creation_time_follows_source_date_epoch(monkeypatch):
    """The same inputs give the same model bytes when SOURCE_DATE_EPOCH is set (reproducible
    builds' convention; the fault-injection suite compares re-runs byte for byte)."""
    import pytest as _pytest

    from pocketnav.errors import InputError
    from pocketnav.model import created_utc

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert created_utc() == "2023-11-14T22:13:20Z"
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with _pytest.raises(InputError, match="SOURCE_DATE_EPOCH"):
        created_utc()


def test_info_summarises_a_model_file(tmp_path: Path, capsys) -> None:
    """``pocketnav info MODEL`` reads a model file and says what calibration learnt: the sessions,
    each device's path-loss model, the GMMs, the step model and whether the filters were tuned;
    ``--json`` the same as one object."""
    from pocketnav.cli import main
    from pocketnav.imu import StepModel

    m = _model(tuned=True)
    m.step_model = StepModel(0.75, 0.2)
    m.inputs = [{"name": "cal", "positions": "truth", "observations": {"B": 10}}]
    path = save_model(m, tmp_path / "model.json")
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "fitted on 1 session(s): cal (truth positions)" in text, text
    assert "phone P0 -40.0 dBm, exponent 2.50, sigma 4.0 dB (100 measurements)" in text
    assert "S = 0.750 m/rad x thigh-pitch amplitude + 0.200 m" in text
    assert "filters: tuned on the calibration walk" in text
    assert main(["info", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["fusion_tuned"] is True and s["step_model"] == {"a_m_per_rad": 0.75, "b_m": 0.2}
    assert set(s["pathloss"]) == set(m.rss.pathloss)
    assert main(["info", str(save_model(_model(tuned=False), tmp_path / "m2.json"))]) == 0
    assert "filters: the defaults (not tuned)" in capsys.readouterr().out


def test_a_results_config_block_records_the_imu_and_wls_configs_and_reads_back_as_filters(
        tmp_path: Path) -> None:
    """``run_config``: the filters by key, the IMU block's and the WLS fixes' configurations; a
    results file holding it reads back (``--ekf-config``) as the same filters."""
    from dataclasses import asdict

    from pocketnav.fusion.methods import run_config
    from pocketnav.imu import ImuConfig
    from pocketnav.rss.fixes import WlsConfig

    fusion = _model(tuned=True).fusion
    cfg = run_config(fusion, ImuConfig(seated_min_s=0.7))
    assert cfg["imu"]["seated_min_s"] == 0.7 and ImuConfig.from_dict(cfg["imu"]).seated_min_s == 0.7
    assert cfg["wls"] == asdict(WlsConfig())
    f = tmp_path / "results.json"
    f.write_text(json.dumps({"paths": {}, "config": {**cfg, "tuned_on": "calibration"}}))
    assert resolve_fusion(None, f) == fusion
