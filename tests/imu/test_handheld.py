"""Hand-held placement: step-length constant, heading offset, corridor directions, and the
hand-held / pocket detector on synthetic IMU logs and on the shared real datasets."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.imu.handheld import (
    CARRY_HAND_MAX_RADPS,
    CARRY_POCKET_MIN_RADPS,
    detect_carry,
    fit_heading_offset,
    fit_weinberg_k,
    segment_heading_offsets,
    segment_steps,
)
from pocketnav.records import ImuLog, Landmarks, Orientation


def test_weinberg_k_makes_the_steps_cover_the_surveyed_length():
    lm = Landmarks([0.0, 10.0, 25.0], [0.0, 12.0, 12.0], [0.0, 0.0, 9.0])
    t = np.linspace(0.5, 24.5, 40)
    w = np.full(40, 1.6)
    ln, ws = segment_steps(t, w, lm)
    np.testing.assert_allclose(ln, [12.0, 9.0])
    assert ws.sum() == pytest.approx(1.6 * 40)
    k = fit_weinberg_k(ln, ws)
    assert k * w.sum() == pytest.approx(21.0)
    with pytest.raises(InputError, match="no steps"):
        fit_weinberg_k(ln, np.zeros(2))


def test_heading_offset_is_recovered_and_a_turn_around_segment_is_left_out():
    rng = np.random.default_rng(2)
    c = np.radians(86.0)
    lm = Landmarks([0.0, 10.0, 20.0, 30.0], [0.0, 12.0, 12.0, 12.0], [0.0, 0.0, 9.0, 0.0])
    t = np.arange(0.0, 30.0, 0.02)
    seg = np.array([0.0, np.pi / 2, -np.pi / 2])
    k = np.minimum((t // 10).astype(int), 2)
    yaw = seg[k] - c + np.radians(3.0) * rng.normal(size=len(t))
    # the third segment turns around in its middle: its yaw is not coherent
    yaw[k == 2] = np.where(t[k == 2] < 25.0, -np.pi / 2, np.pi / 2) - c
    z = segment_heading_offsets(Orientation(t, yaw), lm)
    assert len(z) == 2  # the turn-around segment is not used
    off, spread = fit_heading_offset(z)
    assert np.degrees(abs(np.angle(np.exp(1j * (off - c))))) < 0.5
    assert spread < np.radians(1.0)
    with pytest.raises(InputError, match="no straight segment"):
        fit_heading_offset(np.zeros(0, complex))


def _imu(turn_rate_radps: float, seed: int = 0, gyro: bool = True) -> ImuLog:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 30.0, 0.02)
    acc = np.column_stack([rng.normal(0, 1.0, len(t)), rng.normal(0, 1.0, len(t)),
                           9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t)])
    w = turn_rate_radps * np.column_stack([np.sin(2 * np.pi * 0.9 * t), np.cos(2 * np.pi * 0.9 * t),
                                           np.zeros(len(t))])
    return ImuLog(t, acc, w if gyro else None)


@pytest.mark.parametrize("rate,want", [(0.3, "hand"), (1.6, "pocket"),
                                       (0.5 * (CARRY_HAND_MAX_RADPS + CARRY_POCKET_MIN_RADPS),
                                        "unknown")])
def test_carry_detector_names_hand_pocket_or_unknown(rate, want):
    got = detect_carry(_imu(rate))
    assert got["placement"] == want
    assert got["feature_radps"] == pytest.approx(rate, rel=0.05)
    if want == "unknown":
        assert "between" in got["reason"]


def test_carry_detector_says_unknown_without_gyro_or_movement():
    assert detect_carry(_imu(0.3, gyro=False))["placement"] == "unknown"
    t = np.arange(0.0, 30.0, 0.02)
    still = ImuLog(t, np.tile([0.0, 0.0, 9.81], (len(t), 1)), np.zeros((len(t), 3)))
    got = detect_carry(still)
    assert got["placement"] == "unknown" and "movement" in got["reason"]


@pytest.mark.realdata
def test_carry_detector_on_the_real_datasets():
    """Hand-held IPIN logfiles and pocket sp_sw_har executions (a subset of each) are named right;
    the thresholds split a gap measured on all shared files (scripts/carry_features.py)."""
    from conftest import data_dir
    from pocketnav.datasets import ipin2023, sp_sw_har

    for info in ipin2023.discover(data_dir("ipin2023"))[::9]:
        assert detect_carry(ipin2023.load(info).imu)["placement"] == "hand", info.trial_id
    by_place: dict[str, list] = {}
    for info in sp_sw_har.discover(data_dir("sp_sw_har")):
        by_place.setdefault(info.placement, []).append(info)
    for infos in by_place.values():
        for info in infos[:2]:
            assert detect_carry(sp_sw_har.load(info).imu)["placement"] == "pocket", \
                info.execution_id
