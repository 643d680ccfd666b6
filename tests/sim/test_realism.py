"""Realism: the radio fit recovers the configured model; gait and radio compared with real data."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate_session
from pocketnav.sim.realism import (
    gait_statistics,
    radio_statistics,
    real_gait_segments,
    rtt_hku_pairs,
    session_radio_pairs,
    walking_windows,
)


def _free_space(sc):  # noqa: ANN001, ANN202
    """The replica without walls, body loss, sensitivity cut or misses: only the log-distance model."""
    floor = dataclasses.replace(sc.floor, walls=())
    devs = {n: dataclasses.replace(d, wifi=dataclasses.replace(d.wifi, body_loss_db=0.0,
                                                              sensitivity_dbm=-129.0, miss_prob=0.0,
                                                              offset_db=0.0))
            for n, d in sc.devices.items()}
    anchors = tuple(dataclasses.replace(a, p0_dbm=-40.0, miss_prob=0.0) for a in sc.anchors)
    return dataclasses.replace(sc, floor=floor, devices=devs, anchors=anchors)


def test_fit_recovers_configured_exponent_and_sigma():
    sc = _free_space(load_scenario(REPLICA))
    s = simulate_session(sc, "calibration", 11)
    st = radio_statistics(*session_radio_pairs(s, "phone"))
    fading = sc.devices["phone"].wifi.fading_sigma_db
    want_sigma = np.sqrt(sc.radio.shadowing_sigma_db ** 2 + fading ** 2 + 1.0 / 12.0)
    assert st["alpha"] == pytest.approx(sc.radio.exponent, abs=0.1)
    assert st["p0_dbm"] == pytest.approx(-40.0, abs=2.0)
    assert st["sigma_db"] == pytest.approx(want_sigma, rel=0.1)


@pytest.mark.realdata
def test_radio_compared_with_rtt_hku(replica_dir):
    real = radio_statistics(*rtt_hku_pairs(data_dir("rtt_hku")))
    sim = radio_statistics(*session_radio_pairs(read_session(replica_dir / "calibration"), "phone"))
    assert 1.5 < real["alpha"] < 2.2 and 3.5 < real["sigma_db"] < 6.0  # the library scene
    # the simulated building: a denser, walled floor -> steeper and noisier, in the SPEC's range
    assert 1.6 <= sim["alpha"] <= 3.5
    assert 4.0 <= sim["sigma_db"] <= 8.0


@pytest.fixture(scope="module")
def real_runs() -> list[tuple[str, dict]]:
    """(placement, gait statistics) of every real sp_sw_har WALKING run."""
    return [(pl, gait_statistics(imu))
            for _, pl, imu in real_gait_segments(data_dir("sp_sw_har"), 1.5, "runs")]


@pytest.mark.realdata
def test_gait_inside_real_range(replica_dir, real_runs):
    """Straight walking: the same statistics on the real WALKING runs and on simulated windows."""
    real = [st for _, st in real_runs]
    assert len(real) >= 50
    sims = []
    for p in ("path1", "path2", "path3"):
        s = read_session(replica_dir / p)
        sims += [gait_statistics(s.imu.slice_time(a, b)) for a, b in walking_windows(s, 2.5)[:20]]
    for key in ("pitch_ptp_deg", "cadence_steps_per_s", "swing_rate_p99_dps", "gyro_rms_dps",
                "psd_share_0.5_1.5hz", "psd_share_3_6hz", "psd_share_6_15hz"):
        r = np.array([x[key] for x in real])
        q = np.array([x[key] for x in sims])
        lo, hi = np.nanpercentile(r, 5), np.nanpercentile(r, 95)
        assert lo <= np.median(q) <= hi, (key, lo, np.median(q), hi)
        if not key.startswith("psd"):  # the band shares' tails are looser (see docs/simulator.md)
            assert np.nanmin(r) <= np.nanpercentile(q, 5) and np.nanpercentile(q, 95) <= np.nanmax(r), key


@pytest.mark.realdata
def test_pocket_specific_force_and_gait_bands_inside_the_real_front_pocket_range(replica_dir, real_runs):
    """Issue 13: the replica's phone rides in a front pocket; its walking specific force
    (|f| - g RMS, 8.2-8.5 m/s^2 per walk before the pocket's wobble stopped swinging it about the
    hip) and the gyro's band powers sit inside the real front pockets' range (sp_sw_har WALKING
    runs, front placement: median inside the real 5-95 %, and for the specific force the
    simulated 5-95 % inside the real min-max)."""
    real = [st for pl, st in real_runs if pl == "front"]
    assert len(real) >= 30
    sims = []
    for p in ("path1", "path2", "path3"):
        s = read_session(replica_dir / p)
        sims += [gait_statistics(s.imu.slice_time(a, b)) for a, b in walking_windows(s, 2.5)[:30]]
    for key in ("acc_excess_rms_mps2", "psd_share_0.5_1.5hz", "psd_share_1.5_3hz", "psd_share_3_6hz",
                "psd_share_6_15hz"):
        r = np.array([x[key] for x in real])
        q = np.array([x[key] for x in sims])
        lo, hi = np.nanpercentile(r, 5), np.nanpercentile(r, 95)
        assert lo <= np.median(q) <= hi, (key, lo, np.median(q), hi)
    r = np.array([x["acc_excess_rms_mps2"] for x in real])
    q = np.array([x["acc_excess_rms_mps2"] for x in sims])
    assert r.min() <= np.percentile(q, 5) and np.percentile(q, 95) <= r.max(), (r.min(), r.max())
