"""Attitude UKF on the simulated paper replica (full walks with the simulator's exact truth)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.imu.attitude import AttitudeConfig, estimate_attitude, initial_state
from pocketnav.imu.attitude_stream import AttitudeUkf
from pocketnav.session import read_session

PATHS = ["calibration", "path1", "path2", "path3"]


@pytest.fixture(scope="module")
def sessions(replica_dir):
    return {p: read_session(replica_dir / p) for p in PATHS}


def test_streaming_equals_batch_on_a_full_simulated_walk(sessions):
    s = sessions["path1"]
    imu = s.imu
    cfg = AttitudeConfig()
    att = estimate_attitude(imu, cfg)
    x0, P0 = initial_state(imu.acc_b_mps2[imu.t_s < imu.t_s[0] + cfg.init_window_s], cfg)
    ukf = AttitudeUkf(cfg, x0, P0)
    n = len(imu)
    xs = np.empty((n, 6))
    var = np.empty((n, 6))
    nis = np.empty(n)
    learned = np.empty(n)
    for k in range(n):
        nis[k] = ukf.push(imu.t_s[k], imu.acc_b_mps2[k], imu.gyr_b_radps[k])
        xs[k] = ukf.x
        var[k] = np.diag(ukf.P)
        learned[k] = ukf.still_code
    assert n > 20_000
    assert np.array_equal(xs[:, 2], att.yaw_unwrapped_rad)
    assert np.array_equal(xs[:, 3:], att.bias_radps)
    assert np.array_equal(var[:, :3], att.var_att_rad2)
    assert np.array_equal(var[:, 3:], att.var_bias_radps2)
    assert np.array_equal(nis, att.nis, equal_nan=True)
    assert np.array_equal(learned, att.bias_learned)


@pytest.mark.parametrize("path", PATHS)
def test_heading_drift_is_the_gyro_error_drift(sessions, path):
    """The yaw error grows like the configured gyro errors (the simulator's own integrated
    vertical-rate error, ``heading_drift_rad``), not faster: the filter does not add drift."""
    s = sessions[path]
    att = estimate_attitude(s.imu)
    heading = np.unwrap(s.truth.heading_rad)
    # phone yaw = walking heading + a constant placement offset (taken after the first 5 s)
    k0 = int(np.searchsorted(att.t_s, att.t_s[0] + 5.0))
    err = att.yaw_unwrapped_rad - heading
    err = err - err[k0]
    drift = s.truth.extra["heading_drift_rad"] - s.truth.extra["heading_drift_rad"][k0]
    minutes = (att.t_s[-1] - att.t_s[k0]) / 60.0
    excess_deg = float(np.degrees(err[-1] - drift[-1]))
    print(f"{path}: {minutes:.1f} min, yaw error {np.degrees(err[-1]):.1f} deg, true gyro drift "
          f"{np.degrees(drift[-1]):.1f} deg, excess {excess_deg:.1f} deg")
    assert abs(excess_deg) < 4.0 * minutes  # < 4 deg/min beyond the gyro's own drift
    assert att.n_jitter == 0
    assert np.all(np.isfinite(att.pitch_rad))


def test_biases_are_learned_only_while_standing(sessions):
    """The stillness detector never fires while the simulated walker walks (truth speed), and
    does fire while the walker stands at the start of each walk."""
    for path in PATHS:
        s = sessions[path]
        att = estimate_attitude(s.imu)
        speed = s.truth.extra["speed_mps"]
        learned = att.bias_learned == 2
        assert not np.any(learned & (speed > 0.3)), path
        standing_start = (att.t_s < att.t_s[0] + 4.0) & (speed == 0.0)
        assert learned[standing_start].mean() > 0.5, path


def test_bias_estimates_stay_near_the_true_gyro_bias(sessions):
    """The horizontal-axis biases (phone x and z; y runs along the thigh, near gravity) learned
    while standing stay within 1.5e-3 rad/s of the simulator's true bias on every sample."""
    for path in PATHS:
        s = sessions[path]
        att = estimate_attitude(s.imu)
        true = np.c_[s.truth.extra["gyr_bias_x_radps"], s.truth.extra["gyr_bias_y_radps"],
                     s.truth.extra["gyr_bias_z_radps"]]
        err = np.abs(att.bias_radps - true)[:, [0, 2]]
        print(f"{path}: max |bias error| x/z {err.max():.2e} rad/s")
        assert err.max() < 1.5e-3, path
        assert np.all(att.var_bias_radps2 <= AttitudeConfig().bias_std_radps ** 2 * (1 + 1e-9))


def _yaw_excess_deg(s, att) -> float:
    k0 = int(np.searchsorted(att.t_s, att.t_s[0] + 5.0))
    err = att.yaw_unwrapped_rad - np.unwrap(s.truth.heading_rad)
    drift = s.truth.extra["heading_drift_rad"]
    return float(np.degrees((err[-1] - err[k0]) - (drift[-1] - drift[k0])))


def test_plain_ukf_learns_false_biases_while_walking(sessions):
    """Why the default is the consider update: the plain UKF (bias_learning="always") turns the
    walking thigh's coloured acceleration into false biases and yaw drift."""
    plain_cfg = AttitudeConfig(bias_learning="always")
    worse = 0
    for path in PATHS:
        s = sessions[path]
        plain = estimate_attitude(s.imu, plain_cfg)
        default = estimate_attitude(s.imu)
        true_max = max(float(np.abs(s.truth.extra[f"gyr_bias_{c}_radps"]).max()) for c in "xyz")
        ex_plain, ex_default = _yaw_excess_deg(s, plain), _yaw_excess_deg(s, default)
        print(f"{path}: plain UKF max |bias| {np.abs(plain.bias_radps).max():.4f} rad/s (true max "
              f"{true_max:.4f}), yaw excess plain {ex_plain:.1f} deg vs default {ex_default:.1f} deg")
        assert np.abs(plain.bias_radps).max() > 10 * true_max
        worse += abs(ex_plain) > abs(ex_default)
    assert worse >= 3
