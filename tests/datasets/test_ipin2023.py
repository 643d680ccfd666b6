"""ipin2023 checks: the hand-held step detector and vertical turn rate on synthetic signals, and the
whole check on the real IPIN 2023 trials (skipped without ../shared/data/ipin2023)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.datasets import ipin2023
from pocketnav.frames import GRAVITY_MPS2
from pocketnav.records import ImuLog


def _walk_imu(cadence_hz: float, dur_s: float, tilt_rad: float, yaw_rate_radps: float,
              rng: np.random.Generator) -> ImuLog:
    t = np.arange(0.0, dur_s, 0.02)
    up_b = np.array([0.0, np.sin(tilt_rad), np.cos(tilt_rad)])  # phone tilted towards the user
    bounce = 1.5 * np.sin(2 * np.pi * cadence_hz * t)
    acc = (GRAVITY_MPS2 + bounce)[:, None] * up_b + 0.05 * rng.standard_normal((len(t), 3))
    gyr = yaw_rate_radps * up_b[None, :] + np.array([0.3, 0.0, 0.0]) * np.sin(2 * np.pi * 0.9 * t)[:, None]
    return ImuLog(t, acc, gyr)


def test_handheld_steps_count_each_bounce():
    imu = _walk_imu(1.8, 20.0, 0.6, 0.0, np.random.default_rng(1))
    st = ipin2023.handheld_steps(imu)
    n_true = int(1.8 * 20.0)
    assert abs(len(st["t_s"]) - n_true) <= 1
    # Weinberg term: (a_max - a_min)^(1/4) of a 1.5 m/s^2 sine = 3^(1/4), up to filtering
    np.testing.assert_allclose(np.median(st["weinberg"]), 3.0 ** 0.25, rtol=0.05)


def test_no_steps_when_standing():
    imu = _walk_imu(1.8, 20.0, 0.6, 0.0, np.random.default_rng(2))
    still = ImuLog(imu.t_s, np.tile(imu.acc_b_mps2.mean(axis=0), (len(imu), 1))
                   + 0.05 * np.random.default_rng(3).standard_normal((len(imu), 3)),
                   imu.gyr_b_radps)
    assert len(ipin2023.handheld_steps(still)["t_s"]) == 0


def test_vertical_rate_is_the_yaw_rate_whatever_the_tilt():
    for tilt in (0.0, 0.5, 1.2):
        imu = _walk_imu(1.8, 20.0, tilt, 0.25, np.random.default_rng(4))
        rate = ipin2023.vertical_rate(imu)
        assert np.median(rate) == pytest.approx(0.25, abs=0.01)


@pytest.fixture(scope="module")
def validated():
    return ipin2023.validate(data_dir("ipin2023"))


STAIRS = ("TrainingTrial51", "TrainingTrial52")


def _units(validated, group):
    for name, u in validated["units"].items():
        if (group == "stair walks") == any(k in name for k in STAIRS):
            yield name, u


@pytest.mark.realdata
@pytest.mark.parametrize("group", ["level walks", "stair walks"])
def test_pdr_heading_change_follows_the_reference(validated, group):
    """The net heading change of the reference (out and back: +-180 deg; the stair walks spiral:
    +-540 deg), modulo a full turn (the turn-around's direction is not in the landmarks), from the
    first straight segment to the last (a stair flight's chord is no heading: the stair walks
    start and end on one; on the level walks these are the first and last segments)."""
    names = [name for name, _ in _units(validated, group)]
    assert names
    for name, u in _units(validated, group):
        d = u["pdr"]["heading_change_total_deg"] - u["pdr"]["heading_change_reference_deg"]
        assert abs((d + 180.0) % 360.0 - 180.0) < 45.0, (name, d)


@pytest.mark.realdata
@pytest.mark.parametrize("group", ["level walks", "stair walks"])
def test_validate_on_the_real_trials(validated, group):
    """Everything else on every trial (the heading: the test above, one target per expected
    failure)."""
    root = data_dir("ipin2023")
    res = validated
    json.dumps(res, allow_nan=False)  # JSON-ready, no NaN
    assert res["dataset"] == "ipin2023"
    trials = [t.trial_id for t in ipin2023.discover(root)]
    assert sorted(res["units"]) == sorted(trials) and res["summary"]["n_errors"] == 0
    for name, u in res["units"].items():
        if (group == "stair walks") != any(k in name for k in STAIRS):
            continue
        pdr = u["pdr"]
        # walking at a hand-held cadence while between landmarks (standing pauses included)
        assert 0.5 < pdr["cadence_steps_per_s"] < 2.5
        assert pdr["final_error_pct_of_length"] < 20.0
        w = u["ble"]["wls_test"]
        assert w["n_epochs_total"] > 0 and 0 <= w["n_epochs_with_fix"] <= w["n_epochs_total"]
        # the share is the count over the grid (two keys of one mask: a consistency check only);
        # the count itself is bounded by the 2D WLS rule, >= 3 beacons in an epoch for a fix
        assert w["fix_share"] == pytest.approx(w["n_epochs_with_fix"] / w["n_epochs_total"])
        if w["n_epochs_with_fix"] > 0:
            assert w["max_beacons_per_epoch"] >= 3, (name, w)
        if w["n_epochs_with_fix"] == 0:
            # no fix for a stated reason: too few beacons heard, or no path-loss model because
            # the RSS does not fall with the documented beacon distance (alpha <= 0, reported)
            assert "reason" in w and (w.get("max_beacons_per_epoch", 3) < 3
                                      or "no BLE path-loss model" in w["reason"])


def test_weighted_centroid_baseline():
    off = np.array([0, 2, 2, 5])
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    rss = np.array([-70.0, -70.0, -50.0, -90.0, -90.0])
    c = ipin2023.weighted_centroid(off, xy, rss)
    np.testing.assert_allclose(c[0], [5.0, 0.0])
    assert np.all(np.isnan(c[1]))  # an epoch without beacons has no fix
    np.testing.assert_allclose(c[2], [0.0, 0.0], atol=0.01)  # 40 dB stronger dominates
