"""The gyro step heading as a venue setting (issue 12): chosen by the leave-route-out beside the
yaw and its blends, with its own heading offset, spread and stair factor, kept in the venue file
(an older file reads as off), and the yaw with a note where a recording cannot make it."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.imu.handheld import gyro_heading
from pocketnav.venue import prepare, routes
from pocketnav.venue.build import (
    BuildGrid,
    choose_heading_tau,
    n_parts,
    venue_from,
    venue_with_heading,
)
from pocketnav.venue.model import Venue
from pocketnav.venue.track import STEP, track_events
from venue_synth import ROUTES, walk


@pytest.fixture(scope="module")
def survey():
    return [prepare(walk(r, s, attitude=True)) for r in ROUTES
            for s in (1, 2)]


def test_the_gyro_heading_tracks_with_its_own_calibration_and_round_trips(survey, tmp_path):
    w = prepare(walk("loop", 11, attitude=True))
    v = venue_from(survey, {"wifi": 4.0}, 4, VenueEkfParams())
    g = venue_with_heading(v, survey, 0.0, 1.0)
    # its own offset, spread and stair factor: the survey's gyro headings', as venue_from makes
    direct = venue_from(survey, {"wifi": 4.0}, 4, VenueEkfParams(), heading_gyro_dps=1.0)
    for f in ("heading_offset_rad", "heading_spread_rad", "stair_factor", "heading_gyro_dps"):
        assert getattr(g, f) == getattr(direct, f), f
    assert g.params.hde_yaw_gate_rad == direct.params.hde_yaw_gate_rad
    assert g.heading_offset_rad != v.heading_offset_rad  # fitted on the gyro headings
    ev = track_events(w, g, "pdr-hde")
    st = ev["kind"] == STEP
    ori = w.session.orientation
    own = w.steps_t_s[w.steps_t_s > w.t_start_s]  # each step's own time (an event is at the
    # time its walking bout is known: the first two of a bout at its third)
    assert len(own) == st.sum() and np.all(ev["t_s"][st] >= own)
    want = gyro_heading(w.session.imu, ori, own, w.t_start_s, 1.0) + g.pdr_for(w.device)[1]
    np.testing.assert_array_equal(ev["step_psi_rad"][st], want)
    g.save(tmp_path / "gyro.json")
    back = Venue.load(tmp_path / "gyro.json")
    assert back.heading_gyro_dps == 1.0
    np.testing.assert_array_equal(track_events(w, back, "pdr-hde")["xy_m"], ev["xy_m"])
    # a venue file written before the setting existed reads as the yaw
    d = v.to_dict()
    assert d["pdr"].pop("heading_gyro_dps") == 0.0
    (tmp_path / "old.json").write_text(json.dumps(d, allow_nan=False))
    assert Venue.load(tmp_path / "old.json").heading_gyro_dps == 0.0


def test_a_recording_without_the_rotation_vector_keeps_the_yaw_and_says_so(survey):
    v = venue_with_heading(venue_from(survey, {"wifi": 4.0}, 4, VenueEkfParams()), survey,
                           0.0, 1.0)
    w = prepare(walk("loop", 12))  # no rotation vector
    ev = track_events(w, v, "pdr-hde")
    st = ev["kind"] == STEP
    assert any("not the gyro's" in n for n in w.notes)
    plain = track_events(w, replace(v, heading_gyro_dps=0.0), "pdr-hde")
    np.testing.assert_array_equal(ev["step_psi_rad"][st], plain["step_psi_rad"][st])


def test_the_leave_route_out_scores_the_gyro_heading_beside_the_yaw(survey):
    labels = routes(survey)
    grid = BuildGrid(hde_gate_deg=(15.0,), corridor_gate_m=(0.0,), own_path_gate_m=(0.0,),
                     per_device_k=(False,),
                     heading_tau_s=(0.0,), heading_gyro_dps=(1.0,),
                     heading_noise_deg=((0.5, 5.0),))
    assert grid.heading_options() == [(0.0, 0.0), (0.0, 1.0)]
    res = choose_heading_tau(survey, labels, grid)
    tab = res["table"]
    assert [(r["heading_tau_s"], r["heading_gyro_dps"]) for r in tab] == [(0.0, 0.0), (0.0, 1.0)]
    assert tab[1]["p75_m"] != tab[0]["p75_m"]  # another heading, another track
    assert res["heading_gyro_dps"] == res["chosen"]["heading_gyro_dps"]
    # the heading's source is a level, not an optional part: one heading either way
    assert n_parts(tab[1]) == n_parts(tab[0])
    assert n_parts(dict(tab[0], heading_tau_s=5.0)) == n_parts(tab[0]) + 1  # a blend adds one


def _row(tau: float, gyro: float, per_dev: bool, p75: float) -> dict:
    return {"per_device_k": per_dev, "fix_sigma_m": None, "knn_radius_m": None,
            "hde_gate_deg": 35.0, "corridor_gate_m": 0.0, "heading_tau_s": tau,
            "heading_gyro_dps": gyro, "heading_noise_deg": [0.5, 5.0], "p75_m": p75}


def test_the_heading_stage_profiles_out_the_settings_the_second_stage_chooses_again():
    """Route 24's fold at 7b84149, by hand: the best row is the gyro heading with one step-length
    constant per phone; with one constant the yaw scores below the gyro. The heading stage hands
    on the heading only (the step model is chosen again by the second stage), so each heading
    option scores its best row and the gyro, the lower within one standard error, is chosen;
    counting the per-phone constant as a part would have chosen the yaw."""
    from pocketnav.venue.select import one_se, one_se_heading

    table = [_row(0.0, 0.0, False, 2.80), _row(0.0, 0.0, True, 2.90),
             _row(0.0, 0.5, False, 2.85), _row(0.0, 0.5, True, 2.72),
             _row(5.0, 0.0, False, 2.73)]  # a blend: one part more, so after the levels
    rng = np.random.default_rng(3)
    rts = [f"{i:02d}" for i in range(8)]
    errs = {i: [(r, {"error_m": rng.gamma(2.0, 1.0 + 0.2 * j, 20)}) for j, r in enumerate(rts)]
            for i in range(len(table))}
    best, chosen, se = one_se_heading(errs, table, rts)
    assert best == 3 and se > 0.2  # every row within one standard error of the best
    assert chosen == 3  # the gyro, by its best row
    assert one_se(errs, table, rts)[1] == 0  # the parts' rule: the yaw with one constant
    # the blend's part still counts: a blend below every level is not chosen within one SE
    table[4]["p75_m"] = 2.60
    assert one_se_heading(errs, table, rts)[:2] == (4, 3)
    # and each option is scored by its best row: the yaw's best row alone lower -> the yaw
    table[1]["p75_m"] = 2.65
    assert one_se_heading(errs, table, rts)[1] == 1


@pytest.mark.realdata
def test_the_arbiter_referees_the_hand_over_on_a_biased_gyro(tmp_path):
    """IPIN 2023 route 25's fourth walk (its gyro drifts ~3 deg/s against the yaw, so the
    hand-over to the yaw fires): a gyro venue arbitrates every step after the start between the
    gyro heading with the hand-over and without it (:func:`pocketnav.venue.steps.step_headings`),
    the venue file keeps the setting, and a venue file without it (or 0) is the hand-over alone."""
    from conftest import data_dir
    from pocketnav.datasets import ipin2023
    from pocketnav.venue.steps import ARBITER_HALF_LIFE_STEPS, arbitrate_heading

    root = data_dir("ipin2023")
    infos = {i.trial_id[-24:]: i for i in ipin2023.discover(root)}
    survey = [prepare(ipin2023.load(infos[f"ningTrial{r}_repetition01"])) for r in ("24", "26", "27")]
    w = prepare(ipin2023.load(infos["ningTrial25_repetition04"]))
    v = venue_from(survey, {"wifi": 4.0}, 4, VenueEkfParams(), ipin2023.site_frame(root),
                   heading_gyro_dps=0.5)
    assert v.heading_arbiter_steps == ARBITER_HALF_LIFE_STEPS
    t0 = w.t_start_s
    after = w.steps_t_s > t0
    off = v.pdr_for(w.device)[1]
    a = w.step_heading(0.0, 0.5)[after] + off
    only = w.step_heading_gyro_only(0.5)
    assert only is not None
    b = only[after] + off
    apart = np.abs(a - b) > 1e-9
    assert apart.sum() > 50 and not apart[0]  # the hand-over fired, after the start
    want = arbitrate_heading(a, b, v.directions_rad, ARBITER_HALF_LIFE_STEPS)[0]
    assert np.any(want != a)  # the arbiter takes the gyro's own heading back somewhere
    ev = track_events(w, v, "pdr-hde")
    np.testing.assert_array_equal(ev["step_psi_rad"][ev["kind"] == STEP], want)
    v.save(tmp_path / "v.json")
    back = Venue.load(tmp_path / "v.json")
    assert back.heading_arbiter_steps == ARBITER_HALF_LIFE_STEPS
    np.testing.assert_array_equal(track_events(w, back, "pdr-hde")["xy_m"], ev["xy_m"])
    d = v.to_dict()
    d["pdr"].pop("heading_arbiter_steps")
    (tmp_path / "old.json").write_text(json.dumps(d, allow_nan=False))
    old = Venue.load(tmp_path / "old.json")
    assert old.heading_arbiter_steps == 0.0
    ev0 = track_events(w, old, "pdr-hde")
    np.testing.assert_array_equal(ev0["step_psi_rad"][ev0["kind"] == STEP], a)
