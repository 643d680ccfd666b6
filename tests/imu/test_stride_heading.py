"""Stride-to-stride heading (``pocketnav.imu.stride_heading``, ``ImuConfig.heading_source="stride"``).

The synthetic swinging thigh of ``test_attitude.py`` (exact kinematics, truth known): the rotation
algebra against scipy, the heading against the truth with the true tilt, a tilt error phase-locked
with the swing (what the UKF's Euler yaw rectifies), the full walk through the UKF with and
without gyro bias, sampling gaps, the fallback outside the strides, bad input, and ``run_imu``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_attitude import _WALK_BIAS_RADPS, DEG, c_lb, synth_walk
from test_placement import PLACEMENTS
from test_placement import synth_walk as pocket_walk

from pocketnav.errors import ConfigError, InputError
from pocketnav.imu import ImuConfig, StepModel, run_imu
from pocketnav.imu.attitude import estimate_attitude
from pocketnav.imu.gait import detect_steps
from pocketnav.imu.pdr import tilt_heading
from pocketnav.imu.stride_heading import stride_heading, stride_rotation_kernel

CADENCE_HZ = 0.9  # synth_walk's default stride rate


def _strides(t, pitch):  # noqa: ANN001, ANN202
    return detect_steps(t, pitch, np.zeros(t.size, bool), ImuConfig())[0].i_max


def _stride_means(h, i_max):  # noqa: ANN001, ANN202
    return np.array([np.mean(h[a:b + 1]) for a, b in zip(i_max[:-1], i_max[1:], strict=True)])


@pytest.fixture(scope="module")
def exact_walk():
    """No noise, no bias, no gaps, at 400 Hz: the kinematics' truth is the only input."""
    imu, tr = synth_walk(180.0, 7, fs_hz=400.0, bias_radps=(0.0, 0.0, 0.0),
                         gyro_noise_radps_rthz=0.0, acc_noise_mps2_rthz=0.0)
    return imu, tr, _strides(imu.t_s, tr["pitch_rad"])


def test_stride_rotation_matches_scipy_composition():
    rng = np.random.default_rng(3)
    t = np.cumsum(np.full(120, 0.01))
    gyr = rng.normal(0.0, 2.0, (120, 3))
    bias = np.tile([0.01, -0.02, 0.005], (120, 1))
    *rho, ok = stride_rotation_kernel(t, gyr, bias, 0, 119, 0.05, 0.5)
    assert ok
    r = Rotation.identity()
    for j in range(1, 120):
        a, b = gyr[j - 1] - bias[j - 1], gyr[j] - bias[j - 1]
        dt = t[j] - t[j - 1]
        r = r * Rotation.from_rotvec((0.5 * (a + b) + dt / 12.0 * np.cross(a, b)) * dt)
    np.testing.assert_allclose(rho, r.as_rotvec(), atol=1e-12)
    # a constant rate: exactly rate x time
    *rho, _ = stride_rotation_kernel(t, np.tile([0.3, -0.2, 0.5], (120, 1)), np.zeros((120, 3)), 0, 119,
                                     0.05, 0.5)
    np.testing.assert_allclose(rho, np.array([0.3, -0.2, 0.5]) * (t[-1] - t[0]), atol=1e-13)


def test_stride_means_follow_the_true_yaw_with_the_true_tilt(exact_walk):
    """With exact rates and tilt the stride-mean heading is the stride-mean yaw; what is left is the
    discretisation of the rates (measured max 0.50 / 0.15 / 0.10 deg over 180 s at 100 / 200 /
    400 Hz), far below a rectified swing (the UKF's 27.6 deg)."""
    imu, tr, i_max = exact_walk
    h, used = stride_heading(imu.t_s, imu.gyr_b_radps, np.zeros((len(imu), 3)), tr["roll_rad"],
                             tr["pitch_rad"], i_max)
    assert used == len(i_max) - 1
    e = _stride_means(h, i_max) - _stride_means(tr["yaw_rad"], i_max)
    assert np.degrees(np.abs(e - e[0]).max()) < 0.25


def test_a_tilt_error_phase_locked_with_the_swing_is_not_rectified(exact_walk):
    """The UKF's failure mode, made explicit: a 3 deg roll error in phase with the swing rate. The
    Euler kinematics rectify it (mean of delta * q: 0.5 * 3 deg * 2 rad/s ~ 3 deg/s, hundreds of
    degrees in 3 minutes); the stride rotation does not contain the swing, the error only enters
    through the body vertical at the boundaries (cos 3 deg)."""
    imu, tr, i_max = exact_walk
    t = imu.t_s
    zero = np.zeros((len(imu), 3))
    bad_roll = tr["roll_rad"] + 3.0 * DEG * np.cos(2 * np.pi * CADENCE_HZ * t)
    good, _ = stride_heading(t, imu.gyr_b_radps, zero, tr["roll_rad"], tr["pitch_rad"], i_max)
    bad, _ = stride_heading(t, imu.gyr_b_radps, zero, bad_roll, tr["pitch_rad"], i_max)
    euler = tilt_heading(t, imu.gyr_b_radps, bad_roll, tr["pitch_rad"])
    true = tr["yaw_rad"] - tr["yaw_rad"][0]
    turns_deg = float(np.degrees(np.abs(np.diff(true)).sum()))
    # from the first stride on (before it this walk, which starts in mid-swing, is in the Euler
    # fallback: 1.4 s of the rectified 3 deg/s)
    d = _stride_means(bad, i_max) - _stride_means(good, i_max)
    shift = np.degrees(np.abs(d - d[0]).max())
    assert shift < turns_deg * (1.0 - math.cos(3.0 * DEG))  # 1.2 deg; measured 0.01
    assert abs(np.degrees(euler[-1] - true[-1])) > 100.0


