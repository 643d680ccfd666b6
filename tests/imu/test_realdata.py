"""The IMU block on real pocket recordings: ``oxford_steps`` and ``sp_sw_har`` (shared/data)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.datasets import oxford_steps, sp_sw_har

pytestmark = pytest.mark.realdata


def test_oxford_steps_discovers_every_walk_and_loads_it() -> None:
    root = data_dir("oxford_steps")
    walks = oxford_steps.discover(root)
    on_disk = sorted(p.parent for p in root.rglob("stepcounter.csv") if (p.parent / "accelerometer.csv").is_file())
    assert [w.folder for w in walks] == on_disk and len(walks) >= 4
    w = oxford_steps.load(walks[0])
    assert not w.imu.has_gyro and len(w.truth_step_t_s) > 100
    assert w.imu.t_s[0] <= w.truth_step_t_s[0] <= w.imu.t_s[-1]


@pytest.fixture(scope="module")
def ox_result() -> dict:
    return oxford_steps.validate(data_dir("oxford_steps"))


def test_oxford_steps_count_error_at_most_3_percent_on_every_walk(ox_result: dict) -> None:
    r = ox_result
    json.dumps(r)  # JSON-ready
    assert r["summary"]["n_walks"] == len(oxford_steps.discover(data_dir("oxford_steps")))
    for walk_id, u in r["units"].items():
        assert abs(u["count_error"]) <= 0.03, (walk_id, u)
    assert r["summary"]["all_pass"]
    # the back pockets need the issue-18 stride band: one pitch bump per step (docs/imu.md)
    bands = {wid: u["rhythm"]["stride_band"] for wid, u in r["units"].items()}
    assert all(b == ("BackPocket" in wid) for wid, b in bands.items()), bands


def test_oxford_steps_pocket_detected_on_every_walk(ox_result: dict) -> None:
    s = ox_result["summary"]
    assert s["n_pocket_known"] == s["n_walks"] and s["n_pocket_right"] == s["n_walks"], s["per_pocket"]


def test_oxford_steps_leave_walk_out_every_walk_within_3_percent(ox_result: dict) -> None:
    # issue 18 must-show; was -8.9 % on Pixel_Jamie_Hard_BackPocket_1 before the stride-gap fill
    # (imu.gait.fill_stride_gaps): measured -0.39 % (Pixel back), +0.64 % (Samsung back) since the
    # gait-bout rule (imu.steps.gait_bouts; +0.39 % / +1.27 % before it, docs/imu.md)
    cv = ox_result["summary"]["leave_walk_out"]
    assert cv["n_walks"] == ox_result["summary"]["n_walks"]
    for wid, u in ox_result["units"].items():
        assert abs(u["leave_walk_out"]["count_error"]) <= 0.03, (wid, u["leave_walk_out"])


def test_oxford_steps_leave_walk_out_front_pockets_unchanged(ox_result: dict) -> None:
    # no front-pocket walk changes with the threshold chosen without it (same count as default)
    for wid, u in ox_result["units"].items():
        if u["pocket"] == "front":
            assert u["leave_walk_out"]["count_error"] == u["count_error"], wid


def test_oxford_steps_no_step_while_the_phone_is_handled_on_the_back_walks() -> None:
    """Issue 18: the gait-bout rule (imu.steps.gait_bouts) drops the handling 'cycles' at a walk's
    ends. Measured (scripts/imu_gait_bouts.py): our steps more than 0.3 s outside the foot-switch
    span, rule off -> default: Pixel back 10 -> 6, Samsung back 7 -> 3, every dropped cycle outside
    the span (the count inside it unchanged). Floors are those counts. (With the seated cue's
    0.2 s minimum, which let a handling glimpse sign both back walks, they were 8 -> 6 and 4 -> 2;
    the 0.5 s minimum gives them the sign of the step phase, docs/imu.md "A seated posture held".)"""
    import dataclasses

    from pocketnav.imu import ImuConfig, run_imu

    off = dataclasses.replace(ImuConfig(), gait_bout_edge_max_rel=1e9)
    outside: dict[str, list[int]] = {}
    for w in oxford_steps.discover(data_dir("oxford_steps")):
        if "BackPocket" not in w.walk_id:
            continue
        walk = oxford_steps.load(w)
        tt = walk.truth_step_t_s
        row = []
        for cfg in (off, ImuConfig()):
            ts = np.asarray(run_imu(walk.imu, (0.0, 0.0, 0.0), config=cfg).steps.t_s)
            inside = (ts >= tt[0] - 0.3) & (ts <= tt[-1] + 0.3)
            row += [int(np.sum(~inside)), int(np.sum(inside))]
        outside[w.walk_id.split("/")[-1]] = row
    px, ss = outside["Pixel_Jamie_Hard_BackPocket_1"], outside["Samsung_Carmelo_Hard_BackPocket_1"]
    assert px[2] <= 6 < px[0] and ss[2] <= 3 < ss[0], outside
    assert px[1] == px[3] and ss[1] == ss[3], outside


@pytest.fixture(scope="module")
def sp_result() -> dict:
    return sp_sw_har.validate(data_dir("sp_sw_har"))


def test_sp_sw_har_discovers_every_subject_and_placement() -> None:
    root = data_dir("sp_sw_har")
    ex = sp_sw_har.discover(root)
    subjects_on_disk = sorted(p.name for p in (root / "DATA").glob("s*") if p.is_dir() and any(p.glob("*_sp.csv")))
    assert sorted({e.subject for e in ex}) == subjects_on_disk
    assert {e.placement for e in ex} == set(sp_sw_har.PLACEMENTS)
    e = sp_sw_har.load(ex[0])
    assert e.imu.has_gyro and len(e.labels) == len(e.imu)
    assert {lab for lab, _, _ in e.segments()} >= {"SEATED", "WALKING", "TURNING"}


def test_sp_sw_har_steps_cadence_seated_and_turns_per_placement(sp_result: dict) -> None:
    json.dumps(sp_result)
    per = sp_result["summary"]["per_placement"]
    assert set(per) == set(sp_sw_har.PLACEMENTS)
    for pl, s in per.items():
        # steps in every WALKING segment: every execution, every placement
        assert s["share_steps_ok"] == 1.0, (pl, s)
        # heading change across each TURNING segment 180 +- 45 deg: every execution
        assert s["share_turns_ok"] == 1.0, (pl, s)
        # no step while SEATED: every execution; s03_08 (back_inv, a walker who fidgets while
        # seated: no still seated sample) had one while its sign came from the gait cue, the step
        # phase gives it its seated executions' sign (issue 18, docs/imu.md)
        assert s["share_seated_ok"] == 1.0, (pl, s)
        # cadence 1.2-2.4 steps/s (issue 18): every execution but s09_01 (back_inv, 12 deg swing)
        assert s["share_cadence_ok"] >= 0.95, (pl, s)
        assert 1.6 <= s["median_cadence_steps_per_s"] <= 2.0
        # all checks together (issue 18 must-show, placements with >= 5 executions): >= 95 %,
        # with the default and with the leave-subject-out choice of the step thresholds
        if s["n"] >= 5:
            assert s["share_pass"] >= 0.95, (pl, s)
            assert s["share_pass_leave_subject_out"] >= 0.95, (pl, s)
    assert per["front"]["share_pass"] == 1.0
    assert per["back"]["share_pass"] == 1.0  # 26/28 before issue 18
    assert per["back_inv"]["share_pass"] == 1.0  # 44/45 with the gait cue as the fallback (s03_08)
    n_pass = sum(s["n_pass"] for s in per.values())
    assert n_pass == sp_result["summary"]["n_pass"]


def test_sp_sw_har_pocket_detector(sp_result: dict) -> None:
    """Issue 18: the detected pocket (geometry + the one-sided gait cue, imu.pocket). Measured:
    front 21/21, front_inv 1/1, back_inv 45/45, back 24/28, with the default threshold and with
    the threshold chosen leave-subject-out: 91/95 (95.8 %), 0 wrong, 4 "unknown" (s06_04 / 06 /
    07 / 08: the screen normal says front, the gait back; docs/imu.md). Was 83/95 with the
    geometry alone (s06's sideways phone and s10_07 / s10_10's untilted one were unknown or
    front). Floors are those counts."""
    per = sp_result["summary"]["per_placement"]
    for pl in ("front", "front_inv", "back_inv"):
        assert per[pl]["n_pocket_right"] == per[pl]["n"], (pl, per[pl])
        assert per[pl]["n_pocket_right_leave_subject_out"] == per[pl]["n"], (pl, per[pl])
    assert per["back"]["n_pocket_right"] >= 24 and per["back"]["n_pocket_right_leave_subject_out"] >= 24
    n = sp_result["summary"]["n_executions"]
    cv = sp_result["summary"]["pocket_leave_subject_out"]
    assert cv["n_executions"] == n and cv["n_right"] >= 0.95 * n and cv["n_wrong"] == 0, cv
    assert sp_result["summary"]["n_pocket_right"] >= 0.95 * n
    # it says "unknown" rather than guess: no execution gets a wrong pocket
    wrong = [k for k, u in sp_result["units"].items()
             if not u["pocket_right"] and u["detected_pocket"]["label"] != "unknown"]
    assert wrong == []
    unknown = [k for k, u in sp_result["units"].items() if u["detected_pocket"]["label"] == "unknown"]
    assert all(k.startswith("s06") for k in unknown), unknown


def test_sp_sw_har_turn_direction_matches_the_executions_info(sp_result: dict) -> None:
    ok = [d for u in sp_result["units"].values() for d in u.get("turn_direction_matches_info", [])]
    assert len(ok) >= 150 and np.mean(ok) >= 0.98


def test_sign_cues_against_the_seated_posture() -> None:
    """Gait vs impact pitch-sign cue where the seated posture gives the reference (docs/imu.md),
    on sp_sw_har (oxford_steps: the test below).

    Measured (scripts/imu_sign_cues.py) on the executions a seated posture held for
    ``ImuConfig.seated_min_s`` (0.5 s) signs, 64 of 95: gait 18/18 front, 14/20 back, 19/25
    back_inv; impact 18/18, 15/20, 22/25; the step phase (issue 18, placement.step_phase_deg, no
    gyroscope needed) 18/18, 19/20, 25/25. The floors below are those counts: a change that loses
    an agreement fails here. Without a held seated posture (31 executions: 28 signed by the step
    phase, 3 by the gait cue within its margin) the default agrees with the same subject's seated
    executions on 30/31 (s06_07, within the margin, keeps the gait cue's reversed sign). With the
    0.2 s minimum of before: 77 seated, the step phase 20/20, 21/23, 33/33, and 17 of the 18
    others.
    """
    from pocketnav.imu import ImuConfig, estimate_placement

    agree: dict[str, list[int]] = {}
    ref: dict[tuple[str, str], list[np.ndarray]] = {}
    unseated: list[tuple[str, str, str, np.ndarray]] = []
    for info in sp_sw_har.discover(data_dir("sp_sw_har")):
        pl = estimate_placement(sp_sw_har.load(info).imu, ImuConfig())
        if pl.sign_cue != "seated":
            unseated.append((info.subject, info.placement, pl.sign_cue, pl.mat_tb[0]))
        if pl.sign_cue == "seated":
            ref.setdefault((info.subject, info.placement), []).append(pl.mat_tb[0])
            a = agree.setdefault(info.placement, [0, 0, 0, 0])
            a[0] += 1
            a[1] += bool(pl.gait_sign_agrees)
            a[2] += bool(pl.impact_sign_agrees)
            a[3] += bool(pl.step_phase_sign_agrees)
    # without a held seated posture the default (step phase, the gait cue within its margin) gives
    # the forward axis of the same subject's seated executions in the same placement: 30/31;
    # s06_07 falls within the margin and its gait sign is reversed
    same = [float(x @ np.mean(ref[(s, p)], axis=0)) > 0 for s, p, _, x in unseated if (s, p) in ref]
    assert len(same) == 31 and sum(same) >= 30, same
    assert sum(c == "step_phase" for _, _, c, _ in unseated) == 28
    assert agree["front"][1] == agree["front"][2] == agree["front"][3] == agree["front"][0] == 18
    assert agree["back"][1] >= 14 and agree["back"][2] >= 15 and agree["back"][3] >= 19
    assert agree["back_inv"][1] >= 19 and agree["back_inv"][2] >= 22 and agree["back_inv"][3] >= 25


def test_step_phase_turns_by_half_a_cycle_with_the_forward_axis() -> None:
    """Flipping the forward axis (180 deg about the thigh axis) flips f_x: the step phase moves by
    180 deg, which is what makes it a sign cue."""
    from pocketnav.imu import ImuConfig, estimate_placement
    from pocketnav.imu.placement import motion_masks, step_phase_deg

    imu = oxford_steps.load(oxford_steps.discover(data_dir("oxford_steps"))[0]).imu
    pl = estimate_placement(imu, ImuConfig())
    still, _ = motion_masks(imu, ImuConfig())
    a = step_phase_deg(imu, pl.mat_tb, ~still)
    b = step_phase_deg(imu, np.diag([-1.0, -1.0, 1.0]) @ pl.mat_tb, ~still)
    assert a == pytest.approx(pl.step_phase_deg)
    assert abs((a - b) % 360.0 - 180.0) < 1e-6


def test_impact_sign_cue_agrees_with_the_seated_posture_on_oxford_steps() -> None:
    """The oxford_steps half of the check above. The filter ``sign_cue == "seated"`` keeps the
    walks whose sign a seated posture decided. Until the seated cue needed 0.5 s (the
    leave-subject-out choice on sp_sw_har, ``ImuConfig.seated_min_s``) this failed: on both back
    walks a single still stretch of 0.200 s / 0.386 s outside the foot-switch walk (the phone being
    handled) decided the sign, and the impact cue read it reversed (ln ratio -0.55 / -1.36)."""
    from pocketnav.imu import ImuConfig, estimate_placement

    ox = [estimate_placement(oxford_steps.load(w).imu, ImuConfig())
          for w in oxford_steps.discover(data_dir("oxford_steps"))]
    ox = [p for p in ox if p.sign_cue == "seated"]
    assert len(ox) >= 3 and all(p.impact_sign_agrees for p in ox)


def test_oxford_steps_back_walks_signed_by_the_step_phase_with_the_impact_cue_agreeing() -> None:
    """The two oxford back walks, without a held seated posture, take the step phase's sign, and
    the impact cue (an independent cue: the heel strike's energy after the pitch extrema) agrees
    with it; with a handling glimpse deciding (the 0.2 s minimum of before) it read the sign
    reversed on both."""
    from pocketnav.imu import ImuConfig, estimate_placement

    back = [estimate_placement(oxford_steps.load(w).imu, ImuConfig())
            for w in oxford_steps.discover(data_dir("oxford_steps")) if "BackPocket" in w.walk_id]
    assert len(back) == 2
    assert all(p.sign_cue == "step_phase" and p.impact_log_ratio > 0.0 for p in back), \
        [(p.sign_cue, p.impact_log_ratio) for p in back]


def test_oxford_steps_with_the_impact_sign_cue() -> None:
    from pocketnav.imu import ImuConfig

    r = oxford_steps.validate(data_dir("oxford_steps"), ImuConfig(sign_cue="impact"))
    for walk_id, u in r["units"].items():
        assert abs(u["count_error"]) <= 0.03, (walk_id, u)


def test_sp_sw_har_lever_arm_per_placement(sp_result: dict) -> None:
    """Issue 18: the lever arm per placement with its spread (imu.lever_arm, ``"auto"``).
    Measured, median (min .. max) down the thigh, m: front +0.002 (-0.005 .. +0.010), back -0.004
    (-0.013 .. +0.009), back_inv +0.011 (+0.001 .. +0.027), front_inv +0.014 (one execution); the
    replica's simulated phone is 0.30 m down. About 1 cm in every pocket: no placement needs
    its own lever arm."""
    per = sp_result["summary"]["per_placement"]
    for pl, s in per.items():
        down, fwd = s["lever_arm_down_m"], s["lever_arm_forward_m"]
        assert down["min"] <= down["median"] <= down["max"] and fwd["min"] <= fwd["median"] <= fwd["max"]
        assert -0.02 <= down["min"] and down["max"] <= 0.03, (pl, down)
        if s["n"] >= 5:
            assert down["min"] < down["max"], (pl, down)  # a spread, not one typed value
