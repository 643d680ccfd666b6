"""The simulator's engine: one walk -> one session, checked against the scenario it came from.

Every expected value here comes from the scenario itself or from closed forms (the walked path's
fillet geometry, an exact sampling clock), not from the engine's own intermediate results.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.session import Session
from pocketnav.sim import REPLICA, load_scenario, simulate_session
from pocketnav.sim.engine import component_rng
from pocketnav.sim.geometry import walked_length_m
from pocketnav.sim.walker import simulate_motion

SMALL_OFFICE = REPLICA.parent / "small-office.toml"
WALK = "walk"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SMALL_OFFICE)


@pytest.fixture(scope="module")
def session(scenario) -> Session:
    return simulate_session(scenario, WALK, 3)


def _exact_clock(scenario, rate_hz: float):
    """The scenario with an ideal IMU clock: no rate spread, drift, jitter, gaps or rounding."""
    phone = scenario.devices["phone"]
    imu = dataclasses.replace(phone.imu, rate_hz=rate_hz, rate_hz_claimed=rate_hz,
                              rate_spread_hz=0.0, rate_drift_rel=0.0, jitter_s=0.0,
                              gap_rate_per_min=0.0, time_resolution_s=0.0)
    devices = {**scenario.devices, "phone": dataclasses.replace(phone, imu=imu)}
    return dataclasses.replace(scenario, devices=devices)


def test_session_lasts_as_long_as_its_walk(scenario, session):
    """The IMU and the truth cover the walker's motion from its first to its last instant.

    The motion is the walker's own component stream (``component_rng(seed, "walk", name,
    "walker")``, module docstring of :mod:`pocketnav.sim.engine`) run alone: the session may start
    at most one sample period after 0 (random clock phase) and end at most one period plus the
    longest configured gap before the motion's end.
    """
    motion = simulate_motion(scenario.walker, scenario.path(WALK),
                             component_rng(3, "walk", WALK, "walker"))
    imu_m = scenario.devices["phone"].imu
    period = 1.0 / (imu_m.rate_hz - imu_m.rate_spread_hz)
    t = session.imu.t_s
    assert 0.0 <= t[0] <= period
    assert motion.duration_s - (period + imu_m.gap_max_s) <= t[-1] <= motion.duration_s
    np.testing.assert_array_equal(session.truth.t_s, t)
    # the walk itself: standing still at both ends, walking the fillet path's length in between
    assert motion.duration_s > scenario.walker.start_still_s + scenario.walker.end_still_s
    length = walked_length_m(scenario.path(WALK).xy_m, scenario.walker.turn_radius_m)
    walked = float(np.sum(np.hypot(np.diff(session.truth.x_m), np.diff(session.truth.y_m))))
    assert walked == pytest.approx(length, rel=0.01)


def test_imu_rate_is_the_scenarios(scenario):
    """With an ideal clock every sample interval is exactly 1 / rate_hz, and meta records it."""
    sc = _exact_clock(scenario, 50.0)
    s = simulate_session(sc, WALK, 3)
    dt = np.diff(s.imu.t_s)
    np.testing.assert_allclose(dt, 1.0 / 50.0, rtol=0, atol=1e-9)
    assert s.meta["devices"]["phone"]["imu_rate_hz_claimed"] == 50.0
    assert s.meta["simulated"]["imu_rate_hz_mean"] == 50.0


def test_imu_rate_spread_stays_within_the_configured_bounds(scenario):
    """Real clock: the session's mean rate is drawn in rate_hz +- rate_spread_hz, and the median
    interval (jitter and gaps do not move a median) matches it to the drift's share."""
    imu_m = scenario.devices["phone"].imu
    for seed in range(5):
        s = simulate_session(scenario, WALK, seed)
        rate = s.meta["simulated"]["imu_rate_hz_mean"]
        assert abs(rate - imu_m.rate_hz) <= imu_m.rate_spread_hz
        med = 1.0 / float(np.median(np.diff(s.imu.t_s)))
        assert med == pytest.approx(rate, rel=4 * imu_m.rate_drift_rel)


