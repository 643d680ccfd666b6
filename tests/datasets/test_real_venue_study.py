"""The leave-route-out study's core (scripts/real_venue_study.py) on a small subset of the IPIN 2023
logfiles (skipped without ../shared/data/ipin2023), and its floor rule for stair walks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import data_dir, load_script


def _study():
    return load_script("real_venue_study")


def test_route_and_stair_floor_rules():
    rv = _study()
    assert rv.route_of("IPIN2023_T3_TrainingTrial05_repetition03") == "05"
    with pytest.raises(ValueError, match="TrainingTrialNN"):
        rv.route_of("somewhere")
    # presses at 0, 10, 20 s on floors 0, -1, -1: the floor changes at 5 s (the segment's middle)
    f = rv.reference_floor(np.array([0.0, 10.0, 20.0]), np.array([0, -1, -1]),
                           np.array([0.0, 4.9, 5.0, 5.1, 15.0, 20.0]))
    assert f.tolist() == [0, 0, 0, -1, -1, -1]


@pytest.mark.realdata
def test_leave_route_out_core_on_three_routes():
    rv = _study()
    root = data_dir("ipin2023")
    grid = rv.Grid(k=(1, 4), wifi_window_s=(4.0,), ble_window_s=(2.0,))
    # three routes (the inner leave-route-out needs two training routes), one logfile each
    trials = rv.load_trials(root, grid, routes=["04", "05", "23"], per_route=1)
    assert [t.route for t in trials] == ["04", "05", "23"]
    res = rv.run_study(trials, grid)
    # the venue's extent: every estimate is a weighted mean of reference positions on the
    # training routes' landmark paths, so no horizontal error exceeds the landmarks' diameter
    lm = np.vstack([t.xy_lm for t in trials])
    diameter = float(np.max(np.hypot(*(lm[:, None, :] - lm[None, :, :]).transpose(2, 0, 1))))
    n_floors = 3  # levels 0, -1, -2: at most 2 floors of error, 15 m each
    for name, tr in zip([t.name for t in trials], trials, strict=True):
        unit = res["trials"][name]
        assert set(unit["methods"]) == set(rv.METHODS)
        for m, s in unit["methods"].items():
            assert s["n_points"] == len(tr.t_lm) - 1, m  # every landmark but the start, none missing
            assert s["n_missing"] == 0
            assert math.isfinite(s["p75_m"]) and 0.0 <= s["p75_m"] <= diameter + 15.0 * (n_floors - 1)
            assert 0.0 <= s["cep50_m"] <= s["cep95_m"] <= diameter
            assert 0.0 <= s["floor_hit"] <= 1.0
        # holding the start: the error at landmark j is its distance to the first landmark, and
        # these walks stay on one floor
        d = np.hypot(*(tr.xy_lm[1:] - tr.xy_lm[0]).T)
        start = unit["methods"]["start"]
        assert start["floor_hit"] == 1.0
        np.testing.assert_allclose(start["p75_m"], np.percentile(d, 75, method="hazen"), atol=1e-3)
    for m in rv.METHODS:
        assert res["pooled"][m]["n_points"] == sum(len(t.t_lm) - 1 for t in trials)
    for r, fold in res["folds"].items():
        assert r not in fold["train_routes"]  # the scored route never builds its own map
        for m in rv.METHODS[1:]:
            assert fold[m]["k"] in grid.k
    assert set(res["routes"]) == {"04", "05", "23"}
    assert res["routes"]["23"]["coverage_m"]["n_no_floor"] == len(trials[2].t_lm) - 1  # floor -2
    assert "**pooled**" in rv.markdown(res)
