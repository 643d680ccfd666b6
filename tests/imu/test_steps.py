"""Pitch-cycle step detection and the step-length model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_placement import PLACEMENTS, pitch_waveform, synth_walk

from pocketnav.errors import ConfigError
from pocketnav.imu import ImuConfig, StepModel, cycles_to_steps, detect_cycles, run_imu
from pocketnav.imu.config import (
    REF_BRISK_PITCH_DEG,
    REF_BRISK_STEP_M,
    REF_SLOW_PITCH_DEG,
    REF_SLOW_STEP_M,
)


def _clock(n: int, rng: np.random.Generator, rate_hz: float = 100.0) -> np.ndarray:
    """Jittery, drifting clock with a few gaps."""
    dt = (1.0 / rate_hz) * (1 + 0.05 * np.sin(np.arange(n) / 3000.0)) + rng.normal(0, 0.001, n)
    dt = np.abs(dt) + 1e-4
    gaps = rng.choice(n, 5, replace=False)
    dt[gaps] += rng.uniform(0.05, 0.2, 5)
    return np.cumsum(dt)


def test_default_step_model_is_the_line_through_the_reference_gaits() -> None:
    m = StepModel.DEFAULT
    assert math.isclose(m.length_m(math.radians(REF_SLOW_PITCH_DEG)), REF_SLOW_STEP_M)
    assert math.isclose(m.length_m(math.radians(REF_BRISK_PITCH_DEG)), REF_BRISK_STEP_M)
    assert 0.7 < m.a_m_per_rad < 0.8 and 0.1 < m.b_m < 0.16
    assert StepModel.from_dict(m.to_dict()) == m
    assert StepModel.from_dict({"step_model": m.to_dict()}) == m
    np.testing.assert_allclose(m.length_m(np.array([0.5, 0.7])), m.a_m_per_rad * np.array([0.5, 0.7]) + m.b_m)
    assert m.length_m(-10.0) == 0.0


@pytest.mark.parametrize("bad", [{"a_m_per_rad": "x", "b_m": 0.1}, {"a_m_per_rad": 1.0}, [1, 2],
                                 {"a_m_per_rad": float("nan"), "b_m": 0.1}])
def test_step_model_rejects_bad_input(bad) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError):
        StepModel.from_dict(bad)


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="min_cycle_s"):
        ImuConfig(min_cycle_s=3.0, max_cycle_s=2.0)
    with pytest.raises(ConfigError, match="heading_source"):
        ImuConfig(heading_source="magnetometer")
    with pytest.raises(ConfigError, match="min_pitch_amplitude_deg"):
        ImuConfig(min_pitch_amplitude_deg=-1)
    with pytest.raises(ConfigError, match="unknown"):
        ImuConfig.from_dict({"nope": 1})
    assert ImuConfig.from_dict(ImuConfig().to_dict()) == ImuConfig()


def test_cycles_on_irregular_clock_with_amplitude_and_interval_rules() -> None:
    rng = np.random.default_rng(10)
    t = _clock(6000, rng)
    cycle = 1.05
    th = pitch_waveform(t, 2.0, t[-1] - 2.0, cycle, np.radians(38.0))
    # spurious: small wiggles (6 deg p2p) and a high-frequency double bump near each maximum
    th = th + np.radians(3.0) * np.sin(2 * np.pi * 4.0 * t)
    still = np.zeros(t.size, bool)
    c = detect_cycles(t, th, still, ImuConfig())
    n_true = int((t[-1] - 4.0) / cycle)
    assert abs(len(c) - n_true) <= 1
    d = np.diff(c.t_max_s)
    assert d.min() >= ImuConfig().min_cycle_s
    # amplitude within a few degrees of the truth (except the faded first / last cycle)
    assert np.median(np.degrees(c.delta_pitch_rad)) == pytest.approx(38.0, abs=4.0)


def test_small_swings_and_still_phone_give_no_step() -> None:
    rng = np.random.default_rng(11)
    t = _clock(3000, rng)
    small = pitch_waveform(t, 1.0, t[-1] - 1.0, 1.0, np.radians(7.0))
    assert len(detect_cycles(t, small, np.zeros(t.size, bool))) == 0
    big = pitch_waveform(t, 1.0, t[-1] - 1.0, 1.0, np.radians(40.0))
    assert len(detect_cycles(t, big, np.ones(t.size, bool))) == 0


def test_both_feet_are_reported_and_a_start_from_rest_is_one_step() -> None:
    rng = np.random.default_rng(12)
    t = _clock(2000, rng)
    th = pitch_waveform(t, 2.0, 2.0 + 5 * 1.1 + 0.3, 1.1, np.radians(40.0))
    still = (t < 1.9) | (t > 2.0 + 5 * 1.1 + 1.5)
    c = detect_cycles(t, th, still)
    st = cycles_to_steps(c, StepModel.DEFAULT)
    assert len(st) == 2 * len(c) - int(c.from_rest.sum())
    assert np.all(np.diff(st.t_s) >= 0)
    np.testing.assert_allclose(st.step_len_m, StepModel.DEFAULT.length_m(st.delta_pitch_rad))
    # set off from standing with the instrumented leg: the first rise starts at the (still) posture
    th2 = np.where(t < 2.0 + 0.4 * 1.1, np.maximum(th, 0.0), th) + rng.normal(0, 0.003, t.size)
    c2 = detect_cycles(t, th2, t < 2.05)
    assert c2.from_rest[0] and not c2.from_rest[1:].any()
    st2 = cycles_to_steps(c2)
    assert len(st2) == 2 * len(c2) - 1
    # the cycle from rest keeps only the instrumented foot's step, at its maximum (the module
    # docstring); every later cycle gives the other foot's step at its minimum, then the maximum
    want = np.r_[c2.t_max_s[0], np.column_stack([c2.t_min_s[1:], c2.t_max_s[1:]]).ravel()]
    np.testing.assert_array_equal(st2.t_s, want)


@pytest.mark.parametrize("name", ["front", "back_inv"])
def test_run_imu_counts_steps_of_both_feet_on_a_synthetic_walk(name: str) -> None:
    rng = np.random.default_rng(13)
    imu, truth = synth_walk(PLACEMENTS[name], rng, walk_s=40.0, cycle_s=1.1)
    res = run_imu(imu, (0.0, 0.0, 0.0))
    n_cycles = truth["n_cycles"]
    assert abs(len(res.cycles) - n_cycles) <= 2
    assert abs(len(res.steps) - 2 * n_cycles) <= 3
    # the UKF pitch is the thigh pitch (sign and amplitude), up to the walking-mean offset
    tp = np.interp(imu.t_s, truth["t_s"], truth["pitch_rad"])
    walk = (imu.t_s > 8) & (imu.t_s < 38)
    err = res.attitude.pitch_rad[walk] - tp[walk]
    assert np.degrees(np.std(err)) < 3.0
    assert np.corrcoef(res.attitude.pitch_rad[walk], tp[walk])[0, 1] > 0.98


def test_accelerometer_only_mode_counts_steps_without_heading() -> None:
    rng = np.random.default_rng(14)
    imu, truth = synth_walk(PLACEMENTS["front"], rng, walk_s=40.0, gyro=False)
    res = run_imu(imu, (1.0, 2.0, 0.5))
    assert not res.heading_available and res.attitude.yaw_rad is None
    assert abs(len(res.cycles) - truth["n_cycles"]) <= 2
    np.testing.assert_allclose(res.track.heading_rad, 0.5)
