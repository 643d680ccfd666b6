"""The gyro step heading of a hand-held phone (``pocketnav.imu.handheld.gyro_heading``, issue 12):
the phone's own attitude turned by the gyro, so that the yaw's magnetic error does not enter;
a large gyro bias found from the drift against the yaw; causal; fed batch by batch
(``GyroHeadingStream``, the live tracker's) the same numbers as one run; and on the IPIN 2023
logfiles nearer the landmark segments' directions than the yaw is."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import data_dir
from pocketnav.imu.handheld import (
    GYRO_ANCHOR_S,
    GYRO_BIAS_SPAN_S,
    GYRO_FALLBACK_RAD,
    GyroHeadingStream,
    gyro_heading,
    gyro_heading_pair,
    segment_heading_offsets,
)
from pocketnav.records import ImuLog, Orientation

FS = 50.0
GYRO_FALLBACK_DEG = float(np.degrees(GYRO_FALLBACK_RAD))


def _phone(turn_rad, pitch_deg=50.0, bias_radps=0.0, mag_deg=0.0, seed=0):
    """A phone held at ``pitch_deg`` (y axis up from the horizontal) whose walker heads
    ``turn_rad(t)`` (counter-clockwise): its rotation vector with a magnetic heading error
    ``mag_deg * sin(2 pi t / 40 s)``, its yaw (the same error) and its gyro (+ ``bias_radps``
    on every axis)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 120.0, 1.0 / FS)
    psi = turn_rad(t)
    err = np.radians(mag_deg) * np.sin(2 * np.pi * t / 40.0)
    tilt = Rotation.from_euler("x", pitch_deg, degrees=True)
    true = Rotation.from_euler("z", psi[:, None]) * tilt  # device to world (east, north, up)
    seen = Rotation.from_euler("z", (psi + err)[:, None]) * tilt
    # body rates of the true attitude: R_k^T R_{k+1} = exp([w dt])
    rel = (true[:-1].inv() * true[1:]).as_rotvec() * FS
    gyr = np.vstack([rel, rel[-1]]) + bias_radps + rng.normal(0, 0.002, (len(t), 3))
    acc = true.inv().apply(np.tile([0.0, 0.0, 9.81], (len(t), 1)))
    q = seen.as_quat()  # x, y, z, w
    q[q[:, 3] < 0] *= -1.0
    yaw = psi + err  # the GetSensorData yaw: counter-clockwise, = -azimuth of the y axis
    return t, psi, ImuLog(t, acc, gyr, "phone"), Orientation(t, yaw, q[:, :3])


def _err_deg(h, psi, t, lo):
    d = np.angle(np.exp(1j * (h - psi)))[t >= lo]
    return np.degrees(np.abs(d - np.angle(np.mean(np.exp(1j * d))))).max()


def turns(t):
    """Four 90 deg turns and a turn-around: a walk of corridors."""
    return np.radians(90.0) * np.clip((t - 20) / 2, 0, 1) - np.radians(90.0) * np.clip(
        (t - 45) / 2, 0, 1) + np.pi * np.clip((t - 70) / 3, 0, 1) + np.radians(90.0) * np.clip(
        (t - 95) / 2, 0, 1)


def test_the_tilted_phone_s_turns_are_the_gyro_s_and_the_magnetic_error_stays_out():
    t, psi, imu, ori = _phone(turns, mag_deg=15.0)
    h = gyro_heading(imu, ori, t, 10.0, 1.0)
    assert h is not None
    # the yaw carries the +-15 deg disturbance; the gyro heading is the walk's own within ~1 deg
    assert _err_deg(ori.yaw_rad, psi, t, 10.0) > 12.0
    assert _err_deg(h, psi, t, 10.0) < 1.5
    # anchored at the yaw over the GYRO_ANCHOR_S before the start: its mean there
    m = (t > 10.0 - GYRO_ANCHOR_S) & (t <= 10.0)
    anchor = np.angle(np.mean(np.exp(1j * (ori.yaw_rad[m] - h[m]))))
    assert abs(anchor) < 1e-9


