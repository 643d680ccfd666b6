"""Issue 18: the pocket detector's gait cue, its leave-subject-out threshold, re-detection per
walking bout, and the detected pocket in ``pocketnav info`` and the track header."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.imu.cv import plateau_leave_group_out
from pocketnav.imu.gait import GaitRhythm
from pocketnav.imu.placement import Placement
from pocketnav.imu.pocket import HALF_STRIDE_BACK_MIN, classify_pocket
from pocketnav.imu.segments import placement_summary, pocket_segments, walking_bout_cuts
from pocketnav.records import ImuLog

SIDEWAYS = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # screen normal along the swing axis
# a front-pocket phone facing out, top towards the hip: screen normal forward, tilted up the thigh
_T = np.radians(10.0)
FRONT = np.column_stack([np.cross([np.sin(_T), 0.0, -np.cos(_T)], [np.cos(_T), 0.0, -np.sin(_T)]),
                         [np.sin(_T), 0.0, -np.cos(_T)], [np.cos(_T), 0.0, -np.sin(_T)]])


def _rhythm(half: float) -> GaitRhythm:
    return GaitRhythm(1.1, 0.3, half, 0.5, False, 0.17)


def test_gait_cue_says_back_only_above_its_threshold_and_only_with_a_gyroscope() -> None:
    thr = HALF_STRIDE_BACK_MIN
    # the geometry is silent (sideways): a strong step harmonic says back, a weak one nothing
    got = classify_pocket(Placement(SIDEWAYS, 0.5, 100, "gyro"), _rhythm(thr + 0.2))
    assert got.label == "back" and got.cue == "gait" and got.confidence == pytest.approx(1.0)
    got = classify_pocket(Placement(SIDEWAYS, 0.5, 100, "gyro"), _rhythm(thr + 0.05))
    assert got.label == "back" and got.confidence == pytest.approx(0.5)
    assert classify_pocket(Placement(SIDEWAYS, 0.5, 100, "gyro"), _rhythm(thr - 0.01)).label == "unknown"
    # accelerometer-only logs: the cue is not read
    assert classify_pocket(Placement(SIDEWAYS, 0.5, 100, "accel"), _rhythm(thr + 0.2)).label == "unknown"
    # the geometry says front: a low step harmonic agrees, a high one contradicts -> unknown
    assert classify_pocket(Placement(FRONT, 0.5, 100, "gyro")).label == "front"
    got = classify_pocket(Placement(FRONT, 0.5, 100, "gyro"), _rhythm(thr - 0.1))
    assert got.label == "front" and got.cue == "geometry"
    got = classify_pocket(Placement(FRONT, 0.5, 100, "gyro"), _rhythm(thr + 0.1))
    assert got.label == "unknown" and "disagree" in got.reason and got.confidence == 0.0
    json.dumps(got.to_dict(), allow_nan=False)
    # the threshold is a parameter
    assert classify_pocket(Placement(SIDEWAYS, 0.5, 100, "gyro"), _rhythm(-0.5), -0.6).label == "back"


def test_plateau_choice_is_the_middle_of_the_best_points_of_the_other_groups() -> None:
    # three grid points; A is best at 0, B and C best at 1 and 2 (a plateau over both for B+C)
    score = [[1, 0, 0], [0, 1, 1], [0, 1, 1], [0, 1, 1], [0, 1, 1]]
    groups = ["A", "B", "B", "C", "C"]
    # A held out: B + C tie on points 1 and 2 -> lower middle 1; B held out: A + C = [1, 2, 2] ->
    # 1 (of 1, 2); C held out: same
    assert plateau_leave_group_out(score, groups) == [1, 1, 1, 1, 1]
    score = [[1, 1, 1], [-1, 1, 1], [1, 1, -1]]
    assert plateau_leave_group_out(score, ["A", "B", "C"]) == [1, 0, 1]


def _execution(eid: str) -> ImuLog:
    from pocketnav.datasets import sp_sw_har

    info = next(e for e in sp_sw_har.discover(data_dir("sp_sw_har")) if e.execution_id == eid)
    return sp_sw_har.load(info).imu


@pytest.mark.realdata
def test_a_change_of_pocket_is_redetected_per_walking_bout() -> None:
    """A front-pocket execution (s05_01) followed by a back_inv one (s01_01), as if the walker
    had sat for 8 s and moved the phone (4 s holding the first execution's last posture, 4 s the
    second's first, with sensor noise): two segments, each with its own pocket, cut in the still
    stretch between the bouts. Each execution alone is one segment."""
    a, b = _execution("s05_01"), _execution("s01_01")
    dt = float(np.median(np.diff(a.t_s)))
    rng = np.random.default_rng(7)
    n = int(round(4.0 / dt))

    def hold(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return f + 0.02 * rng.standard_normal((n, 3)), 0.005 * rng.standard_normal((n, 3))

    (fa, wa), (fb, wb) = hold(a.acc_b_mps2[-1]), hold(b.acc_b_mps2[0])
    t_mid = a.t_s[-1] + dt * np.arange(1, 2 * n + 1)
    t = np.r_[a.t_s, t_mid, b.t_s - b.t_s[0] + t_mid[-1] + dt]
    both = ImuLog(t, np.r_[a.acc_b_mps2, fa, fb, b.acc_b_mps2], np.r_[a.gyr_b_radps, wa, wb, b.gyr_b_radps])
    segs = pocket_segments(both)
    assert [s.pocket.label for s in segs] == ["front", "back_inv"], [s.to_dict() for s in segs]
    assert segs[0].t_end_s == segs[1].t_start_s
    assert a.t_s[-1] - 5.0 < segs[0].t_end_s < t_mid[-1] + 5.0 and segs[0].t_start_s == t[0] and segs[1].t_end_s == t[-1]
    for s in segs:
        assert s.walking_s > 5.0 and s.pocket.confidence > 0.5
    one = pocket_segments(a)
    assert len(one) == 1 and one[0].pocket.label == "front"
    # s06's phone lies sideways: the geometry is silent, the gait cue names the back pocket
    s06 = placement_summary(_execution("s06_01"))
    assert s06["label"] == "back" and s06["cue"] == "gait" and s06["n_segments"] == 1


def test_walking_bout_cuts_and_bad_gap() -> None:
    t = np.arange(0.0, 30.0, 0.5)
    sw = (t < 10) | (t >= 20)
    assert walking_bout_cuts(t, sw, 5.0) == [pytest.approx(14.75)]
    assert walking_bout_cuts(t, sw, 12.0) == []
    from pocketnav.errors import InputError

    imu = ImuLog(t, np.tile([0.0, 0.0, 9.81], (t.size, 1)), np.zeros((t.size, 3)))
    with pytest.raises(InputError, match="gap_s"):
        pocket_segments(imu, gap_s=0.0)
    # a still log has no walking: one unknown segment, with the reason
    (seg,) = pocket_segments(imu)
    assert seg.pocket.label == "unknown" and "swinging" in seg.pocket.reason
    assert placement_summary(None)["label"] == "unknown"


def test_placement_summary_names_a_hand_held_phone() -> None:
    """A phone bobbing 2 m/s^2 at the step rate but turning only ~0.3 rad/s is held in the hand
    (imu.carry.detect_carry); the same bobbing with a 1.5 rad/s thigh-like swing is a pocket."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 30.0, 0.01)
    acc = np.column_stack([np.zeros_like(t), np.zeros_like(t), 9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t)])
    acc += 0.05 * rng.standard_normal(acc.shape)
    hand = np.column_stack([0.3 * np.sin(2 * np.pi * 0.9 * t), 0.1 * np.cos(2 * np.pi * 0.5 * t),
                            np.zeros_like(t)])
    s = placement_summary(ImuLog(t, acc, hand))
    assert s["label"] == "hand" and s["carry"]["placement"] == "hand" and 0 < s["confidence"] <= 1
    assert s["n_segments"] == 0
    swing = np.column_stack([2.2 * np.sin(2 * np.pi * 0.9 * t), np.zeros_like(t), np.zeros_like(t)])
    s = placement_summary(ImuLog(t, acc, swing))
    assert s["carry"]["placement"] == "pocket" and s["label"] != "hand" and s["n_segments"] >= 1


