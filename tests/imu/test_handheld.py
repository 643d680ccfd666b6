"""Hand-held placement: step-length constant, heading offset, corridor directions, walking bouts,
and the hand-held / pocket detector (imu.carry) on synthetic IMU logs and on the shared real datasets."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.imu.carry import (
    CARRY_CHANGE_MIN_S,
    CARRY_HAND_MAX_RADPS,
    CARRY_HANDLED_RADPS,
    CARRY_POCKET_MIN_RADPS,
    carry_changes,
    detect_carry,
)
from pocketnav.imu.handheld import (
    fit_heading_offset,
    fit_weinberg_k,
    segment_heading_offsets,
    segment_steps,
    walking_bouts,
)
from pocketnav.records import ImuLog, Landmarks, Orientation

from helpers import walk_with_stretch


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


def test_carry_changes_name_each_placement_of_a_phone_put_into_a_pocket_mid_walk():
    """A pocket from 40 to 80 s of a hand-held walk: three stretches, on the 5 s windows; from
    50 s on, two; none where the other placement lasts less than CARRY_CHANGE_MIN_S, turns
    faster than a pocket (handled), or the log has no gyro or no steps."""
    imu, steps = walk_with_stretch(1.6, 40.0, 80.0)
    got = carry_changes(imu, steps)
    assert [(c["placement"], c["t0_s"], c["t1_s"], c["walking_s"]) for c in got] == [
        ("hand", 0.0, 40.0, 40.0), ("pocket", 40.0, 80.0, 40.0), ("hand", 80.0, 115.0, 35.0)]
    late = carry_changes(imu, steps, 50.0)
    assert [(c["placement"], c["t0_s"], c["t1_s"]) for c in late] == [
        ("pocket", 50.0, 80.0), ("hand", 80.0, 115.0)]
    assert carry_changes(imu, steps, 70.0) == []  # 10 s of pocket left: too short
    short, st = walk_with_stretch(1.6, 40.0, 40.0 + CARRY_CHANGE_MIN_S - 5.0)
    assert carry_changes(short, st) == []
    waved, st = walk_with_stretch(CARRY_HANDLED_RADPS + 2.0, 40.0, 80.0)
    assert carry_changes(waved, st) == []  # handled: neither placement
    assert carry_changes(walk_with_stretch(1.6, 40.0, 80.0, gyro=False)[0], steps) == []
    assert carry_changes(imu, np.zeros(0)) == []  # no walking: no evidence


@pytest.mark.realdata
def test_a_pocket_stretch_spliced_into_a_real_hand_held_walk_is_reported():
    """An IPIN 2023 logfile prepared as the venue does says nothing of a change; with 25 s of
    one sp_sw_har subject's pocket walking spliced in at 45 % of the walk, its notes name the
    pocket stretch within a window of the splice (scripts/carry_features.py --changes measures
    all 38 logfiles)."""
    import dataclasses

    from conftest import data_dir, load_script
    from pocketnav.datasets import ipin2023, sp_sw_har
    from pocketnav.venue import prepare

    cf = load_script("carry_features")
    info = next(i for i in ipin2023.discover(data_dir("ipin2023"))
                if i.trial_id.endswith("Trial24_repetition02"))
    s = ipin2023.load(info)
    walk = prepare(s)
    assert "changes" not in walk.carry
    assert not any("placement changes" in n for n in walk.notes)
    ex = [sp_sw_har.load(i) for i in sp_sw_har.discover(data_dir("sp_sw_har"))
          if i.execution_id.startswith("s01_")]
    t0 = float(s.imu.t_s[0] + 0.45 * (s.imu.t_s[-1] - s.imu.t_s[0]))
    imu, d = cf.splice_pocket(s.imu, cf.pocket_walking(ex, 25.0), t0, 25.0)
    assert d == 25.0
    walk = prepare(dataclasses.replace(s, imu=imu))
    pocket = [c for c in walk.carry["changes"] if c["placement"] == "pocket"]
    assert len(pocket) == 1
    assert abs(pocket[0]["t0_s"] - t0) < 5.0 and abs(pocket[0]["t1_s"] - (t0 + d)) < 5.0
    assert any(n.startswith("placement changes within the walk:") and "pocket" in n
               for n in walk.notes)


def test_walking_bouts_drop_lone_steps_and_know_a_bout_at_its_third_step():
    """Hand-computed: a lone step, a pair, a bout of five at 0.6 s, a step 1.0 s after (a gap
    of exactly the limit joins), and a bout of three; the first two steps of a bout are known
    at its third, the rest at their own time, a dropped step keeps its own."""
    t = np.array([1.0, 5.0, 5.6, 10.0, 10.6, 11.2, 11.8, 12.4, 13.4, 20.0, 20.9, 21.8])
    keep, known = walking_bouts(t, 3, 1.0)
    np.testing.assert_array_equal(
        keep, [False, False, False, True, True, True, True, True, True, True, True, True])
    np.testing.assert_array_equal(
        known, [1.0, 5.0, 5.6, 11.2, 11.2, 11.2, 11.8, 12.4, 13.4, 21.8, 21.8, 21.8])
    assert np.all(np.diff(known[keep]) >= 0)  # still in time order
    k1, n1 = walking_bouts(t, 1, 1.0)  # one step is a bout: every step at its own time
    assert k1.all() and np.array_equal(n1, t)
    k0, n0 = walking_bouts(np.zeros(0))
    assert len(k0) == 0 and len(n0) == 0


def test_the_steps_of_a_walker_standing_at_a_mark_are_mostly_dropped():
    """IPIN 2023 route 27's fourth walk: its walker stands 33 s at one landmark mid-walk
    (pressed twice, 0 m apart), where the detector finds 10 steps (5.5 m at the venue's step
    length); 5 of them are in walking bouts (the first, 0.1 s after the press, ends the walk
    there; four 0.5-0.9 s apart 4-6 s after it), and the walk elsewhere loses at most 1 % of
    its steps."""
    from conftest import data_dir
    from pocketnav.imu.handheld import handheld_steps
    from pocketnav.readers.getsensordata import read_getsensordata_file

    s = read_getsensordata_file(data_dir("ipin2023") / "logfiles"
                                / "IPIN2023_T3_TrainingTrial27_repetition04.txt")
    lm = s.landmarks
    t = handheld_steps(s.imu)["t_s"]
    keep, _ = walking_bouts(t)
    d = np.hypot(np.diff(lm.x_m), np.diff(lm.y_m))
    k = int(np.flatnonzero(d < 0.5)[0])
    pause = (t > lm.t_s[k]) & (t <= lm.t_s[k + 1])
    walk = (t > lm.t_s[0]) & (t <= lm.t_s[-1]) & ~pause
    assert pause.sum() == 10 and (pause & keep).sum() == 5
    assert (walk & ~keep).sum() <= 0.01 * walk.sum()
