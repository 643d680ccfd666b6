"""Attitude estimators on real pocket recordings (../shared/data; skipped with a reason if absent).

- ``sp_sw_har`` (accelerometer + gyroscope, four pocket placements): the UKF runs on one execution per
  placement with a positive definite covariance, the streaming class reproduces it bit for bit, the
  biases are never learned while WALKING or TURNING, and the thigh swing it tracks has a gait
  frequency.
- ``oxford_steps`` (accelerometer only, front and back pockets, foot-switch truth): the
  accelerometer-only tilt swings once per two true steps (one thigh cycle per stride).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.imu.attitude import (
    AttitudeConfig,
    attitude_from_accel,
    estimate_attitude,
)
from pocketnav.imu.attitude_stream import AttitudeUkf

pytestmark = pytest.mark.realdata


def _swing_frequency_hz(t_s: np.ndarray, angles: list[np.ndarray]) -> float:
    """Dominant frequency (0.3-3 Hz) of the angle with the largest variance, on a uniform grid."""
    a = max(angles, key=lambda v: float(np.nanvar(v)))
    fs = 50.0
    tg = np.arange(t_s[0], t_s[-1], 1.0 / fs)
    x = np.interp(tg, t_s, np.unwrap(a))
    x = (x - x.mean()) * np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(len(x), 1.0 / fs)
    band = (f >= 0.3) & (f <= 3.0)
    return float(f[band][np.argmax(spec[band])])


@pytest.fixture(scope="module")
def sp_executions():
    from pocketnav.datasets import sp_sw_har

    root = data_dir("sp_sw_har")
    infos = sp_sw_har.discover(root)
    first = {}
    for info in infos:
        first.setdefault(info.placement, info)
    return [sp_sw_har.load(info) for info in first.values()]


def test_ukf_on_every_pocket_placement(sp_executions):
    assert {ex.info.placement for ex in sp_executions} == {"front", "back", "front_inv", "back_inv"}
    for ex in sp_executions:
        att = estimate_attitude(ex.imu)
        name = ex.info.execution_id
        assert att.n_jitter == 0, name
        assert np.all(np.isfinite(att.pitch_rad)) and np.all(np.isfinite(att.roll_rad)), name
        assert np.all(att.var_att_rad2[:, :2] > 0) and np.all(att.var_bias_radps2 > 0), name
        moving = np.isin(ex.labels, ["WALKING", "TURNING"])
        assert not np.any(att.bias_learned[moving] == 2), name
        walking = ex.labels == "WALKING"
        f_hz = _swing_frequency_hz(att.t_s[walking], [att.roll_rad[walking], att.pitch_rad[walking]])
        print(f"{name} ({ex.info.placement}): thigh swing {f_hz:.2f} Hz, mean NIS {np.nanmean(att.nis):.2f}")
        assert 0.6 <= f_hz <= 1.25, (name, f_hz)  # one thigh cycle per stride: 1.2-2.5 steps/s


def test_streaming_equals_batch_on_a_real_recording(sp_executions):
    ex = sp_executions[0]
    cfg = AttitudeConfig(init_window_s=0.0)
    att = estimate_attitude(ex.imu, cfg)
    ukf = AttitudeUkf(cfg)
    xs = np.array([(ukf.push(t, f, w), *ukf.x)
                   for t, f, w in zip(ex.imu.t_s, ex.imu.acc_b_mps2, ex.imu.gyr_b_radps, strict=True)])
    assert np.array_equal(xs[:, 0], att.nis, equal_nan=True)
    assert np.array_equal(xs[:, 3], att.yaw_unwrapped_rad)
    assert np.array_equal(xs[:, 4:], att.bias_radps)


def test_accel_only_tilt_swings_once_per_stride_on_oxford_steps():
    """Issue 18. Was a strict expected failure: with one 3 Hz pass the tilt of
    Samsung_Carmelo_Hard_BackPocket_1 swung at 1.810 Hz at 1.799 steps/s (once per STEP). Not a
    rotation: on sp_sw_har the gyro-integrated thigh pitch peaks at the stride frequency in all 95
    executions, the 3 Hz tilt at the step frequency in 30, and the tilt's difference from the gyro
    angle peaks at the step frequency in 64 (linear acceleration). The default gravity estimate
    (3 passes at 2 Hz, chosen against the gyro, scripts/imu_accel_tilt.py) swings at 0.908 Hz
    there; now every walk is checked (was the first four)."""
    from pocketnav.datasets import oxford_steps

    root = data_dir("oxford_steps")
    infos = oxford_steps.discover(root)
    assert infos
    checked = 0
    for info in infos:
        walk = oxford_steps.load(info)
        att = attitude_from_accel(walk.imu)
        steps = walk.truth_step_t_s
        if len(steps) < 20:
            continue
        m = (att.t_s >= steps[0]) & (att.t_s <= steps[-1])
        step_rate = (len(steps) - 1) / (steps[-1] - steps[0])
        f_hz = _swing_frequency_hz(att.t_s[m], [att.roll_rad[m], att.pitch_rad[m]])
        print(f"{info.walk_id}: tilt swing {f_hz:.3f} Hz, true steps {step_rate:.3f} /s")
        assert f_hz == pytest.approx(step_rate / 2.0, rel=0.1), info.walk_id
        checked += 1
    assert checked == len(infos)
