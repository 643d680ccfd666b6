"""The venue's walkable space from survey walks and the pf venue method (tests/venue_synth.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue import build_venue, prepare, track_walk
from pocketnav.venue.build import BuildGrid
from pocketnav.venue.walkable import attach_walkable, walkable_of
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
    w = prepare(walk("loop", 99))
    lm = w.landmarks
    tr = track_walk(w, venue, "pf")
    assert tr.t_s[0] == lm.t_s[0] and tr.x_m[0] == lm.x_m[0]
    e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                        np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor)
    sc = competition_score(e)
    assert sc["p75_m"] < 2.0 and sc["floor_hit"] == 1.0
    sp = walkable_of(venue)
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