def test_info_shows_the_pocket(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pocketnav.cli import main
    from pocketnav.session import write_session

    from helpers import small_session

    folder = write_session(small_session(), tmp_path / "s")
    assert main(["info", str(folder), "--json"]) == 0
    pl = json.loads(capsys.readouterr().out)["placement"]
    assert pl["label"] == "unknown" and "swinging" in pl["reason"] and pl["n_segments"] == 1
    assert main(["info", str(folder)]) == 0
    assert "placement unknown (" in capsys.readouterr().out


def test_track_header_carries_the_detected_pocket(replica_dir: Path, tmp_path: Path) -> None:
    """The header holds the IMU block's pocket of the tracked session. (On the simulator the
    screen-normal tilt is random, so the geometric cue names front or back by chance there:
    path3 reads "back" for a front pocket, docs/imu.md.)"""
    from pocketnav.cli import main
    from pocketnav.imu import run_imu
    from pocketnav.session import read_session

    out = tmp_path / "t.csv"
    assert main(["track", str(replica_dir / "path3"), "--method", "imu", "--out", str(out)]) == 0
    head = [ln for ln in out.read_text().splitlines() if ln.startswith("# placement: ")]
    assert len(head) == 1
    pl = json.loads(head[0][len("# placement: "):])
    want = run_imu(read_session(replica_dir / "path3").imu, (0.0, 0.0, 0.0)).pocket
    assert want is not None and pl == json.loads(json.dumps(want.to_dict()))
    assert pl["label"] in ("front", "back") and pl["cue"] == "geometry" and 0 < pl["confidence"] <= 1
