"""Lever-arm compensation of the thigh-mounted accelerometer (ImuConfig.lever_arm_m)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.imu import ImuConfig
from pocketnav.imu.pdr import remove_lever_arm
from pocketnav.records import ImuLog


def _swing(lever_m: float, n: int = 3000, fs: float = 100.0):
    """A thigh swinging about the hip (x_w axis) at 0.9 Hz with the phone ``lever_m`` below it:
    the accelerometer reads gravity plus the lever-arm accelerations, exactly."""
    t = np.arange(n) / fs
    amp, w0 = np.radians(20.0), 2 * np.pi * 0.9
    theta = amp * np.sin(w0 * t)
    omega = np.zeros((n, 3))
    omega[:, 0] = amp * w0 * np.cos(w0 * t)
    alpha = np.zeros((n, 3))
    alpha[:, 0] = -amp * w0**2 * np.sin(w0 * t)
    r = np.array([0.0, 0.0, -lever_m])
    g = 9.80665 * np.column_stack([np.zeros(n), np.sin(theta), np.cos(theta)])  # gravity in w
    lever = np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    return ImuLog(t, g + lever, omega), g


def test_removes_the_lever_arm_accelerations() -> None:
    imu, gravity_only = _swing(0.3)
    out = remove_lever_arm(imu, 0.3, 15.0)
    raw_err = np.abs(imu.acc_b_mps2 - gravity_only)[100:-100].max()
    err = np.abs(out.acc_b_mps2 - gravity_only)[100:-100].max()
    assert raw_err > 1.0  # the swing's lever-arm accelerations are large (m/s^2)
    assert err < 0.02 * raw_err
    assert np.array_equal(out.gyr_b_radps, imu.gyr_b_radps) and np.array_equal(out.t_s, imu.t_s)


def test_wrong_lever_arm_leaves_the_difference() -> None:
    imu, gravity_only = _swing(0.3)
    under = remove_lever_arm(imu, 0.15, 15.0)
    mid = slice(100, -100)
    left = np.abs(under.acc_b_mps2 - gravity_only)[mid].max()
    full = np.abs(imu.acc_b_mps2 - gravity_only)[mid].max()
    assert 0.4 * full < left < 0.6 * full  # half the lever arm removes about half


def test_config() -> None:
    assert ImuConfig().lever_arm_m == 0.0  # off by default (measured trade-off: docs/imu.md)
    assert ImuConfig(lever_arm_m=0.3).lever_arm_m == 0.3
    with pytest.raises(ConfigError, match="lever_arm_m"):
        ImuConfig(lever_arm_m=-0.1)
    with pytest.raises(ConfigError, match="lever_arm_lowpass_hz"):
        ImuConfig(lever_arm_lowpass_hz=0.0)
