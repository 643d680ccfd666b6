"""The simulated replica: session files, the paper's anchor statistics, truth consistency, seeds."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from pocketnav.info import summarize
from pocketnav.session import read_session, write_session
from pocketnav.sim import REPLICA, load_scenario, simulate, simulate_session

PATHS = ("path1", "path2", "path3")


@pytest.fixture(scope="module")
def sessions(replica_dir):
    return {p: read_session(replica_dir / p) for p in ("calibration",) + PATHS}


def test_session_folders(replica_dir, sessions):
    for name, s in sessions.items():
        for f in ("imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv", "anchors.csv", "landmarks.csv",
                  "meta.json", "truth/pose.csv", "truth/steps.csv"):
            assert (replica_dir / name / f).is_file(), f
        meta = json.loads((replica_dir / name / "meta.json").read_text())
        assert meta["simulated"]["scenario"] == "paper-replica"
        assert meta["simulated"]["path"] == name
        assert meta["devices"]["phone"]["imu_rate_hz_claimed"] == 100.0
        assert s.start_pose is not None
        assert len(s.truth) == len(s.imu)
        assert {"pitch_rad", "heading_drift_rad", "gyr_bias_z_radps"} <= set(s.truth.extra)
        info = summarize(s)
        assert 90.0 < info["imu"]["rate_hz"] < 110.0
        assert info["imu"]["gaps"] >= 1  # the clock drops samples
        assert set(s.wifi) == {"phone", "watch"}


def test_paper_anchor_statistics(sessions):
    """Figure 4 of the paper: >=3 anchors in 44 % (phone) / 61 % (phone+watch) of the epochs."""
    n = ph = co = 0
    m_phone = m_watch = 0
    for p in PATHS:
        a = summarize(sessions[p])["anchors_per_epoch"]
        k = a["n_epochs"]
        n += k
        ph += a["phone"]["ge3_share"] * k
        co += a["combined"]["ge3_share"] * k
        m_phone += len(sessions[p].wifi["phone"])
        m_watch += len(sessions[p].wifi["watch"])
    assert abs(ph / n - 0.44) <= 0.05, ph / n
    assert abs(co / n - 0.61) <= 0.05, co / n
    assert 0.25 <= m_watch / m_phone <= 0.35, m_watch / m_phone


def test_radio_values_and_unsynchronised_scans(sessions):
    s = sessions["path1"]
    for w in s.wifi.values():
        assert np.all(w.rss_dbm == np.round(w.rss_dbm))
        assert w.rss_dbm.max() <= -1 and w.rss_dbm.min() >= -95
        # scan period: time between the first rows of consecutive non-empty scans divided by the
        # number of scans between them (scan ids count the scans that heard nothing too)
        first = np.r_[True, np.diff(w.scan_id) > 0]
        period = np.diff(w.t_s[first]) / np.diff(w.scan_id[first])
        assert 0.7 < np.median(period) < 1.3
    tp = s.wifi["phone"].t_s[0]
    tw = s.wifi["watch"].t_s[0]
    assert tp != tw


def test_truth_steps_and_lengths(sessions, replica_dir):
    sc = load_scenario(REPLICA)
    for p, want in (("path1", 620.0), ("path2", 420.0), ("path3", 338.0)):
        s = sessions[p]
        tr = s.truth
        walked = float(np.sum(np.hypot(np.diff(tr.x_m), np.diff(tr.y_m))))
        assert abs(walked - want) <= 0.01 * want
        st = s.truth_steps
        assert st.step_len_m.sum() == pytest.approx(walked, rel=0.005)
        assert 0.55 < np.median(st.step_len_m) < 0.8
        cadence = 1.0 / np.median(np.diff(st.t_s))
        assert 1.5 < cadence < 2.1
        # the walker's own step model links the true lengths to the pitch amplitudes
        a, b = sc.walker.step_model_a_m_per_rad, sc.walker.step_model_b_m
        stride = 0.5 * (st.step_len_m[1:] + st.step_len_m[:-1])
        pred = a * st.delta_pitch_rad[1:] + b
        inside = (st.step_len_m[1:] > 0.5) & (st.step_len_m[:-1] > 0.5)
        resid = (pred - stride)[inside]
        assert abs(np.median(resid)) < 0.02 and np.std(resid) < 0.06
        # landmark presses near the true passage of each landmark
        lm = s.landmarks
        x = np.interp(lm.t_s, tr.t_s, tr.x_m)
        y = np.interp(lm.t_s, tr.t_s, tr.y_m)
        assert np.median(np.hypot(x - lm.x_m, y - lm.y_m)) < 1.0


def test_pitch_amplitude_follows_step_model(sessions):
    s = sessions["path3"]
    pitch = s.truth.extra["pitch_rad"]
    t = s.truth.t_s
    st = s.truth_steps
    dp = np.degrees(np.median(st.delta_pitch_rad))
    assert 30.0 < dp < 50.0
    # peak-to-peak of the pitch over each stride equals the recorded amplitude
    tt = st.t_s
    for k in range(10, 60, 2):
        m = (t >= tt[k] - 0.3) & (t <= tt[k + 2] - 0.3)
        ptp = np.ptp(pitch[m])
        assert ptp == pytest.approx(st.delta_pitch_rad[k + 1], rel=0.2)


def test_heading_drift_follows_configured_biases(sessions):
    """Large drift on paths 1 and 2, small on path 3, as in the paper, from the gyro errors."""
    drift = {p: abs(np.degrees(sessions[p].truth.extra["heading_drift_rad"][-1])) for p in PATHS}
    assert drift["path1"] > 5.0 and drift["path2"] > 5.0
    assert drift["path3"] < 2.5


def test_still_phone_reads_bias_and_gravity(sessions):
    """Standing still before the walk: the gyro reads its recorded bias, the accelerometer gravity."""
    s = sessions["path3"]
    t = s.imu.t_s
    still = t < 4.0
    g = s.imu.gyr_b_radps[still].mean(axis=0)
    b = np.column_stack([s.truth.extra[f"gyr_bias_{a}_radps"] for a in "xyz"])[still].mean(axis=0)
    assert np.linalg.norm(g - b) < 2e-4  # Earth rate (7e-5) + averaged noise
    acc = np.linalg.norm(s.imu.acc_b_mps2[still], axis=1).mean()
    assert acc == pytest.approx(9.80665, abs=0.1)


def test_same_seed_same_bytes(tmp_path):
    sc = load_scenario(REPLICA)
    a = write_session(simulate_session(sc, "path3", 7), tmp_path / "a")
    b = write_session(simulate_session(sc, "path3", 7), tmp_path / "b")
    c = write_session(simulate_session(sc, "path3", 8), tmp_path / "c")
    for f in ("imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv", "landmarks.csv", "truth/pose.csv",
              "truth/steps.csv", "meta.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert (a / "imu_phone.csv").read_bytes() != (c / "imu_phone.csv").read_bytes()


def test_components_have_their_own_streams():
    """Adding an anchor changes neither the IMU nor the other anchors' draws."""
    sc = load_scenario(REPLICA)
    extra = dataclasses.replace(sc.anchors[0], id="AP99", x_m=1.0, y_m=1.0)
    sc2 = dataclasses.replace(sc, anchors=sc.anchors + (extra,))
    s1 = simulate_session(sc, "path3", 3)
    s2 = simulate_session(sc2, "path3", 3)
    assert np.array_equal(s1.imu.gyr_b_radps, s2.imu.gyr_b_radps)
    assert np.array_equal(s1.landmarks.t_s, s2.landmarks.t_s)


def test_simulate_refuses_existing_output(tmp_path):
    from pocketnav.errors import InputError

    sc = load_scenario(REPLICA)
    small = dataclasses.replace(sc, paths=(sc.path("path3"),))
    simulate(small, tmp_path, seed=1)
    with pytest.raises(InputError, match="already exists"):
        simulate(small, tmp_path, seed=1)
    simulate(small, tmp_path, seed=1, overwrite=True)
