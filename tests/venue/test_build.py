"""Venue build on a simulated surveyed venue (tests/venue_synth.py): every learnt quantity against
the simulation's truth, the leave-route-out choice, the file round trip, and tracking a walk the
venue was not built from."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue import METHODS, Venue, build_venue, prepare, routes, track_walk
from pocketnav.venue.build import (
    BuildGrid,
    calibrate_pdr,
    corridor_directions,
    floor_levels,
    n_parts,
    route_bootstrap_se,
)
from venue_synth import C_TRUE, DOM_TRUE, LEVEL_HPA, ROUTES, TX, rot, stair_walk, walk

GRID = BuildGrid(windows=((("wifi", 4.0),),), k=(4,), fix_sigma_m=(10.0, float("inf")),
                 hde_gate_deg=(0.0, 15.0), corridor_gate_m=(0.0, 2.5), per_device_k=(False, True))


@pytest.fixture(scope="module")
def survey():
    return [prepare(walk(r, s)) for r in ROUTES for s in (1, 2)] + [prepare(stair_walk(7))]


@pytest.fixture(scope="module")
def venue(survey):
    return build_venue(survey, grid=GRID)


def test_routes_group_the_repetitions(survey):
    labels = routes(survey)
    assert labels == ["r1", "r1", "r2", "r2", "r3", "r3", "r4", "r4", "r5"]


def test_step_length_heading_offset_and_directions_are_recovered(survey):
    cal = calibrate_pdr(survey)
    assert np.degrees(abs(np.angle(np.exp(1j * (cal["heading_offset_rad"] - C_TRUE))))) < 1.0
    dirs = np.degrees(cal["directions_rad"])
    np.testing.assert_allclose(sorted(dirs), [np.degrees(DOM_TRUE), np.degrees(DOM_TRUE) + 90],
                               atol=0.5)
    # K makes the steps of every walk cover its surveyed length within 2 %
    for w in survey:
        lm = w.landmarks
        inside = (w.steps_t_s > lm.t_s[0]) & (w.steps_t_s <= lm.t_s[-1])
        length = np.sum(np.hypot(np.diff(lm.x_m), np.diff(lm.y_m)))
        assert cal["weinberg_k"] * w.weinberg[inside].sum() == pytest.approx(length, rel=0.02)


def test_corridor_directions_cluster_and_ignore_short_segments():
    ang = np.radians([20.0, 21.0, 200.5, 110.0, 111.0, 55.0])
    got = np.degrees(corridor_directions(np.array([10.0, 10, 10, 10, 10, 1.0]), ang))
    np.testing.assert_allclose(got, [20.5, 110.5], atol=0.3)


def test_floor_levels_from_the_stair_walk_and_the_fallback(survey):
    levels, src = floor_levels(survey)
    assert levels[-1] - levels[0] == pytest.approx(LEVEL_HPA[-1] - LEVEL_HPA[0], abs=0.02)
    assert "barometer" in src
    levels, src = floor_levels([w for w in survey if not w.name.startswith("stairs")])
    assert "standard atmosphere" in src and levels[-1] > levels[0]


def test_transmitters_are_found_on_their_floor_near_their_position(venue):
    assert set(venue.transmitters) == {f"wifi:{k}" for k in TX}
    for tid, (x, y, f) in TX.items():
        e = venue.transmitters[f"wifi:{tid}"]
        p = rot(np.array([x, y]))
        assert e["floor"] == f, tid
        # the log-distance fit puts even the off-path ones (e, h) within 4 m
        assert np.hypot(e["x_m"] - p[0], e["y_m"] - p[1]) < 4.0, (tid, e)
        assert e["source"] == "log-distance fit", (tid, e)


def test_settings_come_from_the_leave_route_out_and_the_file_round_trips(venue, tmp_path):
    cv = venue.cv
    assert "leave-route-out over 5 routes" in cv["protocol"]
    # 2 searches x 2 step models x (2 sigmas x 2 gates x 2 corridors x 2 own-path gates), less
    # the local search without radio (it cannot matter)
    assert len(cv["table"]) == 2 * 16 + 2 * 8
    # the one-standard-error rule: the fewest optional parts within best + SE, then the lowest p75
    best = min(cv["table"], key=lambda r: r["p75_m"])
    assert cv["best"] == best and cv["standard_error_m"] > 0
    parts = [(r["hde_gate_deg"] > 0) + (r["fix_sigma_m"] is not None)
             + (r["fix_sigma_m"] is not None and r["knn_radius_m"] is not None)
             + (r["corridor_gate_m"] > 0) + (r["own_path_gate_m"] > 0) + bool(r["per_device_k"])
             + (r["heading_tau_s"] > 0)
             for r in cv["table"]]
    within = [(n, r["p75_m"]) for n, r in zip(parts, cv["table"], strict=True)
              if r["p75_m"] <= best["p75_m"] + cv["standard_error_m"]]
    assert (n_parts(cv["chosen"]), cv["chosen"]["p75_m"]) == min(within)
    # the heading stage's noise pair is every row's of the second stage, and the venue's filter
    noise = cv["heading"]["heading_noise_deg"]
    assert all(r["heading_noise_deg"] == noise for r in cv["table"])
    assert cv["chosen"]["heading_noise_deg"] == noise
    assert np.degrees([venue.params.bias_sigma_rad, venue.params.hde_sigma_rad]) == \
        pytest.approx(noise)
    venue.save(tmp_path / "v.json")
    v2 = Venue.load(tmp_path / "v.json")
    assert v2.to_dict() == venue.to_dict()
    (tmp_path / "bad.json").write_text('{"format": "pocketnav-venue", "version": 1}')
    with pytest.raises(InputError, match="incomplete or malformed"):
        Venue.load(tmp_path / "bad.json")
    with pytest.raises(InputError, match="not a venue file"):
        Venue.load(_write(tmp_path / "m.json", "{}"))
    doc = venue.to_dict()  # a filter value that is not a number is refused, not converted
    for bad in (True, "0.5"):
        doc["filter"] = dict(venue.to_dict()["filter"], hde_gate_rad=bad)
        with pytest.raises(InputError, match=rf"filter\.hde_gate_rad: expected a number or "
                                             rf"null, got {bad!r}"):
            Venue.from_dict(json.loads(json.dumps(doc)))


def test_a_walk_tracked_with_the_built_venue_equals_one_tracked_with_its_file(venue, tmp_path):
    """The file rounds the fingerprints (0.01 dB, 1 mm) and corridors (1 mm): build_venue returns
    the venue as its file holds it, so that a study or batch tracking with the venue in memory
    gets the numbers ``pocketnav track --venue FILE`` gets, to the last bit."""
    venue.save(tmp_path / "v.json")
    v2 = Venue.load(tmp_path / "v.json")
    w = prepare(walk("loop", 99))
    for m in METHODS:
        a, b = track_walk(w, venue, m), track_walk(w, v2, m)
        assert np.array_equal(a.xy_m, b.xy_m, equal_nan=True), m
        assert np.array_equal(a.extra["floor"], b.extra["floor"]), m


def test_the_route_bootstrap_standard_error_by_hand():
    """Route a's errors are all 1 m, route b's all 3 m, as many: a draw of (a, a) has p75 1 m and
    every other draw 3 m (hazen), so the p75 is 3 - 2 Bernoulli(1/4): SE = 2 sqrt(3/16) = 0.866."""
    e = [{"error_m": np.ones(8)}, {"error_m": np.full(8, 3.0)}]
    se = route_bootstrap_se(e, ["a", "b"], ["a", "b"], n=2000, seed=1)
    assert se == pytest.approx(2 * np.sqrt(3 / 16), abs=0.05)
    assert route_bootstrap_se([e[0], e[0]], ["a", "b"], ["a", "b"]) == 0.0


def _write(p, text):
    p.write_text(text)
    return p


def test_a_single_route_venue_says_it_was_not_cross_validated(survey):
    v = build_venue(survey[:2], grid=GRID)
    assert any("single route" in n for n in v.notes)
    assert v.cv["protocol"].startswith("none")


def test_a_new_walk_is_tracked_from_its_first_landmark_with_every_method(venue):
    w = prepare(walk("loop", 99))
    lm = w.landmarks
    scores = {}
    for m in METHODS:
        tr = track_walk(w, venue, m)
        assert tr.t_s[0] == lm.t_s[0] and tr.x_m[0] == lm.x_m[0]  # starts at the first landmark
        assert np.all(np.diff(tr.t_s) == pytest.approx(0.5))
        e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                            np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor)
        scores[m] = competition_score(e)
    # dead reckoning with the learnt K and offset closes a 100 m loop within 2 m at every corner
    assert scores["pdr"]["p75_m"] < 2.0 and scores["pdr"]["floor_hit"] == 1.0
    assert scores["fused"]["p75_m"] < 2.0
    # the radio alone is far coarser than the steps; WLS on the learnt transmitters (each within
    # 4 m, 3 dB RSS noise) stays within a few metres (3.6 m measured; a wrong range model is tens)
    assert scores["knn"]["p75_m"] > scores["pdr"]["p75_m"]
    assert scores["wls"]["p75_m"] < 5.0 and scores["wls"]["floor_hit"] == 1.0


def test_each_phone_model_gets_its_own_step_length_constant():
    from pocketnav.venue.build import per_device_pdr

    a = [prepare(walk(r, s, device="A")) for r in ("loop", "ell") for s in (1, 2)]
    b = [prepare(walk(r, s, step_len_m=0.8, device="B")) for r in ("loop", "ell") for s in (3, 4)]
    few = [prepare(walk("loop", 5, device="C"))]
    got = per_device_pdr(a + b + few)
    assert set(got) == {"A", "B"}  # C has fewer than MIN_DEVICE_WALKS survey walks
    assert got["B"]["weinberg_k"] / got["A"]["weinberg_k"] == pytest.approx(0.8 / 0.7, rel=0.03)
    v = build_venue(a + b + few, grid=replace(GRID, per_device_k=(True,)))
    assert v.pdr_for("B") == (got["B"]["weinberg_k"], v.heading_offset_rad)
    assert v.pdr_for("C") == (v.weinberg_k, v.heading_offset_rad)
    # when the leave-route-out picks one constant, every phone gets it
    one = build_venue(a + b + few, grid=replace(GRID, per_device_k=(False,)))
    assert one.per_device == {} and one.pdr_for("B") == (one.weinberg_k, one.heading_offset_rad)


def test_a_step_and_a_fix_at_the_same_time_to_a_microsecond_are_ordered_step_first():
    """A step on the 50 Hz grid and an epoch of the 1 s grid from the same first sample meet up
    to rounding, and the live tracker's clock offset changes that rounding: within
    ``TIE_S`` the step comes first whichever time is the larger, farther apart time decides."""
    from pocketnav.fusion.venue_ekf import FIX, STEP
    from pocketnav.venue.track import TIE_S, merge_events

    t_fix = np.array([71.0113, 80.0])
    for d in (1e-14, -1e-14, 0.0):
        t, kind, *_ = merge_events(np.array([71.0113 + d, 79.0]), np.ones(2), np.zeros(2),
                                   np.ones(2, bool), t_fix, np.zeros((2, 2)))
        assert list(kind) == [STEP, FIX, STEP, FIX], d
    t, kind, *_ = merge_events(np.array([71.0113 + 3 * TIE_S]), np.ones(1), np.zeros(1),
                               np.ones(1, bool), t_fix[:1], np.zeros((1, 2)))
    assert list(kind) == [FIX, STEP]
