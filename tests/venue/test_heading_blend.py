"""The step heading's complementary blend of the yaw with the gyro (issue 12): it is causal, it is
a complementary filter (gyro over seconds, yaw over longer), ``heading_tau_s = 0`` is exactly the
yaw-only track, older venue files read as off, and the leave-route-out chooses it."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from pocketnav.fusion.venue_ekf import STEP, VenueEkfParams
from pocketnav.imu.handheld import BLEND_GATE_RAD, complementary_heading, yaw_at
from pocketnav.records import ImuLog, Orientation
from pocketnav.venue import Venue, prepare, routes
from pocketnav.venue.build import BuildGrid, choose_heading_tau, n_parts, venue_from
from pocketnav.venue.track import track_events
from venue_synth import ROUTES, walk

FS = 50.0


def _log(n_s: float = 40.0, bias: float = 0.0, seed: int = 0) -> tuple[ImuLog, Orientation]:
    """A phone turning about a tilted "up" (so the rate about gravity needs the gravity
    estimate): 0.5 rad/s between 10 and 13 s, a noisy yaw that turns the same."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, n_s, 1.0 / FS)
    up = np.array([0.3, 0.1, 1.0]) / np.linalg.norm([0.3, 0.1, 1.0])
    rate = np.where((t > 10.0) & (t < 13.0), 0.5, 0.0)
    acc = 9.81 * up[None, :] + rng.normal(0, 0.3, (len(t), 3))
    gyr = (rate + bias)[:, None] * up[None, :] + rng.normal(0, 0.01, (len(t), 3))
    yaw = np.cumsum(rate) / FS + np.radians(3.0) * rng.normal(0, 1, len(t))
    # the yaw at 25 Hz, between the IMU samples (as the phone's sensors are not in step)
    return ImuLog(t, acc, gyr, "phone"), Orientation(t[::2] + 0.013,
                                                     np.angle(np.exp(1j * yaw[::2])))


def test_the_blend_is_causal():
    imu, ori = _log()
    t_q = np.sort(np.concatenate([np.arange(1.0, 39.0, 0.37), imu.t_s]))  # and at every sample
    h = complementary_heading(imu, ori, t_q, 5.0)
    cut = 20.0
    # everything recorded after the cut changes: acceleration (so a zero-phase gravity estimate),
    # gyro and yaw
    late, late_o = imu.t_s > cut, ori.t_s > cut
    acc = imu.acc_b_mps2.copy()
    acc[late] = acc[late][:, [2, 0, 1]]
    gyr = imu.gyr_b_radps.copy()
    gyr[late] += 1.0
    yaw = ori.yaw_rad.copy()
    yaw[late_o] = -yaw[late_o] + 1.0
    h2 = complementary_heading(ImuLog(imu.t_s, acc, gyr, "phone"), Orientation(ori.t_s, yaw),
                               t_q, 5.0)
    before = t_q <= cut
    np.testing.assert_array_equal(h2[before], h[before])
    assert np.max(np.abs(h2[~before] - h[~before])) > 0.5  # the change is seen after the cut


def test_the_blend_follows_the_gyro_through_a_turn_and_the_yaw_over_time():
    imu, ori = _log(bias=0.02)
    yaw = yaw_at(ori, imu.t_s)
    for tau in (2.0, 10.0):
        h = complementary_heading(imu, ori, imu.t_s, tau)
        # a constant gyro bias b against a still yaw settles at b x tau (a first-order blend)
        still = (imu.t_s > 13.0 + 6 * tau) | ((imu.t_s > 6 * tau) & (imu.t_s < 10.0))
        if still.any():
            assert np.median(h[still] - yaw[still]) == pytest.approx(0.02 * tau, rel=0.15)
    # and the yaw's 3 deg noise is smoothed: the blend is much steadier than the yaw it follows
    h = complementary_heading(imu, ori, imu.t_s, 5.0)
    q = (imu.t_s > 20.0) & (imu.t_s < 38.0)
    assert np.std(np.diff(h[q])) < 0.2 * np.std(np.diff(yaw[q]))


def test_the_blend_restarts_at_the_yaw_where_the_gyro_strays():
    imu, ori = _log(bias=1.0)  # a gyro turning 1 rad/s while the yaw stays: the phone handled
    yaw = yaw_at(ori, imu.t_s)
    h = complementary_heading(imu, ori, imu.t_s, 10.0)
    d = np.abs(np.angle(np.exp(1j * (h - yaw))))
    assert d.max() <= BLEND_GATE_RAD + np.radians(10.0)  # the yaw's own noise on top
    assert d.max() > 0.5 * BLEND_GATE_RAD  # it did stray and was held


def test_off_is_exactly_the_yaw_and_a_missing_gyro_falls_back_to_it():
    imu, ori = _log()
    t_q = np.arange(1.0, 39.0, 0.37)
    np.testing.assert_array_equal(complementary_heading(imu, ori, t_q, 0.0), yaw_at(ori, t_q))
    np.testing.assert_array_equal(complementary_heading(None, ori, t_q, 5.0), yaw_at(ori, t_q))
    assert not np.array_equal(complementary_heading(imu, ori, t_q, 5.0), yaw_at(ori, t_q))