def test_a_gyro_bias_is_found_from_the_drift_against_the_yaw():
    # 0.016 rad/s on each axis: 1.3 deg/s about the vertical of a phone at 50 deg pitch, found
    # once the samples since the anchor span GYRO_BIAS_SPAN_S, before the drift reaches the gate
    t, psi, imu, ori = _phone(turns, bias_radps=0.016, mag_deg=3.0)
    h = gyro_heading(imu, ori, t, 10.0, 1.0)
    late = t > 10.0 - GYRO_ANCHOR_S + GYRO_BIAS_SPAN_S + 5.0
    rate = np.polyfit(t[late], np.unwrap(h[late] - psi[late]), 1)[0]
    assert abs(np.degrees(rate)) < 0.2
    assert _err_deg(h, psi, t, 10.0) < GYRO_FALLBACK_DEG  # never handed to the yaw
    # a small bias (below the threshold) is left alone: the heading is the gyro's
    t, psi, imu, ori = _phone(turns, bias_radps=0.004, mag_deg=3.0)
    h = gyro_heading(imu, ori, t, 10.0, 1.0)
    raw = gyro_heading(imu, ori, t, 10.0, 100.0)
    np.testing.assert_array_equal(h, raw)


def test_a_heading_that_strays_past_the_gate_is_the_yaw_from_there_on():
    # 4.4 deg/s about the vertical: 30 deg off within 7 s, before the bias can be estimated
    t, psi, imu, ori = _phone(turns, bias_radps=0.06, mag_deg=10.0)
    h = gyro_heading(imu, ori, t, 10.0, 1.0)
    e = np.angle(np.exp(1j * (ori.yaw_rad - h)))
    assert not np.any((t > 10.0) & (np.abs(e) > GYRO_FALLBACK_RAD))  # the yaw after the gate
    d = np.unwrap(ori.yaw_rad - h)
    after = t > 20.0
    assert np.ptp(d[after]) < 1e-9 and abs(d[after][0]) < 1e-9
    assert np.ptp(d[(t > 5.0) & (t < 10.0)]) > 0.01  # before, the gyro's own turns


def test_the_heading_reads_nothing_after_its_time():
    t, psi, imu, ori = _phone(turns, bias_radps=0.06, mag_deg=10.0)
    full = gyro_heading(imu, ori, t, 10.0, 1.0)
    for cut in (30.0, 47.0, 80.0):
        k = t <= cut
        part = gyro_heading(ImuLog(t[k], imu.acc_b_mps2[k], imu.gyr_b_radps[k], "phone"),
                            Orientation(t[k], ori.yaw_rad[k], ori.quat_xyz[k]), t[k], 10.0, 1.0)
        np.testing.assert_allclose(part, full[k], rtol=0, atol=1e-12)


def _fed_in_batches(imu, ori, t0, bias_dps, step_s, start_at_s=None):
    """The stream fed ``step_s`` batches (each with the last 0.3 s of orientation samples again,
    which it skips), its start set once the batches reach ``start_at_s`` (default: at once)."""
    s = GyroHeadingStream(bias_dps, t0_s=None)
    if start_at_s is None:
        s.set_start(t0)
    out = []
    edges = np.arange(imu.t_s[0], imu.t_s[-1] + step_s, step_s)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if s.t0_s is None and hi >= start_at_s:
            s.set_start(t0)
        mi = (imu.t_s >= lo) & (imu.t_s < hi)
        mo = (ori.t_s >= lo - 0.3) & (ori.t_s < hi)
        out.append(s.feed(imu.t_s[mi], imu.gyr_b_radps[mi], ori.t_s[mo], ori.quat_xyz[mo],
                          ori.yaw_rad[mo]))
    out.append(s.finish())
    return tuple(np.concatenate([o[k] for o in out]) for k in range(3))


@pytest.mark.parametrize("step_s,start_at_s", [(0.7, None), (5.0, 40.0), (1e3, None)])
def test_the_heading_fed_batch_by_batch_is_the_one_run_to_the_last_bit(step_s, start_at_s):
    """The live tracker's stream (issue 14): a gyro that drifts (the bias estimate acts) and
    strays (the hand-over fires), fed in 0.7 s batches, in 5 s batches with the start learnt
    30 s late (the samples wait for it), or at once: every orientation sample's heading is the
    batch's, bit for bit."""
    t, psi, imu, ori = _phone(turns, bias_radps=0.06, mag_deg=10.0)
    for bias_dps, t0 in ((1.0, 10.0), (0.5, 30.0)):
        ref = gyro_heading_pair(imu, ori, ori.t_s, t0, bias_dps)
        assert ref is not None
        tt, h, g = _fed_in_batches(imu, ori, t0, bias_dps, step_s, start_at_s)
        np.testing.assert_array_equal(tt, ori.t_s)
        np.testing.assert_array_equal(h, ref[0])
        np.testing.assert_array_equal(g, ref[1])  # and without the hand-over
    ref = ref[0]
    assert np.ptp(np.unwrap(ori.yaw_rad - ref)[t > 60.0]) < 1e-9  # the hand-over fired
    s = GyroHeadingStream(1.0, t0_s=10.0)
    with pytest.raises(ValueError, match="already set"):
        s.set_start(20.0)


