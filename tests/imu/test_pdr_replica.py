"""The IMU block on the simulated paper replica (``replica_dir``): steps, distance, pitch, heading.

Must show (issue 4): detected step count within 1 % of ``truth/steps.csv``; walked distance within
2 % of the true length with ``(a, b)`` fitted on the calibration walk; pitch RMS error against the
truth reported; heading error growth consistent with the configured gyro errors (the simulator's
``heading_drift_rad`` truth column integrates the turn-rate error about the vertical).
"""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.imu import fit_step_model, run_imu, start_pose_of
from pocketnav.imu.pdr import HEADING_WINDOW_S, centred_mean
from pocketnav.session import read_session

PATHS = ("path1", "path2", "path3")


@pytest.fixture(scope="module")
def replica(replica_dir):  # noqa: ANN001, ANN201
    sessions = {p.name: read_session(p) for p in sorted(replica_dir.iterdir()) if p.is_dir()}
    model = fit_step_model([sessions["calibration"]])
    results = {n: run_imu(s.imu, start_pose_of(s), model) for n, s in sessions.items()}
    return sessions, model, results


def _true_length_m(s) -> float:  # noqa: ANN001
    xy = s.truth.xy_m
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


@pytest.mark.parametrize("name", PATHS)
def test_step_count_within_1_percent(replica, name: str) -> None:  # noqa: ANN001
    sessions, _, results = replica
    n_true = len(sessions[name].truth_steps)
    n = len(results[name].steps)
    assert abs(n - n_true) <= 0.01 * n_true, (n, n_true)


@pytest.mark.parametrize("name", PATHS)
def test_distance_within_2_percent_with_the_calibrated_step_model(replica, name: str) -> None:  # noqa: ANN001
    sessions, model, results = replica
    true_m = _true_length_m(sessions[name])
    assert results[name].distance_m == pytest.approx(true_m, rel=0.02)
    # the fit is a real fit: it moved away from the default towards the walker's own model
    assert model != type(model).DEFAULT


@pytest.mark.parametrize("name", PATHS)
def test_pitch_error_against_truth(replica, name: str, record_property) -> None:  # noqa: ANN001
    sessions, _, results = replica
    s, r = sessions[name], results[name]
    truth = np.interp(s.imu.t_s, s.truth.t_s, s.truth.extra["pitch_rad"])
    err = r.attitude.pitch_rad - truth
    rms = float(np.degrees(np.sqrt(np.mean(err**2))))
    sd = float(np.degrees(np.std(err)))
    record_property("pitch_rms_deg", rms)
    record_property("pitch_err_std_deg", sd)
    record_property("pitch_offset_deg", float(np.degrees(np.mean(err))))
    # with the default lever-arm compensation (ImuConfig.lever_arm_m="auto", docs/imu.md) the
    # measured error std is 1.0-1.3 deg and the RMS 1.8-2.9 deg on paths 1-3; without it the UKF
    # pitch sat ~12 deg below the truth while walking (std 5-6 deg, RMS 12.5-13.7 deg)
    assert sd < 2.5
    assert rms < 5.0


@pytest.mark.parametrize("name", ("calibration",) + PATHS)
def test_heading_error_follows_the_true_gyro_drift(replica, name: str, record_property) -> None:  # noqa: ANN001
    sessions, _, results = replica
    s, r = sessions[name], results[name]
    t, err, drift = _heading_err_and_drift(s, r)
    resid = np.degrees(err - drift)
    record_property("heading_err_end_deg", float(np.degrees(err[-1])))
    record_property("true_drift_end_deg", float(np.degrees(drift[-1])))
    record_property("heading_minus_drift_rms_deg", float(np.sqrt(np.mean(resid**2))))
    slope_err, slope_drift = _slopes(t, err, drift)
    record_property("heading_err_slope_deg_per_min", float(slope_err))
    record_property("true_drift_slope_deg_per_min", float(slope_drift))
    # the heading error follows the configured gyro drift: measured RMS deviation 1.7-7.5 deg over
    # 5-9 min walks whose true drift reaches 10-23 deg (docs/imu.md; 4.5-7.8 deg before the default
    # lever-arm compensation); the rest is the filter's tilt error leaking into yaw and the thigh's
    # own yaw motion
    assert np.sqrt(np.mean(resid**2)) < 9.0
    if abs(slope_drift) > 1.0:  # paths whose drift is resolvable; all paths: the pooled test below
        _check_slope_gaps([slope_err], [slope_drift])


