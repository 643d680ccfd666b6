"""EKF tuning on a calibration walk: picks the noise values the data calls for."""

from __future__ import annotations

import numpy as np

from fusion_synth import _inputs
from pocketnav.fusion.config import EkfConfig
from pocketnav.records import Landmarks, Trajectory
from pocketnav.session import Session
from pocketnav.tuning import tune_filter


def test_tuning_prefers_the_right_fix_variance_and_extends_the_grid():
    inp, xy = _inputs(seed=7)
    t = inp.t_s
    truth = Trajectory(t, xy[:, 0], xy[:, 1], "truth", heading_rad=np.zeros(len(t)))
    s = Session(meta={}, truth=truth, landmarks=Landmarks(t[[0, -1]], xy[[0, -1], 0], xy[[0, -1], 1]))
    grid = {"r_xy_m2": (0.01, 0.04)}  # far too small for 3 m fix noise: must be extended upwards
    res = tune_filter(s, None, "ekf", inputs=inp, grid=grid, base=EkfConfig(), methods=("ekf-smart",))
    assert res.scored_against == "truth"
    assert res.config.r_xy_m2 > 0.04
    assert any(r.get("extended") == "r_xy_m2" for r in res.table)
    assert res.score_m == min(r["score_m"] for r in res.table)
    full = tune_filter(s, None, "ekf", inputs=inp, methods=("ekf-smart",))
    # the default grid holds the true fix variance (3 m noise: 9 m^2), the restricted one does
    # not reach it (measured: full 1.278 m at r_xy 9.0, restricted 1.483 m at r_xy 2.56)
    assert full.score_m <= res.score_m
    assert full.config.r_xy_m2 == 9.0
    d = full.to_dict()
    assert d["grid_size"] == len(full.table) and len(d["top10"]) == 10
