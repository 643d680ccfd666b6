"""The venue's walkable space from survey walks and the pf venue method (tests/venue_synth.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue import build_venue, prepare, track_walk
from pocketnav.venue.build import BuildGrid
from pocketnav.venue.walkable import walkable_of
from pocketnav.venue.walkable_learn import attach_walkable
from venue_synth import ROUTES, stair_walk, walk

GRID = BuildGrid(windows=((("wifi", 4.0),),), k=(4,), fix_sigma_m=(10.0,),
                 hde_gate_deg=(0.0,), corridor_gate_m=(0.0,))


@pytest.fixture(scope="module")
def venue():
    survey = [prepare(walk(r, 1)) for r in ROUTES] + [prepare(stair_walk(7))]
    v = build_venue(survey, grid=GRID)
    attach_walkable(v, survey)
    return v


def test_width_and_stairs_are_learnt_from_the_survey(venue):
    info = venue.config["walkable"]
    assert 1.5 <= info["width_m"] <= 4.0 and info["n_stretches"] > 10
    conn = np.asarray(info["connectors"])
    assert len(conn) >= 2 and set(conn[:, 3:].ravel().tolist()) == {0.0, -1.0}
    sp = walkable_of(venue)
    assert sp.floors == (-1, 0)
    w = prepare(walk("loop", 99))  # a new walk's landmarks lie in the learnt corridors
    lm = w.landmarks
    assert sp.is_free(np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor).all()


def test_pf_tracks_a_new_walk_in_the_corridors(venue):
    """With the learnt share off the corridors and with the corridors as walls (0): a walk
    inside them is tracked within 2 m p75, and the walls hold the track in them."""
    w = prepare(walk("loop", 99))
    lm = w.landmarks
    sp = walkable_of(venue)
    walls = {**venue.config, "walkable": {**venue.config["walkable"], "off_walkable_p": 0.0}}
    for v in (venue, replace(venue, config=walls)):
        tr = track_walk(w, v, "pf")
        assert tr.t_s[0] == lm.t_s[0] and tr.x_m[0] == lm.x_m[0]
        e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                            np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor)
        sc = competition_score(e)
        assert sc["p75_m"] < 2.0 and sc["floor_hit"] == 1.0
    assert sp.is_free(tr.xy_m[1:], tr.extra["floor"][1:].astype(int)).mean() > 0.95


def test_unknown_stairs_let_the_floor_change_anywhere_without_opening_the_map(venue):
    """A multi-floor venue whose stairs were not learnt (no attach_walkable): the floor may change
    anywhere, but the grid stays the corridors' size and only the corridors are walkable."""
    import copy

    bare = copy.copy(venue)
    bare.config = {k: x for k, x in venue.config.items() if k != "walkable"}
    sp, known = walkable_of(bare), walkable_of(venue)
    assert sp.floors == known.floors == (-1, 0)
    assert sp.free.size <= 4 * known.free.size  # not a 1e9 m disc's grid
    share = sp.free.mean(axis=(1, 2))
    assert np.all(share < 0.5)  # corridors, not the whole grid
    assert np.all(sp.connectors[:, 2] > 1e5)  # the "anywhere" connector is kept for the filter


def _p75(w, tr):
    lm = w.landmarks
    e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                        np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor)
    return competition_score(e)["p75_m"]


def test_pf_degrades_gracefully_off_the_surveyed_corridors(venue):
    """A walk that leaves the survey's corridors (here: a venue that kept only the corridors along
    one side of the loop): with soft corridors the pf scores as well as ``fused`` (the same steps,
    building directions and kNN fixes in the EKF) instead of holding the particles in the
    corridors the walker left (the corridors as walls: about 18 m)."""
    from pocketnav.venue.walkable import OFF_WALKABLE_P

    info = venue.config["walkable"]
    assert info["off_walkable_p"] in OFF_WALKABLE_P
    assert set(info["cv"]["p75_m"]) == {str(p) for p in OFF_WALKABLE_P}
    keep = np.abs(venue.corridors[:, 3]) < 0.5  # the corridors along the loop's long sides
    w = prepare(walk("loop", 98))
    ref = _p75(w, track_walk(w, venue, "fused"))
    scores = {}
    for p in (0.0, 0.1, 1.0):
        v = replace(venue, corridors=venue.corridors[keep], corridor_floor=venue.corridor_floor[keep],
                    config={**venue.config, "walkable": {**info, "off_walkable_p": p}})
        assert walkable_of(v).free.mean() < walkable_of(venue).free.mean()
        scores[p] = _p75(w, track_walk(w, v, "pf"))
    assert scores[1.0] < ref + 0.3 and scores[0.1] < ref + 0.3, (scores, ref)
    assert scores[0.1] < scores[0.0], scores  # the corridors as walls hold the walker back