def _slopes(t, err, drift) -> tuple[float, float]:
    t_min = (t - t[0]) / 60.0
    return (float(np.polyfit(t_min, np.degrees(err), 1)[0]),
            float(np.polyfit(t_min, np.degrees(drift), 1)[0]))


def _heading_err_and_drift(s, r):  # noqa: ANN001, ANN202
    step_rows = r.track.extra["is_step"] == 1
    t = r.track.t_s[step_rows]
    true_h = centred_mean(s.truth.t_s, np.unwrap(s.truth.heading_rad), t, HEADING_WINDOW_S)
    err = np.unwrap(r.track.heading_rad[step_rows]) - true_h
    err = np.unwrap(err - err[0])
    drift = np.interp(t, s.truth.t_s, s.truth.extra["heading_drift_rad"])
    return t, err, drift - drift[0]


def _check_slope_gaps(slopes_err, slopes_drift) -> None:
    """Sum over walks of |heading-error slope - true-drift slope| is below half the sum of |true
    slope|.

    Bound (derived): a PDR heading that doubles the gyro drift, or cancels it, has a gap equal to
    the true slope (ratio 1); the midpoint 0.5 separates those from the right drift. Measured
    (deg/min, error vs true): calibration 3.22 vs 3.46, path1 1.40 vs 1.34, path2 -1.95 vs -1.73,
    path3 0.70 vs 0.35: gaps 0.87 in all against 6.88 of true slope (ratio 0.13)."""
    gap = float(np.sum(np.abs(np.subtract(slopes_err, slopes_drift))))
    true = float(np.sum(np.abs(slopes_drift)))
    assert gap < 0.5 * true, f"heading slope gap {gap:.2f} deg/min vs true drift {true:.2f} deg/min"


def _all_slopes(replica, mutate=None):  # noqa: ANN001, ANN202
    sessions, _, results = replica
    se, sd = [], []
    for name in ("calibration",) + PATHS:
        t, err, drift = _heading_err_and_drift(sessions[name], results[name])
        if mutate is not None:
            err = mutate(err, drift)
        a, b = _slopes(t, err, drift)
        se.append(a)
        sd.append(b)
    return se, sd


def test_heading_slopes_follow_the_true_drift_on_all_walks(replica) -> None:  # noqa: ANN001
    _check_slope_gaps(*_all_slopes(replica))


@pytest.mark.parametrize("mutate", [lambda e, d: e + d, lambda e, d: e - d],
                         ids=["doubled-drift", "cancelled-drift"])
def test_slope_check_catches_a_doubled_or_cancelled_drift(replica, mutate) -> None:  # noqa: ANN001
    with pytest.raises(AssertionError, match="slope gap"):
        _check_slope_gaps(*_all_slopes(replica, mutate))


def test_calibrate_steps_cli_writes_a_self_describing_model(replica, replica_dir, tmp_path) -> None:  # noqa: ANN001
    import json

    from pocketnav.cli import main
    from pocketnav.imu.step_model import load_step_model

    _, model, _ = replica
    out = tmp_path / "steps.json"
    assert main(["calibrate-steps", str(replica_dir / "calibration"), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "pocketnav-step-model" and doc["created_by"].startswith("pocketnav ")
    assert doc["inputs"] == [str(replica_dir / "calibration")]
    assert doc["fit"]["n_segments"] > 5 and "rms_residual_m" in doc["fit"]
    assert load_step_model(out) == model
    assert main(["calibrate-steps", str(tmp_path / "missing"), "--out", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(Exception, match="not JSON"):
        load_step_model(tmp_path / "bad.json")
