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


def _yaw_err_and_drift(s, att):
    """Yaw error and the simulator's true gyro drift (``heading_drift_rad``) from 5 s on, both
    zeroed there (phone yaw = walking heading + a constant placement offset)."""
    k0 = int(np.searchsorted(att.t_s, att.t_s[0] + 5.0))
    err = att.yaw_unwrapped_rad - np.unwrap(s.truth.heading_rad)
    drift = s.truth.extra["heading_drift_rad"]
    return err[k0:] - err[k0], drift[k0:] - drift[k0]


def _check_drift_gain(pairs) -> float:
    """Least-squares gain beta of the yaw error on the true gyro drift, pooled over the walks.

    Bound (derived, not fitted): a filter that adds no heading drift of its own has beta = 1; one
    that doubles the gyro's drift has beta = 2 and one that (impossibly, without heading aiding)
    cancels it has beta = 0, so |beta - 1| < 0.5 is the midpoint between the right answer and each
    of those failures. Measured on the default replica: beta = 0.98 pooled (per walk 1.05 / 2.34 /
    0.25 / -3.4: single walks whose true drift is small are dominated by the tilt error leaking
    into yaw, so the gain is pooled)."""
    e = np.concatenate([p[0][::50] for p in pairs])
    d = np.concatenate([p[1][::50] for p in pairs])
    beta = float(d @ e / (d @ d))
    assert abs(beta - 1.0) < 0.5, f"yaw error / true gyro drift gain {beta:.2f}, expected 1"
    return beta


def test_heading_drift_is_the_gyro_error_drift(sessions):
    """The yaw error grows like the configured gyro errors (the simulator's own integrated
    vertical-rate error, ``heading_drift_rad``), not faster: the filter does not add drift."""
    pairs = []
    for path in PATHS:
        s = sessions[path]
        att = estimate_attitude(s.imu)
        err, drift = _yaw_err_and_drift(s, att)
        print(f"{path}: yaw error {np.degrees(err[-1]):.1f} deg, true gyro drift "
              f"{np.degrees(drift[-1]):.1f} deg")
        assert att.n_jitter == 0
        assert np.all(np.isfinite(att.pitch_rad))
        pairs.append((err, drift))
    _check_drift_gain(pairs)


def test_drift_gain_check_catches_a_doubled_or_cancelled_drift(sessions):
    pairs = [_yaw_err_and_drift(sessions[p], estimate_attitude(sessions[p].imu)) for p in PATHS]
    for broken in ([(e + d, d) for e, d in pairs], [(e - d, d) for e, d in pairs]):
        with pytest.raises(AssertionError, match="gain"):
            _check_drift_gain(broken)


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


def _true_bias(s):
    return np.c_[s.truth.extra["gyr_bias_x_radps"], s.truth.extra["gyr_bias_y_radps"],
                 s.truth.extra["gyr_bias_z_radps"]]


def _check_z_bias(t_s, est_z, true_z, path) -> float:
    """RMS error of the phone-z bias estimate after the first 10 s (the standing start where it is
    learned) is below half the RMS true bias.

    Bound (derived): a zero estimate, or one of twice the true bias, has an error ratio of exactly
    1; 0.5 means the filter removes at least half of the true bias. Measured: 0.08 / 0.10 / 0.07 /
    0.41 (calibration, path1..3; true |bias| 2.3-5.8e-4 rad/s)."""
    k = t_s > t_s[0] + 10.0
    ratio = float(np.sqrt(np.mean((est_z[k] - true_z[k]) ** 2)) / np.sqrt(np.mean(true_z[k] ** 2)))
    assert ratio < 0.5, f"{path}: z-bias error / true bias = {ratio:.2f}"
    return ratio


def test_bias_estimates_stay_near_the_true_gyro_bias(sessions):
    """The phone-z bias (horizontal while standing; y runs along the thigh, near gravity) learned
    while standing removes most of the simulator's true bias. The x bias is not learned on this
    replica (estimate near 0 or off by up to 6e-4 rad/s, measured): the filter says so, its
    reported x-bias std stays above 4e-3 rad/s, so only its consistency is checked."""
    bias_std = AttitudeConfig().bias_std_radps
    for path in PATHS:
        s = sessions[path]
        att = estimate_attitude(s.imu)
        true = _true_bias(s)
        ratio = _check_z_bias(att.t_s, att.bias_radps[:, 2], true[:, 2], path)
        print(f"{path}: z-bias error ratio {ratio:.2f}")
        # x: the error is inside the filter's own 3-sigma band on every sample
        assert np.all(np.abs(att.bias_radps[:, 0] - true[:, 0])
                      < 3 * np.sqrt(att.var_bias_radps2[:, 0])), path
        assert np.all(att.var_bias_radps2 <= bias_std ** 2 * (1 + 1e-9))


def test_z_bias_check_catches_a_zero_or_doubled_estimate(sessions):
    s = sessions["path1"]
    t, true_z = s.imu.t_s, _true_bias(s)[:, 2]
    for broken in (np.zeros_like(true_z), 2 * true_z):
        with pytest.raises(AssertionError, match="z-bias"):
            _check_z_bias(t, broken, true_z, "path1")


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
