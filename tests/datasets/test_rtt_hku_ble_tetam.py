"""Real radio recordings: rtt_hku (WiFi, known APs, continuous truth) and ble_tetam (BLE receivers)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.datasets import ble_tetam, rtt_hku
from pocketnav.errors import InputError


@pytest.mark.realdata
def test_rtt_hku_discovers_every_scene_and_walk():
    root = data_dir("rtt_hku")
    walks = rtt_hku.discover(root)
    scenes = {w.scene for w in walks}
    on_disk = {p.name for p in (root / "raw_data").iterdir()
               if (p / f"AP_idx_{p.name}.csv").is_file()}
    assert scenes == on_disk and len(scenes) >= 2
    for sc in scenes:  # every circle folder with cleaned files, two phones each
        circles = {p.name for p in (root / "raw_data" / sc).iterdir() if p.is_dir()}
        assert {w.circle for w in walks if w.scene == sc} == circles
    assert all(w.device in ("M1", "M2") for w in walks)
    s = rtt_hku.load(walks[0])
    assert len(s.anchors) >= 4 and len(s.wifi["phone"]) > 100 and s.truth is not None
    assert np.all(s.wifi["phone"].rss_dbm < 0)


def test_rtt_hku_unused_ap_and_bad_file(tmp_path):
    ap = tmp_path / "AP_idx_X.csv"
    ap.write_text("\ufeff,x,y\nAP1,1,2\nAP2,10000,10000\nAP3,0,0\n")
    a = rtt_hku.read_aps(ap)
    assert a.anchor_id.tolist() == ["AP1", "AP3"]
    ap.write_text(",x,y\nAP1,one,2\n")
    with pytest.raises(InputError, match=r"AP_idx_X.csv:2"):
        rtt_hku.read_aps(ap)


@pytest.mark.realdata
def test_rtt_hku_library_gmm_beats_pathloss():
    r = rtt_hku.validate(data_dir("rtt_hku"), only=["Library"])
    lib = r["summary"]["scenes"]["Library"]
    assert lib["gmm_beats_pathloss_ranging"]
    assert set(lib["feature_scores"]) == {"log10d", "d"}
    assert len(r["units"]) == lib["walks"] == 8
    for u, m in r["units"].items():
        assert m["group"] == u.split("/")[1]
        assert m["group"] not in {w.split("/")[1] for w in m["trained_on"]}  # held out
        assert {w.split("/")[2] for w in m["trained_on"]} == {u.split("/")[2]}  # same phone
        assert m["wls"]["wls-phone-gmm"]["epochs_with_fix"] > 0.9 * m["wls"]["wls-phone-gmm"]["epochs"]
    assert lib["pooled"]["wls-phone-gmm"]["rmse_m"] < 6.0


@pytest.mark.realdata
def test_ble_tetam_tracks():
    root = data_dir("ble_tetam")
    tracks = ble_tetam.discover(root)
    assert len(tracks) == len(list((root / "trk").glob("*.mbd"))) >= 2
    anchors, z, beacons = ble_tetam.read_devices(root / "cnf" / "tetam.dev")
    assert len(anchors) == 12 and len(beacons) == 1
    s = ble_tetam.load(next(t for t in tracks if t.track_id.startswith("straight_05")))
    assert s.repairs.get("rssi_out_of_range_rows_dropped") == 2


def test_ble_tetam_bad_row(tmp_path):
    (tmp_path / "cnf").mkdir()
    (tmp_path / "trk").mkdir()
    (tmp_path / "cnf" / "tetam.dev").write_text('Dongles:{"aa": [[0, 0, 1], 1, "s"]}\nBeacons:{"bb": [[], 1, "b"]}\n')
    (tmp_path / "trk" / "t.mbd").write_text("1.0,aa,bb,-60,1,1,1\n2.0,aa,bb,x,1,1,1\n")
    with pytest.raises(InputError, match=r"t.mbd:2"):
        ble_tetam.load(ble_tetam.discover(tmp_path)[0])


def test_unit_figures_from_a_result(tmp_path):
    st = {"rmse_m": 3.0, "p90_m": 5.0}
    res = {"units": {f"u{i}": {"ranging": {"pathloss": st, "gmm": st},
                               "wls": {"wls-phone": st, "wls-phone-gmm": st}} for i in range(3)}}
    (p,) = ble_tetam.figures(res, tmp_path)
    (q,) = rtt_hku.figures(res, tmp_path)
    assert p.stat().st_size > 1000 and q.stat().st_size > 1000 and p != q


@pytest.mark.realdata
def test_ble_tetam_single_track_is_reported_not_an_error(tmp_path):
    root = data_dir("ble_tetam")
    (tmp_path / "trk").mkdir()
    (tmp_path / "cnf").symlink_to(root / "cnf")
    one = sorted((root / "trk").glob("*.mbd"))[0]
    (tmp_path / "trk" / one.name).symlink_to(one)
    res = ble_tetam.validate(tmp_path)
    assert res["units"] == {} and res["summary"]["tracks"] == 1
    assert "needs two" in res["summary"]["note"]
    assert ble_tetam.figures(res, tmp_path) == []