@pytest.fixture(scope="module")
def walk():
    return synth_walk(180.0, 7, gaps=[(60.0, 0.4), (120.0, 2.0)])  # test_attitude.py's walk


def _ukf_stride_heading(imu, **kw):  # noqa: ANN001, ANN202
    att = estimate_attitude(imu)
    return stride_heading(imu.t_s, imu.gyr_b_radps, att.bias_radps, att.roll_rad, att.pitch_rad,
                          _strides(att.t_s, att.pitch_rad), **kw)[0], att


def test_yaw_drift_is_the_vertical_bias_drift(walk):
    """test_attitude.py's strict xfail for the UKF's own yaw (53.4 deg against 22.8 deg of vertical
    bias drift), with the assertion unchanged, on the stride heading (measured 23.4 deg)."""
    imu, tr = walk
    h, _ = _ukf_stride_heading(imu)
    err = h - (tr["yaw_rad"] - tr["yaw_rad"][0])
    c = c_lb(tr["roll_rad"], tr["pitch_rad"], tr["yaw_rad"])
    dt = np.diff(imu.t_s, prepend=imu.t_s[0])
    dt[dt > 0.1] = 0.0
    drift = np.cumsum((c @ _WALK_BIAS_RADPS)[:, 2] * dt)
    assert abs(err[-1] - drift[-1]) < 0.5 * abs(drift[-1])


def test_no_rectified_drift_without_gyro_bias():
    """Zero gyro bias: the UKF's yaw drifts 25.9 deg in 180 s (this walk without gaps), the stride
    heading only by the cos(tilt error) of the turns, below sum|turns| (1 - cos 5 deg) = 3.1 deg
    with 5 deg above the UKF's tilt RMS (1.0 / 0.8 deg here); measured -1.1 deg."""
    imu, tr = synth_walk(180.0, 7, bias_radps=(0.0, 0.0, 0.0))
    h, att = _ukf_stride_heading(imu)
    true = tr["yaw_rad"] - tr["yaw_rad"][0]
    bound = float(np.degrees(np.abs(np.diff(true)).sum())) * (1.0 - math.cos(5.0 * DEG))
    assert abs(np.degrees(h[-1] - true[-1])) < bound
    assert abs(np.degrees(att.yaw_unwrapped_rad[-1] - true[-1])) > 3 * bound


def _cut(imu, tr, i_max, k, n_gap):  # noqa: ANN001, ANN202
    """Drop ``n_gap`` samples in the middle of stride ``k``; the new arrays and indices."""
    a, b = i_max[k], i_max[k + 1]
    j = (a + b) // 2
    keep = np.r_[0:j, j + n_gap:len(imu)]
    idx = np.where(i_max > j, i_max - n_gap, i_max)
    return keep, idx


def test_gap_inside_a_stride(exact_walk):
    """A 0.25 s gap in a straight stride of the exact walk: the straight-walking bridge joins the
    stride means on either side (measured 0.03 deg), holding 0.05 s loses the swing's rotation in
    the gap as far as it is about the vertical (0.76 deg)."""
    imu, tr, i_max = exact_walk
    t, true = imu.t_s, tr["yaw_rad"]
    k = int(np.searchsorted(t[i_max], 40.0))  # 40 s: straight (turns at 10, 30, 50 s)
    keep, idx = _cut(imu, tr, i_max, k, 100)
    errs = {}
    for fill in ("hold", "bridge"):
        h, _ = stride_heading(t[keep], imu.gyr_b_radps[keep], np.zeros((keep.size, 3)),
                              tr["roll_rad"][keep], tr["pitch_rad"][keep], idx, gap_fill=fill)
        e = _stride_means(h, idx) - _stride_means(true[keep], idx)
        errs[fill] = float(np.degrees(abs(e[k + 3] - e[k - 3])))
    assert errs["bridge"] < 0.2
    assert errs["hold"] > 5 * errs["bridge"]