def test_a_real_logfile_fed_batch_by_batch_gives_the_one_run():
    """IPIN 2023 route 25's fourth walk (its gyro drifts 3 deg/s against the yaw), its yaw
    unwrapped across the batches as over the whole series."""
    from pocketnav.readers.getsensordata import read_getsensordata_file

    s = read_getsensordata_file(data_dir("ipin2023") / "logfiles"
                                / "IPIN2023_T3_TrainingTrial25_repetition04.txt")
    ori, lm = s.orientation, s.landmarks
    assert ori is not None and ori.quat_xyz is not None and lm is not None
    t0 = float(lm.t_s[0])
    ref = gyro_heading_pair(s.imu, ori, ori.t_s, t0, 0.5)
    assert ref is not None
    tt, h, g = _fed_in_batches(s.imu, ori, t0, 0.5, 1.0, t0 + 2.0)
    np.testing.assert_array_equal(tt, ori.t_s)
    np.testing.assert_array_equal(h, ref[0])
    np.testing.assert_array_equal(g, ref[1])


def test_the_gyro_only_heading_is_the_heading_without_the_hand_over():
    """``gyro_heading_pair``'s second heading (the heading arbiter's other candidate,
    :func:`pocketnav.venue.steps.arbitrate_heading`) is the gyro heading with the hand-over
    switched off, and the first is ``gyro_heading``: the same before the hand-over, apart after."""
    t, psi, imu, ori = _phone(turns, bias_radps=0.06, mag_deg=10.0)
    pair = gyro_heading_pair(imu, ori, t, 10.0, 1.0)
    assert pair is not None
    np.testing.assert_array_equal(pair[0], gyro_heading(imu, ori, t, 10.0, 1.0))
    np.testing.assert_array_equal(pair[1], gyro_heading(imu, ori, t, 10.0, 1.0, float("inf")))
    apart = np.abs(pair[0] - pair[1]) > 1e-9
    first = int(np.argmax(apart))
    assert apart.any() and not apart[:first].any() and t[first] > 10.0


def test_no_gyro_heading_without_a_gyroscope_or_a_rotation_vector():
    t, _, imu, ori = _phone(turns)
    assert gyro_heading(ImuLog(t, imu.acc_b_mps2, None, "phone"), ori, t, 10.0, 1.0) is None
    assert gyro_heading(imu, Orientation(t, ori.yaw_rad), t, 10.0, 1.0) is None


def _segment_offsets(t, h, lm):
    """RMS of the straight segments' heading offsets less the walk's mean, deg."""
    o = np.unwrap(np.angle(segment_heading_offsets(Orientation(t, h), lm)))
    return np.degrees(np.sqrt(np.mean((o - o.mean()) ** 2)))


@pytest.mark.parametrize("trial,ratio", [("TrainingTrial21_repetition02", 0.5),
                                         ("TrainingTrial27_repetition04", 0.5),
                                         ("TrainingTrial25_repetition03", 1.05)])
def test_on_ipin_logfiles_the_gyro_heading_follows_the_segments_better_than_the_yaw(trial, ratio):
    """Measured on all 38 logfiles (scripts/gyro_heading_check.py, docs/real_venue.md): the
    straight segments' heading offset less the walk's mean, RMS, with the yaw and the gyro
    heading: 21_02 10.1 -> 2.9 deg, 27_04 6.3 -> 1.6 deg; 25_03, whose gyro drifts 4 deg/s
    against the yaw, 12.2 deg either way (the hand-over to the yaw; without it 20.4 deg)."""
    from pocketnav.readers.getsensordata import read_getsensordata_file

    s = read_getsensordata_file(data_dir("ipin2023") / "logfiles" / f"IPIN2023_T3_{trial}.txt")
    ori, lm = s.orientation, s.landmarks
    assert ori is not None and ori.quat_xyz is not None and lm is not None
    h = gyro_heading(s.imu, ori, ori.t_s, float(lm.t_s[0]), 1.0)
    yaw_rms = _segment_offsets(ori.t_s, np.unwrap(ori.yaw_rad), lm)
    gyro_rms = _segment_offsets(ori.t_s, h, lm)
    assert gyro_rms < ratio * yaw_rms, (gyro_rms, yaw_rms)
    if ratio > 1:  # the hand-over is what bounds it
        free = gyro_heading(s.imu, ori, ori.t_s, float(lm.t_s[0]), 1.0, float("inf"))
        assert _segment_offsets(ori.t_s, free, lm) > 1.5 * yaw_rms
