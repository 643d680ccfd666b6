"""Issue 18: a change of pocket inside a recording is tracked with each bout's own placement,
and the attitude filter's state is carried across the change (pocketnav.imu.handover)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import data_dir
from pocketnav.imu import ImuConfig, estimate_placement, run_imu, start_pose_of
from pocketnav.imu.handover import (
    carry_state,
    euler_matrix,
    placement_groups,
    rotation_angle_deg,
    walking_bout_cuts,
)
from pocketnav.imu.placement import motion_masks
from pocketnav.sim.pocket_change import (
    HOLD_S,
    TURN_S,
    heading_error_after_deg,
    join_logs,
    replica_pocket_change,
)


@pytest.mark.parametrize("pockets", [("front", "back"), ("back", "back_inv")])
def test_a_change_of_pocket_keeps_the_steps_and_the_heading(pockets: tuple[str, str],
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """front -> back (a half turn about the thigh: the swing axis reverses in the phone) and back
    -> back_inv (a half turn about the swing axis). One placement for the whole log reverses the
    heading after the change or turns it (measured: 179 and 45 deg median error); one
    per bout with the attitude carried follows it (within 4 deg of the second pocket's own error, median and p90),
    505 of 505 steps. Without the carry (the filter's state taken over unchanged) it does not."""
    session, joined, cut, shift = replica_pocket_change(*pockets)
    pose = start_pose_of(session)
    res = run_imu(joined, pose)
    assert len(res.segments) == 2
    assert cut < res.segments[0].t_end_s < res.segments[1].t_start_s < cut + 2 * HOLD_S + TURN_S
    n_true = len(session.truth_steps)
    assert abs(len(res.steps) - n_true) <= 0.01 * n_true
    err = heading_error_after_deg(res.track, session.truth, cut, shift)
    # against the same walk in the second pocket alone, no change (its own drift): measured on
    # the round-2 replica 5.07 vs 1.66 deg median (front -> back) and 4.33 vs 1.73 (back ->
    # back_inv); the p90s 8.0 vs 8.1 and 7.7 vs 4.3 deg
    alone = _second_pocket_alone(pockets[1])
    err_alone = heading_error_after_deg(run_imu(alone.imu, start_pose_of(alone)).track,
                                        alone.truth, cut, 0.0)
    assert np.median(err) < np.median(err_alone) + 4.0, (np.median(err), np.median(err_alone))
    assert np.percentile(err, 90) < np.percentile(err_alone, 90) + 4.0
    # the old way, one placement for the log: the heading after the change is reversed
    one = run_imu(joined, pose, placement=estimate_placement(joined))
    assert len(one.segments) == 1
    # (measured on the round-2 replica: 179 deg median front -> back, 45 deg back -> back_inv)
    assert np.median(heading_error_after_deg(one.track, session.truth, cut, shift)) > 30.0
    # the state taken over without rewriting it into the new frame (measured 178.6 / 156.8 deg)
    import pocketnav.imu.pdr as pdr

    monkeypatch.setattr(pdr, "carry_state", lambda x, v, m1, m2: (np.array(x, dtype=float),
                                                                  carry_state(x, v, m1, m2)[1]))
    res = run_imu(joined, pose)
    assert np.median(heading_error_after_deg(res.track, session.truth, cut, shift)) > 90.0


def _second_pocket_alone(pocket: str) -> object:
    import dataclasses

    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim.engine import simulate_session

    base = load_scenario(REPLICA)
    sc = dataclasses.replace(base, paths=tuple(dataclasses.replace(w, placement=pocket)
                                               for w in base.paths))
    return simulate_session(sc, "path3", rng=None)


def test_carry_state_keeps_the_body_attitude_and_the_bias() -> None:
    rng = np.random.default_rng(1)
    m1, m2 = Rotation.random(2, random_state=rng).as_matrix()
    x1 = np.r_[0.3, -0.2, 7.0, 0.01, -0.02, 0.005]
    var = np.r_[1e-4, 2e-4, 3e-4, 1e-6, 2e-6, 3e-6]
    x2, p2 = carry_state(x1, var, m1, m2)
    # the body's attitude C^l_b = C^l_u M_ub is the same in both frames; so is the bias in b
    np.testing.assert_allclose(euler_matrix(*x2[:3]) @ m2, euler_matrix(*x1[:3]) @ m1, atol=1e-12)
    np.testing.assert_allclose(m2.T @ x2[3:], m1.T @ x1[3:], atol=1e-15)
    assert abs(x2[2] - x1[2]) <= np.pi  # the yaw branch nearest the old one
    np.linalg.cholesky(p2)
    # the bias variance turns with the frame; the total is kept
    assert np.trace(p2[3:, 3:]) == pytest.approx(var[3:].sum())
    # the attitude variances follow the Jacobian: a tiny tilt change maps to a tiny change
    d = np.r_[1e-5, 0.0, 0.0]
    x2d, _ = carry_state(x1 + np.r_[d, 0, 0, 0], var, m1, m2)
    assert rotation_angle_deg(euler_matrix(*x2d[:3]), euler_matrix(*x2[:3])) == pytest.approx(
        np.degrees(1e-5), rel=1e-3)


def test_one_pocket_is_one_placement_even_where_the_pocket_labels_of_its_bouts_differ() -> None:
    """Replica path2 (front pocket): its walking bouts (3 or 4, with the replica's pauses) carry
    different pocket labels (the screen-normal cue reads the simulator's random tilt) but their
    rotations agree, so the track uses one placement (and stays bit-identical to the
    single-placement run)."""
    from pocketnav.imu.segments import pocket_segments
    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim.engine import simulate_session

    imu = simulate_session(load_scenario(REPLICA), "path2").imu
    cfg = ImuConfig()
    still, sw = motion_masks(imu, cfg)
    assert len(walking_bout_cuts(imu.t_s, sw, 5.0)) >= 2
    assert len({s.pocket.label for s in pocket_segments(imu)}) > 1
    assert placement_groups(imu, cfg, still, sw) == [(0, len(imu))]
    # a smaller change threshold than the bouts' spread splits it
    assert len(placement_groups(imu, cfg, still, sw, change_deg=1.0)) > 1
    res = run_imu(imu, (0.0, 0.0, 0.0))
    one = run_imu(imu, (0.0, 0.0, 0.0), placement=estimate_placement(imu, cfg, (still, sw)))
    assert len(res.segments) == 1
    np.testing.assert_array_equal(res.track.xy_m, one.track.xy_m)


def _execution(eid: str):  # type: ignore[no-untyped-def]
    from pocketnav.datasets import sp_sw_har

    info = next(e for e in sp_sw_har.discover(data_dir("sp_sw_har")) if e.execution_id == eid)
    return sp_sw_har.load(info)


def _cycles_between(cycles, t0: float, t1: float, shift: float = 0.0):  # type: ignore[no-untyped-def]
    from pocketnav.imu.steps import Cycles

    m = (cycles.t_max_s >= t0) & (cycles.t_max_s < t1)
    return Cycles(cycles.i_max[m], cycles.i_min[m], cycles.t_max_s[m] - shift,
                  cycles.t_min_s[m] - shift, cycles.delta_pitch_rad[m], cycles.from_rest[m])


@pytest.mark.realdata
def test_a_change_of_pocket_between_two_sp_sw_har_executions() -> None:
    """s05_01 (front: seated, stands up, walks, turns, walks back, sits down), then the phone
    taken out and turned onto the first posture of s01_01 (back_inv) and that execution. Each
    half, tracked in the joined log, passes the dataset's step checks (steps in every WALKING
    segment, cadence, none while SEATED) with the same cycles as the execution alone; one
    placement for the joined log does not."""
    from pocketnav.datasets.sp_sw_har import step_checks

    ex_a, ex_b = _execution("s05_01"), _execution("s01_01")
    a, b = ex_a.imu, ex_b.imu
    f_a, f_b = a.acc_b_mps2[-20:].mean(axis=0), b.acc_b_mps2[:20].mean(axis=0)
    rot, _ = Rotation.align_vectors([f_a], [f_b])  # b's body axes in a's body frame
    joined, shift = join_logs(a, len(a), b, 0, rot.as_rotvec(), np.zeros(3), 7)
    res = run_imu(joined, (0.0, 0.0, 0.0))
    assert [s.pocket.label for s in res.segments] == ["front", "back_inv"]
    alone = [run_imu(x, (0.0, 0.0, 0.0)).cycles for x in (a, b)]
    one = run_imu(joined, (0.0, 0.0, 0.0), placement=estimate_placement(joined)).cycles
    ok_one = []
    for ex, lo, hi, sh, c_alone in ((ex_a, a.t_s[0], a.t_s[-1] + 1e-9, 0.0, alone[0]),
                                    (ex_b, b.t_s[0] + shift, np.inf, shift, alone[1])):
        got = _cycles_between(res.cycles, lo, hi, sh)
        chk = step_checks(ex, got)
        assert chk["_walk_ok"], chk
        assert len(got) == len(c_alone), (got.t_max_s, c_alone.t_max_s)
        ok_one.append(step_checks(ex, _cycles_between(one, lo, hi, sh))["_walk_ok"])
    assert not all(ok_one)


def test_lever_arm_spread_per_placement() -> None:
    """The validate table's per-placement lever arm: median, min and max of the per-execution
    estimates down the thigh (z_t) and forward (x_t); executions without one are left out."""
    from pocketnav.datasets.sp_sw_har import _lever_arm_spread

    units = [{"lever_arm_estimate_t_m": [0.01, 0.5, 0.02]}, {"lever_arm_estimate_t_m": [0.03, 0.5, -0.01]},
             {"lever_arm_estimate_t_m": [0.02, 0.5, 0.05]}, {"error": "too little walking"},
             {"lever_arm_estimate_t_m": [float("nan")] * 3}]
    got = _lever_arm_spread(units)
    assert got["lever_arm_down_m"] == {"median": 0.02, "min": -0.01, "max": 0.05}
    assert got["lever_arm_forward_m"] == {"median": 0.02, "min": 0.01, "max": 0.03}
    assert _lever_arm_spread([{"error": "x"}]) == {"lever_arm_down_m": None, "lever_arm_forward_m": None}


@pytest.mark.realdata
def test_each_sp_sw_har_unit_records_its_lever_arm_estimate() -> None:
    from pocketnav.datasets.sp_sw_har import check_execution

    ex = _execution("s05_01")
    u = check_execution(ex)
    want = run_imu(ex.imu, (0.0, 0.0, 0.0)).lever_arm_estimate_t_m
    assert u["lever_arm_estimate_t_m"] == [float(v) for v in want]
    assert abs(u["lever_arm_estimate_t_m"][2]) < 0.05  # ~1 cm on the real data (docs/imu.md)


def test_the_track_header_lists_the_placement_segments_after_a_change() -> None:
    """The header's ``placement`` (pipeline._placement_of) is the main pocket, plus every
    placement segment when the pocket changed; a log with one placement keeps the old header."""
    import json
    from types import SimpleNamespace

    from pocketnav.pipeline import _placement_of

    session, joined, cut, _ = replica_pocket_change("front", "back_inv")
    res = run_imu(joined, start_pose_of(session))
    head = _placement_of(SimpleNamespace(inputs=SimpleNamespace(imu=res)))  # type: ignore[arg-type]
    assert head is not None
    segs = head["segments"]
    assert len(segs) == 2 and segs[0]["t_end_s"] < segs[1]["t_start_s"]
    assert segs[0]["t_end_s"] > cut and segs[1]["label"] != "unknown"
    assert {k: head[k] for k in res.pocket.to_dict()} == res.pocket.to_dict()  # type: ignore[union-attr]
    json.dumps(head, allow_nan=False)
    one = run_imu(session.imu, start_pose_of(session))
    assert _placement_of(SimpleNamespace(inputs=SimpleNamespace(imu=one))) == one.pocket.to_dict()  # type: ignore[arg-type, union-attr]


@pytest.mark.realdata
def test_a_short_last_bout_does_not_start_a_placement() -> None:
    """oxford_steps Samsung_Carmelo_Hard_FrontPocket_1 (one front pocket) ends with 2.6 s of
    walking after a stop; that bout's accelerometer-only rotation is 104 deg off the rest, so
    without the minimum walking (handover.CHANGE_MIN_WALK_S) the walk would be split and its
    count drop from 278 to 274 of 277 steps."""
    from pocketnav.datasets import oxford_steps

    info = next(i for i in oxford_steps.discover(data_dir("oxford_steps"))
                if i.walk_id.endswith("Samsung_Carmelo_Hard_FrontPocket_1"))
    imu = oxford_steps.load(info).imu
    cfg = ImuConfig()
    still, sw = motion_masks(imu, cfg)
    assert len(walking_bout_cuts(imu.t_s, sw, 5.0)) == 1
    assert placement_groups(imu, cfg, still, sw) == [(0, len(imu))]
    assert len(placement_groups(imu, cfg, still, sw, min_walk_s=0.0)) == 2
