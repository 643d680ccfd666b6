"""Lever-arm compensation of the thigh-mounted accelerometer (ImuConfig.lever_arm_m)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.imu import ImuConfig, run_imu
from pocketnav.imu.lever_arm import estimate_lever_arm, remove_lever_arm
from pocketnav.imu.pdr import MAT_UT
from pocketnav.records import ImuLog


def _swing(lever_m: float, n: int = 3000, fs: float = 100.0):
    """A thigh swinging about the hip (x_u axis) at 0.9 Hz with the phone ``lever_m`` below it:
    the accelerometer reads gravity plus the lever-arm accelerations, exactly."""
    t = np.arange(n) / fs
    amp, w0 = np.radians(20.0), 2 * np.pi * 0.9
    theta = amp * np.sin(w0 * t)
    omega = np.zeros((n, 3))
    omega[:, 0] = amp * w0 * np.cos(w0 * t)
    alpha = np.zeros((n, 3))
    alpha[:, 0] = -amp * w0**2 * np.sin(w0 * t)
    r = np.array([0.0, 0.0, -lever_m])
    g = 9.80665 * np.column_stack([np.zeros(n), np.sin(theta), np.cos(theta)])  # gravity in u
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


def _gait_swing(r_u: np.ndarray, n: int = 6000, fs: float = 100.0, noise: float = 0.0, rng=None):
    """A thigh swing with a second harmonic (a real gait's pitch is not a pure sine: the fast forward
    swing and the slow stance), the phone at ``r_u`` (frame u: y forward, z up) from the hip; the
    accelerometer reads gravity, a constant hip acceleration and the exact lever-arm terms."""
    t = np.arange(n) / fs
    w0 = 2 * np.pi * 0.9
    a1, a2, ph = np.radians(20.0), np.radians(6.0), 0.7
    theta = a1 * np.sin(w0 * t) + a2 * np.sin(2 * w0 * t + ph)
    omega = np.zeros((n, 3))
    omega[:, 0] = a1 * w0 * np.cos(w0 * t) + 2 * a2 * w0 * np.cos(2 * w0 * t + ph)
    alpha = np.zeros((n, 3))
    alpha[:, 0] = -a1 * w0**2 * np.sin(w0 * t) - 4 * a2 * w0**2 * np.sin(2 * w0 * t + ph)
    g = 9.80665 * np.column_stack([np.zeros(n), np.sin(theta), np.cos(theta)])
    f = g + np.cross(alpha, r_u) + np.cross(omega, np.cross(omega, r_u)) + np.array([0.0, 0.1, -0.05])
    gen = np.random.default_rng(rng)
    acc = f + noise * gen.standard_normal(f.shape)
    gyr = omega + 0.1 * noise * gen.standard_normal(omega.shape)
    return ImuLog(t, acc, gyr)


@pytest.mark.parametrize("r_u", [np.array([0.0, 0.06, -0.30]),    # front pocket: forward, low
                                 np.array([0.0, -0.08, -0.12])])  # back pocket: behind, near the hip
def test_estimate_recovers_the_phone_position(r_u) -> None:
    imu = _gait_swing(r_u)
    est = estimate_lever_arm(imu, np.ones(len(imu), bool), 6.0, 0.5)
    assert est[0] == 0.0
    assert np.abs(est - r_u).max() < 0.01, est
    noisy = _gait_swing(r_u, noise=0.3, rng=1)
    est = estimate_lever_arm(noisy, np.ones(len(noisy), bool), 6.0, 0.5)
    assert np.abs(est - r_u).max() < 0.02, est


def test_estimate_is_clipped_and_needs_a_gyro() -> None:
    imu = _gait_swing(np.array([0.0, 0.0, -0.45]))
    est = estimate_lever_arm(imu, np.ones(len(imu), bool), 6.0, 0.2)
    assert np.linalg.norm(est) == pytest.approx(0.2)
    no_gyro = ImuLog(imu.t_s, imu.acc_b_mps2)
    assert np.array_equal(estimate_lever_arm(no_gyro, np.ones(len(imu), bool), 6.0, 0.5), np.zeros(3))
    assert np.array_equal(estimate_lever_arm(imu, np.zeros(len(imu), bool), 6.0, 0.5), np.zeros(3))


def test_vector_lever_arm_equals_the_distance_form() -> None:
    imu, _ = _swing(0.3)
    a = remove_lever_arm(imu, 0.3, 15.0).acc_b_mps2
    b = remove_lever_arm(imu, np.array([0.0, 0.0, -0.3]), 15.0).acc_b_mps2
    assert np.allclose(a, b, atol=1e-12)
    # the written-out formula equals the cross products for a general r
    r = np.array([0.02, 0.06, -0.3])
    imu2 = _gait_swing(r)
    out = remove_lever_arm(imu2, r, 15.0).acc_b_mps2
    from pocketnav.imu.placement import lowpass

    w = lowpass(imu2.t_s, imu2.gyr_b_radps, 15.0)
    alpha = np.gradient(w, imu2.t_s, axis=0)
    ref = imu2.acc_b_mps2 - (np.cross(alpha, r) + np.cross(w, np.cross(w, r)))
    assert np.allclose(out, ref, atol=1e-12)


def test_auto_in_run_imu_reports_the_estimate(replica_dir) -> None:
    """On the replica's calibration walk ``"auto"`` reports its estimate and removes only the
    along-thigh component. The simulator's phone sits 0.30 m down the femur and 0.06 m in front of
    it, but the pocket's wobble turns it about itself (issue 13: the real pockets' specific force),
    so the gyro sees rotations that carry no lever-arm acceleration and the fit lands well below
    0.30 m, as it does on the real recordings (about 1 cm, docs/imu.md); the rigid case is
    ``test_estimate_recovers_the_phone_position``."""
    from pocketnav.imu import start_pose_of
    from pocketnav.session import read_session

    s = read_session(replica_dir / "calibration")
    res = run_imu(s.imu, start_pose_of(s), config=ImuConfig(lever_arm_m="auto"))
    est = res.lever_arm_estimate_t_m
    assert 0.02 < est[2] < 0.15  # down the thigh (thigh z is down); rigid femur: 0.30 m
    assert 0.0 < est[0] < 0.06  # forward of the thigh axis: a front pocket
    assert np.array_equal(res.lever_arm_t_m, np.array([0.0, 0.0, est[2]]))
    assert np.allclose(MAT_UT @ res.lever_arm_t_m, [0.0, 0.0, -est[2]])
    fixed = run_imu(s.imu, start_pose_of(s), config=ImuConfig(lever_arm_m=0.3))
    assert np.array_equal(fixed.lever_arm_t_m, [0.0, 0.0, 0.3])
    assert np.isnan(fixed.lever_arm_estimate_t_m).all()


def test_config() -> None:
    assert ImuConfig().lever_arm_m == "auto"  # the default since it was measured better (docs/imu.md)
    assert ImuConfig(lever_arm_m=0.3).lever_arm_m == 0.3
    with pytest.raises(ConfigError, match="lever_arm_m"):
        ImuConfig(lever_arm_m=-0.1)
    with pytest.raises(ConfigError, match="lever_arm_lowpass_hz"):
        ImuConfig(lever_arm_lowpass_hz=0.0)
    for bad in ("Auto", "0.3", True, float("nan")):
        with pytest.raises(ConfigError, match="lever_arm_m"):
            ImuConfig(lever_arm_m=bad)
    with pytest.raises(ConfigError, match="lever_arm_fit_lowpass_hz"):
        ImuConfig(lever_arm_fit_lowpass_hz=-1.0)
    with pytest.raises(ConfigError, match="lever_arm_max_m"):
        ImuConfig(lever_arm_max_m=0.0)


@pytest.mark.parametrize("lever", [0.0, 0.3, "auto"])
def test_config_json_round_trip(lever) -> None:
    import json

    c = ImuConfig(lever_arm_m=lever)
    back = ImuConfig.from_dict(json.loads(json.dumps(c.to_dict())))
    assert back == c and back.lever_arm_m == lever
    # a config written before the "auto" fields existed still loads
    old = {k: v for k, v in c.to_dict().items() if k not in ("lever_arm_fit_lowpass_hz", "lever_arm_max_m")}
    assert ImuConfig.from_dict(old).lever_arm_fit_lowpass_hz == ImuConfig().lever_arm_fit_lowpass_hz