@pytest.fixture(scope="module")
def survey():
    return [prepare(walk(r, s)) for r in ROUTES for s in (1, 2)]


def test_tau_off_keeps_todays_track_and_old_venue_files_read_as_off(survey, tmp_path):
    w = prepare(walk("loop", 11))
    v = venue_from(survey, {"wifi": 4.0}, 4, VenueEkfParams())
    assert v.heading_tau_s == 0.0
    ev = track_events(w, v, "pdr-hde")
    st = ev["kind"] == STEP
    # today's headings: the phone's yaw at each step (interpolated) + the venue's offset
    k, c = v.pdr_for(w.device)
    t_st = w.steps_t_s[w.steps_t_s > w.t_start_s]  # each step's own time (its event is when
    # its walking bout is known, walking_bouts)
    assert len(t_st) == st.sum() and np.all(ev["t_s"][st] >= t_st)
    ori = w.session.orientation
    assert ori is not None
    np.testing.assert_array_equal(ev["step_psi_rad"][st], yaw_at(ori, t_st) + c)
    # a venue file written before the setting existed reads as off and tracks the same
    d = v.to_dict()
    assert d["pdr"].pop("heading_tau_s") == 0.0
    (tmp_path / "old.json").write_text(json.dumps(d, allow_nan=False))
    old = Venue.load(tmp_path / "old.json")
    assert old.heading_tau_s == 0.0
    ev_old = track_events(w, old, "pdr-hde")
    np.testing.assert_array_equal(ev_old["xy_m"], ev["xy_m"])
    # a blend is a different track, and it round-trips through the file
    vb = replace(v, heading_tau_s=5.0)
    assert not np.array_equal(track_events(w, vb, "pdr-hde")["step_psi_rad"][st],
                              ev["step_psi_rad"][st])
    vb.save(tmp_path / "blend.json")
    assert Venue.load(tmp_path / "blend.json").heading_tau_s == 5.0


def test_the_leave_route_out_chooses_the_blend_with_the_one_se_rule(survey):
    labels = routes(survey)
    grid = BuildGrid(hde_gate_deg=(15.0,), corridor_gate_m=(0.0,), own_path_gate_m=(0.0,),
                     per_device_k=(False,),
                     heading_tau_s=(0.0, 5.0), heading_gyro_dps=(), heading_noise_deg=((0.5, 5.0),))
    res = choose_heading_tau(survey, labels, grid)
    tab = res["table"]
    assert sorted(r["heading_tau_s"] for r in tab) == [0.0, 5.0]
    best = min(tab, key=lambda r: r["p75_m"])
    assert res["best"] == best
    within = [r for r in tab if r["p75_m"] <= best["p75_m"] + res["standard_error_m"]]
    assert res["chosen"] == min(within, key=lambda r: (n_parts(r), r["p75_m"]))
    assert res["heading_tau_s"] == res["chosen"]["heading_tau_s"]
    # the blend is an optional part: off is simpler
    assert n_parts(tab[1]) == n_parts(tab[0]) + 1


def test_the_leave_route_out_chooses_the_heading_noise_pair_by_score(survey):
    """The heading noise pair (bias random walk, building-direction sigma) is a level, not an
    optional part: crossed with the gates, skipped where nothing measures the heading, chosen
    by the lower score within one standard error, and carried into the venue's filter."""
    labels = routes(survey)
    pairs = ((0.5, 5.0), (2.0, 2.5))
    grid = BuildGrid(hde_gate_deg=(0.0, 15.0), corridor_gate_m=(0.0,), own_path_gate_m=(0.0,),
                     per_device_k=(False,),
                     heading_tau_s=(0.0,), heading_gyro_dps=(), heading_noise_deg=pairs)
    res = choose_heading_tau(survey, labels, grid)
    tab = res["table"]
    # hde off: one row (the noise changes no position); hde on: one row per pair
    assert sorted((r["hde_gate_deg"], tuple(r["heading_noise_deg"])) for r in tab) == [
        (0.0, pairs[0]), (15.0, pairs[0]), (15.0, pairs[1])]
    on = [r for r in tab if r["hde_gate_deg"] > 0]
    assert n_parts(on[0]) == n_parts(on[1])
    assert on[0]["p75_m"] != on[1]["p75_m"]  # the pair changes the track
    best = min(tab, key=lambda r: r["p75_m"])
    # each pair scores its best row (the gate is chosen again by the second stage); within one
    # standard error the lower of the pairs' scores decides
    pair_best = [min((r for r in tab if r["heading_noise_deg"] == list(q)),
                     key=lambda r: r["p75_m"]) for q in pairs]
    within = [r for r in pair_best if r["p75_m"] <= best["p75_m"] + res["standard_error_m"]]
    assert res["chosen"] == min(within, key=lambda r: r["p75_m"])
    assert res["heading_noise_deg"] == res["chosen"]["heading_noise_deg"]
    # the pair reaches the filter's parameters
    from pocketnav.venue.build import with_heading_noise
    p = with_heading_noise(VenueEkfParams(), pairs[1])
    assert p.bias_sigma_rad == pytest.approx(np.radians(2.0))
    assert p.hde_sigma_rad == pytest.approx(np.radians(2.5))
