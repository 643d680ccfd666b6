"""The step-model fit from walks of known length, and the calibrate-steps file format."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_placement import PLACEMENTS, synth_walk

from pocketnav.errors import InputError
from pocketnav.imu import ImuConfig, StepModel, run_imu
from pocketnav.imu.step_model import (
    FIT_SIGMA_M,
    FIT_SIGMA_REL,
    STEP_MODEL_FORMAT,
    STEP_MODEL_VERSION,
    fit_step_model,
    fit_step_model_report,
    load_step_model,
    step_model_document,
)
from pocketnav.records import ImuLog, Landmarks, Trajectory
from pocketnav.session import Session, new_meta


def _session(imu: ImuLog | None = None, landmarks: Landmarks | None = None,
             truth: Trajectory | None = None) -> Session:
    return Session(meta=new_meta(name="synthetic"), imu=imu, landmarks=landmarks, truth=truth)


def test_a_saved_model_loads_back_exactly(tmp_path) -> None:  # noqa: ANN001
    """The document written by calibrate-steps (JSON) gives back the very same floats."""
    model = StepModel(1.0 / 3.0, 0.1 + 0.2)
    report = {"n_segments": 2, "rms_residual_m": 0.125}
    doc = step_model_document(model, report, ["walk_a", "walk_b"])
    path = tmp_path / "steps.json"
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    back = load_step_model(path)
    assert back == model
    assert back.a_m_per_rad == 1.0 / 3.0 and back.b_m == 0.1 + 0.2
    read = json.loads(path.read_text(encoding="utf-8"))
    assert read["format"] == STEP_MODEL_FORMAT == "pocketnav-step-model"
    assert read["format_version"] == STEP_MODEL_VERSION == 1
    assert read["step_model"] == {"a_m_per_rad": 1.0 / 3.0, "b_m": 0.1 + 0.2}
    assert read["default"] == StepModel.DEFAULT.to_dict()
    assert ImuConfig.from_dict(read["config"]) == ImuConfig()
    assert read["inputs"] == ["walk_a", "walk_b"] and read["fit"] == report
    # a plain {"a_m_per_rad", "b_m"} mapping is a step-model file too
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps({"a_m_per_rad": 0.9, "b_m": -0.05}), encoding="utf-8")
    assert load_step_model(plain) == StepModel(0.9, -0.05)


def test_load_step_model_rejects_bad_files(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(InputError, match="cannot read"):
        load_step_model(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(InputError, match="not JSON"):
        load_step_model(tmp_path / "bad.json")
    (tmp_path / "nokey.json").write_text(json.dumps({"step_model": {"a_m_per_rad": 1.0}}),
                                         encoding="utf-8")
    with pytest.raises(InputError, match="b_m"):
        load_step_model(tmp_path / "nokey.json")
    (tmp_path / "nan.json").write_text('{"a_m_per_rad": NaN, "b_m": 0.1}', encoding="utf-8")
    with pytest.raises(InputError, match="finite"):
        load_step_model(tmp_path / "nan.json")


def test_fit_recovers_a_known_step_length_from_the_truth() -> None:
    """One walk at one speed where every detected step is exactly 0.7 m along the true path
    (a staircase truth sampled at the IMU times, landmarks on IMU samples): the fitted model gives
    0.7 m at the walk's pitch amplitude, and each segment's length and step count are the ones
    counted here. (One speed cannot separate a from b; the weak prior picks the split.)"""
    step_m = 0.7
    rng = np.random.default_rng(31)
    imu, _ = synth_walk(PLACEMENTS["front"], rng, walk_s=60.0, amp_deg=42.0, cycle_s=1.1)
    res = run_imu(imu, (0.0, 0.0, 0.0))
    t = imu.t_s
    walked = step_m * np.searchsorted(res.steps.t_s, t, side="right")
    truth = Trajectory(t, walked, np.zeros(t.size), "truth")
    idx = np.searchsorted(t, t[0] + np.array([1.0, 20.0, 40.0, t[-1] - t[0] - 1.0]))
    t_lm = t[idx]
    lm = Landmarks(t_lm, walked[idx] + 0.5, np.zeros(4))  # off by 0.5 m: the truth wins
    model, rep = fit_step_model_report([_session(imu, lm, truth)])
    assert rep["n_sessions"] == 1 and rep["n_segments"] == 3
    for k, seg in enumerate(rep["segments"]):
        n = int(np.count_nonzero((res.steps.t_s > t_lm[k]) & (res.steps.t_s <= t_lm[k + 1])))
        assert seg["length_source"] == "truth"
        assert seg["n_steps"] == n > 10
        assert seg["length_m"] == pytest.approx(step_m * n, abs=1e-9)
    mean_delta = float(np.mean(res.steps.delta_pitch_rad))
    assert model.length_m(mean_delta) == pytest.approx(step_m, abs=0.01)
    assert rep["total_fitted_m"] == pytest.approx(rep["total_length_m"], rel=0.01)
    for seg in rep["segments"]:  # within each segment's stated uncertainty
        assert abs(seg["residual_m"]) <= FIT_SIGMA_M + FIT_SIGMA_REL * seg["length_m"]


def test_fit_step_model_recovers_a_and_b_from_two_speeds() -> None:
    """Walks whose landmark segments are exactly ``a sum(dtheta) + b N`` long for the detected
    steps: the fit returns (a, b) (the weak prior moves it only slightly)."""
    rng = np.random.default_rng(23)
    a_true, b_true = 0.55, 0.28
    sessions = []
    for amp, cyc in ((30.0, 1.2), (48.0, 1.0)):
        imu, _ = synth_walk(PLACEMENTS["front"], rng, walk_s=60.0, amp_deg=amp, cycle_s=cyc)
        res = run_imu(imu, (0.0, 0.0, 0.0))
        t_lm = np.array([imu.t_s[0] + 1.0, imu.t_s[0] + 25.0, imu.t_s[0] + 45.0, imu.t_s[-1] - 1.0])
        cum = [0.0]
        for k in range(3):
            m = (res.steps.t_s > t_lm[k]) & (res.steps.t_s <= t_lm[k + 1])
            cum.append(cum[-1] + a_true * res.steps.delta_pitch_rad[m].sum() + b_true * m.sum())
        lm = Landmarks(t_lm, np.array(cum), np.zeros(4))  # straight walk along x
        sessions.append(_session(imu, lm))
    model, rep = fit_step_model_report(sessions)
    assert model.a_m_per_rad == pytest.approx(a_true, abs=0.05)
    assert model.b_m == pytest.approx(b_true, abs=0.03)
    assert rep["n_segments"] == 6 and rep["rms_residual_m"] < 0.3
    assert fit_step_model(sessions) == model


def test_fit_step_model_needs_landmarks() -> None:
    rng = np.random.default_rng(24)
    imu, _ = synth_walk(PLACEMENTS["front"], rng, walk_s=10.0)
    with pytest.raises(InputError, match="landmark"):
        fit_step_model([_session(imu)])
    with pytest.raises(InputError, match="no sessions"):
        fit_step_model([])