def test_without_strides_it_is_the_euler_kinematics(walk):
    """No stride boundaries: the bias-corrected Euler kinematics at the filter's tilt of each step's
    start, gaps held over gap_threshold_s (written here again in numpy)."""
    imu, _ = walk
    att = estimate_attitude(imu)
    t, g, b = imu.t_s, imu.gyr_b_radps, att.bias_radps
    h, used = stride_heading(t, g, b, att.roll_rad, att.pitch_rad, np.zeros(0, int))
    w = 0.5 * (g[1:] + g[:-1]) - b[:-1]
    phi, th = att.roll_rad[:-1], att.pitch_rad[:-1]
    rate = (w[:, 1] * np.sin(phi) + w[:, 2] * np.cos(phi)) / np.cos(th)
    ref = np.r_[0.0, np.cumsum(rate * np.minimum(np.diff(t), 0.05))]
    assert used == 0
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-9)


def test_bad_inputs_raise_input_errors(walk):
    imu, _ = walk
    n = 50
    t, g, z1, z3 = imu.t_s[:n], imu.gyr_b_radps[:n], np.zeros(n), np.zeros((n, 3))
    with pytest.raises(InputError, match="t_s"):
        stride_heading(t[::-1], g, z3, z1, z1, [])
    with pytest.raises(InputError, match="gyr_radps expected shape"):
        stride_heading(t, g[:, :2], z3, z1, z1, [])
    with pytest.raises(InputError, match="roll_rad contains NaN"):
        stride_heading(t, g, z3, np.full(n, np.nan), z1, [])
    with pytest.raises(InputError, match="i_stride"):
        stride_heading(t, g, z3, z1, z1, [3, 2])
    with pytest.raises(InputError, match="i_stride"):
        stride_heading(t, g, z3, z1, z1, [0, n])
    with pytest.raises(InputError, match="gap_fill"):
        stride_heading(t, g, z3, z1, z1, [], gap_fill="guess")
    with pytest.raises(InputError, match="max_stride_s"):
        stride_heading(t, g, z3, z1, z1, [], max_stride_s=0.0)
    with pytest.raises(ConfigError, match="heading_source"):
        ImuConfig(heading_source="strides")


@pytest.mark.parametrize("placement", ["front", "back"])
def test_run_imu_with_the_stride_heading(placement):
    """The PDR track of test_pdr.py's walk (straight, a 90 deg left turn, straight) with
    ``heading_source="stride"``: the same steps as the default, the same headings within a few
    degrees."""
    rng = np.random.default_rng(21)

    def rate(t):  # noqa: ANN001, ANN202
        return np.where((t > 18.0) & (t < 22.0), (math.pi / 2) / 4.0, 0.0)

    imu, _ = pocket_walk(PLACEMENTS[placement], rng, walk_s=40.0, turn_rate_radps=rate)
    ref = run_imu(imu, (10.0, 20.0, 0.0), StepModel(0.8, 0.15))
    res = run_imu(imu, (10.0, 20.0, 0.0), StepModel(0.8, 0.15), ImuConfig(heading_source="stride"))
    np.testing.assert_array_equal(res.steps.t_s, ref.steps.t_s)
    tr = res.track
    step = tr.extra["is_step"] == 1
    first = step & (tr.t_s < 16.0)
    last = step & (tr.t_s > 25.0) & (tr.t_s < 40.0)
    assert np.degrees(np.abs(tr.heading_rad[first])).max() < 4.0
    assert np.degrees(tr.heading_rad[last]).mean() == pytest.approx(90.0, abs=5.0)
    assert res.attitude.yaw_rad is not None and np.all(np.isfinite(res.attitude.yaw_rad))


def test_a_change_of_pocket_with_the_stride_heading() -> None:
    """test_pocket_change.py's front -> back change with ``heading_source="stride"``: each stretch's
    heading continues from the previous one's across the change of frame (without the frame's yaw
    offset it was reversed: 176 deg median error). The median error after the change is within
    4 deg of the second pocket's own (measured 4.7 against 2.6 deg), the p90 within 4 deg of the
    default heading's on the same log (8.5 against 8.0 deg; the second pocket alone has 3.4)."""
    from test_pocket_change import _second_pocket_alone

    from pocketnav.imu import start_pose_of
    from pocketnav.sim.pocket_change import heading_error_after_deg, replica_pocket_change

    cfg = ImuConfig(heading_source="stride")
    session, joined, cut, shift = replica_pocket_change("front", "back")
    res = run_imu(joined, start_pose_of(session), config=cfg)
    assert len(res.segments) == 2
    err = heading_error_after_deg(res.track, session.truth, cut, shift)
    alone = _second_pocket_alone("back")
    err_alone = heading_error_after_deg(run_imu(alone.imu, start_pose_of(alone), config=cfg).track,
                                        alone.truth, cut, 0.0)
    err_ukf = heading_error_after_deg(run_imu(joined, start_pose_of(session)).track, session.truth,
                                      cut, shift)
    assert np.median(err) < np.median(err_alone) + 4.0, (np.median(err), np.median(err_alone))
    assert np.percentile(err, 90) < np.percentile(err_ukf, 90) + 4.0