def test_truth_path_passes_through_the_waypoints(scenario, session):
    """Start and end exactly at the first and last waypoint; every interior waypoint is cut by its
    turn fillet, whose closest point lies ``r (1 / cos(a / 2) - 1)`` from the corner (radius ``r``
    at most ``walker.turn_radius_m``, turn angle ``a``); 5 cm allowed for the time smoothing of the
    positions and the sampling of the truth."""
    wp = scenario.path(WALK).xy_m
    xy = np.column_stack([session.truth.x_m, session.truth.y_m])
    np.testing.assert_allclose(xy[0], wp[0], atol=1e-6)
    np.testing.assert_allclose(xy[-1], wp[-1], atol=1e-6)
    heading = np.arctan2(np.diff(wp[:, 1]), np.diff(wp[:, 0]))
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    r = scenario.walker.turn_radius_m
    for i, a in enumerate(turn, start=1):
        cut = r * (1.0 / np.cos(a / 2.0) - 1.0)
        closest = float(np.min(np.hypot(*(xy - wp[i]).T)))
        assert closest <= cut + 0.05, (i, closest, cut)
    # the landmark presses are placed at the landmark waypoints
    lm_idx = list(scenario.path(WALK).landmarks)
    np.testing.assert_array_equal(session.landmarks.x_m, wp[lm_idx, 0])
    np.testing.assert_array_equal(session.landmarks.y_m, wp[lm_idx, 1])
    assert np.all(np.diff(session.landmarks.t_s) > 0)


def test_same_seed_same_session_and_seed_forms(scenario, session):
    """An int seed, a generator and None (the scenario's seed) are all reproducible."""
    again = simulate_session(scenario, WALK, 3)
    for a, b in ((session.imu.t_s, again.imu.t_s), (session.imu.acc_b_mps2, again.imu.acc_b_mps2),
                 (session.imu.gyr_b_radps, again.imu.gyr_b_radps),
                 (session.truth.x_m, again.truth.x_m), (session.landmarks.t_s, again.landmarks.t_s)):
        np.testing.assert_array_equal(a, b)
    for dev in session.wifi:
        np.testing.assert_array_equal(session.wifi[dev].rss_dbm, again.wifi[dev].rss_dbm)
        np.testing.assert_array_equal(session.wifi[dev].t_s, again.wifi[dev].t_s)
    g1 = simulate_session(scenario, WALK, np.random.default_rng(12))
    g2 = simulate_session(scenario, WALK, np.random.default_rng(12))
    np.testing.assert_array_equal(g1.imu.acc_b_mps2, g2.imu.acc_b_mps2)
    default = simulate_session(scenario, WALK)
    own = simulate_session(scenario, WALK, scenario.seed)
    np.testing.assert_array_equal(default.imu.acc_b_mps2, own.imu.acc_b_mps2)
    assert default.meta["simulated"]["seed"] == scenario.seed
    with pytest.raises(ConfigError, match="rng"):
        simulate_session(scenario, WALK, "seven")  # type: ignore[arg-type]


def test_different_seed_different_noise_same_building(scenario, session):
    other = simulate_session(scenario, WALK, 4)
    n = min(len(session.imu), len(other.imu))
    assert not np.allclose(session.imu.acc_b_mps2[:n], other.imu.acc_b_mps2[:n])
    assert not np.array_equal(session.wifi["phone"].rss_dbm[:50], other.wifi["phone"].rss_dbm[:50])
    # the building and the route do not depend on the seed
    np.testing.assert_array_equal(session.anchors.x_m, other.anchors.x_m)
    np.testing.assert_array_equal(session.landmarks.x_m, other.landmarks.x_m)
    np.testing.assert_allclose([other.truth.x_m[0], other.truth.y_m[0]],
                               [session.truth.x_m[0], session.truth.y_m[0]], atol=1e-6)
    # standing still at the start the signal is constant, so the sample-to-sample differences are
    # the sensor noise: independent draws are uncorrelated (|rho| below 4 / sqrt(m), four standard
    # errors of a sample correlation of m independent pairs), one seed correlates perfectly
    m = int(np.sum(session.imu.t_s < scenario.walker.start_still_s - 1.0))
    m = min(m, int(np.sum(other.imu.t_s < scenario.walker.start_still_s - 1.0)))
    same = simulate_session(scenario, WALK, 3)
    for k in range(3):
        a = np.diff(session.imu.acc_b_mps2[:m, k])
        b = np.diff(other.imu.acc_b_mps2[:m, k])
        assert abs(np.corrcoef(a, b)[0, 1]) < 4.0 / np.sqrt(m - 1)
        assert np.corrcoef(a, np.diff(same.imu.acc_b_mps2[:m, k]))[0, 1] == pytest.approx(1.0)


def test_unknown_path_and_wifi_devices(scenario, session):
    with pytest.raises(ConfigError, match="no path"):
        simulate_session(scenario, "nowhere", 1)
    assert set(session.wifi) == {n for n, d in scenario.devices.items() if d.wifi.enabled}
    phone = scenario.devices["phone"]
    off = {**scenario.devices, "watch": dataclasses.replace(
        scenario.devices["watch"], wifi=dataclasses.replace(scenario.devices["watch"].wifi,
                                                            enabled=False))}
    s = simulate_session(dataclasses.replace(scenario, devices=off), WALK, 3)
    assert set(s.wifi) == {"phone"} and phone.wifi.enabled
