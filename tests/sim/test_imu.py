"""The pocket IMU model: attitude and turn rate agree, placements are rotations, the clock behaves."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pocketnav.sim import PLACEMENTS, REPLICA, load_scenario
from pocketnav.sim.engine import component_rng
from pocketnav.sim.imu import EARTH_RATE_RADPS, placement_matrix, pocket_kinematics, sample_clock
from pocketnav.sim.walker import GRID_DT_S, simulate_motion


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(REPLICA)


@pytest.fixture(scope="module")
def motion(scenario):
    walk = scenario.path("path3")
    short = type(walk)(**{**walk.__dict__, "waypoints_m": walk.waypoints_m[:3], "landmarks": (0, 1, 2),
                          "nominal_length_m": None})
    return simulate_motion(scenario.walker, short, component_rng(5, "test"))


@pytest.mark.parametrize("placement", PLACEMENTS)
def test_turn_rate_integrates_to_the_attitude(scenario, motion, placement):
    """Integrating the exact turn rate (Earth rate removed) reproduces the exact attitude."""
    c_tb = placement_matrix(placement, np.radians([3.0, -2.0, 5.0]))
    k = pocket_kinematics(motion, scenario.walker, c_tb, 41.5, placement.startswith("back"))
    lat = np.radians(41.5)
    w_ie_b = np.einsum("nji,j->ni", k.c_nb, EARTH_RATE_RADPS * np.array([0, np.cos(lat), np.sin(lat)]))
    w = k.gyr_b_radps - w_ie_b
    steps = Rotation.from_rotvec(0.5 * (w[:-1] + w[1:]) * GRID_DT_S)
    r = Rotation.from_matrix(k.c_nb[0])
    worst = 0.0
    for i in range(len(steps)):
        r = r * steps[i]
        if i % 500 == 0:
            worst = max(worst, (Rotation.from_matrix(k.c_nb[i + 1]).inv() * r).magnitude())
    assert np.degrees(worst) < 0.2
    # at rest the accelerometer reads gravity only
    still = motion.t_s < 3.0
    f = np.linalg.norm(k.acc_b_mps2[still], axis=1)
    assert np.allclose(f, 9.80665, atol=1e-6)


def test_placements_are_rotations_and_distinct():
    mats = [placement_matrix(p) for p in PLACEMENTS]
    for m in mats:
        assert np.allclose(m @ m.T, np.eye(3)) and np.linalg.det(m) == pytest.approx(1.0)
    for i in range(len(mats)):
        for j in range(i + 1, len(mats)):
            assert not np.allclose(mats[i], mats[j])


def test_clock(scenario):
    imu = scenario.devices["phone"].imu
    t, rate = sample_clock(imu, 600.0, component_rng(1, "clock"))
    dt = np.diff(t)
    assert np.all(dt > 0)
    assert abs(rate - imu.rate_hz) <= imu.rate_spread_hz
    assert 0.5 * imu.jitter_s < np.std(dt[dt < 0.02]) < 5 * imu.jitter_s + 0.01 / rate
    gaps = dt > 0.025
    assert 2 <= gaps.sum() <= 40  # about one per minute
    assert dt.max() <= imu.gap_max_s + 0.03


def test_heading_drift_is_the_integral_of_the_vertical_gyro_error(scenario):
    from pocketnav.sim import simulate_session

    s = simulate_session(scenario, "path3", 4)
    e = s.truth.extra["gyr_err_up_radps"]
    t = s.truth.t_s
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * np.diff(t))])
    assert np.allclose(integral, s.truth.extra["heading_drift_rad"], atol=1e-6)
    bias = np.radians(np.array(scenario.path("path3").gyro_turn_on_bias_dps))
    assert np.allclose(s.truth.extra["gyr_bias_x_radps"][0], bias[0], atol=np.radians(0.01))
