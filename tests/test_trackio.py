"""Track files: the self-describing CSV (header lines, then a table that reads back) and GeoJSON in
WGS84 when the session has a geodetic frame, in the local frame (and saying so) otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.geo import LocalFrame
from pocketnav.records import Anchors, Trajectory
from pocketnav.session import Session
from pocketnav.trackio import track_csv_text, track_geojson, write_track_csv, write_track_geojson


def _track() -> Trajectory:
    t = np.array([1.0, 2.0, 3.0])
    return Trajectory(t, np.array([0.0, 1.5, np.nan]), np.array([0.0, -2.0, np.nan]), "ekf-smart",
                      cov_m2=np.broadcast_to(np.diag([4.0, 9.0]), (3, 2, 2)).copy(),
                      v_mps=np.array([0.0, 1.2, 1.1]), heading_rad=np.array([0.0, 0.5, 0.6]))


def test_csv_header_and_table_read_back(tmp_path: Path) -> None:
    tr = _track()
    text = track_csv_text(tr, {"method": "ekf-smart", "config": {"r_xy_m2": 9.0}})
    lines = text.splitlines()
    assert lines[0] == '# method: "ekf-smart"' and json.loads(lines[1][len("# config: "):]) == \
        {"r_xy_m2": 9.0}
    cols = lines[2].split(",")
    assert cols[:3] == ["t_s", "x_m", "y_m"] and "cov_yy_m2" in cols and "heading_rad" in cols
    data = np.genfromtxt(lines[3:], delimiter=",")
    np.testing.assert_array_equal(data[:, 0], tr.t_s)
    np.testing.assert_array_equal(data[:2, 1], [0.0, 1.5])
    assert np.isnan(data[2, 1])
    np.testing.assert_array_equal(data[:, cols.index("cov_yy_m2")], [9.0, 9.0, 9.0])
    p = write_track_csv(tmp_path / "t.csv", tr, {"method": "ekf-smart"})
    assert p.read_text() == track_csv_text(tr, {"method": "ekf-smart"})


def test_geojson_without_a_georeference_is_refused_saying_why() -> None:
    """Floor metres written as lon/lat put the building in the Gulf of Guinea (issue 16, item 6)."""
    s = Session(meta={}, anchors=Anchors(["a"], [10.0], [20.0]))
    with pytest.raises(InputError, match="GeoJSON needs the session's georeference"):
        track_geojson(_track(), s)


def test_geojson_skips_epochs_without_a_position_and_adds_the_anchors() -> None:
    frame = {"lat0_deg": 49.45, "lon0_deg": 11.08}
    s = Session(meta={"source": {"frame": frame}}, anchors=Anchors(["a"], [0.0], [0.0]))
    fc = track_geojson(_track(), s)
    line = fc["features"][0]
    assert len(line["geometry"]["coordinates"]) == 2 and line["properties"]["t_s"] == [1.0, 2.0]
    assert fc["features"][1]["geometry"]["coordinates"] == pytest.approx([11.08, 49.45])
    assert fc["features"][1]["properties"]["anchor_id"] == "a"


def test_geojson_in_wgs84_with_a_geodetic_frame(tmp_path: Path) -> None:
    frame = {"lat0_deg": 49.45, "lon0_deg": 11.08, "h0_m": 0.0, "origin": "test"}
    s = Session(meta={"source": {"frame": frame}})
    fc = track_geojson(_track(), s, {"pocketnav": "x"})
    lon, lat = fc["features"][0]["geometry"]["coordinates"][1]
    # 1.5 m east and 2 m south of the origin, by the frame's own inverse
    x, y = LocalFrame(49.45, 11.08, 0.0, "test").to_local(lat, lon)
    assert float(x) == pytest.approx(1.5, abs=1e-6) and float(y) == pytest.approx(-2.0, abs=1e-6)
    assert lat < 49.45 and lon > 11.08 and "RFC 7946" in fc["properties"]["coordinates"]
    p = write_track_geojson(tmp_path / "t.geojson", _track(), s)
    assert json.loads(p.read_text())["type"] == "FeatureCollection"
