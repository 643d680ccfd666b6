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


def test_edge_advice_says_what_to_do_and_what_was_widened():
    """Issue 16 (items 7, 10): 'at the grid edge' was printed with no advice."""
    from pocketnav.tuning import DEFAULT_GRID, edge_advice

    cfg = EkfConfig().to_dict() | {"q_psi_rad2ps": 12.8, "r_xy_m2": 2304.0, "q_xy_m2ps": 0.05}
    lines = edge_advice("ekf", ["q_psi_rad2ps"], cfg)
    assert len(lines) == 3
    edge = next(x for x in lines if "q_psi_rad2ps =" in x)
    assert "upper edge" in edge and "after 3 widenings" in edge
    assert lines[-1].startswith("tuning ekf: what to do about q_psi_rad2ps on an edge")
    assert "--ekf-config" in lines[-1]
    assert f"grid {min(DEFAULT_GRID['q_psi_rad2ps']):g} .. 0.2" in edge
    wide = next(x for x in lines if "r_xy_m2" in x)
    assert "widened beyond its grid (grid 4 .. 144) to 2304" in wide
    low = edge_advice("ekf", ["r_xy_m2"], cfg | {"r_xy_m2": 0.0625})
    assert any("lower edge" in x and "smaller values" in x for x in low)
    assert edge_advice("ekf", [], EkfConfig().to_dict() | {"r_xy_m2": 16.0, "q_xy_m2ps": 0.05,
                                                          "r_psi_rad2": 0.01,
                                                          "q_psi_rad2ps": 0.01}) == []


def test_calibrate_prints_what_to_do_when_tuning_ends_on_the_edge(tmp_path, monkeypatch, capsys):
    """Issue 16 (item 10): `calibrate` printed 'at the grid edge: ...' with no advice."""
    import pocketnav.pipeline as pipeline
    from pocketnav.cli import main
    from pocketnav.model import PositioningModel
    from pocketnav.rss.models import RssModels
    from pocketnav.session import write_session
    from pocketnav.tuning import TuningResult

    from helpers import small_session

    write_session(small_session(), tmp_path / "walk")
    cfg = EkfConfig().replace(q_psi_rad2ps=12.8)
    tuned = {"ekf": TuningResult(cfg, 3.2, "truth", [], ["q_psi_rad2ps"])}
    monkeypatch.setattr(pipeline, "calibrate_and_tune",
                        lambda *a, **k: (PositioningModel(rss=RssModels()), tuned))
    assert main(["calibrate", str(tmp_path / "walk"), "--out", str(tmp_path / "m.json")]) == 0
    out = capsys.readouterr().out
    assert "note: tuning ekf: q_psi_rad2ps = 12.8 is still on the upper edge" in out
    assert "note: tuning ekf: what to do about q_psi_rad2ps on an edge" in out
    assert "--ekf-config" in out
