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
from pocketnav.imu.steps import Cycles, gait_bouts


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


def _cycles(t_max: list[float], amp_deg: list[float]) -> Cycles:
    tm = np.asarray(t_max, dtype=float)
    i = np.arange(tm.size, dtype=np.int64) * 100 + 50
    return Cycles(i, i - 30, tm, tm - 0.5, np.radians(np.asarray(amp_deg, dtype=float)),
                  np.zeros(tm.size, dtype=bool))


def test_gait_bouts_drop_handling_at_a_walk_s_edges_but_not_inside_it() -> None:
    # a walk of 8 strides (1.1 s, 30 deg) with a 100 deg "cycle" 0.9 s before it (the phone going
    # into the pocket), one inside it (kept: walking brackets it) and one 1.6 s after it; then,
    # after a 5 s pause, a bout of two ordinary cycles
    walk = [2.0 + 1.1 * k for k in range(8)]
    t = [1.1] + walk[:4] + [walk[3] + 1.0] + [x + 1.0 for x in walk[4:]]
    t = t + [t[-1] + 1.6, t[-1] + 6.6, t[-1] + 7.7]
    amp = [100.0] + [30.0] * 4 + [100.0] + [30.0] * 4 + [100.0, 28.0, 31.0]
    c = _cycles(t, amp)
    cfg = ImuConfig()
    assert (cfg.gait_bout_min_cycles, cfg.gait_bout_edge_max_rel) == (1, 3.0)
    kept = gait_bouts(c, cfg)
    np.testing.assert_array_equal(kept.t_max_s, np.delete(np.asarray(t), [0, 10]))
    assert np.all(np.isin(kept.i_max, c.i_max)) and kept.i_min.size == kept.i_max.size
    # a bout must hold at least gait_bout_min_cycles cycles: the two after the pause go at 3
    k3 = gait_bouts(c, ImuConfig(gait_bout_min_cycles=3))
    np.testing.assert_array_equal(k3.t_max_s, np.asarray(t)[1:10])
    # nothing to drop: the same object back
    assert gait_bouts(kept, cfg) is kept
    assert len(gait_bouts(_cycles([], []), cfg)) == 0
    # a gap beyond max_cycle_s splits bouts, so an edge inside a walk with a pause is an edge
    c2 = _cycles([1.0, 2.1, 3.2, 6.0, 7.1], [30.0, 30.0, 30.0, 100.0, 30.0])
    np.testing.assert_array_equal(gait_bouts(c2, cfg).t_max_s, [1.0, 2.1, 3.2, 7.1])
    with pytest.raises(ConfigError, match="gait_bout_min_cycles"):
        ImuConfig(gait_bout_min_cycles=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="gait_bout_edge_max_rel"):
        ImuConfig(gait_bout_edge_max_rel=0.0)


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
