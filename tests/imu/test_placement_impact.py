"""The heel-strike impact cue of the pitch sign (``ImuConfig.sign_cue = "impact"``).

Synthetic walker of ``test_placement`` with heel-strike transients, in every pocket placement,
and the simulator's replica walker (which models heel strikes on the thigh) in every placement.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_placement import PLACEMENTS, _angle_deg, _rot, synth_walk

from pocketnav.errors import ConfigError
from pocketnav.imu import ImuConfig, estimate_placement
from pocketnav.imu.placement import pitch_extrema

IMPACT = ImuConfig(sign_cue="impact")


@pytest.mark.parametrize("name", sorted(PLACEMENTS))
def test_impact_cue_finds_the_sign_where_the_gait_cue_is_fooled(name: str) -> None:
    # a reversed gait asymmetry (slow swing, fast stance) fools the skewness cue; the impact after
    # the pitch maximum still tells forward from backward
    rng = np.random.default_rng(11)
    c_tb = PLACEMENTS[name] @ _rot("x", 0.1) @ _rot("z", -0.15)
    imu, _ = synth_walk(c_tb, rng, swing_fraction=0.6, impact_mps2=6.0)
    gait = estimate_placement(imu, ImuConfig(sign_cue="gait"))
    assert gait.sign_cue == "gait" and _angle_deg(gait.mat_tb[1], c_tb[1]) > 170.0
    pl = estimate_placement(imu, IMPACT)
    assert pl.sign_cue == "impact" and pl.impact_log_ratio > IMPACT.impact_min_log_ratio
    assert _angle_deg(pl.mat_tb[1], c_tb[1]) < 5.0
    assert np.isclose(np.linalg.det(pl.mat_tb), 1.0)


def test_impact_cue_agrees_with_the_gait_cue_on_a_normal_gait() -> None:
    # gyro only: without a gyroscope this synthetic walker's accelerometer pitch (tangential
    # acceleration ~ r * theta'' as large as the gravity swing) misplaces the extrema and the cue
    # fails; on the real accelerometer-only oxford_steps walks it agrees with the seated posture
    # (tests/imu/test_realdata.py, docs/imu.md)
    rng = np.random.default_rng(12)
    c_tb = PLACEMENTS["back"]
    imu, _ = synth_walk(c_tb, rng, impact_mps2=6.0)
    g, i = estimate_placement(imu), estimate_placement(imu, IMPACT)
    assert i.sign_cue == "impact" and np.allclose(g.mat_tb, i.mat_tb)
    assert _angle_deg(i.mat_tb[1], c_tb[1]) < 5.0


@pytest.mark.parametrize("name", sorted(PLACEMENTS))
def test_impact_cue_follows_the_impacts(name: str) -> None:
    # the stronger transient moved to the pitch minima: the cue now calls that end "forward"
    # (so it measures the impacts, not some other feature of this walker's waveform)
    rng = np.random.default_rng(11)
    c_tb = PLACEMENTS[name] @ _rot("x", 0.1) @ _rot("z", -0.15)
    imu, _ = synth_walk(c_tb, rng, impact_mps2=2.4, impact_other_leg=2.5)
    pl = estimate_placement(imu, IMPACT)
    assert pl.sign_cue == "impact" and _angle_deg(pl.mat_tb[1], c_tb[1]) > 170.0
    assert _angle_deg(estimate_placement(imu).mat_tb[1], c_tb[1]) < 5.0  # the gait cue is right


def test_at_a_low_rate_the_gait_cue_decides() -> None:
    rng = np.random.default_rng(13)
    slow, _ = synth_walk(PLACEMENTS["front"], rng, rate_hz=15.0, impact_mps2=6.0)
    pl = estimate_placement(slow, IMPACT)  # 15 Hz cannot carry the 8 Hz high-pass band
    assert pl.sign_cue == "gait" and np.isnan(pl.impact_log_ratio)
    assert _angle_deg(pl.mat_tb[1], PLACEMENTS["front"][1]) < 5.0


def test_pitch_extrema_hysteresis_ignores_wiggles() -> None:
    t = np.arange(0, 10, 0.01)
    th = np.radians(20) * np.sin(2 * np.pi * t) + np.radians(1) * np.sin(2 * np.pi * 9 * t)
    rate = np.gradient(th, t)
    i_max, i_min = pitch_extrema(t, rate, np.ones(t.size, bool), np.radians(5))
    assert i_max.size == 9  # one per cycle, the first minimum precedes the first kept maximum
    assert np.all(np.abs(np.mod(t[i_max], 1.0) - 0.25) < 0.05)
    assert np.all(np.abs(np.mod(t[i_min], 1.0) - 0.75) < 0.05) and np.all(i_min < i_max)


def test_bad_sign_cue_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="sign_cue"):
        ImuConfig(sign_cue="vote")
    assert ImuConfig.from_dict(IMPACT.to_dict()) == IMPACT


@pytest.mark.parametrize("placement", ["front", "back", "front_inv", "back_inv"])
def test_impact_cue_on_the_simulated_replica_walker(placement: str) -> None:
    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim.engine import simulate_session

    sc = load_scenario(REPLICA)
    walk = dataclasses.replace(sc.path("path1"), placement=placement)
    sc = dataclasses.replace(sc, paths=tuple(walk if w.name == "path1" else w for w in sc.paths))
    s = simulate_session(sc, "path1", rng=1)
    pl = estimate_placement(s.imu, IMPACT)
    assert pl.sign_cue == "impact" and pl.impact_log_ratio > 0.5
    # the sign is right: the thigh pitch rate follows the simulator's true pitch rate
    w_y = s.imu.gyr_b_radps @ pl.mat_tb[1]
    true_rate = np.interp(s.imu.t_s, s.truth.t_s, np.gradient(s.truth.extra["pitch_rad"], s.truth.t_s))
    assert np.corrcoef(w_y, true_rate)[0, 1] > 0.5
